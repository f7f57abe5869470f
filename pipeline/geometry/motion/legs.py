"""The legs of a creature and their gaits: legs from joint roles, paired front to back,
the gait by leg count and Froude number, the phase of each leg, where its stance lies and
the stride it can reach, and how near neighbouring legs come (no pxr here).

Conventions as in skeleton.py: column vectors, world = R @ local, metres, +Z forward, +Y up.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from bestiary.geometry.skeleton import Skeleton

GRAVITY = 9.81   # m/s^2

# duty factor and phase per leg; legs are keyed (pair index front to back, side)
# (Hildebrand's duty factor: the stance's share of a stride) at a run; a biped's and a
# pacer's run and a gallop have a flight phase, all feet off the ground
GAIT_DUTY = {"biped": 0.35, "walk": 0.65, "trot": 0.35, "pace": 0.35, "gallop": 0.25,
             "tripod": 0.5, "metachronal": 0.6, "undulate": 0.0}
# and at a walk (Fr below WALK_BELOW): two feet down at once, or more
WALK_DUTY = {"biped": 0.62, "pace": 0.6, "tripod": 0.6, "metachronal": 0.75}
WALK_BELOW = 0.5


def duty_factor(gait: str, froude: float) -> float:
    """The duty factor of `gait` at Froude number `froude`."""
    if froude < WALK_BELOW and gait in WALK_DUTY:
        return WALK_DUTY[gait]
    return GAIT_DUTY[gait]


@dataclass(frozen=True)
class Leg:
    """A leg from its hip to its foot; `knee` is -1 for a one-bone leg. `chain` is every joint
    from the hip to the foot. side: "L" (+X), "R" or "" on the midline."""

    hip: int
    knee: int
    foot: int
    chain: tuple[int, ...]
    side: str
    pair: int = 0




def find_legs(skeleton: Skeleton) -> list[Leg]:
    """Legs from roles: a chain starting at a "leg" joint whose parent is not leg or foot,
    down to its first "foot" joint (else its last leg joint). Pairs are numbered front to
    back by hip position."""
    roles, parents, pos = skeleton.roles, skeleton.parents, skeleton.positions
    limb = [bool({"leg", "foot"} & set(r)) for r in roles]
    children: list[list[int]] = [[] for _ in parents]
    for c in np.flatnonzero(parents >= 0):
        children[parents[c]].append(int(c))
    legs = []
    for hip in range(len(parents)):
        if "leg" not in roles[hip] or (parents[hip] >= 0 and limb[parents[hip]]):
            continue
        chain = [hip]
        while "foot" not in roles[chain[-1]]:
            nxt = [c for c in children[chain[-1]] if limb[c]]
            if not nxt:
                break
            chain.append(nxt[0])
        if len(chain) < 2:
            continue
        foot = chain[-1]
        x = pos[foot][0] - pos[0][0]
        side = "L" if x > 1e-6 else "R" if x < -1e-6 else ""
        legs.append(Leg(hip, chain[1] if len(chain) >= 3 else -1, foot, tuple(chain), side))
    # pairs front to back: rank hips by forward position within each side
    out = []
    for side in ("L", "R", ""):
        mine = sorted((leg for leg in legs if leg.side == side),
                      key=lambda leg: -pos[leg.hip][2])
        out += [Leg(leg.hip, leg.knee, leg.foot, leg.chain, side, pair)
                for pair, leg in enumerate(mine)]
    return sorted(out, key=lambda leg: (leg.pair, leg.side))


def choose_gait(legs: list[Leg], requested: str, froude: float) -> str:
    """The gait for this many legs; quadrupeds pick walk, trot or gallop by Froude number
    (Alexander's transitions near Fr 0.5 and 2.5) unless one is requested."""
    if not legs:
        return "undulate"
    pairs = max(leg.pair for leg in legs) + 1
    if len(legs) <= 2:
        return "biped"
    if len(legs) == 4 and pairs == 2:
        if requested in ("walk", "trot", "pace", "gallop"):
            return requested
        return "walk" if froude < 0.5 else "trot" if froude < 2.5 else "gallop"
    if len(legs) == 6 and pairs == 3:
        return "tripod"
    return "metachronal"


def leg_phases(legs: list[Leg], gait: str) -> np.ndarray:
    """(legs,) phase offsets in cycles, from the gait's phase table."""
    pairs = max((leg.pair for leg in legs), default=0) + 1
    table = {
        "biped": {(0, "L"): 0.0, (0, "R"): 0.5, (0, ""): 0.0},
        "walk": {(1, "L"): 0.0, (0, "L"): 0.25, (1, "R"): 0.5, (0, "R"): 0.75},
        "trot": {(0, "L"): 0.0, (1, "R"): 0.0, (0, "R"): 0.5, (1, "L"): 0.5},
        "gallop": {(1, "L"): 0.0, (1, "R"): 0.1, (0, "L"): 0.5, (0, "R"): 0.6},
    }.get(gait)
    out = []
    for leg in legs:
        if table is not None and (leg.pair, leg.side) in table:
            out.append(table[(leg.pair, leg.side)])
        elif gait == "pace":     # each side's legs together, the sides half a cycle apart
            out.append(0.5 if leg.side == "R" else 0.0)
        elif gait == "tripod":   # L1 R2 L3 together, then R1 L2 R3
            out.append(0.0 if (leg.pair % 2 == 0) == (leg.side == "L") else 0.5)
        else:                    # a wave from the back forward on each side, sides opposed
            out.append(((pairs - 1 - leg.pair) / pairs + (0.5 if leg.side == "R" else 0.0)) % 1)
    return np.array(out)


def hip_height(skeleton: Skeleton, legs: list[Leg]) -> float:
    """Mean height of the hips above the ground (metres); the body's centre without legs."""
    if legs:
        return float(np.mean([skeleton.positions[leg.hip][1] for leg in legs]))
    return float(max(skeleton.positions[0][1], skeleton.radii[0]))


def leg_clearance(skeleton: Skeleton, legs: list[Leg], world_positions: np.ndarray) -> float:
    """The least gap (metres; negative where they overlap) between neighbouring legs on
    one side over every frame of world_positions (f, j, 3): each leg's bones from the hip
    down, sampled as spheres of the interpolated radius (the round cones
    the skin is made of), its toes included. inf with fewer than two legs on a side."""
    return float(leg_clearances(skeleton, legs, world_positions, len(world_positions))[0])


def leg_clearances(skeleton: Skeleton, legs: list[Leg], world_positions: np.ndarray,
                   block: int) -> np.ndarray:
    """(k,) leg_clearance of each run of `block` frames of world_positions (k * block, j, 3),
    metres: several trial cycles posed end to end, measured at once."""
    radii = skeleton.radii
    k = len(world_positions) // block
    if len(world_positions) != k * block:
        raise ValueError(f"want whole blocks of {block} frames; got {len(world_positions)}")
    worst = np.full(k, np.inf)
    samples = {leg.foot: _leg_samples(leg, toes_of(skeleton, leg)) for leg in legs}
    for side in ("L", "R"):
        same = sorted((leg for leg in legs if leg.side == side), key=lambda leg: leg.pair)
        for a, b in zip(same, same[1:], strict=False):
            (ia, ja, ta), (ib, jb, tb) = samples[a.foot], samples[b.foot]
            pa = (1 - ta)[:, None] * world_positions[:, ia] + ta[:, None] * world_positions[:, ja]
            pb = (1 - tb)[:, None] * world_positions[:, ib] + tb[:, None] * world_positions[:, jb]
            ra = (1 - ta) * radii[ia] + ta * radii[ja]
            rb = (1 - tb) * radii[ib] + tb * radii[jb]
            diff = pa[:, :, None] - pb[:, None]
            squared = np.add.reduce(diff * diff, axis=-1)            # norm's own sum
            nearest = squared.reshape(k, block, *squared.shape[1:]).min(axis=1)
            gaps = np.sqrt(nearest) - (ra[:, None] + rb[None])
            worst = np.minimum(worst, gaps.reshape(k, -1).min(axis=1))
    return worst


def _leg_samples(leg: Leg, toes: list[tuple[int, int]] = ()
                 ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(from joints, to joints, t): points along a leg's bones from the hip to the foot,
    closest along the thigh (a knee swinging forward meets the hip and thigh ahead), and
    along its `toes` bones (parent, toe): a hind toe reaches the heel ahead."""
    start, end, t = [], [], []
    bones = [*zip(leg.chain, leg.chain[1:], strict=False), *toes]
    for k, (a, b) in enumerate(bones):
        ts = np.linspace(0.0, 1.0, 6) if k == 0 else np.linspace(0.2, 1.0, 5)
        start += [a] * len(ts)
        end += [b] * len(ts)
        t += list(ts)
    return np.array(start), np.array(end), np.array(t)


def toes_of(skeleton: Skeleton, leg: Leg) -> list[tuple[int, int]]:
    """The bones (parent, joint) below a leg's foot whose joints are feet too (toes, a
    tarsus), parents first."""
    bones, below = [], [leg.foot]
    while below:
        parent = below.pop(0)
        for child in np.flatnonzero(skeleton.parents == parent):
            if "foot" in skeleton.roles[child]:
                bones.append((parent, int(child)))
                below.append(int(child))
    return bones


def stance_centre(skeleton: Skeleton, leg: Leg) -> np.ndarray:
    """(3,) metres: where the middle of a leg's stance lies in the run, its rest foot moved
    fore or aft to right under its hip. A standing body plan rakes its front legs forward
    to bring the feet under the centre of mass, and a stance around that foot made the
    leg reach its stride's whole front half beyond the rake: the body crouched to the cap
    and the swinging knees came up under the hips and shoulders ahead of them."""
    centre = skeleton.positions[leg.foot].copy()
    centre[2] = skeleton.positions[leg.hip][2]
    return centre


MAX_CROUCH = 0.2   # of the hip height: any deeper and the run reads as a squat


def fit_stride(skeleton: Skeleton, legs: list[Leg], duty: float, stride: float,
               bob: float) -> tuple[float, float]:
    """(stride, crouch): lower the body by `crouch` metres (at most MAX_CROUCH of the hip
    height) so that every leg reaches both ends of its stance at 95 % of its length, with
    the bob on top; shorten the stride where even that is not enough."""
    return stride_fitter(skeleton, legs, duty, bob)(stride)


def stride_fitter(skeleton: Skeleton, legs: list[Leg], duty: float, bob: float):
    """fit_stride's function of the stride (metres) alone, its legs' reaches measured once:
    a stride search fits a dozen strides to the same legs."""
    needs = []
    for leg in legs:
        hip = skeleton.positions[leg.hip]
        joints = [leg.hip] + ([leg.knee] if leg.knee >= 0 else []) + [leg.foot]
        reach = 0.95 * float(np.sum(np.linalg.norm(np.diff(skeleton.positions[joints], axis=0),
                                                   axis=1)))
        d = stance_centre(skeleton, leg) - hip
        needs.append((reach, abs(d[0]), abs(d[1]), abs(d[2])))
    h = hip_height(skeleton, legs)
    max_crouch = MAX_CROUCH * h

    def crouch_for(length: float) -> float | None:
        worst = 0.0
        for reach, dx, dy, dz in needs:
            room = reach ** 2 - dx ** 2 - (dz + duty * length / 2) ** 2
            if room <= 0:
                return None
            worst = max(worst, dy + bob - math.sqrt(room))
        return worst if worst <= max_crouch else None

    def fit(stride: float) -> tuple[float, float]:
        for length in stride * np.linspace(1.0, 0.1, 19):
            crouch = crouch_for(length)
            if crouch is not None:
                return float(length), max(crouch, 0.0)
        return 0.1 * stride, max_crouch

    return fit


KNEE_FLEX_MIN = math.radians(20.0)   # issue 42: every knee (or elbow) flexes this much a cycle
# aimed at where the plan falls short: the spine's bends and the roll move the hips a little
# off the body's line, so the knee measured on the baked clip comes out a few degrees off
# (up to 8 on many-jointed arthropod legs, whose two-bone model is rougher: 25 left 9 of
# 1000 prior plans under 20)
KNEE_FLEX_AIM = math.radians(30.0)


def knee_bounds(skeleton: Skeleton, leg: Leg) -> tuple[float, float]:
    """(thigh, shin) metres: the two bones of a leg's two-bone IK (hip to knee, knee to foot;
    the joints between knee and foot ride rigidly)."""
    pos = skeleton.positions
    return (float(np.linalg.norm(pos[leg.knee] - pos[leg.hip])),
            float(np.linalg.norm(pos[leg.foot] - pos[leg.knee])))


def knee_angle(thigh: float, shin: float, reach: np.ndarray) -> np.ndarray:
    """(f,) radians the knee is bent between the thigh and the shin (0: straight) for a foot
    `reach` (f,) metres from the hip, clipped to the reach the two bones have."""
    d = np.clip(reach, abs(thigh - shin) + 1e-9, (thigh + shin) * (1 - 1e-9))
    inner = np.arccos(np.clip((thigh ** 2 + shin ** 2 - d ** 2) / (2 * thigh * shin), -1, 1))
    return np.pi - inner


def tuck_swing(skeleton: Skeleton, leg: Leg, targets: np.ndarray, hips: np.ndarray,
               swing: np.ndarray) -> np.ndarray:
    """(..., f, 3) metres: a leg's foot targets with the swing drawn in towards the hip, just
    so far that the knee flexes KNEE_FLEX_AIM over the cycle, or the targets as they are
    where it already does (or the leg has one bone). A sprawling insect's foot, far out
    beside its hip, barely changes its reach over a stride (the stride is across the reach,
    not along it), and a short stride changes anyone's little: the knee stayed within 12-18
    degrees. A swinging leg folds (the tibia flexes as the femur levates) and unfolds to
    touch down.

    targets : (..., f, 3) the feet's IK targets, a cycle (or several trial cycles, on the
    leading axes: each drawn in on its own)   hips : (..., f, 3) where the hip is on each
    frame   swing : (f,) 0 in stance, rising to 1 at mid-swing and back (its shape: zero
    speed at lift-off and touch-down).
    """
    if leg.knee < 0 or not (swing > 0).any():
        return targets
    thigh, shin = knee_bounds(skeleton, leg)
    reach = np.linalg.norm(targets - hips, axis=-1)                         # (..., f)
    bent = knee_angle(thigh, shin, reach)
    short = np.ptp(bent, axis=-1) < KNEE_FLEX_AIM                           # (...)
    if not short.any():
        return targets
    out = targets.copy()
    up = swing > 0
    for k in map(tuple, np.argwhere(short)):          # () for a single cycle
        # the reach at which the knee is bent KNEE_FLEX_AIM more than at its straightest
        bend = min(float(bent[k].min()) + KNEE_FLEX_AIM, np.pi - 1e-6)
        need = math.sqrt(thigh ** 2 + shin ** 2 + 2 * thigh * shin * math.cos(bend))
        # the least pull that brings some swing frame in to `need` (the frames are discrete)
        pull = float(np.clip(((1.0 - need / reach[k][up]) / swing[up]).min(), 0.0, 1.0))
        out[k] = hips[k] + (targets[k] - hips[k]) * (1.0 - pull * swing)[:, None]
    return out
