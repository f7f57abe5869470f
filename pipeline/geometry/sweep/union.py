"""The sweep joined by a boolean union: closed tubes and joint spheres, refined, united,
cleaned and re-quadded."""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np

from bestiary.geometry.arrays import unique
from bestiary.geometry.skeleton import Skeleton
from bestiary.geometry.sweep.builder import _Builder
from bestiary.geometry.sweep.chains import _chains, _hull_joints
from bestiary.geometry.sweep.model import DEFAULT_PARAMS, SweepParams, _Chain
from bestiary.geometry.sweep.rings import (
    _cross_section,
    _ring_inflation,
    _rings,
    _Station,
    _untangle,
)


def sweep_union(skeleton: Skeleton, params: SweepParams = DEFAULT_PARAMS, levels: int = 2, *,
                unite: Callable, quads: bool = True
                ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The sweep joined by a boolean union instead of hulls: every chain becomes a closed
    tube (rings on rotation-minimising frames, rounded ends), every hull joint a sphere,
    each piece is refined `levels` times by Catmull-Clark, and manifold3d unites them.

    Hulls cannot join branches that overlap side by side (fanned tails, crowded fingers);
    a union joins anything, and it is closed and 2-manifold by construction. The pieces are
    refined before they are joined because a union's creases fold when subdivided after it.
    Returns points (n, 3), face_counts (f,) (quads, with triangles along the seams) and
    face_indices; a polygon mesh to draw as it is (subdivisionScheme none). `unite` is the
    boolean union (adapters.manifold.union: [(points, triangles)] -> points, triangles and
    each triangle's source triangle), passed in so this kernel imports no adapter. Without
    `quads` the union comes back as triangles only (for a decimation that would split the
    quads again).
    """
    from bestiary.geometry.mesh_checks import inward_shells, triangulate
    from bestiary.geometry.subdivision import catmull_clark

    n_ring = params.ring_vertices
    inflation = _ring_inflation(n_ring, levels)     # the rings' girth after `levels` steps
    parents = skeleton.parents
    degree = np.bincount(parents[parents >= 0], minlength=len(parents)) + (parents >= 0)
    hull = (_hull_joints(skeleton, degree, max_turn=math.radians(150.0))
            if len(parents) > 1 else np.ones(1, dtype=bool))
    cages = [] if len(parents) == 1 else [
        _closed_tube(skeleton, chain, hull, n_ring, inflation, levels)
        for chain in _chains(skeleton, degree, hull, params.ring_spacing)]
    for joint in np.flatnonzero(hull):
        builder = _Builder(n_ring)
        builder.quad_sphere(skeleton.positions[joint], float(skeleton.radii[joint]), levels)
        cages.append(builder.arrays())
    pieces, piece_quads = [], []
    for points, counts, indices in cages:
        points, counts, indices = catmull_clark(points, counts, indices, levels)
        quad = indices.reshape(-1, 4) if levels else None
        pieces.append((points, triangulate(counts, indices) if quad is None else
                       np.concatenate([quad[:, [0, 1, 2]], quad[:, [0, 2, 3]]])))
        piece_quads.append(quad)
    points, triangles, source = unite(pieces)
    # pieces fanned around a joint (tails) can enclose an empty pocket: fill it
    inward, _ = inward_shells(points, triangles)
    triangles, source = triangles[~inward], source[~inward]
    keep, triangles = _weld_specks(points, triangles, 1e-4 * float(skeleton.radii.min()))
    source = source[keep]
    triangles = flip_needles(points, triangles)
    if not quads:
        used = np.zeros(len(points), dtype=bool)
        used[triangles.ravel()] = True
        remap = np.cumsum(used) - 1
        return (points[used], np.full(len(triangles), 3, dtype=np.int64),
                remap[triangles].reshape(-1).astype(np.int64))
    return _requad(points, triangles, source, pieces, piece_quads)


def _closed_tube(skeleton: Skeleton, chain: _Chain, hull: np.ndarray, n_ring: int,
                 inflation: float, levels: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """One chain as a closed cage to refine `levels` times, its rings `inflation` times the
    girth they must keep: rings along it and a dome at each end. An end at a hull
    joint starts a little inside that joint's sphere (97 % of its radius), so the sphere
    covers the dome and the two surfaces never coincide."""
    builder = _Builder(n_ring)
    last = len(chain.radii) - 1
    girth = _cross_section(chain.centres, chain.radii) / chain.radii
    stations = []
    for k in range(last + 1):
        radius = float(chain.radii[k]) * inflation * float(girth[k])
        end = k in (0, last)
        if end and hull[chain.joints[0] if k == 0 else chain.joints[-1]]:
            radius *= 0.97
        stations.append(_Station(chain.centres[k], radius, None,
                                 not end and not chain.at_joint[k], int(chain.owner[k])))
    # stations on top of one another (a zero-length bone) would make zero-area quads
    merged = [stations[0]]
    for station in stations[1:]:
        if np.linalg.norm(station.centre - merged[-1].centre) > 1e-3 * station.radius:
            merged.append(station)
        elif station.radius > merged[-1].radius:
            merged[-1] = station
    if len(merged) == 1:        # the whole chain is one sphere
        builder.quad_sphere(merged[0].centre, merged[0].radius / inflation, levels)
        return builder.arrays()
    stations = _untangle(merged, skeleton)
    rings = _rings(builder, stations)
    first, final = stations[0], stations[-1]
    builder.dome(rings[0], first.centre, first.radius, -first.tangent, behind=True)
    builder.dome(rings[-1], final.centre, final.radius, final.tangent, behind=False)
    for a, b in zip(rings[:-1], rings[1:], strict=True):
        builder.band(a, b)
    return builder.arrays()


def _weld_specks(points: np.ndarray, triangles: np.ndarray, eps: float
                 ) -> tuple[np.ndarray, np.ndarray]:
    """Weld the ends of edges shorter than `eps` metres: where two pieces barely graze, a
    union leaves specks of triangles a ten-thousandth of a radius across. A speck whose weld
    would pinch the surface (an edge of three faces, or two fans at a point) is left as it
    is. Returns which triangles remain (t,) bool and the triangles (t', 3) over the same
    points."""
    from bestiary.geometry.mesh_checks import _labels, nonmanifold_places

    edges = np.concatenate([triangles[:, [0, 1]], triangles[:, [1, 2]], triangles[:, [2, 0]]])
    short = np.linalg.norm(points[edges[:, 0]] - points[edges[:, 1]], axis=1) < eps
    if not short.any():
        return np.ones(len(triangles), dtype=bool), triangles
    labels = _labels(len(points), edges[short])
    first = np.full(int(labels.max()) + 1, len(points), dtype=np.int64)
    np.minimum.at(first, labels, np.arange(len(points)))    # each speck keeps its first point
    allowed = np.ones(len(first), dtype=bool)
    before = set(nonmanifold_places(len(points), triangles).tolist())
    for _ in range(8):
        target = np.where(allowed[labels], first[labels], np.arange(len(points)))
        welded = target[triangles]
        keep = ((welded[:, 0] != welded[:, 1]) & (welded[:, 1] != welded[:, 2])
                & (welded[:, 0] != welded[:, 2]))
        pinched = [v for v in nonmanifold_places(len(points), welded[keep]).tolist()
                   if v not in before]
        if not pinched:
            return keep, welded[keep]
        allowed[labels[pinched]] = False
    return np.ones(len(triangles), dtype=bool), triangles


def flip_needles(points: np.ndarray, triangles: np.ndarray, rounds: int = 4) -> np.ndarray:
    """Flip the longest edge of each needle (a triangle whose corners are all but collinear,
    as a union leaves along its seams) with the triangle across it: the two new triangles
    cover the same ground, so the surface does not move. Returns triangles (t, 3)."""
    tris = np.array(triangles, dtype=np.int64)
    n = max(len(points), 1)
    for _ in range(rounds):
        c = points[tris]
        area2 = np.linalg.norm(np.cross(c[:, 1] - c[:, 0], c[:, 2] - c[:, 0]), axis=1)
        needles = np.flatnonzero(area2 <= 1e-8 * float(np.median(area2)))
        if not len(needles):
            break
        directed = np.concatenate([tris[:, [0, 1]], tris[:, [1, 2]], tris[:, [2, 0]]])
        keys = directed[:, 0] * n + directed[:, 1]
        order = np.argsort(keys)
        sorted_keys = keys[order]
        existing = set((np.minimum(directed[:, 0], directed[:, 1]) * n
                        + np.maximum(directed[:, 0], directed[:, 1])).tolist())
        touched: set[int] = set()
        for t in needles.tolist():
            if t in touched:
                continue
            corners = tris[t]
            lengths = [np.linalg.norm(points[corners[(k + 1) % 3]] - points[corners[k]])
                       for k in range(3)]
            k = int(np.argmax(lengths))
            a, b, apex = corners[k], corners[(k + 1) % 3], corners[(k + 2) % 3]
            where = np.searchsorted(sorted_keys, b * n + a)     # the twin edge b -> a
            if where >= len(sorted_keys) or sorted_keys[where] != b * n + a:
                continue
            other = int(order[where] % len(tris))
            if other in touched:
                continue
            far = int(np.setdiff1d(tris[other], [a, b])[0])
            if min(apex, far) * n + max(apex, far) in existing:
                continue                                       # the flip would double an edge
            tris[t] = [apex, a, far]
            tris[other] = [apex, far, b]
            existing.add(min(apex, far) * n + max(apex, far))
            touched.update((t, other))
    return tris


def _requad(points: np.ndarray, triangles: np.ndarray, source: np.ndarray,
            pieces: list[tuple[np.ndarray, np.ndarray]], quads: list[np.ndarray | None]
            ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Put back together the quads the union left whole: both halves survive, with all four
    of their original corners. Everything the union cut stays triangles."""
    offsets = np.cumsum([0] + [len(p) for p, _ in pieces])
    originals = np.concatenate([p for p, _ in pieces])
    # output vertex -> input vertex, by exact position (the union copies untouched ones)
    together = np.concatenate([originals, points])
    _, first, inverse = np.unique(together, axis=0, return_index=True, return_inverse=True)
    inverse = inverse.reshape(-1)
    origin = first[inverse[len(originals):]]
    origin[origin >= len(originals)] = -1                 # a new vertex on a seam
    # each input triangle's global quad id (or -1) and half
    quad_of, tri_first = [], 0
    for (_, tris), quad in zip(pieces, quads, strict=True):
        count = len(tris)
        if quad is None:
            quad_of.append(np.full(count, -1))
        else:
            q = np.arange(len(quad)) + tri_first // 2
            quad_of.append(np.concatenate([q, q]))
        tri_first += count
    quad_of = np.concatenate(quad_of)
    all_quads = np.concatenate([q + o for q, o in zip(quads, offsets, strict=False)
                                if q is not None]) if any(q is not None for q in quads) \
        else np.zeros((0, 4), dtype=np.int64)
    qid = quad_of[source]
    # a quad is whole when exactly two output triangles come from it and every one of its
    # corners is an output vertex
    present = np.bincount(qid[qid >= 0], minlength=len(all_quads))
    corner_out = np.full(len(originals), -1, dtype=np.int64)
    seen = origin >= 0
    corner_out[origin[seen]] = np.flatnonzero(seen)
    whole = (present == 2) & np.all(corner_out[all_quads] >= 0, axis=1)
    # ...and its two triangles use exactly those corners
    tri_ok = (qid >= 0) & whole[np.maximum(qid, 0)]
    if tri_ok.any():
        corners = corner_out[all_quads[qid[tri_ok]]]                 # (k, 4)
        uses = np.all(np.any(triangles[tri_ok][:, :, None] == corners[:, None, :], axis=2),
                      axis=1)
        bad = unique(qid[tri_ok][~uses])
        whole[bad] = False
        tri_ok = (qid >= 0) & whole[np.maximum(qid, 0)]
    kept_quads = corner_out[all_quads[whole]]
    rest = triangles[~tri_ok]
    counts = np.concatenate([np.full(len(kept_quads), 4), np.full(len(rest), 3)])
    indices = np.concatenate([kept_quads.reshape(-1), rest.reshape(-1)])
    used = np.zeros(len(points), dtype=bool)
    used[indices] = True
    remap = np.cumsum(used) - 1
    return points[used], counts.astype(np.int64), remap[indices].astype(np.int64)
