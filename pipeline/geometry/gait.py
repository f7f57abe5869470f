"""Gait planning and cycles: legs from joint roles, phase tables by leg count, stride from hip
height (Alexander: stride ~ 2.3 h Fr^0.3), analytic two-bone IK that plants the feet, and
secondary motion; baked as joint-local transforms on every frame (no pxr here).

Conventions as in skeleton.py: column vectors, world = R @ local, metres, +Z forward, +Y up.
A cycle is authored in place: the body stays near the origin and planted feet slide
backwards at the body's speed, so that adding the root motion (speed x time along +Z, which
the world stage applies) leaves them fixed on the ground.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field

import numpy as np

from bestiary.geometry.clearance import chain_samples, depth_between
from bestiary.geometry.rotations import align, axis_angle, quaternions
from bestiary.geometry.skeleton import Skeleton, descends, first_of_role, joint_depths

GRAVITY = 9.81   # m/s^2

# duty factor and phase per leg; legs are keyed (pair index front to back, side)
GAIT_DUTY = {"biped": 0.4, "walk": 0.65, "trot": 0.45, "pace": 0.45, "gallop": 0.3, "tripod": 0.5,
             "metachronal": 0.65, "undulate": 0.0}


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


@dataclass
class Clip:
    """A baked cycle. Arrays are per frame f (n_frames) and joint j, in joint-local space:
    translations (f, j, 3) metres, rotations (f, j, 4) unit quaternions (w, x, y, z), scales
    (j, 3). world_positions (f, j, 3): the joints in skeleton space, for checks.
    stance: foot joint -> (f,) bool, planted on that frame. root_motion: (3,) metres the body
    travels per cycle; speed in m/s."""

    name: str
    gait: str
    fps: float
    cycle_frames: int
    translations: np.ndarray
    rotations: np.ndarray
    scales: np.ndarray
    world_positions: np.ndarray
    root_motion: np.ndarray
    speed: float
    stance: dict[int, np.ndarray] = field(default_factory=dict)

    @property
    def n_frames(self) -> int:
        return len(self.rotations)


@dataclass(frozen=True)
class GaitParams:
    fps: float = 24.0
    cycle_frames: int = 0          # 0: from the stride frequency
    gait: str = "auto"             # auto | walk | trot | pace | gallop (quadrupeds)
    froude: float = 1.0            # run: Fr = v^2 / (g h)
    step_height: float = 0.12      # swing lift, as a fraction of hip height
    min_frames: int = 72           # clips repeat whole cycles to at least this many frames


# ---------------------------------------------------------------- the legs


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


# ---------------------------------------------------------------- the cycle


@dataclass
class Plan:
    """What moves each joint: extra local rotations (axis in rest world space, angles (f,)),
    joints whose world rotation holds its rest value, and leg IK targets."""

    sway: dict[int, list[tuple[np.ndarray, np.ndarray]]] = field(default_factory=dict)
    steady: set[int] = field(default_factory=set)
    targets: dict[int, np.ndarray] = field(default_factory=dict)   # foot -> (f, 3)
    root_offset: np.ndarray | None = None                          # (f, 3)

    def add(self, joint: int, axis, angles: np.ndarray) -> None:
        self.sway.setdefault(joint, []).append((np.asarray(axis, dtype=np.float64), angles))

    def copy(self) -> Plan:
        """A plan to add trial turns to: its own sway lists, the rest shared."""
        return dataclasses.replace(self, sway={j: list(v) for j, v in self.sway.items()})


def hip_height(skeleton: Skeleton, legs: list[Leg]) -> float:
    """Mean height of the hips above the ground (metres); the body's centre without legs."""
    if legs:
        return float(np.mean([skeleton.positions[leg.hip][1] for leg in legs]))
    return float(max(skeleton.positions[0][1], skeleton.radii[0]))


def run_cycle(skeleton: Skeleton, params: GaitParams = GaitParams()) -> Clip:
    """The run cycle: gait by leg count, stride from hip height, feet planted by IK."""
    legs = find_legs(skeleton)
    gait = choose_gait(legs, params.gait, params.froude)
    h = hip_height(skeleton, legs)
    if gait == "undulate":
        return _undulate(skeleton, params, h)
    speed = math.sqrt(params.froude * GRAVITY * h)
    stride = 2.3 * h * params.froude ** 0.3
    frequency = speed / stride
    bob_amplitude = 0.025 * h
    if params.cycle_frames:
        cycle = int(params.cycle_frames)
    else:
        cycle = max(8, round(params.fps / frequency))
    runs = {name: _RunSearch(skeleton, params, legs, name, cycle, stride, bob_amplitude, h)
            for name in (gait, "pace")}
    kept = runs[gait].longest(PACE_BELOW)
    if kept is None and params.gait == "auto" and gait not in ("biped", "pace"):
        # Long legs on a short body: pace, as camels and giraffes do, so each side's legs
        # swing together and keep their spacing, rather than shuffle at a fraction of the
        # stride
        paced = runs["pace"].longest(PACE_BELOW)
        if paced is not None:
            return runs["pace"].clip_off_tails(paced)
        kept, paced = runs[gait].longest(0.0), runs["pace"].longest(0.0)
        if (paced or 0.0) > (kept or 0.0):
            return runs["pace"].clip_off_tails(paced)
    elif kept is None:
        kept = runs[gait].longest(0.0)
    return runs[gait].clip_off_tails(max(kept or 0.0, 1 / 64))


