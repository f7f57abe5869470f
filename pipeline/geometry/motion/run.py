"""The run cycle: the gait by leg count and speed, the stride from hip height (Alexander:
stride ~ 2.3 h Fr^0.3) no longer than keeps neighbouring legs apart, the feet's paths, the
body's bob and roll and the secondary motion; legless bodies undulate (no pxr here).

Conventions as in skeleton.py: column vectors, world = R @ local, metres, +Z forward, +Y up.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from bestiary.geometry.clearance import chain_samples, depth_between
from bestiary.geometry.motion.body import carry_arms, spine_motion, sprawls, tail_swing
from bestiary.geometry.motion.keep_clear import bake_tails_up, calm_elbows, hold_arms_clear
from bestiary.geometry.motion.legs import (
    GRAVITY,
    WALK_BELOW,
    Leg,
    choose_gait,
    duty_factor,
    find_legs,
    hip_height,
    leg_clearances,
    leg_phases,
    stance_centre,
    stride_fitter,
    toes_of,
    tuck_swing,
)
from bestiary.geometry.motion.pose import (
    Clip,
    GaitParams,
    Plan,
    bake,
    chain_shares,
    pose,
    with_ancestors,
)
from bestiary.geometry.skeleton import Skeleton, first_of_role, joint_depths


def body_speed(skeleton: Skeleton, legs: list[Leg], params: GaitParams) -> GaitParams:
    """params with a quadruped's run at params.gallop_froude, where its gait is its own
    ("auto") and params.froude is a run's, not a walk's: four legs gallop, with a flight
    phase; bipeds, many legs and sprawlers run at params.froude (a lizard runs at a trot,
    its spine bending side to side: its sprawled legs cannot gather under it to gallop)."""
    pairs = max((leg.pair for leg in legs), default=-1) + 1
    if len(legs) == 4 and pairs == 2 and params.gait == "auto" and \
            params.froude >= WALK_BELOW and not sprawls(skeleton, legs):
        return dataclasses.replace(params, froude=params.gallop_froude)
    return params


def natural_cycle(skeleton: Skeleton, params: GaitParams) -> int:
    """Frames per cycle at params.froude: the stride frequency's (legless: the undulation's
    UNDULATE_SECONDS, longer at a walk), or params.cycle_frames where it is set."""
    if params.cycle_frames:
        return int(params.cycle_frames)
    legs = find_legs(skeleton)
    params = body_speed(skeleton, legs, params)
    if not legs:
        seconds = UNDULATE_SECONDS * (1.6 if params.froude < WALK_BELOW else 1.0)
        return max(8, round(params.fps * seconds))
    h = hip_height(skeleton, legs)
    frequency = math.sqrt(params.froude * GRAVITY * h) / (2.3 * h * params.froude ** 0.3)
    return max(8, round(params.fps / frequency))


def run_cycle(skeleton: Skeleton, params: GaitParams | None = None) -> Clip:
    """The run cycle (or, at a walking Froude number, the walk): gait by leg count and
    speed, stride from hip height, feet planted by IK. A quadruped gallops (body_speed)
    unless its gallop leaves a tail or an arm in a leg (a centaur's arms hang where the
    gallop's knees come up; a fan of tails hangs where its hind legs reach): then it runs
    at params.froude."""
    params = params or GaitParams()
    legs = find_legs(skeleton)
    fast = body_speed(skeleton, legs, params)
    if fast is not params:
        clip = _run(skeleton, fast, legs)
        if not _limbs_meet(skeleton, clip):
            return clip
    return _run(skeleton, params, legs)


def _limbs_meet(skeleton: Skeleton, clip: Clip) -> bool:
    """Whether a tail or an arm goes into a leg on some frame of the clip."""
    samples = chain_samples(skeleton)
    if samples is None:
        return False
    hanging = (samples.role == "tail") | (samples.role == "arm")
    return depth_between(samples, clip.world_positions, hanging, samples.role == "leg",
                         within=0.0)[0] > 0.0


def _run(skeleton: Skeleton, params: GaitParams, legs: list[Leg]) -> Clip:
    """run_cycle at params.froude as it is."""
    gait = choose_gait(legs, params.gait, params.froude)
    h = hip_height(skeleton, legs)
    if gait == "undulate":
        return _undulate(skeleton, params, h)
    stride = 2.3 * h * params.froude ** 0.3
    bob_amplitude = 0.025 * h
    cycle = natural_cycle(skeleton, params)
    runs = {name: _RunSearch(skeleton, params, legs, name, cycle, stride, bob_amplitude, h)
            for name in (gait, "pace")}
    kept = runs[gait].longest(PACE_BELOW)
    # a hexapod never paces: its tripod shortens its stride instead
    if kept is None and params.gait == "auto" and gait not in ("biped", "pace", "tripod"):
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


UNDULATE_SECONDS = 1.0   # a legless body's wave at a run
# the wave's sideways reach, in wavelengths (1.5 waves a body): 0.13 swings the body about a
# tenth of its length to each side, a snake's clear S (0.06 read as a straight body sliding)
UNDULATE_REACH = 0.13
PACE_BELOW = 0.5   # pace when the gait keeps its legs apart only below half its stride
# a run shortens its stride down to this share of the legs' own to keep its legs off the
# tails (no further: below it, the tails' lift is left to do what it can)
TAIL_STRIDE_FLOOR = 0.25


SPECULATE = 3   # bisection levels a stride search poses at once (1 + 2 + 4 shares)


def _midpoints(low: float, high: float, levels: int) -> list[float]:
    """The shares a bisection of [low, high] to 1/64 may visit in its next `levels` steps,
    level by level (the first: the middle)."""
    out, spans = [], [(low, high)]
    for _ in range(levels):
        spans = [part for lo, hi in spans if hi - lo > 1 / 64
                 for part in ((lo, 0.5 * (lo + hi)), (0.5 * (lo + hi), hi))]
        out += [hi for _, hi in spans[::2]]
    return out


class _RunSearch:
    """The run of one gait at shares of the full stride. Cruse's rule for walking insects:
    a leg's front end of stance lies behind the back end of the leg ahead's, so the stride
    is the longest at which neighbouring legs on one side never touch over the cycle. The
    rhythm stays, so a shorter stride is a slower run."""

    def __init__(self, skeleton, params, legs, gait, cycle, stride, bob_amplitude, h):
        self.skeleton, self.params, self.legs, self.gait = skeleton, params, legs, gait
        self.cycle, self.stride, self.bob_amplitude, self.h = cycle, stride, bob_amplitude, h
        self.duty, self.phases = duty_factor(gait, params.froude), leg_phases(legs, gait)
        # the legs' positions hang on their chains (toes too) and the spine above them alone
        self.chains = with_ancestors(skeleton.parents, [
            *(j for leg in legs for j in leg.chain),
            *(toe for leg in legs for _, toe in toes_of(skeleton, leg))])
        self._body: Plan | None = None        # the stride-free plan of one cycle (clears)
        self.fit = stride_fitter(skeleton, legs, self.duty, bob_amplitude)

    def _plan(self, share: float, params: GaitParams) -> tuple[Plan, dict, float]:
        length, crouch = self.fit(self.stride * share)
        return (*_run_plan(self.skeleton, params, self.legs, self.gait, self.phases,
                           self.duty, self.cycle, length, crouch, self.bob_amplitude, self.h),
                length)

    def clears(self, shares: list[float]) -> list[bool]:
        """Whether neighbouring legs keep apart over one cycle at each share of the stride,
        every share's cycle posed in one go: the body's turns are the same at any stride
        (its plan is made once), only the feet's targets and the crouch differ, and the
        posing is numpy on a cycle's few frames, its cost mostly per call."""
        one_cycle = dataclasses.replace(self.params, min_frames=self.cycle)
        if self._body is None:
            self._body = _body_plan(self.skeleton, one_cycle, self.legs, self.gait,
                                    self.phases, self.duty, self.cycle)[0]
        strides, crouches = zip(*(self.fit(self.stride * share) for share in shares),
                                strict=True)
        targets, offset = _feet(self.skeleton, one_cycle, self.legs, self.gait, self.phases,
                                self.duty, self.cycle, strides, crouches, self.bob_amplitude)
        plan = dataclasses.replace(
            self._body, targets=targets, root_offset=offset,
            sway={j: [(axis, np.tile(angles, len(shares))) for axis, angles in turns]
                  for j, turns in self._body.sway.items()},
            folds={foot: np.tile(fold, len(shares)) for foot, fold in self._body.folds.items()})
        world_p = pose(self.skeleton, plan, self.legs, self.chains)[1]
        return list(leg_clearances(self.skeleton, self.legs, world_p, self.cycle) >= 0.0)

    def longest(self, floor: float) -> float | None:
        """The largest share in [floor, 1] that keeps the legs apart (bisected to 1/64),
        or None when even `floor` does not. Where the bisection meets a share it has not
        posed, it poses it with every midpoint of the SPECULATE levels below it at once
        (and the floor with the first), so it takes the same steps to the same share in
        three posings, not seven."""
        known: dict[float, bool] = {}

        def clear(share: float, span: tuple[float, float] | None = None) -> bool:
            if share not in known:   # with the midpoints the bisection of `span` may visit
                shares = [share, *(m for m in _midpoints(*span, SPECULATE) if m != share)] \
                    if span else [share]
                known.update(zip(shares, self.clears(shares), strict=True))
            return known[share]

        if clear(1.0):     # most runs keep their whole stride: pose it alone
            return 1.0
        if floor > 0.0 and not clear(floor, (floor, 1.0)):
            return None
        low, high = floor, 1.0
        while high - low > 1 / 64:   # clearance shrinks with the stride
            mid = 0.5 * (low + high)
            low, high = (mid, high) if clear(mid, (low, high)) else (low, mid)
        return low if low > 0.0 else None

    def clip(self, share: float) -> Clip:
        plan, stance, length = self._plan(share, self.params)
        hold_arms_clear(self.skeleton, plan, self.legs)
        calm_elbows(self.skeleton, plan, self.legs, plan.elbows)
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
    plan, stance = _body_plan(skeleton, params, legs, gait, phases, duty, cycle)
    plan.targets, plan.root_offset = _feet(skeleton, params, legs, gait, phases, duty, cycle,
                                           stride, crouch, bob_amplitude)
    return plan, stance


def _frames(params: GaitParams, cycle: int) -> np.ndarray:
    """(f,) the clip's frames in cycles since frame 1: whole cycles, params.min_frames or more."""
    return np.arange(cycle * max(1, math.ceil(params.min_frames / cycle))) / cycle


def _swing(u_body: np.ndarray, phase: float, duty: float) -> tuple[np.ndarray, ...]:
    """(u, on, s), each (f,): a leg's time in its own cycle, whether it stands, and how far
    through its swing it is (0 to 1; 0 in stance)."""
    u = np.mod(u_body - phase, 1.0)
    return u, u < duty, np.clip((u - duty) / (1.0 - duty), 0.0, 1.0)


def _body_plan(skeleton: Skeleton, params: GaitParams, legs: list[Leg], gait: str,
               phases: np.ndarray, duty: float, cycle: int
               ) -> tuple[Plan, dict[int, np.ndarray]]:
    """(plan, stance): the run cycle's plan at any stride, its feet's targets and the
    body's offset left out (_feet's): the paws' folds, the roll and the secondary motion."""
    u_body = _frames(params, cycle)
    plan = Plan(root_offset=np.zeros((len(u_body), 3)))
    pace = swing_pace(params.froude)
    stance = {}
    for leg, phase in zip(legs, phases, strict=True):
        lift = params.step_height * leg_length(skeleton, leg) * (1.0 + 0.8 * pace)
        _, on, s = _swing(u_body, phase, duty)
        dy = np.where(on, 0.0, lift * lift_shape(s, params.froude))
        # the paw rolls off at push-off and folds its toes back through the swing
        fold = np.where(on, 0.0, FOLD * (1.0 + 0.8 * pace) * np.sin(np.pi * s ** 0.7))
        plan.folds[leg.foot] = np.minimum(fold, _fold_room(skeleton, leg, dy))
        stance[leg.foot] = on
    angle = 2 * np.pi * u_body
    root = int(np.flatnonzero(skeleton.parents < 0)[0])
    if gait != "gallop":     # a gallop pitches with its back's arch (body.py) instead
        plan.add(root, [0.0, 0.0, 1.0], np.radians(2.5) * np.sin(angle))
    plan.elbows = _secondary(skeleton, plan, legs, phases, gait, u_body, angle)
    return plan, stance


def _feet(skeleton: Skeleton, params: GaitParams, legs: list[Leg], gait: str,
          phases: np.ndarray, duty: float, cycle: int, strides, crouches,
          bob_amplitude: float) -> tuple[dict[int, np.ndarray], np.ndarray]:
    """(targets, root offset): each foot's IK targets (k f, 3) and the body's bob (k f, 3),
    metres, at k strides and crouches ((k,) metres; or floats, k = 1), the clip's f frames
    of each end to end: all of the run's plan that the stride changes."""
    u_body = _frames(params, cycle)
    strides = np.reshape(np.asarray(strides, dtype=np.float64), (-1, 1))      # (k, 1)
    crouches = np.reshape(np.asarray(crouches, dtype=np.float64), (-1, 1))
    shape = (len(strides), len(u_body))
    pace = swing_pace(params.froude)
    bounces = 1 if gait == "gallop" else 2
    angle = 2 * np.pi * u_body
    bob = -crouches - bob_amplitude * np.cos(bounces * angle)                 # (k, f)
    root_offset = np.stack([np.zeros_like(bob), bob, np.zeros_like(bob)], -1)
    targets = {}
    for leg, phase in zip(legs, phases, strict=True):
        rest = stance_centre(skeleton, leg)
        lift = params.step_height * leg_length(skeleton, leg) * (1.0 + 0.8 * pace)
        u, on, s = _swing(u_body, phase, duty)
        # stance: back from +duty*L/2 to -duty*L/2; swing: a cycloid forward in the world
        # (no speed at lift-off and touch-down), less the body's own travel
        dz = np.where(on, duty * strides * 0.5 - u * strides,
                      -duty * strides * 0.5
                      + strides * (s - np.sin(2 * np.pi * s) / (2 * np.pi))
                      - (1.0 - duty) * strides * s)                          # (k, f)
        dy = np.broadcast_to(np.where(on, 0.0, lift * lift_shape(s, params.froude)), shape)
        # the knee folds in the swing where the stride alone would barely bend it
        targets[leg.foot] = tuck_swing(
            skeleton, leg, rest + np.stack([np.zeros_like(dz), dy, dz], -1),
            skeleton.positions[leg.hip] + root_offset,
            np.where(on, 0.0, 0.5 * (1.0 - np.cos(2 * np.pi * s)))).reshape(-1, 3)
    return targets, root_offset.reshape(-1, 3)


FOLD = math.radians(25.0)      # a paw's fold in the swing at a walk (more, faster)


def _fold_room(skeleton: Skeleton, leg: Leg, lift: np.ndarray) -> np.ndarray:
    """(f,) radians: the most the paw may fold back on each frame with the foot `lift` (f,)
    metres up, its toes never below where they stand: a paw pointing down and forward
    swings through straight down as it folds, and only a lifted foot has room for that."""
    pos = skeleton.positions
    toes = [toe for _, toe in toes_of(skeleton, leg)]
    if not toes:
        return np.full(len(lift), np.inf)
    tip = max(toes, key=lambda t: float(np.linalg.norm(pos[t] - pos[leg.foot])))
    paw = pos[tip] - pos[leg.foot]
    reach = float(np.hypot(paw[1], paw[2]))
    if reach < 1e-9:
        return np.full(len(lift), np.inf)
    forward = math.atan2(paw[2], -paw[1])       # from straight down towards +Z
    if forward <= 0.0:
        return np.full(len(lift), np.inf)       # toes already back: folding lifts them
    # the paw turned back by t reaches reach cos(forward - t) down: at most half of `lift`
    # more (the other half for the body's turns, which tilt the axis it folds about)
    level = math.cos(forward) + 0.5 * lift / reach
    room = forward - np.arccos(np.clip(level, -1.0, 1.0))
    return np.where(level >= 1.0, np.inf, room)


def lift_shape(s: np.ndarray, froude: float) -> np.ndarray:
    """(f,) a swinging foot's height, as a share of its lift, s (f,) of the way through its
    swing: at a walk (Fr under WALK_BELOW) it eases off the ground and onto it, (1 - cos
    2 pi s) / 2; at a run (Fr 1 and over) it pushes off and lands with speed, sin(pi s), so
    a gait's flight shows as every foot off the ground (the eased lift left a foot that had
    just pushed off a fraction of a millimetre up); blended between."""
    run = float(np.clip((froude - WALK_BELOW) / (1.0 - WALK_BELOW), 0.0, 1.0))
    eased = 0.5 * (1.0 - np.cos(2 * np.pi * s))
    return eased if run == 0.0 else (1.0 - run) * eased + run * np.sin(np.pi * s)


def swing_pace(froude: float) -> float:
    """0 at a walk (Fr 0.25) to 1 at a gallop (Fr 3): how much higher and more folded the
    swing is."""
    return float(np.clip((froude - 0.25) / 2.75, 0.0, 1.0))


def leg_length(skeleton: Skeleton, leg: Leg) -> float:
    """Metres from the hip to the foot along the leg's bones."""
    return float(np.sum(np.linalg.norm(np.diff(skeleton.positions[list(leg.chain)], axis=0),
                                       axis=1)))


def _secondary(skeleton: Skeleton, plan: Plan, legs, phases, gait: str, u: np.ndarray,
               angle: np.ndarray) -> list[int]:
    """The trunk bends with the legs (body.py), tails swing against the pelvis, necks
    answer the bob, heads steady themselves, arms counter-swing with their elbows bent
    (returned: the elbows)."""
    roles = skeleton.roles
    share = chain_shares(skeleton)
    depth = joint_depths(skeleton.parents)
    pelvis = spine_motion(skeleton, plan, legs, phases, gait, u)
    tail_swing(skeleton, plan, pelvis, gait, angle, share["tail"], depth)
    for j, r in enumerate(roles):
        if "neck" in r and "tail" not in r:
            plan.add(j, [1.0, 0.0, 0.0], share["neck"](6.0) * np.sin(2 * angle - 0.8))
    plan.steady.update(first_of_role(skeleton, "head"))
    left = [p for leg, p in zip(legs, phases, strict=True) if leg.side == "L" and leg.pair == 0]
    phase = left[0] if left else 0.0
    swings = {}
    for j in first_of_role(skeleton, "arm"):
        side = 1.0 if skeleton.positions[j][0] >= 0 else -1.0
        # counter-swing: opposite to the same-side front leg (the right leg is half a cycle on)
        offset = phase + (0.5 if side > 0 else 0.0)
        swings[j] = np.sin(angle - 2 * np.pi * offset)
        plan.add(j, [1.0, 0.0, 0.0], np.radians(18.0) * swings[j])
    # the forearm comes forward as the arm swings back (a runner's arm)
    return carry_arms(skeleton, plan, {j: -wave for j, wave in swings.items()})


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
    cycle = natural_cycle(skeleton, params)
    period = cycle / params.fps
    n_frames = cycle * max(1, math.ceil(params.min_frames / cycle))
    u = np.arange(n_frames) / cycle
    plan = Plan(root_offset=np.zeros((n_frames, 3)))
    arc = _arc_from_root(skeleton)
    # curvature wave k(s, t) = k0 sin(2 pi (t/T - s/wavelength)) with lateral amplitude
    # UNDULATE_REACH wavelengths: each joint bends by k x its bone length
    k0 = UNDULATE_REACH * wavelength * (2 * np.pi / wavelength) ** 2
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
    clip = bake(skeleton, plan, [], "run", "undulate", params.fps, cycle)
    # and slide it sideways so the body's centre stays on the line of travel
    plan.root_offset[:, 0] = -clip.world_positions[:, body, 0].mean(axis=1)
    clip = bake(skeleton, plan, [], "run", "undulate", params.fps, cycle)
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
