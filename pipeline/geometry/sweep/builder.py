"""The growing cage: points and faces as the sweep adds rings, caps, hulls and domes."""

from __future__ import annotations

import functools
import math

import numpy as np

from bestiary.geometry.arrays import cross3


class _Builder:
    """Accumulates cage points and faces (quads and triangles), wound outward."""

    def __init__(self, n_ring: int):
        self.points: list[np.ndarray] = []
        self.count = 0
        self.faces: list[np.ndarray] = []
        phi = 2.0 * math.pi * np.arange(n_ring) / n_ring
        self.cos, self.sin = np.cos(phi)[:, None], np.sin(phi)[:, None]

    def add_points(self, pts: np.ndarray) -> list[int]:
        pts = np.asarray(pts, dtype=np.float64).reshape(-1, 3)
        ids = list(range(self.count, self.count + len(pts)))
        self.points.append(pts)
        self.count += len(pts)
        return ids

    def points_array(self) -> np.ndarray:
        if not self.points:
            return np.zeros((0, 3))
        if len(self.points) != 1:
            self.points = [np.concatenate(self.points)]
        return self.points[0]

    def add_faces(self, faces: np.ndarray) -> None:
        self.faces.append(np.asarray(faces, dtype=np.int64))

    def ring(self, centre, radius, tangent, normal) -> list[int]:
        """Points counter-clockwise about `tangent`, starting at `normal`."""
        binormal = cross3(tangent, normal)
        return self.add_points(centre + radius * (self.cos * normal + self.sin * binormal))

    def band(self, a: list[int], b: list[int]) -> None:
        """Quads between ring a and ring b, b further along the rings' tangent."""
        a, b = np.array(a), np.array(b)
        self.add_faces(np.column_stack([a, np.roll(a, -1), np.roll(b, -1), b]))

    def dome(self, ring: list[int], centre, radius: float, outward, *, behind: bool) -> None:
        """A rounded cap on `ring` (about `centre`): a ring at 45 degrees, then a pole fan.
        `behind`: the dome lies against the ring's tangent (a chain's first ring)."""
        pts = self.points_array()[ring]
        # the fan at the pole is an extraordinary vertex; its limit point sits deeper than a
        # regular ring's, so the dome reaches a little further
        half, reach = math.sqrt(0.5), _DOME_REACH
        mid = np.array(self.add_points(centre + (pts - centre) * half * reach
                                       + radius * half * reach * outward))
        pole = self.add_points(centre + radius * reach * outward)[0]
        ring, poles = np.array(ring), np.full(len(ring), pole)
        if behind:
            self.add_faces(np.column_stack([mid, np.roll(mid, -1), np.roll(ring, -1), ring]))
            self.add_faces(np.column_stack([poles, np.roll(mid, -1), mid]))
        else:
            self.add_faces(np.column_stack([ring, np.roll(ring, -1), np.roll(mid, -1), mid]))
            self.add_faces(np.column_stack([mid, np.roll(mid, -1), poles]))

    def quad_sphere(self, centre, radius: float, levels: int = 5) -> None:
        """A closed all-quad sphere cage (a cube's faces in 2 x 2 quads, pushed onto the
        sphere), sized so that after `levels` Catmull-Clark steps (5: its limit) it holds the
        sphere's volume (its radius stays within 2 % of `radius`). Mirror-symmetric in
        every axis."""
        points, quads = _cube_sphere()
        inflation = _CUBE_SPHERE_LIMIT if levels >= 5 else _cube_sphere_inflation(levels)
        ids = np.array(self.add_points(centre + radius * inflation * points))
        self.add_faces(ids[quads])

    def sphere(self, centre, radius: float) -> None:
        up = np.array([0.0, 1.0, 0.0])
        equator = self.ring(centre, radius, up, np.array([0.0, 0.0, 1.0]))
        self.dome(equator, centre, radius, up, behind=False)
        self.dome(equator, centre, radius, -up, behind=True)

    def arrays(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        counts = np.concatenate([np.full(len(f), f.shape[1]) for f in self.faces])
        indices = np.concatenate([f.reshape(-1) for f in self.faces])
        return self.points_array(), counts.astype(np.int64), indices.astype(np.int64)


# Cage radius over limit radius of the cube sphere (five Catmull-Clark steps, equal volume).
_CUBE_SPHERE_LIMIT = 1.1945


@functools.cache
def _cube_sphere_inflation(levels: int) -> float:
    """Cage radius over the radius of the ball as large as the cube sphere after `levels`
    Catmull-Clark steps (one step: 1.169, against 1.1945 for the limit)."""
    from bestiary.geometry.mesh_checks import signed_volume, triangulate
    from bestiary.geometry.subdivision import catmull_clark

    points, quads = _cube_sphere()
    points, counts, indices = catmull_clark(points, np.full(len(quads), 4), quads.ravel(),
                                            levels)
    volume = signed_volume(points, triangulate(counts, indices))
    return 1.0 / (3.0 * volume / (4.0 * math.pi)) ** (1.0 / 3.0)


# How much further than its radius a dome's mid ring and pole reach in the cage: the pole is
# an extraordinary vertex, whose limit sits deeper than a regular ring's.
_DOME_REACH = 1.10


@functools.cache
def _cube_sphere() -> tuple[np.ndarray, np.ndarray]:
    """Unit points (26, 3) and outward quads (24, 4) of a cube split 2 x 2 on each face;
    built once (every joint sphere of a union asks for it), read-only."""
    grid = np.array([[x, y, z] for x in (-1, 0, 1) for y in (-1, 0, 1) for z in (-1, 0, 1)
                     if (x, y, z) != (0, 0, 0)], dtype=np.float64)
    index = {tuple(p): i for i, p in enumerate(grid.astype(int))}
    quads = []
    for axis in range(3):
        u, v = [a for a in range(3) if a != axis]
        for sign in (-1, 1):
            for a in (-1, 0):
                for b in (-1, 0):
                    quad = []
                    for da, db in ((0, 0), (1, 0), (1, 1), (0, 1)):
                        corner = [0, 0, 0]
                        corner[axis], corner[u], corner[v] = sign, a + da, b + db
                        quad.append(index[tuple(corner)])
                    c = grid[quad]
                    if np.cross(c[1] - c[0], c[2] - c[0]) @ c.mean(axis=0) < 0:
                        quad.reverse()
                    quads.append(quad)
    points = grid / np.linalg.norm(grid, axis=1, keepdims=True)
    quads = np.array(quads, dtype=np.int64)
    points.flags.writeable = quads.flags.writeable = False
    return points, quads
