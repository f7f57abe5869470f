"""Name the joints nearest to what is wrong with a mesh, for error messages."""

from __future__ import annotations

import numpy as np

from bestiary.geometry.mesh_checks import MeshReport, polygon_edges
from bestiary.geometry.skeleton import Skeleton


def nearest_joints(skeleton: Skeleton, points: np.ndarray, most: int = 4) -> list[str]:
    """Names of the joints whose spheres lie nearest to `points` (k, 3), most common first."""
    if len(points) == 0:
        return []
    d = np.linalg.norm(points[:, None, :] - skeleton.positions[None, :, :], axis=2)
    d -= skeleton.radii[None, :]
    nearest = np.argmin(d, axis=1)
    ids, counts = np.unique(nearest, return_counts=True)
    ranked = ids[np.argsort(-counts, kind="stable")][:most]
    return [skeleton.names[i] for i in ranked]


def fault_points(points: np.ndarray, counts: np.ndarray, indices: np.ndarray,
                 report: MeshReport) -> np.ndarray:
    """Points near the faults: boundary and non-manifold edges, self-intersecting faces."""
    edges = polygon_edges(counts, indices)
    key = np.sort(edges, axis=1)
    _, inverse, per_edge = np.unique(key, axis=0, return_inverse=True, return_counts=True)
    bad_edges = key[per_edge[inverse.reshape(-1)] != 2]
    found = [points[bad_edges.ravel()]]
    if len(report.bad_faces):
        from bestiary.geometry.mesh_checks import triangulate

        tris = triangulate(counts, indices)
        found.append(points[tris[report.bad_faces].ravel()])
    return np.concatenate(found) if found else np.zeros((0, 3))
