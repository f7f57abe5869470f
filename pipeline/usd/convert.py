"""numpy <-> Vt conversions."""

import numpy as np
from pxr import Gf, Vt


def matrix4d_array(matrices: np.ndarray) -> Vt.Matrix4dArray:
    """(n, 4, 4) float64 row-vector matrices -> Vt.Matrix4dArray."""
    return Vt.Matrix4dArray.FromNumpy(np.ascontiguousarray(matrices, dtype=np.float64))


def vec3f_array(points: np.ndarray) -> Vt.Vec3fArray:
    """(n, 3) -> Vt.Vec3fArray (float32)."""
    return Vt.Vec3fArray.FromNumpy(np.ascontiguousarray(points, dtype=np.float32))


def extent_of(points: np.ndarray) -> Vt.Vec3fArray:
    """[min, max] of (n, 3) points as a USD extent."""
    points = np.asarray(points, dtype=np.float64)
    return Vt.Vec3fArray([Gf.Vec3f(*points.min(axis=0)), Gf.Vec3f(*points.max(axis=0))])
