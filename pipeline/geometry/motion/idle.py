"""The standing clips: the idle (a creature on planted feet, breathing, looking around,
swaying its tail and shifting its weight) and the graze (its head down at the ground,
nibbling, chewing and sweeping side to side, where its neck can take it there); baked like
the run (motion/run.py) as joint-local transforms on every frame (no pxr here).
Conventions as in skeleton.py.
"""

from __future__ import annotations

import copy

import numpy as np

from bestiary.geometry.clearance import chain_samples, depth_between
from bestiary.geometry.motion.body import carry_arms
from bestiary.geometry.motion.keep_clear import bake_tails_up, calm_elbows
from bestiary.geometry.motion.legs import Leg, find_legs, hip_height
from bestiary.geometry.motion.pose import Clip, GaitParams, Plan, chain_shares, in_curl, pose
from bestiary.geometry.skeleton import (
    Skeleton,
    first_of_role,
    head_children,
    joint_depths,
)

# the idle's rhythms, seconds per cycle (each rounded so a whole number fits the clip)
BREATH_SECONDS = 3.2     # a resting breath
LOOK_SECONDS = 6.0       # the head's slow look around
SHIFT_SECONDS = 5.0      # weight from one side to the other and back
TAIL_SECONDS = 2.6       # a tail's lazy sway
# and its sizes
BREATH_DEGREES = 5.0     # the spine's pitch swing over a breath, spread over its joints
LOOK_DEGREES = 30.0      # the neck's yaw swing (the head's own, without a neck: half)
SHIFT_FRACTION = 0.035   # lateral sway of the body, as a fraction of hip height
BREATH_SETTLE = 0.01     # of the hip height: half the body's settle over a breath
CURL_FLEX_DEGREES = 3.0  # each joint of a curled tail's spiral, tightening and easing
JAW_DEGREES = 8.0        # the lower jaw's opening at the top of a breath
# the graze's
NIBBLE_SECONDS = 0.75    # the head's bob as it crops (or sniffs) at the ground
NIBBLE_DEGREES = 10.0    # the bob's swing at the head's first joint
CHEW_SECONDS = 0.6       # the jaw's chewing rhythm
CHEW_DEGREES = 12.0      # and its opening
SWEEP_DEGREES = 24.0     # the neck's slow yaw over the ground, side to side
GRAZE_NECK_DEGREES = 70.0   # below level: the neck's chord (base to head) at its lowest
GRAZE_MUZZLE_DEGREES = 65.0  # below level: where the head turns its muzzle, at most
MUZZLE_LEAD = 30.0          # degrees the muzzle points below the neck's chord, grazing
GRAZE_HEAD_DEGREES = 35.0   # a head's own without a neck (more tucks the chin in)
GRAZE_DIP_DEGREES = 20.0    # the body's pitch down at the front, as the neck swings down
GRAZE_CROUCH = 0.16         # of the hip height: how far the body sinks on bending legs
GRAZE_TRIES = 4             # bakes of the graze, each a quarter less deep, before giving up
GRAZE_ROOM = 0.03           # of the hip height: the muzzle's lowest above the ground, at most


def idle_cycle(skeleton: Skeleton, params: GaitParams | None = None,
               n_frames: int | None = None, stand: Stand | None = None) -> Clip:
    """Standing on planted feet: breathing in the chest, the head looking around, the tail
    swaying, the arms hanging loose and the weight shifting from side to side; a legless
    body ripples. Every rhythm is a whole number of cycles of `n_frames` frames, so the clip
    loops. `stand`: the Stand to add to (its own copy; made here if None)."""
    params = params or GaitParams()
    stand = stand or Stand(skeleton, params, n_frames)
    plan, wave, roles = stand.plan, stand.wave, skeleton.roles
    look = 0.8 * wave(LOOK_SECONDS) + 0.2 * wave(LOOK_SECONDS / 3, 1.3)   # eases at the ends
    share = chain_shares(skeleton)
    for j, r in enumerate(roles):
        if "neck" in r:
            plan.add(j, [0.0, 1.0, 0.0], share["neck"](LOOK_DEGREES) * look)
            plan.add(j, [1.0, 0.0, 0.0], share["neck"](8.0) * wave(LOOK_SECONDS / 2, 1.0))
    if not any("neck" in r for r in roles):   # no neck: the head itself looks around
        for j in first_of_role(skeleton, "head"):
            plan.add(j, [0.0, 1.0, 0.0], np.radians(0.5 * LOOK_DEGREES) * look)
            plan.add(j, [1.0, 0.0, 0.0], np.radians(5.0) * wave(LOOK_SECONDS / 2, 1.0))
    # the mouth opens a little with each breath in
    stand.jaws(np.radians(JAW_DEGREES) * 0.5 * (1.0 + stand.breath))
    return stand.bake("idle")


