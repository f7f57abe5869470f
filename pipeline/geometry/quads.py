"""Triangles paired into quads, without moving a point or changing the surface."""

from __future__ import annotations

import numpy as np


def pair_into_quads(points: np.ndarray, triangles: np.ndarray, *, min_normal_dot: float = 0.7,
                    max_corner_degrees: float = 160.0) -> tuple[np.ndarray, np.ndarray]:
    """Pairs of triangles across an edge made into quads, best first (greedily, by how
    square and flat the quad is), each triangle in at most one. A quad (a, c2, b, c1) from
    triangles (a, b, c1) and (b, a, c2) fans from its first corner back into exactly those
    two, as USD and Hydra triangulate a polygon, so the surface drawn is the triangles' own.
    Pairs are skipped where the two normals part by more than acos(min_normal_dot) or a
    corner would exceed `max_corner_degrees` (a concave or sliver quad).

    points (n, 3); triangles (t, 3) wound outward. Returns face_counts (f,) of 4 and 3 and
    face_indices over the same points: the quads, then the triangles left unpaired."""
    tris = np.asarray(triangles, dtype=np.int64)
    t = len(tris)
    n = max(len(points), 1)
    a = tris.reshape(-1)                                   # directed edge k: corner k -> next
    b = tris[:, [1, 2, 0]].reshape(-1)
    apex = tris[:, [2, 0, 1]].reshape(-1)
    owner = np.repeat(np.arange(t), 3)
    keys = a * n + b
    order = np.argsort(keys)
    twin_keys = b * n + a
    where = np.minimum(np.searchsorted(keys[order], twin_keys), len(keys) - 1)
    twin = np.where(keys[order][where] == twin_keys, order[where], -1)
    mine = np.flatnonzero((twin >= 0) & (a < b))            # each interior edge once
    if not len(mine):
        return np.full(t, 3, dtype=np.int64), tris.reshape(-1).copy()
    other = twin[mine]
    quads = np.stack([a[mine], apex[other], b[mine], apex[mine]], axis=1)      # (e, 4)
    corners = points[quads]
    normals = np.cross(corners[:, 2] - corners[:, 0], corners[:, 3] - corners[:, 0]), \
        np.cross(corners[:, 1] - corners[:, 0], corners[:, 2] - corners[:, 0])
    unit = [v / np.maximum(np.linalg.norm(v, axis=1, keepdims=True), 1e-300) for v in normals]
    flat = np.sum(unit[0] * unit[1], axis=1)
    before = corners[:, [3, 0, 1, 2]] - corners
    after = corners[:, [1, 2, 3, 0]] - corners
    cos = np.sum(before * after, axis=2) / np.maximum(
        np.linalg.norm(before, axis=2) * np.linalg.norm(after, axis=2), 1e-300)
    # a corner is over max_corner_degrees where the quad turns the wrong way there or folds
    turn = np.einsum("ecd,ed->ec", np.cross(after, before), unit[0] + unit[1])
    angle = np.degrees(np.arccos(np.clip(cos, -1.0, 1.0)))
    angle = np.where(turn >= 0.0, angle, 360.0 - angle)
    good = (flat >= min_normal_dot) & np.all(angle <= max_corner_degrees, axis=1)
    score = flat * (1.0 - np.max(np.abs(cos), axis=1))
    taken = np.zeros(t, dtype=bool)
    chosen = []
    for e in np.flatnonzero(good)[np.argsort(-score[good], kind="stable")]:
        k1, k2 = owner[mine[e]], owner[other[e]]
        if not (taken[k1] or taken[k2]):
            taken[k1] = taken[k2] = True
            chosen.append(e)
    paired = quads[np.array(chosen, dtype=np.int64)].reshape(-1, 4)
    rest = tris[~taken]
    counts = np.concatenate([np.full(len(paired), 4), np.full(len(rest), 3)]).astype(np.int64)
    return counts, np.concatenate([paired.reshape(-1), rest.reshape(-1)])