PACE_BELOW = 0.5   # pace when the gait keeps its legs apart only below half its stride
# a run shortens its stride down to this share of the legs' own to keep its legs off the
# tails (no further: below it, the tails' lift is left to do what it can)
TAIL_STRIDE_FLOOR = 0.25


class _RunSearch:
    """The run of one gait at shares of the full stride. Cruse's rule for walking insects:
    a leg's front end of stance lies behind the back end of the leg ahead's, so the stride
    is the longest at which neighbouring legs on one side never touch over the cycle. The
    rhythm stays, so a shorter stride is a slower run."""

    def __init__(self, skeleton, params, legs, gait, cycle, stride, bob_amplitude, h):
        self.skeleton, self.params, self.legs, self.gait = skeleton, params, legs, gait
        self.cycle, self.stride, self.bob_amplitude, self.h = cycle, stride, bob_amplitude, h
        self.duty, self.phases = GAIT_DUTY[gait], leg_phases(legs, gait)
        # the legs' positions hang on their chains (toes too) and the spine above them alone
        self.chains = _with_ancestors(skeleton.parents, [
            *(j for leg in legs for j in leg.chain),
            *(toe for leg in legs for _, toe in toes_of(skeleton, leg))])

    def _plan(self, share: float, params: GaitParams) -> tuple[Plan, dict, float]:
        length, crouch = _fit_stride(self.skeleton, self.legs, self.duty, self.stride * share,
                                     self.bob_amplitude)
        return (*_run_plan(self.skeleton, params, self.legs, self.gait, self.phases,
                           self.duty, self.cycle, length, crouch, self.bob_amplitude, self.h),
                length)

    def clear(self, share: float) -> bool:
        """Whether neighbouring legs keep apart over one cycle at this share of stride."""
        one_cycle = dataclasses.replace(self.params, min_frames=self.cycle)
        world_p = _pose(self.skeleton, self._plan(share, one_cycle)[0], self.legs,
                        self.chains)[1]
        return leg_clearance(self.skeleton, self.legs, world_p) >= 0.0

    def longest(self, floor: float) -> float | None:
        """The largest share in [floor, 1] that keeps the legs apart (bisected to 1/64),
        or None when even `floor` does not."""
        if self.clear(1.0):
            return 1.0
        if floor > 0.0 and not self.clear(floor):
            return None
        low, high = floor, 1.0
        while high - low > 1 / 64:   # clearance shrinks with the stride
            mid = 0.5 * (low + high)
            low, high = (mid, high) if self.clear(mid) else (low, mid)
        return low if low > 0.0 else None

    def clip(self, share: float) -> Clip:
        plan, stance, length = self._plan(share, self.params)
        hold_arms_clear(self.skeleton, plan, self.legs)
        clip = bake_tails_up(self.skeleton, plan, self.legs, "run", self.gait,
                              self.params.fps, self.cycle)
        clip.root_motion = np.array([0.0, 0.0, length])
        clip.speed = length / (self.cycle / self.params.fps)
        clip.stance = stance
        return clip

    def clip_off_tails(self, share: float) -> Clip:
        """clip(share), or the clip at the longest shorter share (bisected to 1/64, down to
        TAIL_STRIDE_FLOOR of `share`) on which no leg goes into a tail: the outer tails of a
        wide fan leave the rump where the rear legs' shins and thighs swing back, and no
        pitch of the tails at their roots moves a tail's root."""
        clip = self.clip(share)
        samples = chain_samples(self.skeleton)
        if samples is None or not (samples.role == "tail").any():
            return clip

        def into_legs(clip: Clip) -> float:
            return depth_between(samples, clip.world_positions, samples.role == "tail",
                                 samples.role == "leg", within=0.0)[0]

        if into_legs(clip) <= 0.0:
            return clip
        low, high = TAIL_STRIDE_FLOOR * share, share
        kept = self.clip(low)
        if into_legs(kept) > 0.0:
            return clip
        while high - low > 1 / 64:
            mid = 0.5 * (low + high)
            trial = self.clip(mid)
            if into_legs(trial) <= 0.0:
                low, kept = mid, trial
            else:
                high = mid
        return kept