def graze_cycle(skeleton: Skeleton, params: GaitParams | None = None,
                n_frames: int | None = None, stand: Stand | None = None) -> Clip | None:
    """The head down towards the ground (as far as the neck's swing and the body's dip
    take it, keeping clear of the legs): cropping with a bob of the head and a chewing jaw,
    sweeping slowly from side to side, while the body breathes, the tail sways and the
    weight shifts as in the idle; the clip loops (whole cycles of every rhythm). The reach
    is searched on a few frames (graze_reach); where two chains then touch on a frame
    between them, deeper than at rest, it comes back a quarter at a time. `stand`: as
    idle_cycle's. None for a creature without a head, or one that cannot lower it at all:
    its graze would be an idle without the look."""
    if not first_of_role(skeleton, "head"):
        return None
    params = params or GaitParams()
    stand = stand or Stand(skeleton, params, n_frames)
    wave = stand.wave
    nibble = np.radians(NIBBLE_DEGREES) * 0.5 * (1.0 + wave(NIBBLE_SECONDS))
    sweep = np.radians(SWEEP_DEGREES) * wave(stand.seconds)
    reach = graze_reach(skeleton, stand.legs, stand.plan, nibble, sweep)
    samples = chain_samples(skeleton)
    every = None if samples is None else np.ones(len(samples.t), dtype=bool)
    allowed = 0.0 if samples is None else max(
        depth_between(samples, skeleton.positions[None], every, every, within=0.0)[0], 0.0)
    for _ in range(GRAZE_TRIES):
        if reach <= 1e-3:
            return None
        trial = stand.copy()
        _lower_heads(skeleton, trial.legs, trial.plan, reach, nibble, sweep)
        trial.jaws(np.radians(CHEW_DEGREES) * 0.5 * (1.0 + wave(CHEW_SECONDS)))
        clip = trial.bake("graze")
        if samples is None or depth_between(samples, clip.world_positions, every, every,
                                            within=0.0)[0] <= allowed + 1e-9:
            return clip
        reach *= 0.75
    return None


