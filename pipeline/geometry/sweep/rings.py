"""Sweeping a chain: rotation-minimising frames, stations and the rings of the cage."""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import numpy as np

from bestiary.geometry.arrays import cross3
from bestiary.geometry.skeleton import Skeleton
from bestiary.geometry.sweep.builder import _Builder
from bestiary.geometry.sweep.model import SweepError, _Cap, _Chain


def _ring_limit(n_ring: int) -> float:
    """Cage radius over limit radius of a ring of `n_ring` points under Catmull-Clark (a
    regular polygon's cubic B-spline limit sits at (2 + cos(2 pi / n)) / 3 of it)."""
    if n_ring < 4 or n_ring % 2:
        raise ValueError(f"ring_vertices must be even and >= 4, not {n_ring}")
    return 3.0 / (2.0 + math.cos(2.0 * math.pi / n_ring))


@functools.cache
def _ring_inflation(n_ring: int, levels: int) -> float:
    """Cage radius over the radius of the circle with the area of a ring of `n_ring` points
    after `levels` Catmull-Clark steps, so a tube refined that far holds its spheres' girth
    (one step leaves the ring 1.2 % wider than its limit, 2.5 % in volume). Across a
    uniform tube Catmull-Clark is cubic B-spline subdivision of the ring: new vertex points
    (p[k-1] + 6 p[k] + p[k+1]) / 8, new edge points (p[k] + p[k+1]) / 2."""
    _ring_limit(n_ring)                                  # the same check of n_ring
    ring = np.exp(2j * np.pi * np.arange(n_ring) / n_ring)
    for _ in range(levels):
        vertex = (np.roll(ring, 1) + 6.0 * ring + np.roll(ring, -1)) / 8.0
        ring = np.stack([vertex, 0.5 * (ring + np.roll(ring, -1))], axis=1).ravel()
    area = 0.5 * float(np.sum(ring.real * np.roll(ring, -1).imag
                              - np.roll(ring, -1).real * ring.imag))
    return 1.0 / math.sqrt(area / math.pi)


def _cross_section(centres: np.ndarray, radii: np.ndarray) -> np.ndarray:
    """(k,) radius of the union of round cones between consecutive spheres (k, 3), (k,), in
    the plane through each centre normal to the chain. Next to a fatter sphere it is wider
    than the sphere: the cone's surface meets that plane at r / cos(a), sin(a) being the
    taper dr/dl (a palm-to-finger cone would otherwise lose a third of its girth), or, inside
    the fatter sphere's cap, at that sphere's own section."""
    out = radii.copy()
    for step in (1, -1):
        near = np.roll(np.arange(len(radii)), -step)
        valid = np.ones(len(radii), dtype=bool)
        valid[-1 if step == 1 else 0] = False
        r, rn = radii, radii[near]
        length = np.linalg.norm(centres[near] - centres, axis=1)
        fatter = valid & (rn > r) & (length > 0)
        sine = np.where(fatter, (rn - r) / np.where(length > 0, length, 1.0), 0.0)
        cone = fatter & (sine < 1.0) & (length >= rn * sine)
        cosine = np.sqrt(np.maximum(1.0 - sine**2, 1e-12))
        cap = fatter & ~cone
        section = np.where(cone, r / cosine,
                           np.where(cap, np.sqrt(np.maximum(rn**2 - length**2, 0.0)), r))
        out = np.maximum(out, section)
    return out


