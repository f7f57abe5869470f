"""Catmull-Clark subdivision of closed polygon meshes, vectorised in numpy.

The rules are Catmull and Clark's as OpenSubdiv (and so Hydra) applies them to a USD mesh
with subdivisionScheme catmullClark: face points are face centroids, edge points the mean
of an edge's ends and its two face points, and a vertex of valence n moves to
(F + 2R + (n - 3) v) / n. MeshLab's filter uses other weights (a cube's corner goes to 7/36
instead of 2/9), so it does not reproduce the surface a renderer draws from the same cage.
Used by the sweep to refine its tubes before joining them, thousands of faces in a few
milliseconds.

Meshes are USD-style polygon lists: points (n, 3), face_counts (f,), face_indices (sum,).
"""

from __future__ import annotations

import numpy as np

from bestiary.geometry.mesh_checks import polygon_edges


def catmull_clark(points: np.ndarray, counts: np.ndarray, indices: np.ndarray,
                  iterations: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Subdivide a closed 2-manifold mesh `iterations` times. Returns points (n', 3),
    face_counts (all 4) and face_indices; the original vertices keep their ids."""
    points = np.asarray(points, dtype=np.float64)
    counts = np.asarray(counts, dtype=np.int64)
    indices = np.asarray(indices, dtype=np.int64)
    for _ in range(iterations):
        points, counts, indices = _step(points, counts, indices)
    return points, counts, indices


def _step(points, counts, indices):
    n, f = len(points), len(counts)
    starts = np.r_[0, np.cumsum(counts)[:-1]]
    face_of_corner = np.repeat(np.arange(f), counts)
    face_points = np.add.reduceat(points[indices], starts, axis=0) / counts[:, None]

    # every corner's outgoing edge, numbered by its undirected edge
    directed = polygon_edges(counts, indices)                       # (corners, 2)
    lo, hi = directed.min(axis=1), directed.max(axis=1)
    edge_ids, edge_of_corner = np.unique(lo * n + hi, return_inverse=True)
    edge_of_corner = edge_of_corner.reshape(-1)
    e = len(edge_ids)
    ends = np.stack([edge_ids // n, edge_ids % n], axis=1)          # (e, 2)

    # edge points: the mean of an edge's two ends and its two face points
    face_sum = np.zeros((e, 3))
    np.add.at(face_sum, edge_of_corner, face_points[face_of_corner])
    midpoint = 0.5 * (points[ends[:, 0]] + points[ends[:, 1]])
    edge_points = 0.5 * midpoint + 0.25 * face_sum

    # vertex points
    valence = np.bincount(ends.ravel(), minlength=n).astype(np.float64)
    edge_mid_sum = np.zeros((n, 3))
    np.add.at(edge_mid_sum, ends[:, 0], midpoint)
    np.add.at(edge_mid_sum, ends[:, 1], midpoint)
    face_sum_v = np.zeros((n, 3))
    np.add.at(face_sum_v, indices, face_points[face_of_corner])
    faces_at = np.bincount(indices, minlength=n).astype(np.float64)
    safe = np.maximum(valence, 1.0)
    vertex_points = ((face_sum_v / np.maximum(faces_at, 1.0)[:, None]
                      + 2.0 * edge_mid_sum / safe[:, None]
                      + (valence - 3.0)[:, None] * points) / safe[:, None])

    # new quads: one per corner (vertex, next edge, face, previous edge)
    position = np.arange(len(indices)) - np.repeat(starts, counts)
    previous = np.where(position == 0, np.repeat(starts + counts - 1, counts),
                        np.arange(len(indices)) - 1)
    v_new = indices
    e_new = n + edge_of_corner
    f_new = n + e + face_of_corner
    quads = np.stack([v_new, e_new, f_new, n + edge_of_corner[previous]], axis=1)
    new_points = np.concatenate([vertex_points, edge_points, face_points])
    return new_points, np.full(len(quads), 4, dtype=np.int64), quads.reshape(-1)


def catmull_clark_linear_uv(points: np.ndarray, counts: np.ndarray, indices: np.ndarray,
                            uv: np.ndarray, iterations: int
                            ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Catmull-Clark subdivision of the surface, carrying a faceVarying uv (corners, 2), one
    per face corner, the way a renderer does under faceVaryingLinearInterpolation "all":
    linearly within each face (a face point's uv is the mean of its corners', an edge
    point's the mean of its two ends' within that face). Returns points (n', 3), face_counts
    (all 4), face_indices and the uv (4 f', 2) of every new face corner: each original face
    corner becomes the quad (its corner, next edge, face, previous edge), so a refined face's
    uvs tile its cage face's exactly and both sides of a seam reach the same surface points."""
    points = np.asarray(points, dtype=np.float64)
    counts = np.asarray(counts, dtype=np.int64)
    indices = np.asarray(indices, dtype=np.int64)
    uv = np.asarray(uv, dtype=np.float64)
    for _ in range(iterations):
        uv = _linear_uv_step(counts, uv)
        points, counts, indices = _step(points, counts, indices)
    return points, counts, indices, uv


def _linear_uv_step(counts: np.ndarray, uv: np.ndarray) -> np.ndarray:
    """(4 corners, 2): the uvs of the quads one Catmull-Clark step makes, in _step's order."""
    starts = np.r_[0, np.cumsum(counts)[:-1]]
    face_of_corner = np.repeat(np.arange(len(counts)), counts)
    centre = np.add.reduceat(uv, starts, axis=0) / counts[:, None]
    position = np.arange(len(uv)) - np.repeat(starts, counts)
    first = np.repeat(starts, counts)
    nxt = np.where(position + 1 == np.repeat(counts, counts), first, np.arange(len(uv)) + 1)
    prev = np.where(position == 0, first + np.repeat(counts, counts) - 1, np.arange(len(uv)) - 1)
    quads = np.stack([uv, 0.5 * (uv + uv[nxt]), centre[face_of_corner], 0.5 * (uv + uv[prev])],
                     axis=1)
    return quads.reshape(-1, 2)
