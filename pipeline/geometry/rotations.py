"""Rotation kernels for the cycles and the world: rotations about an axis, frames from two
directions, unit quaternions of rotation matrices, and quaternion (w, x, y, z) products and
rotations of vectors (numpy, no pxr). Column vectors: world = R @ local.
"""

from __future__ import annotations

import numpy as np

from bestiary.geometry.arrays import cross


def axis_angle(axis: np.ndarray, angle: np.ndarray) -> np.ndarray:
    """(f, 3, 3) rotations about unit axes (3,) or (f, 3) by angles (f,) radians."""
    axis = np.broadcast_to(np.asarray(axis, dtype=np.float64), (len(angle), 3))
    x, y, z = axis.T
    c, s = np.cos(angle), np.sin(angle)
    t = 1.0 - c
    return np.stack([t * x * x + c, t * x * y - s * z, t * x * z + s * y,
                     t * x * y + s * z, t * y * y + c, t * y * z - s * x,
                     t * x * z - s * y, t * y * z + s * x, t * z * z + c], -1).reshape(-1, 3, 3)


def frame_of(v: np.ndarray, n: np.ndarray) -> np.ndarray:
    """(f, 3, 3) orthonormal frames with column 0 along v and column 1 towards n (both
    (f, 3) or (3,))."""
    v, n = np.broadcast_arrays(np.atleast_2d(v), np.atleast_2d(n))
    x = v / np.linalg.norm(v, axis=-1, keepdims=True)
    y = n - np.sum(n * x, axis=-1, keepdims=True) * x
    y /= np.linalg.norm(y, axis=-1, keepdims=True)
    return np.stack([x, y, cross(x, y)], axis=-1)      # np.cross's bits, faster


def align(v_from, n_from, v_to, n_to) -> np.ndarray:
    """(f, 3, 3) rotations taking direction v_from to v_to with n_from's plane to n_to's."""
    return frame_of(v_to, n_to) @ np.swapaxes(frame_of(v_from, n_from), -1, -2)


def quaternions(rotations: np.ndarray) -> np.ndarray:
    """(..., 4) unit quaternions (w, x, y, z) of rotation matrices (..., 3, 3)."""
    m = rotations
    trace = m[..., 0, 0] + m[..., 1, 1] + m[..., 2, 2]
    q = np.zeros(m.shape[:-2] + (4,))
    # Shepperd's method: pick the largest of w, x, y, z to divide by
    cases = np.stack([trace, m[..., 0, 0], m[..., 1, 1], m[..., 2, 2]], -1).argmax(-1)
    w = np.sqrt(np.maximum(1.0 + trace, 1e-30)) * 0.5
    x = np.sqrt(np.maximum(1.0 + m[..., 0, 0] - m[..., 1, 1] - m[..., 2, 2], 1e-30)) * 0.5
    y = np.sqrt(np.maximum(1.0 - m[..., 0, 0] + m[..., 1, 1] - m[..., 2, 2], 1e-30)) * 0.5
    z = np.sqrt(np.maximum(1.0 - m[..., 0, 0] - m[..., 1, 1] + m[..., 2, 2], 1e-30)) * 0.5
    a21, a12 = m[..., 2, 1], m[..., 1, 2]
    a02, a20 = m[..., 0, 2], m[..., 2, 0]
    a10, a01 = m[..., 1, 0], m[..., 0, 1]
    options = [
        np.stack([w, (a21 - a12) / (4 * w), (a02 - a20) / (4 * w), (a10 - a01) / (4 * w)], -1),
        np.stack([(a21 - a12) / (4 * x), x, (a01 + a10) / (4 * x), (a02 + a20) / (4 * x)], -1),
        np.stack([(a02 - a20) / (4 * y), (a01 + a10) / (4 * y), y, (a12 + a21) / (4 * y)], -1),
        np.stack([(a10 - a01) / (4 * z), (a02 + a20) / (4 * z), (a12 + a21) / (4 * z), z], -1),
    ]
    for k, option in enumerate(options):
        q[cases == k] = option[cases == k]
    q *= np.where(q[..., :1] < 0, -1.0, 1.0)   # one hemisphere, so samples interpolate well
    return q / np.linalg.norm(q, axis=-1, keepdims=True)


def matrices(quats: np.ndarray) -> np.ndarray:
    """(..., 3, 3) rotation matrices of unit quaternions (..., 4) (w, x, y, z)."""
    w, x, y, z = np.moveaxis(np.asarray(quats, dtype=np.float64), -1, 0)
    return np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y),
                     2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x),
                     2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
                    -1).reshape(w.shape + (3, 3))


def rotate(quats: np.ndarray, vectors: np.ndarray) -> np.ndarray:
    """(..., 3) vectors rotated by unit quaternions (..., 4) (w, x, y, z)."""
    w, u = quats[..., :1], quats[..., 1:]
    t = 2.0 * cross(u, vectors)
    return vectors + w * t + cross(u, t)


def quat_multiply(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """(..., 4) Hamilton products a b of quaternions (w, x, y, z)."""
    aw, ax, ay, az = np.moveaxis(a, -1, 0)
    bw, bx, by, bz = np.moveaxis(b, -1, 0)
    return np.stack([aw * bw - ax * bx - ay * by - az * bz,
                     aw * bx + ax * bw + ay * bz - az * by,
                     aw * by - ax * bz + ay * bw + az * bx,
                     aw * bz + ax * by - ay * bx + az * bw], axis=-1)