def graze_reach(skeleton: Skeleton, legs: list[Leg], plan: Plan, nibble: np.ndarray,
                sweep: np.ndarray) -> float:
    """How far down the graze goes, in [0, 1]: the share of the neck's swing down (each
    neck's chord, base to head, from its rest slope to GRAZE_NECK_DEGREES below level; a
    head alone turns GRAZE_HEAD_DEGREES) and of the body's dip with it (GRAZE_DIP_DEGREES at
    the front, the body lowered GRAZE_CROUCH hip heights on bending legs: a short neck on
    long legs reaches only so). The most, to a 64th, that keeps the lowest head sphere at
    least half GRAZE_ROOM hip heights above the ground, no head nearer a leg, arm or tail
    and no chain further into another than standing without it (touching, at worst):
    measured on a few frames of the standing `plan` (Stand's) with the head's bob `nibble`
    and the neck's sweep `sweep` (f,) radians, the bob's and the breath's lowest among
    them."""
    heads = first_of_role(skeleton, "head")
    if not heads:
        return 0.0
    parents, pos, radii, frames = skeleton.parents, skeleton.positions, skeleton.radii, \
        skeleton.frames
    ground = float((pos[:, 1] - radii).min())
    room = GRAZE_ROOM * (hip_height(skeleton, legs) if legs else float(radii.max()))
    in_head = np.zeros(len(parents), dtype=bool)
    in_head[heads] = True
    for j in range(len(parents)):      # parents come first
        in_head[j] |= parents[j] >= 0 and in_head[parents[j]]
    spheres = np.flatnonzero(in_head[skeleton.sphere_joint])
    owner = skeleton.sphere_joint[spheres]
    local = np.einsum("sba,sb->sa", frames[owner], skeleton.spheres[spheres, :3] - pos[owner])
    samples = chain_samples(skeleton)
    if samples is not None:
        # what a head may not go into: the limbs and tails (its own neck meets it)
        limbs = np.flatnonzero(samples.role != "neck")
        every = np.ones(len(samples.t), dtype=bool)

    n = len(plan.root_offset)
    picks = np.unique(np.concatenate([np.linspace(0, n - 1, 8).round().astype(int),
                                      [int(np.argmax(nibble)), int(np.argmin(
                                          plan.root_offset[:, 1]))]]))
    few = Plan(sway={j: [(axis, angles[picks]) for axis, angles in turns]
                     for j, turns in plan.sway.items()},
               steady=plan.steady, targets={f: t[picks] for f, t in plan.targets.items()},
               folds={f: a[picks] for f, a in plan.folds.items()}, elbows=plan.elbows,
               root_offset=plan.root_offset[picks])

    def lowered(share: float) -> tuple[float, float]:
        """(the heads' lowest point above the ground, metres; the least gap between the
        heads or necks and the legs, and between any two chains, metres) at `share`."""
        trial = few.copy()
        _lower_heads(skeleton, legs, trial, share, nibble[picks], sweep[picks])
        world_r, world_p, _ = pose(skeleton, trial, legs)
        centres = world_p[:, owner] + np.einsum("fsab,sb->fsa", world_r[:, owner], local)
        low = float((centres[..., 1] - skeleton.spheres[spheres, 3]).min()) - ground
        if samples is None:
            return low, np.inf
        # a chain into another (measured where they touch: a neck swung down, an arm the
        # body's dip carries into a leg), a head into a limb or a tail
        chains = -depth_between(samples, world_p, every, every, within=0.0)[0]
        return low, min(_head_gap(centres, skeleton.spheres[spheres, 3],
                                  samples.points(world_p, limbs), samples.radius[limbs]),
                        chains)

    floor = min(lowered(0.0)[1], 0.0)

    def fits(share: float) -> bool:    # clear, and no deeper than half the room
        low, gap = lowered(share)
        return gap >= floor - 1e-6 and low >= 0.5 * room

    good = 0.0
    for share in (0.25, 0.5, 0.75, 1.0):
        if not fits(float(share)):
            return _least(good, float(share), fits)
        good = float(share)
    return good


def _head_gap(centres: np.ndarray, radii: np.ndarray, points: np.ndarray,
              point_radii: np.ndarray) -> float:
    """The least gap (metres; < 0: inside) between spheres `centres` (f, s, 3) of `radii`
    (s,) and round points `points` (f, m, 3) of `point_radii` (m,) on the same frame,
    measured only for the points near the spheres' box (inf if none is)."""
    grow = float(radii.max()) + float(point_radii.max(initial=0.0))
    best = np.inf
    for c, p in zip(centres, points, strict=True):
        near = np.all((p >= c.min(axis=0) - grow) & (p <= c.max(axis=0) + grow), axis=1)
        if near.any():
            gap = np.linalg.norm(c[:, None] - p[near][None], axis=-1) \
                - radii[:, None] - point_radii[near][None]
            best = min(best, float(gap.min()))
    return best


def _least(good: float, bad: float, holds) -> float:
    """The largest share between `good` (where `holds`) and `bad` (where not) that holds,
    bisected four times (to a 16th of a step)."""
    for _ in range(4):
        mid = 0.5 * (good + bad)
        good, bad = (mid, bad) if holds(mid) else (good, mid)
    return good


def _slope(v: np.ndarray) -> float:
    """Radians above level of the direction v (3,), Y up."""
    return float(np.arctan2(v[1], np.hypot(v[0], v[2])))


