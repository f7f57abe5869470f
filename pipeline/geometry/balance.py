"""Balance: where a creature's mass is and what it stands on. The centre of mass of the
bones' round cones (or of a closed skin), the polygon of the soles on the ground, and how
far inside it a point lies. Metres, +Y up; the ground is y = 0.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial import ConvexHull

from bestiary.geometry.skeleton import Skeleton


def bone_centre_of_mass(skeleton: Skeleton) -> np.ndarray:
    """(3,) the centre of mass of the skeleton's round cones, each bone a frustum of its two
    joint radii (uniform density), the root a sphere."""
    p, r, parents = skeleton.positions, skeleton.radii, skeleton.parents
    child = np.flatnonzero(parents >= 0)
    a, b = p[parents[child]], p[child]
    ra, rb = r[parents[child]], r[child]
    length = np.linalg.norm(b - a, axis=1)
    square = ra * ra + ra * rb + rb * rb
    volume = np.pi * length * square / 3.0
    t = (ra * ra + 2 * ra * rb + 3 * rb * rb) / (4 * square)      # frustum centroid
    centres = a + t[:, None] * (b - a)
    roots = np.flatnonzero(parents < 0)
    volume = np.concatenate([volume, 4.0 / 3.0 * np.pi * r[roots] ** 3])
    centres = np.concatenate([centres, p[roots]])
    return (volume[:, None] * centres).sum(axis=0) / volume.sum()


def solid_centroid(points: np.ndarray, triangles: np.ndarray) -> np.ndarray:
    """(3,) the centroid of the solid a closed, outward-wound triangle mesh bounds."""
    a, b, c = (points[triangles[:, k]] for k in range(3))
    volume = np.einsum("ij,ij->i", a, np.cross(b, c)) / 6.0      # signed tetrahedra
    return ((a + b + c) / 4.0 * volume[:, None]).sum(axis=0) / volume.sum()


def soles(skeleton: Skeleton, samples: int = 16) -> np.ndarray:
    """(k, 2) x, z points outlining every foot sphere that touches the ground (its bottom
    within a third of its radius of y = 0): the creature's contact patches."""
    p, r = skeleton.positions, skeleton.radii
    feet = [j for j, roles in enumerate(skeleton.roles)
            if "foot" in roles and p[j, 1] - r[j] < r[j] / 3.0]
    angles = np.linspace(0.0, 2.0 * np.pi, samples, endpoint=False)
    ring = np.stack([np.cos(angles), np.sin(angles)], axis=1)
    return np.concatenate([p[j, [0, 2]] + r[j] * ring for j in feet]) if feet else \
        np.zeros((0, 2))


def support_depth(patches: np.ndarray, point: np.ndarray) -> float:
    """How far (metres) the x, z `point` lies inside the convex hull of `patches` (k, 2);
    negative outside, -inf without at least three patch points."""
    if len(patches) < 3:
        return -np.inf
    hull = ConvexHull(patches)
    return float(-(hull.equations[:, :2] @ point + hull.equations[:, 2]).max())
