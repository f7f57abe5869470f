"""The hull-joined sweep cage, and its inflation calibrated so the limit surface keeps the
skeleton's volume."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from bestiary.geometry.skeleton import Skeleton
from bestiary.geometry.sweep.builder import _Builder
from bestiary.geometry.sweep.caps import _plan_caps
from bestiary.geometry.sweep.chains import _chains, _hull_joints
from bestiary.geometry.sweep.hulls import _hull_node
from bestiary.geometry.sweep.model import DEFAULT_PARAMS, SweepError, SweepParams, _Cap
from bestiary.geometry.sweep.rings import _ring_limit, _sweep_chain


def sweep_cage(skeleton: Skeleton, params: SweepParams = DEFAULT_PARAMS
               ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The cage: points (n, 3), face_counts (f,) of 3 and 4, face_indices (sum counts,).

    Raises SweepError, naming the joints, where no sound cage can be made.
    """
    n_ring = params.ring_vertices
    cc_limit = _ring_limit(n_ring)
    builder = _Builder(n_ring)
    parents = skeleton.parents
    if len(parents) == 1:
        builder.sphere(skeleton.positions[0], float(skeleton.radii[0]) * cc_limit)
        return builder.arrays()
    degree = np.bincount(parents[parents >= 0], minlength=len(parents)) + (parents >= 0)
    hull = _hull_joints(skeleton, degree)
    chains = _chains(skeleton, degree, hull, params.ring_spacing)
    caps = _plan_caps(skeleton, chains, hull, params, cc_limit)
    for index, chain in enumerate(chains):
        _sweep_chain(builder, skeleton, chain, caps.get((index, 0)), caps.get((index, 1)),
                     cc_limit)
    by_node: dict[int, list[_Cap]] = {}
    for cap in caps.values():
        by_node.setdefault(cap.node, []).append(cap)
    for node in sorted(by_node):
        _hull_node(builder, skeleton, node, by_node[node], params)
    return builder.arrays()


def calibrated_cage(skeleton: Skeleton, volume: float | Callable[[], float],
                    params: SweepParams = DEFAULT_PARAMS,
                    screen: Callable[[tuple], str | None] | None = None
                    ) -> tuple[tuple, tuple, float, float]:
    """The cage whose Catmull-Clark limit (two steps, OpenSubdiv's rules) holds `volume` m^3
    most closely, over the hull spheres' inflation. `volume` may be a function giving it,
    asked for only once the first cage passes `screen` (it costs more than the screen).
    How far a hull's limit sinks below its cage depends on how many branches it joins and
    how they part, so no one inflation suits a three-joint blob, a hand and a quadruped
    alike (their limits hold 0.97, 0.96 and 0.95 of the skeleton at 1.19, and a change of
    0.08 moves them by 19 %, 8 % and 3.5 %).
    The volume grows with the inflation, so a secant step from two trials finds it.

    Returns the cage and its two-step limit (each points, face_counts, face_indices), the
    cage's inflation and its limit's volume over `volume`. Raises SweepError where even the
    first trial has no cage, or where `screen` (the first cage -> what is wrong with it, or
    None) finds fault with it: a cage that crosses itself at one inflation all but always
    does at the others, and most random body plans are joined by a union instead, so the
    other trials would be wasted."""
    from dataclasses import replace

    from bestiary.geometry.mesh_checks import signed_volume, triangulate
    from bestiary.geometry.subdivision import catmull_clark

    trials: dict[float, tuple[float, tuple, tuple]] = {}
    target = volume if not callable(volume) else None

    def trial(inflation: float, cage: tuple | None = None) -> float:
        cage = cage or sweep_cage(skeleton, replace(params, node_inflation=inflation))
        limit = catmull_clark(*cage, 2)
        ratio = signed_volume(limit[0], triangulate(limit[1], limit[2])) / target
        trials[inflation] = (ratio, cage, limit)
        return ratio

    first = params.node_inflation
    cage = sweep_cage(skeleton, replace(params, node_inflation=first))
    fault = screen(cage) if screen is not None else None
    if fault:                   # before its limit is made: most screened cages fail
        raise SweepError(fault, [])
    if target is None:
        target = float(volume())
    ratio = trial(first, cage)
    if abs(ratio - 1.0) > 0.01 and len(skeleton.parents) > 1:
        second = first + (0.08 if ratio < 1.0 else -0.08)
        try:
            slope = (trial(second) - ratio) / (second - first)
            if slope > 1e-3:
                guess = float(np.clip(first + (1.0 - ratio) / slope, *_INFLATION_RANGE))
                if min(abs(guess - k) for k in trials) > 1e-3:
                    trial(guess)
        except SweepError:      # another inflation can crowd the hulls; keep what worked
            pass
    best = min(trials, key=lambda k: abs(trials[k][0] - 1.0))
    ratio, cage, limit = trials[best]
    return cage, limit, best, ratio


_INFLATION_RANGE = (1.05, 1.45)