def _pitch_axis(v: np.ndarray) -> np.ndarray:
    """(3,) the level axis a turn about which (right-handed, positive) tips the direction
    v (3,) down: +X for a direction ahead (+Z)."""
    level = np.array([v[0], 0.0, v[2]])
    norm = float(np.linalg.norm(level))
    ahead = level / norm if norm > 1e-9 else np.array([0.0, 0.0, 1.0])
    return np.cross([0.0, 1.0, 0.0], ahead)


def _lower_heads(skeleton: Skeleton, legs: list[Leg], plan: Plan, reach: float,
                 nibble: np.ndarray, sweep: np.ndarray) -> None:
    """Add to `plan` the graze's turns at `reach` (graze_reach), the head's bob `nibble`
    (f,) and the neck's sweep `sweep` (f,), radians. A neck swings down whole at its base,
    as a grazer's does from the withers (bent along its joints, it hooked back into the
    legs), and its head turns its muzzle towards GRAZE_MUZZLE_DEGREES below level; the body
    dips with it."""
    n = len(plan.root_offset)
    pos, parents, roles = skeleton.positions, skeleton.parents, skeleton.roles
    swing = min(reach, 1.0)
    for head in first_of_role(skeleton, "head"):
        neck = []          # the neck joints above the head, base first
        j = int(parents[head])
        while j >= 0 and "neck" in roles[j]:
            neck.insert(0, j)
            j = int(parents[j])
        muzzles, _ = head_children(skeleton, head)
        tip = pos[muzzles[0]] if muzzles else 2.0 * pos[head] - pos[max(parents[head], 0)]
        if neck:
            chord = pos[head] - pos[neck[0]]
            axis = _pitch_axis(chord)
            down = swing * (_slope(chord) + np.radians(GRAZE_NECK_DEGREES))
            plan.add(neck[0], axis, np.full(n, down))
            plan.add(neck[0], [0.0, 1.0, 0.0], sweep)
            # the muzzle turned from its slope after the neck's swing towards
            # MUZZLE_LEAD below the neck's (no lower than GRAZE_MUZZLE_DEGREES below level):
            # a neck stopped short holds its head in line, not hooked straight down
            aim = max(_slope(chord) - down - np.radians(MUZZLE_LEAD),
                      -np.radians(GRAZE_MUZZLE_DEGREES))
            head_down = swing * (_slope(tip - pos[head]) - down - aim)
        else:
            axis = _pitch_axis(tip - pos[head])
            head_down = swing * np.radians(GRAZE_HEAD_DEGREES)
            plan.add(head, [0.0, 1.0, 0.0], sweep)
        plan.add(head, axis, nibble + head_down)
    if swing and legs:     # the body dips as the neck swings down
        for j in np.flatnonzero(parents < 0):
            plan.add(int(j), [1.0, 0.0, 0.0], np.full(n, np.radians(GRAZE_DIP_DEGREES) * swing))
        plan.root_offset = plan.root_offset.copy()
        plan.root_offset[:, 1] -= GRAZE_CROUCH * hip_height(skeleton, legs) * swing


