"""Branch-joint hulls: the convex hull of the caps and filler points on the joint's sphere."""

from __future__ import annotations

import math

import numpy as np

from bestiary.geometry.skeleton import Skeleton
from bestiary.geometry.sweep.builder import _Builder
from bestiary.geometry.sweep.model import SweepError, SweepParams, _Cap


def _hull_node(builder: _Builder, skeleton: Skeleton, node: int, caps: list[_Cap],
               params: SweepParams) -> None:
    """Close a hull joint: the convex hull of its cap rings and of filler points on its
    sphere and on the samples it took in, minus the cap faces, wound outward. Filler stays
    behind every cap plane, so each cap ring is a face; filler the hull does not use (inside
    an overlap) is never added to the cage."""
    from scipy.spatial import ConvexHull

    delta = 2.0 * math.pi / params.ring_vertices
    unit = _sphere_points(delta)
    spheres = [(caps[0].node_centre, caps[0].node_radius)]
    for cap in caps:
        spheres += list(zip(cap.outward[:cap.absorbed],
                            cap.outward_radii[:cap.absorbed] * params.node_inflation, strict=True))
    filler = np.concatenate([c + r * unit for c, r in spheres])
    keep = np.ones(len(filler), dtype=bool)
    for cap in caps:
        if cap.whole:
            continue
        centre, radius = cap.disc()
        if cap.absorbed == 0:   # stay clear of the disc by half a filler step
            keep &= unit_dirs(filler, cap.node_centre) @ cap.direction < \
                math.cos(cap.half_angle + 0.5 * delta)
        keep &= (filler - centre) @ cap.direction < -0.25 * delta * radius
    rings = [cap.ring for cap in caps if not cap.whole]
    ring_ids = np.array([i for ring in rings for i in ring], dtype=np.int64)
    points = np.concatenate([builder.points_array()[ring_ids], filler[keep]])
    hull = ConvexHull(points)
    n_ring = len(ring_ids)
    used = np.zeros(len(points), dtype=bool)
    used[hull.vertices] = True
    if not used[:n_ring].all():
        raise SweepError(f"the hull at joint '{skeleton.names[node]}' swallows a branch's ring",
                         [skeleton.names[node]])
    # cage ids: rings keep theirs, used filler is added now, in order
    new_ids = np.full(len(points), -1, dtype=np.int64)
    new_ids[:n_ring] = ring_ids
    extra = np.flatnonzero(used[n_ring:]) + n_ring
    new_ids[extra] = builder.add_points(points[extra])
    ring_of = np.full(len(points), -1)
    ring_of[:n_ring] = np.repeat(np.arange(len(rings)), [len(r) for r in rings])
    tris = hull.simplices
    cap_face = (ring_of[tris[:, 0]] >= 0) & (ring_of[tris[:, 0]] == ring_of[tris[:, 1]]) & \
        (ring_of[tris[:, 1]] == ring_of[tris[:, 2]])
    tris, normals = tris[~cap_face], hull.equations[~cap_face, :3]
    corners = points[tris]
    facing = np.einsum("ij,ij->i", np.cross(corners[:, 1] - corners[:, 0],
                                            corners[:, 2] - corners[:, 0]), normals)
    builder.add_faces(new_ids[np.where((facing < 0)[:, None], tris[:, ::-1], tris)])


def unit_dirs(points: np.ndarray, centre: np.ndarray) -> np.ndarray:
    """(m, 3) unit directions from `centre` to `points`."""
    d = points - centre
    return d / np.maximum(np.linalg.norm(d, axis=1, keepdims=True), 1e-300)


def _sphere_points(delta: float) -> np.ndarray:
    """(m, 3) unit vectors about `delta` radians apart, mirror-symmetric in x."""
    rows = max(2, round(math.pi / delta))
    out = []
    for j in range(rows):
        lat = -0.5 * math.pi + (j + 0.5) * math.pi / rows
        count = max(3, round(2.0 * math.pi * math.cos(lat) / delta))
        phi = 2.0 * math.pi * (np.arange(count) + 0.5) / count
        out.append(np.column_stack([math.cos(lat) * np.sin(phi), np.full(count, math.sin(lat)),
                                    math.cos(lat) * np.cos(phi)]))
    return np.concatenate(out)