def _run_plan(skeleton: Skeleton, params: GaitParams, legs: list[Leg], gait: str,
              phases: np.ndarray, duty: float, cycle: int, stride: float, crouch: float,
              bob_amplitude: float, h: float) -> tuple[Plan, dict[int, np.ndarray]]:
    """(plan, stance) of the run cycle at one stride (metres) and crouch (metres the body
    is lowered): the feet's IK targets, the bob and roll, and the secondary motion."""
    n_frames = cycle * max(1, math.ceil(params.min_frames / cycle))
    u_body = np.arange(n_frames) / cycle                              # cycles since frame 1
    plan = Plan()
    lift = params.step_height * h
    stance = {}
    for leg, phase in zip(legs, phases, strict=True):
        rest = stance_centre(skeleton, leg)
        u = np.mod(u_body - phase, 1.0)
        on = u < duty
        s = np.clip((u - duty) / (1.0 - duty), 0.0, 1.0)
        # stance: back from +duty*L/2 to -duty*L/2; swing: a cycloid forward in the world
        # (no speed at lift-off and touch-down), less the body's own travel
        dz = np.where(on, duty * stride * 0.5 - u * stride,
                      -duty * stride * 0.5 + stride * (s - np.sin(2 * np.pi * s) / (2 * np.pi))
                      - (1.0 - duty) * stride * s)
        dy = np.where(on, 0.0, lift * 0.5 * (1.0 - np.cos(2 * np.pi * s)))
        plan.targets[leg.foot] = rest + np.stack([np.zeros_like(dz), dy, dz], -1)
        stance[leg.foot] = on
    angle = 2 * np.pi * u_body
    bounces = 1 if gait == "gallop" else 2
    bob = -crouch - bob_amplitude * np.cos(bounces * angle)
    plan.root_offset = np.stack([np.zeros_like(bob), bob, np.zeros_like(bob)], -1)
    root = int(np.flatnonzero(skeleton.parents < 0)[0])
    if gait == "gallop":
        plan.add(root, [1.0, 0.0, 0.0], np.radians(4.0) * np.sin(angle))
    else:
        plan.add(root, [0.0, 0.0, 1.0], np.radians(2.5) * np.sin(angle))
    _secondary(skeleton, plan, legs, phases, angle, amplitude=1.0)
    return plan, stance


def leg_clearance(skeleton: Skeleton, legs: list[Leg], world_positions: np.ndarray) -> float:
    """The least gap (metres; negative where they overlap) between neighbouring legs on
    one side over every frame of world_positions (f, j, 3): each leg's bones from the hip
    down, sampled as spheres of the interpolated radius (the round cones
    the skin is made of), its toes included. inf with fewer than two legs on a side."""
    radii, worst = skeleton.radii, np.inf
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
            nearest = np.add.reduce(diff * diff, axis=-1).min(axis=0)    # norm's own sum
            worst = min(worst, float((np.sqrt(nearest) - (ra[:, None] + rb[None])).min()))
    return worst