class Stand:
    """What the idle and the graze share: the feet planted, the body breathing and leaning
    over one side's feet, then the other's, the tails swaying and the arms hanging loose;
    `wave(period, phase)` a sine of a whole number of cycles of the clip."""

    def __init__(self, skeleton: Skeleton, params: GaitParams, n_frames: int | None):
        self.skeleton, self.params = skeleton, params
        self.legs = legs = find_legs(skeleton)
        self.n_frames = n = n_frames or max(params.min_frames, 48)
        self.seconds = n / params.fps
        self.u = np.arange(n) / n
        wave = self.wave
        self.breath = breath = wave(BREATH_SECONDS)
        shift = wave(SHIFT_SECONDS, 0.5)
        self.plan = plan = Plan()
        h = hip_height(skeleton, legs)
        # the body settles a little as the lungs empty, and leans over one side's feet,
        # then the other's (the feet stay planted: the legs' IK takes the sway up)
        plan.root_offset = np.stack([SHIFT_FRACTION * h * shift if legs else np.zeros(n),
                                     BREATH_SETTLE * h * (breath - 1.0), np.zeros(n)], -1)
        for leg in legs:
            plan.targets[leg.foot] = np.repeat(skeleton.positions[leg.foot][None], n, 0)
        roles, parents = skeleton.roles, skeleton.parents
        share = chain_shares(skeleton)
        depth = joint_depths(parents)
        for j, r in enumerate(roles):
            if "spine" in r and parents[j] >= 0:
                # breathing lifts the chest; the spine leans into the weight shift;
                # legless, a slow ripple runs down the body, which lies on the ground (a
                # breath's pitch, summed down its length, lifted a long body's head 15 cm)
                if legs:
                    plan.add(j, [1.0, 0.0, 0.0], share["spine"](BREATH_DEGREES) * 0.5 * breath)
                    plan.add(j, [0.0, 0.0, 1.0], share["spine"](3.0) * shift)
                else:
                    plan.add(j, [0.0, 1.0, 0.0], share["spine"](10.0) *
                             wave(LOOK_SECONDS, -0.35 * depth[j]))
            if "tail" in r:
                lag = 0.45 * depth[j]
                plan.add(j, [0.0, 1.0, 0.0], share["tail"](24.0) * wave(TAIL_SECONDS, -lag))
                if legs:     # a legless body's tail lies on the ground: it only sways
                    plan.add(j, [1.0, 0.0, 0.0],
                             share["tail"](8.0) * wave(TAIL_SECONDS / 2, -lag))
                curl = _curl_axis(skeleton, j)
                if curl is not None:      # a curl tightens and eases, a wave down its spiral
                    plan.add(j, curl, np.radians(CURL_FLEX_DEGREES) * wave(TAIL_SECONDS, -lag))
        for j in first_of_role(skeleton, "arm"):
            side = 1.0 if skeleton.positions[j][0] >= 0 else -1.0
            # arms hang loose and drift with the breath, a little out of step side to side
            plan.add(j, [1.0, 0.0, 0.0], np.radians(6.0) * wave(BREATH_SECONDS, 0.8 * side))
            plan.add(j, [0.0, 0.0, 1.0], side * np.radians(3.0) * shift)
        # the arms carry themselves, elbows bent (straightened where forearms would meet)
        calm_elbows(skeleton, plan, legs, carry_arms(skeleton, plan, {}, hold=0.75))

    def copy(self) -> Stand:
        """A Stand to add one clip's turns to: its own plan (Plan.copy), the rest shared."""
        twin = copy.copy(self)
        twin.plan = self.plan.copy()
        return twin

    def wave(self, period: float, phase: float = 0.0) -> np.ndarray:
        cycles = max(1, round(self.seconds / period))
        return np.sin(2 * np.pi * cycles * self.u + phase)

    def jaws(self, angles: np.ndarray) -> None:
        """Open each lower jaw (at its first joint) by `angles` (f,) radians."""
        roles, parents = self.skeleton.roles, self.skeleton.parents
        for j, r in enumerate(roles):
            if "jaw" in r and parents[j] >= 0 and "jaw" not in roles[parents[j]]:
                self.plan.add(j, [1.0, 0.0, 0.0], angles)

    def bake(self, name: str) -> Clip:
        clip = bake_tails_up(self.skeleton, self.plan, self.legs, name, name,
                             self.params.fps, self.n_frames)
        clip.root_motion, clip.speed = np.zeros(3), 0.0
        clip.stance = {leg.foot: np.ones(self.n_frames, dtype=bool) for leg in self.legs}
        return clip


def _curl_axis(skeleton: Skeleton, joint: int) -> np.ndarray | None:
    """(3,) the unit axis (rest world space) a curled tail turns about at `joint`, from the
    bone into it to the bone out of it; None off a curl or at its tip."""
    parents = skeleton.parents
    children = np.flatnonzero(parents == joint)
    if parents[joint] < 0 or len(children) != 1 or not in_curl(skeleton, joint):
        return None
    p = skeleton.positions
    axis = np.cross(p[joint] - p[parents[joint]], p[children[0]] - p[joint])
    norm = float(np.linalg.norm(axis))
    return axis / norm if norm > 1e-9 else None
