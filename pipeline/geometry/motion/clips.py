"""A creature's clips together: the run, the walk, the idle and the graze over the same
frames, each a
whole number of its own cycles, so every clip loops and the asset's one time range and
per-frame extents hold them all (no pxr here)."""

from __future__ import annotations

import dataclasses
import math

from bestiary.geometry.motion.idle import Stand, graze_cycle, idle_cycle
from bestiary.geometry.motion.pose import Clip, GaitParams
from bestiary.geometry.motion.run import natural_cycle, run_cycle
from bestiary.geometry.skeleton import Skeleton

STANDING = ("idle", "graze")   # the clips of a creature that stands where it is
MIN_CYCLE = 8        # frames: a cycle any shorter reads as a flicker at 24 fps


def _nearest_divisor(n: int, natural: int) -> int:
    """The divisor of n (at least MIN_CYCLE, at most n / 2) nearest `natural` in ratio."""
    divisors = [d for d in range(MIN_CYCLE, n // 2 + 1) if n % d == 0] or [n]
    return min(divisors, key=lambda d: (abs(math.log(d / natural)), d))


def shared_frames(naturals: list[int], min_frames: int, fixed: int = 0
                  ) -> tuple[int, list[int]]:
    """(frames, cycles): the clip length (at least min_frames) and, for each clip, a cycle
    that divides it and comes nearest its natural cycle (frames), over lengths up to twice
    min_frames (a longer clip costs a little: it bakes and stores more); with `fixed` the
    first clip's cycle is that, and the length its first whole number of cycles from
    min_frames."""
    if fixed:
        n = fixed * max(1, math.ceil(min_frames / fixed))
        return n, [fixed] + [_nearest_divisor(n, c) for c in naturals[1:]]

    low = max(min_frames, 2 * MIN_CYCLE)

    def cost(n: int) -> float:
        # each cycle's error in ratio, and a tenth for every further min_frames of length
        return sum(abs(math.log(_nearest_divisor(n, c) / c)) for c in naturals) + \
            0.1 * (n - low) / low

    n = min(range(low, 2 * low + 1), key=lambda n: (round(cost(n), 6), n))
    return n, [_nearest_divisor(n, c) for c in naturals]


def bake_clips(skeleton: Skeleton, params: GaitParams, walk_froude: float | None = 0.25,
               idle: bool = True, graze: bool = True) -> tuple[Clip, ...]:
    """(run, walk, idle, graze): the run at params.froude, the walk at `walk_froude` (None:
    no walk; the gait picked by speed alone), the idle and the graze (head down at the
    ground; left out of a creature without a head it can lower), on one shared length of
    frames; `idle` or `graze` False leaves that one out."""
    walk_params = None if walk_froude is None else \
        dataclasses.replace(params, froude=walk_froude, gait="auto")
    naturals = [natural_cycle(skeleton, dataclasses.replace(params, cycle_frames=0))]
    if walk_params is not None:
        naturals.append(natural_cycle(skeleton, dataclasses.replace(walk_params,
                                                                    cycle_frames=0)))
    n, cycles = shared_frames(naturals, params.min_frames, params.cycle_frames)
    run = run_cycle(skeleton, dataclasses.replace(params, cycle_frames=cycles[0],
                                                  min_frames=n))
    clips = [run]
    if walk_params is not None:
        walk = run_cycle(skeleton, dataclasses.replace(walk_params, cycle_frames=cycles[1],
                                                       min_frames=n))
        walk.name = "walk"
        clips.append(walk)
    if idle or graze:   # what both stand on (its arms' calm is the costly part) made once
        stand = Stand(skeleton, params, run.n_frames)
        if idle:
            clips.append(idle_cycle(skeleton, params, stand=stand.copy()))
        grazing = graze_cycle(skeleton, params, stand=stand.copy()) if graze else None
        if grazing is not None:      # a creature with a head it can lower
            clips.append(grazing)
    return tuple(clips)