def _leg_samples(leg: Leg, toes: list[tuple[int, int]] = ()
                 ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(from joints, to joints, t): points along a leg's bones from the hip to the foot,
    closest along the thigh (a knee swinging forward meets the hip and thigh ahead), and
    along its `toes` bones (parent, toe): a hind toe reaches the heel ahead."""
    start, end, t = [], [], []
    bones = [*zip(leg.chain, leg.chain[1:], strict=False), *toes]
    for k, (a, b) in enumerate(bones):
        ts = np.linspace(0.0, 1.0, 6) if k == 0 else np.linspace(0.25, 1.0, 4)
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


def chain_shares(skeleton: Skeleton) -> dict:
    """role -> f(total degrees) -> radians per joint: a sway spread over a chain's joints, so
    a 20-joint tail or neck bends as far in all as a 3-joint one (rotations accumulate down
    a chain)."""
    def share(role: str):
        joints = [j for j, r in enumerate(skeleton.roles) if role in r]
        chains = max(len(first_of_role(skeleton, role)), 1)
        if role == "tail":
            # a curl's joints bend about axes that turn with it, so their sways cancel
            # rather than add up: only the joints of the straight run count
            joints = [j for j in joints if not in_curl(skeleton, j)]
        per_chain = max(len(joints) / chains, 1.0)
        return lambda degrees: np.radians(degrees) / per_chain

    return {role: share(role) for role in ("spine", "neck", "tail")}


def in_curl(skeleton: Skeleton, joint: int) -> bool:
    """Whether the bone into tail joint `joint` turns over 60 degrees from its tail's second
    bone (the first can leave the body at an angle of its own): a curled tail's spiral."""
    roles, parents, positions = skeleton.roles, skeleton.parents, skeleton.positions
    chain = [joint]                  # from the joint back to its tail's first joint
    while parents[chain[-1]] >= 0 and "tail" in roles[parents[chain[-1]]]:
        chain.append(int(parents[chain[-1]]))
    reference = chain[-2] if len(chain) > 1 else joint
    if parents[joint] < 0:
        return False
    bone = positions[joint] - positions[parents[joint]]
    start = positions[reference] - positions[parents[reference]]
    cos = bone @ start / max(np.linalg.norm(bone) * np.linalg.norm(start), 1e-12)
    return bool(cos < 0.5)


def _secondary(skeleton: Skeleton, plan: Plan, legs, phases, angle, amplitude: float) -> None:
    """Tails and necks follow with a phase lag, heads steady themselves, arms counter-swing."""
    roles, parents = skeleton.roles, skeleton.parents
    share = chain_shares(skeleton)
    depth = joint_depths(parents)
    for j, r in enumerate(roles):
        if "tail" in r:
            lag = 0.5 * depth[j]
            plan.add(j, [0.0, 1.0, 0.0], amplitude * share["tail"](30.0) * np.sin(angle - lag))
            plan.add(j, [1.0, 0.0, 0.0], amplitude * share["tail"](12.0)
                     * np.sin(2 * angle - lag))
        elif "neck" in r:
            plan.add(j, [1.0, 0.0, 0.0], amplitude * share["neck"](6.0)
                     * np.sin(2 * angle - 0.8))
    plan.steady.update(first_of_role(skeleton, "head"))
    left = [p for leg, p in zip(legs, phases, strict=True) if leg.side == "L" and leg.pair == 0]
    phase = left[0] if left else 0.0
    for j in first_of_role(skeleton, "arm"):
        side = 1.0 if skeleton.positions[j][0] >= 0 else -1.0
        # counter-swing: opposite to the same-side front leg (the right leg is half a cycle on)
        offset = phase + (0.5 if side > 0 else 0.0)
        plan.add(j, [1.0, 0.0, 0.0], amplitude * np.radians(18.0)
                 * np.sin(angle - 2 * np.pi * offset))


def _undulate(skeleton: Skeleton, params: GaitParams, h: float) -> Clip:
    """Legless: a lateral wave travels tail-wards along the body; the body slips forward at
    a fraction of the wave speed."""
    roles, parents = skeleton.roles, skeleton.parents
    body = [j for j, r in enumerate(roles) if {"spine", "tail", "neck"} & set(r)]
    if not body:
        body = list(range(len(parents)))
    length = float(np.sum(np.linalg.norm(
        skeleton.positions[[j for j in body if parents[j] >= 0]]
        - skeleton.positions[parents[[j for j in body if parents[j] >= 0]]], axis=1)))
    wavelength = max(length / 1.5, 4.0 * float(skeleton.radii.max()))
    period = 1.0
    cycle = params.cycle_frames or max(8, round(params.fps * period))
    period = cycle / params.fps
    n_frames = cycle * max(1, math.ceil(params.min_frames / cycle))
    u = np.arange(n_frames) / cycle
    plan = Plan(root_offset=np.zeros((n_frames, 3)))
    arc = _arc_from_root(skeleton)
    # curvature wave k(s, t) = k0 sin(2 pi (t/T - s/wavelength)) with lateral amplitude
    # 0.06 wavelength: each joint bends by k x its bone length
    k0 = 0.06 * wavelength * (2 * np.pi / wavelength) ** 2
    bends = np.zeros((len(parents), n_frames))
    heading = np.zeros((len(parents), n_frames))
    for j in body:
        p = parents[j]
        if p < 0:
            continue
        bone = float(np.linalg.norm(skeleton.positions[j] - skeleton.positions[p]))
        bends[j] = k0 * bone * np.sin(2 * np.pi * (u - arc[j] / wavelength))
        heading[j] = heading[p] + bends[j]
        plan.add(j, [0.0, 1.0, 0.0], bends[j])
    # turn the root against the body's mean heading, so the wave does not swing the body
    plan.add(int(np.flatnonzero(parents < 0)[0]), [0.0, 1.0, 0.0],
             -heading[body].mean(axis=0))
    plan.steady.update(first_of_role(skeleton, "head"))
    clip = _bake(skeleton, plan, [], "run", "undulate", params.fps, cycle)
    # and slide it sideways so the body's centre stays on the line of travel
    plan.root_offset[:, 0] = -clip.world_positions[:, body, 0].mean(axis=1)
    clip = _bake(skeleton, plan, [], "run", "undulate", params.fps, cycle)
    travel = 0.6 * wavelength
    clip.root_motion, clip.speed = np.array([0.0, 0.0, travel]), travel / period
    return clip


def _arc_from_root(skeleton: Skeleton) -> np.ndarray:
    """(j,) arc length from the root along the tree, metres."""
    arc = np.zeros(len(skeleton.parents))
    for j, p in enumerate(skeleton.parents):
        if p >= 0:
            arc[j] = arc[p] + np.linalg.norm(skeleton.positions[j] - skeleton.positions[p])
    return arc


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


def _fit_stride(skeleton: Skeleton, legs: list[Leg], duty: float, stride: float,
               bob: float) -> tuple[float, float]:
    """(stride, crouch): lower the body by `crouch` metres (at most MAX_CROUCH of the hip
    height) so that every leg reaches both ends of its stance at 95 % of its length, with
    the bob on top; shorten the stride where even that is not enough."""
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

    for length in stride * np.linspace(1.0, 0.1, 19):
        crouch = crouch_for(length)
        if crouch is not None:
            return float(length), max(crouch, 0.0)
    return 0.1 * stride, max_crouch


ARM_ROOM = 0.05             # sections the arms keep from the legs in the run
ARM_RAISE_MAX = math.radians(45.0)
CHEST_PITCH_MAX = math.radians(20.0)


def hold_arms_clear(skeleton: Skeleton, plan: Plan, legs: list[Leg]) -> None:
    """Add to `plan` a steady raise of every arm out from the body at its shoulder, the
    same angle for all (bisected to under a degree, at most ARM_RAISE_MAX), the least
    that keeps the arms' bones ARM_ROOM sections out of the legs' on every frame: the run's
    crouch lowers the arms onto knees that come up and forward in the swing. Where no raise
    does (a knee that passes under the shoulder itself), the front of the body also pitches
    up, steadily, at the spine joint ahead of the front legs' hips (which stay where they
    are), by the least of a few angles up to CHEST_PITCH_MAX that lets a raise clear them;
    where none does, the pair of angles that comes nearest. Nothing when they keep apart."""
    arms = first_of_role(skeleton, "arm")
    samples = chain_samples(skeleton)
    if not arms or not legs or samples is None:
        return
    is_arm, is_leg = samples.role == "arm", samples.role == "leg"
    section = float(skeleton.radii[int(np.flatnonzero(skeleton.parents < 0)[0])]) / 1.1
    joints = _with_ancestors(skeleton.parents, [*samples.start[is_arm | is_leg],
                                                *samples.end[is_arm | is_leg]])
    n_frames = len(plan.root_offset)
    chest = _chest_pivot(skeleton, legs)

    def posed(raise_: float, pitch: float) -> Plan:
        trial = plan.copy()
        for j in arms:        # out and up, on either side
            side = 1.0 if skeleton.positions[j][0] >= 0 else -1.0
            trial.add(j, [0.0, 0.0, side], np.full(n_frames, raise_))
        if pitch:             # nose up: a negative turn about +X (Y up, Z forward)
            trial.add(chest, [1.0, 0.0, 0.0], np.full(n_frames, -pitch))
        return trial

    def depth(raise_: float, pitch: float = 0.0) -> float:
        world_p = _pose(skeleton, posed(raise_, pitch), legs, joints)[1]
        room = ARM_ROOM * section
        return depth_between(samples, world_p, is_arm, is_leg, within=room)[0] + room

    if depth(0.0) <= 0.0:
        return
    pitches = [0.0] if chest is None else list(np.linspace(0.0, CHEST_PITCH_MAX, 5))
    steps = np.linspace(0.0, ARM_RAISE_MAX, 4)[1:]
    nearest = (np.inf, 0.0, 0.0)
    for pitch in pitches:
        depths = [depth(a, pitch) for a in steps]
        k = int(np.argmin(depths))
        nearest = min(nearest, (depths[k], float(steps[k]), float(pitch)))
        if depths[k] > 0.0:
            continue
        k = next(i for i, d in enumerate(depths) if d <= 0.0)
        least = _least_angle(float(steps[k - 1]) if k else 0.0, float(steps[k]),
                             lambda angle, pitch=pitch: depth(angle, pitch) <= 0.0)
        plan.sway = posed(least, float(pitch)).sway
        return
    plan.sway = posed(nearest[1], nearest[2]).sway      # not even the most clears them


def _least_angle(low: float, high: float, clears) -> float:
    """The least angle (radians) in (low, high] for which `clears(angle)` holds, bisected
    to under a degree; `clears(high)` holds and `clears(low)` does not."""
    while high - low > math.radians(1.0):
        mid = 0.5 * (low + high)
        low, high = (low, mid) if clears(mid) else (mid, high)
    return high


def _chest_pivot(skeleton: Skeleton, legs: list[Leg]) -> int | None:
    """The spine joint just ahead of the one the front legs hang from (pitching it moves
    what lies ahead of the legs and none of their hips), or None."""
    front = max(legs, key=lambda leg: skeleton.positions[leg.hip][2])
    base = int(skeleton.parents[front.hip])
    ahead = [int(c) for c in np.flatnonzero(skeleton.parents == base)
             if "spine" in skeleton.roles[c]
             and skeleton.positions[c][2] > skeleton.positions[base][2]]
    return ahead[0] if base >= 0 and ahead else None


TAIL_ROOM = 0.25   # sections a swaying tail keeps above the ground (less, if it rests lower)


def bake_tails_up(skeleton: Skeleton, plan: Plan, legs: list[Leg], name: str, gait: str,
                   fps: float, cycle: int) -> Clip:
    """_bake, with each tail lifted at its root (a steady pitch up) as far as keeps its
    joints' spheres TAIL_ROOM sections above the ground on every frame, or as high as
    they rest if that is lower: a hanging tail's sway and the run's crouch would otherwise
    swing it through the floor."""
    roots = first_of_role(skeleton, "tail")
    # how many turns of each joint are the clip's own motion, before any lift below
    own = {j: len(turns) for j, turns in plan.sway.items()}
    clip = _bake(skeleton, plan, legs, name, gait, fps, cycle)
    if not roots or not legs:
        return clip
    pos, radii, parents = skeleton.positions, skeleton.radii, skeleton.parents
    ground = float((pos[:, 1] - radii).min())
    section = float(radii[int(np.flatnonzero(parents < 0)[0])]) / 1.1   # the pelvis: 1.1
    chains = {root: [j for j in range(len(parents)) if descends(parents, j, root)]
              for root in roots}
    for _ in range(3):
        lifts = {}
        for root, chain in chains.items():
            floor = np.minimum(pos[chain, 1] - radii[chain], ground + TAIL_ROOM * section)
            bottoms = clip.world_positions[:, chain, 1] - radii[chain]            # (f, c)
            short = floor[None] - bottoms
            f, c = np.unravel_index(short.argmax(), short.shape)
            if short[f, c] <= 1e-4:
                continue
            # the angle at the root that raises that joint by `short`
            arm = np.linalg.norm(clip.world_positions[f, chain[c], [1, 2]]
                                 - clip.world_positions[f, root, [1, 2]])
            lifts[root] = float(np.arctan2(short[f, c], max(arm, 1e-6)))
        if not lifts:
            break
        for root, angle in lifts.items():
            plan.add(root, [1.0, 0.0, 0.0], np.full(len(plan.root_offset), angle))
        clip = _bake(skeleton, plan, legs, name, gait, fps, cycle)
    if _lift_tails_off_legs(skeleton, plan, legs, roots, clip.world_positions, section):
        clip = _bake(skeleton, plan, legs, name, gait, fps, cycle)
    if _calm_tails_apart(skeleton, plan, legs, chains, own, clip.world_positions, section):
        clip = _bake(skeleton, plan, legs, name, gait, fps, cycle)
    return clip


TAIL_TAIL_ROOM = 0.02   # sections two moving tails keep apart (less, if they rest nearer)


def _calm_tails_apart(skeleton: Skeleton, plan: Plan, legs: list[Leg],
                      chains: dict[int, list[int]], own: dict[int, int],
                      world_positions: np.ndarray, section: float) -> bool:
    """Scale the own motion of the tails that meet (each of their joints' first `own[j]`
    turns of the plan, not the lifts after them) by the largest factor, bisected to 1/64,
    that keeps every two tails TAIL_TAIL_ROOM sections apart on every frame of
    world_positions (f, J, 3), or as far apart as they rest where that is nearer, while
    they keep as high and as far off the legs as they are: the curls of a fan tighten and
    ease, and a fan of hanging tails swings, into each other. The tails that keep apart
    move as before. `chains`: each tail's root -> its joints. Whether it scaled any (not
    where still tails would meet)."""
    samples = chain_samples(skeleton)
    roots = list(chains)
    if len(roots) < 2 or samples is None:
        return False
    is_tail, is_leg = samples.role == "tail", samples.role == "leg"
    at_rest = depth_between(samples, skeleton.positions[None], is_tail, is_tail)[0]
    allowed = max(at_rest, -TAIL_TAIL_ROOM * section)
    if at_rest > 0.0:
        return False      # in each other already at rest: the body plan's to mend
    parents, radii = skeleton.parents, skeleton.radii
    tail_joints = [j for chain in chains.values() for j in chain]
    leg_room = TAIL_LEG_ROOM * section

    def into_tails(world_p: np.ndarray, root: int | None = None) -> float:
        mine = is_tail if root is None else is_tail & (samples.owner == root)
        return depth_between(samples, world_p, mine, is_tail, within=-allowed)[0]

    def measures(world_p: np.ndarray) -> tuple[float, float, float]:
        """(tails into each other, tails into the legs, the tails' lowest point)"""
        return (into_tails(world_p),
                depth_between(samples, world_p, is_tail, is_leg, within=leg_room)[0],
                float((world_p[:, tail_joints, 1] - radii[tail_joints]).min()))

    tails, into_legs, lowest = measures(world_positions)
    if tails <= allowed:
        return False
    leg_limit = max(into_legs, -leg_room)
    floor = min(lowest, float((skeleton.positions[:, 1] - radii).min()) + TAIL_ROOM * section)
    joints = _with_ancestors(parents, [*samples.start[is_leg], *samples.end[is_leg],
                                       *tail_joints])

    def calmed(calm: list[int], factor: float) -> Plan:
        trial = plan.copy()
        for j in (j for root in calm for j in chains[root]):
            turns, mine = plan.sway.get(j, []), own.get(j, 0)
            trial.sway[j] = [(axis, factor * angles) for axis, angles in turns[:mine]] + \
                turns[mine:]
        return trial

    def posed(calm: list[int], factor: float) -> np.ndarray:
        return _pose(skeleton, calmed(calm, factor), legs, joints)[1]

    def clears(calm: list[int], factor: float) -> bool:
        tails, legs_depth, low = measures(posed(calm, factor))
        return tails <= allowed and legs_depth <= leg_limit and low >= floor - 1e-6

    calm: list[int] = []
    world_p = world_positions
    for _ in range(len(roots)):       # the tails that meet, and then any they now meet
        calm += [root for root in roots
                 if root not in calm and into_tails(world_p, root) > allowed]
        if clears(calm, 0.0):
            break
        world_p = posed(calm, 0.0)
    else:
        return False
    low, high = 0.0, 1.0
    while high - low > 1.0 / 64:
        mid = 0.5 * (low + high)
        low, high = (mid, high) if clears(calm, mid) else (low, mid)
    plan.sway = calmed(calm, low).sway
    return True


TAIL_LEG_ROOM = 0.05               # sections a tail keeps from the legs
TAIL_LIFT_MAX = math.radians(30.0)


def _lift_tails_off_legs(skeleton: Skeleton, plan: Plan, legs: list[Leg], roots: list[int],
                         world_positions: np.ndarray, section: float) -> bool:
    """Pitch the tails that go into a leg on some frame of world_positions (f, J, 3) at
    their roots, up or down, by the least common angle (bisected to under a degree, at most
    TAIL_LIFT_MAX) that keeps them TAIL_LEG_ROOM sections off every leg on every frame and
    no lower than the ground lift left them, or by the one of a few that comes nearest: the
    outer tails of a wide fan curl beside the hind legs, and splayed insect shins swing
    through them (down swings an upright curl back, up lifts a hanging tail). Whether it
    pitched any."""
    samples = chain_samples(skeleton)
    if samples is None:
        return False
    is_leg = samples.role == "leg"
    room = TAIL_LEG_ROOM * section

    def depth(world_p: np.ndarray, tails: list[int]) -> float:
        mine = np.isin(samples.owner, tails) & (samples.role == "tail")
        return depth_between(samples, world_p, mine, is_leg, within=room)[0] + room

    if depth(world_positions, roots) <= 0.0:
        return False
    touching = [root for root in roots if depth(world_positions, [root]) > 0.0]
    parents, radii = skeleton.parents, skeleton.radii
    tail_joints = [j for j in range(len(parents))
                   if any(descends(parents, j, root) for root in touching)]
    joints = _with_ancestors(parents, [*samples.start[is_leg], *samples.end[is_leg],
                                       *tail_joints])
    lowest = (world_positions[:, tail_joints, 1] - radii[tail_joints]).min()
    n_frames = len(plan.root_offset)

    def pitched(angle: float) -> Plan:
        trial = plan.copy()
        for root in touching:
            trial.add(root, [1.0, 0.0, 0.0], np.full(n_frames, angle))
        return trial

    def judged(angle: float) -> tuple[bool, float]:
        """(whether the tails stay as high as before, how far they go into the legs)"""
        world_p = _pose(skeleton, pitched(angle), legs, joints)[1]
        low = (world_p[:, tail_joints, 1] - radii[tail_joints]).min()
        return low >= lowest - 1e-6, depth(world_p, touching)

    steps = np.linspace(0.0, TAIL_LIFT_MAX, 4)[1:]
    nearest = (np.inf, 0.0)
    for k, size in enumerate(steps):
        for sign in (1.0, -1.0):
            high_enough, d = judged(sign * size)
            if not high_enough:
                continue
            nearest = min(nearest, (d, sign * float(size)))
            if d > 0.0:
                continue
            def clears(angle: float, sign: float = sign) -> bool:
                fine, d = judged(sign * angle)
                return fine and d <= 0.0

            least = _least_angle(float(steps[k - 1]) if k else 0.0, float(size), clears)
            plan.sway = pitched(sign * least).sway
            return True
    if nearest[1] == 0.0 or nearest[0] >= depth(world_positions, touching):
        return False                      # nothing comes nearer than leaving them be
    plan.sway = pitched(nearest[1]).sway
    return True


def _with_ancestors(parents: np.ndarray, joints) -> set[int]:
    """`joints` and every joint above them: a set _pose can pose alone."""
    closed: set[int] = set()
    for j in joints:
        j = int(j)
        while j >= 0 and j not in closed:
            closed.add(j)
            j = int(parents[j])
    return closed


def _bake(skeleton: Skeleton, plan: Plan, legs: list[Leg], name: str, gait: str,
          fps: float, cycle: int) -> Clip:
    """Forward kinematics with the plan's sways, steady joints and leg IK, frame-vectorised."""
    parents = skeleton.parents
    n_joints = len(parents)
    world_r, world_p, offsets = _pose(skeleton, plan, legs)
    n_frames = len(world_p)
    local_r = world_r.copy()
    child = np.flatnonzero(parents >= 0)
    local_r[:, child] = np.swapaxes(world_r[:, parents[child]], -1, -2) @ world_r[:, child]
    translations = np.broadcast_to(offsets, (n_frames, n_joints, 3)).copy()
    roots = np.flatnonzero(parents < 0)
    translations[:, roots] = world_p[:, roots]
    return Clip(name=name, gait=gait, fps=fps, cycle_frames=cycle,
                translations=translations, rotations=quaternions(local_r),
                scales=np.ones((n_joints, 3)), world_positions=world_p,
                root_motion=np.zeros(3), speed=0.0)


def _pose(skeleton: Skeleton, plan: Plan, legs: list[Leg], joints: set[int] | None = None
          ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(world rotations (f, j, 3, 3), world positions (f, j, 3), rest offsets (j, 3) in the
    parent's frame) of every joint, or of `joints` alone (a set closed under parents; the
    others stay zero)."""
    parents, frames, pos = skeleton.parents, skeleton.frames, skeleton.positions
    n_joints = len(parents)
    n_frames = len(plan.root_offset)
    rest_local = frames.copy()
    offsets = np.zeros((n_joints, 3))
    for j in range(n_joints):
        p = parents[j]
        if p >= 0:
            rest_local[j] = frames[p].T @ frames[j]
            offsets[j] = frames[p].T @ (pos[j] - pos[p])
    world_r = np.zeros((n_frames, n_joints, 3, 3))
    world_p = np.zeros((n_frames, n_joints, 3))
    ik: dict[int, np.ndarray] = {}
    by_hip = {leg.hip: leg for leg in legs}
    for j in range(n_joints):
        if joints is not None and j not in joints:
            continue
        p = parents[j]
        if p < 0:
            world_r[:, j] = frames[j]
            world_p[:, j] = pos[j] + plan.root_offset
        else:
            world_r[:, j] = world_r[:, p] @ rest_local[j]
            world_p[:, j] = world_p[:, p] + np.einsum("fab,b->fa", world_r[:, p], offsets[j])
        for axis, angles in plan.sway.get(j, []):
            # turn about a rest-world axis, carried along by the parent's motion
            carried = (world_r[:, p] @ frames[p].T @ axis) if p >= 0 else \
                np.broadcast_to(axis, (n_frames, 3))
            world_r[:, j] = axis_angle(carried, angles) @ world_r[:, j]
        if j in plan.steady:
            world_r[:, j] = frames[j]
        if j in by_hip and by_hip[j].foot in plan.targets:
            ik.update(_two_bone(skeleton, by_hip[j], world_r, world_p, plan.targets))
        if j in ik:
            world_r[:, j] = ik[j]
    return world_r, world_p, offsets


def _two_bone(skeleton: Skeleton, leg: Leg, world_r, world_p, targets) -> dict[int, np.ndarray]:
    """World rotations (f, 3, 3) for the hip, knee and foot that put the foot on its target:
    the knee bends in the rest pose's bend plane (carried by the body), the joints between
    knee and foot ride rigidly, and the foot keeps its rest orientation (planted flat)."""
    frames, pos, parents = skeleton.frames, skeleton.positions, skeleton.parents
    hip, knee, foot = leg.hip, leg.knee, leg.foot
    target = targets[foot]
    h_now = world_p[:, hip]
    parent = parents[hip]
    carry = world_r[:, parent] @ frames[parent].T if parent >= 0 else \
        np.broadcast_to(np.eye(3), (len(target), 3, 3))
    out = {foot: np.broadcast_to(frames[foot], (len(target), 3, 3)).copy()}
    if knee < 0:   # one bone: aim it
        rest_dir = pos[foot] - pos[hip]
        side = frames[hip][:, 0]
        out[hip] = align(rest_dir, side, target - h_now,
                         np.einsum("fab,b->fa", carry, side)) @ frames[hip]
        return out
    h0, k0, f0 = pos[hip], pos[knee], pos[foot]
    a, b = np.linalg.norm(k0 - h0), np.linalg.norm(f0 - k0)
    bend = np.cross(k0 - h0, f0 - k0)
    if np.linalg.norm(bend) < 1e-9 * a * b:   # a straight leg: bend about the hip's X axis
        bend = frames[hip][:, 0]
    bend = bend / np.linalg.norm(bend)
    u0 = (f0 - h0) / np.linalg.norm(f0 - h0)
    side = np.sign(np.dot(np.cross(bend, u0), k0 - h0)) or 1.0
    axis = np.einsum("fab,b->fa", carry, bend)                                   # (f, 3)
    reach = target - h_now
    d = np.clip(np.linalg.norm(reach, axis=1), abs(a - b) + 1e-9, (a + b) * (1 - 1e-9))
    u = reach / np.linalg.norm(reach, axis=1, keepdims=True)
    w = side * np.cross(axis, u)
    w /= np.linalg.norm(w, axis=1, keepdims=True)
    cos_hip = np.clip((a * a + d * d - b * b) / (2 * a * d), -1.0, 1.0)
    knee_now = h_now + a * (cos_hip[:, None] * u + np.sqrt(1 - cos_hip ** 2)[:, None] * w)
    out[hip] = align(k0 - h0, bend, knee_now - h_now, axis) @ frames[hip]
    out[knee] = align(f0 - k0, bend, target - knee_now, axis) @ frames[knee]
    return out