def _reference_normal(tangent: np.ndarray) -> np.ndarray:
    """A first ring normal that mirrors with the skeleton: world X (or Y) made normal."""
    ref = np.array([1.0, 0.0, 0.0]) if abs(tangent[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    n = ref - (ref @ tangent) * tangent
    return n / np.linalg.norm(n)


def _transport(normal: np.ndarray, x0, t0, x1, t1) -> np.ndarray:
    """Carry `normal` from (x0, t0) to (x1, t1) by double reflection (Wang et al. 2008)."""
    v1 = x1 - x0
    c1 = v1 @ v1
    if c1 > 1e-24:
        normal = normal - (2.0 / c1) * (v1 @ normal) * v1
        t0 = t0 - (2.0 / c1) * (v1 @ t0) * v1
    v2 = t1 - t0
    c2 = v2 @ v2
    if c2 > 1e-24:
        normal = normal - (2.0 / c2) * (v2 @ normal) * v2
    normal = normal - (normal @ t1) * t1
    return normal / np.linalg.norm(normal)


@dataclass
class _Station:
    centre: np.ndarray
    radius: float
    tangent: np.ndarray | None     # None until the tangents are set
    movable: bool                  # may be dropped to untangle a bend
    joint: int                     # nearest joint, for fault messages
    cap: bool = False              # a cap ring on a branch joint's sphere


def _sweep_chain(builder: _Builder, skeleton: Skeleton, chain: _Chain, start: _Cap | None,
                 end: _Cap | None, cc_limit: float) -> None:
    """Rings along one chain, bands between them, domes at leaves, cap rings at hulls."""
    if any(cap is not None and cap.whole for cap in (start, end)) or \
            (len(chain.radii) < 2 and (start is not None or end is not None)):
        return  # taken up by its hull joint, which covers it
    # chain samples the caps own: the joint's own sphere, the absorbed ones and the cap's
    first = 0 if start is None else 1 + start.absorbed + (start.absorbed > 0)
    stop = len(chain.radii) - (0 if end is None else 1 + end.absorbed + (end.absorbed > 0))
    stations = []
    girth = _cross_section(chain.centres, chain.radii) / chain.radii
    for k in range(first, stop):
        leaf_end = (k == 0 and start is None) or (k == len(chain.radii) - 1 and end is None)
        stations.append(_Station(chain.centres[k], float(chain.radii[k] * girth[k]) * cc_limit,
                                 None,
                                 not leaf_end and not chain.at_joint[k], int(chain.owner[k])))
    if start is not None:
        centre, radius = start.disc()
        stations.insert(0, _Station(centre, radius, start.direction, False, start.node,
                                    cap=True))
    if end is not None:
        centre, radius = end.disc()
        stations.append(_Station(centre, radius, -end.direction, False, end.node, cap=True))
    stations = _untangle(stations, skeleton)
    rings = _rings(builder, stations)
    if start is not None:
        start.ring = rings[0]
    else:
        s = stations[0]
        builder.dome(rings[0], s.centre, s.radius, -s.tangent, behind=True)
    if end is not None:
        end.ring = rings[-1]
    else:
        s = stations[-1]
        builder.dome(rings[-1], s.centre, s.radius, s.tangent, behind=False)
    for a, b in zip(rings[:-1], rings[1:], strict=True):
        builder.band(a, b)


def _rings(builder: _Builder, stations: list[_Station]) -> list[list[int]]:
    """One ring per station, its frame carried along by rotation-minimising transport."""
    normal = _reference_normal(stations[0].tangent)
    rings = []
    for i, s in enumerate(stations):
        if i:
            prev = stations[i - 1]
            normal = _transport(normal, prev.centre, prev.tangent, s.centre, s.tangent)
        rings.append(builder.ring(s.centre, s.radius, s.tangent, normal))
    return rings


def _set_tangents(stations: list[_Station], lone: np.ndarray) -> None:
    """Interior rings face the bisector of their two bones; cap rings keep theirs; a lone
    ring (a chain of one sphere, domed on both sides) faces along `lone`, a (3,) vector."""
    for i, s in enumerate(stations):
        if s.cap:
            continue
        prev = stations[i - 1].centre if i > 0 else None
        nxt = stations[i + 1].centre if i + 1 < len(stations) else None
        if prev is None and nxt is None:
            d = lone
        elif prev is None:
            d = nxt - s.centre
        elif nxt is None:
            d = s.centre - prev
        else:
            a, b = s.centre - prev, nxt - s.centre
            d = a / np.linalg.norm(a) + b / np.linalg.norm(b)
            if np.linalg.norm(d) < 1e-9:
                d = b
        s.tangent = d / np.linalg.norm(d)


def _untangle(stations: list[_Station], skeleton: Skeleton) -> list[_Station]:
    """Drop rings that would cross a neighbour (sharp bends, steep tapers) until none do."""
    # a lone ring faces along the bone into its joint (a head's sphere between the hulls
    # of its neck and its face: one station, no neighbour to aim at); _set_tangents scales it
    joint = stations[0].joint
    parent = int(skeleton.parents[joint])
    lone = skeleton.positions[joint] - skeleton.positions[max(parent, 0)]
    if not lone.any():
        lone = np.array([0.0, 0.0, 1.0])
    while True:
        _set_tangents(stations, lone)
        clash = None
        for i in range(len(stations) - 1):
            a, b = stations[i], stations[i + 1]
            s = math.sqrt(float(np.sum(cross3(a.tangent, b.tangent) ** 2)))
            step = b.centre - a.centre
            if step @ a.tangent - 1.05 * b.radius * s <= 1e-9 * b.radius or \
                    step @ b.tangent - 1.05 * a.radius * s <= 1e-9 * a.radius:
                clash = (i, i + 1)
                break
        if clash is None:
            return stations
        a, b = (stations[k] for k in clash)
        movable = [k for k in clash if stations[k].movable]
        if not movable:
            movable = [k for k in clash if not stations[k].cap
                       and 0 < k < len(stations) - 1]
        if not movable:
            names = sorted({skeleton.names[a.joint], skeleton.names[b.joint]})
            raise SweepError(f"the tube folds on itself between joints "
                             f"{', '.join(repr(n) for n in names)}", names)
        drop = min(movable, key=lambda k: stations[k].radius)
        del stations[drop]
