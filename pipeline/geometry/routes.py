"""Routes over the terrain: creatures walk forward, turn now and then (seeded), steer away
from steep ground and the world's edge, and stand tilted to the ground (no pxr here).

Headings are radians about +Y with 0 facing +Z (the creature's forward), so a heading h
moves along (sin h, cos h) in (x, z).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from bestiary.geometry.terrain import Heightfield


@dataclass(frozen=True)
class Paths:
    """positions (k, f, 3) metres on the ground, headings (k, f) radians, normals (k, f, 3)
    the ground's unit normal under each creature."""

    positions: np.ndarray
    headings: np.ndarray
    normals: np.ndarray


def walk(field: Heightfield, starts: np.ndarray, headings: np.ndarray, speeds: np.ndarray,
         frames: int, fps: float, rng: np.random.Generator, *, slope_limit: float = 25.0,
         turn_rate: float = 60.0, margin: float = 2.0) -> Paths:
    """Walk k creatures for `frames` frames from starts (k, 2) (x, z) at headings (k,) and
    speeds (k,) m/s. Every 2-5 s (seeded per creature) a creature picks a new heading within
    70 degrees; it turns at most `turn_rate` degrees a second; a look-ahead of 1.5 s steers
    it towards the centre near the edge and away from slopes over `slope_limit` degrees."""
    k = len(starts)
    pos = np.array(starts, dtype=np.float64)
    heading = np.array(headings, dtype=np.float64)
    goal = heading.copy()
    next_turn = rng.uniform(2.0, 5.0, k)
    half = 0.5 * field.size - margin
    cos_limit = np.cos(np.radians(slope_limit))
    max_turn = np.radians(turn_rate) / fps
    out_pos = np.zeros((k, frames, 2))
    out_heading = np.zeros((k, frames))
    for f in range(frames):
        out_pos[:, f], out_heading[:, f] = pos, heading
        t = f / fps
        due = t >= next_turn
        goal[due] = heading[due] + np.radians(rng.uniform(-70.0, 70.0, int(due.sum())))
        next_turn[due] = t + rng.uniform(2.0, 5.0, int(due.sum()))
        ahead = pos + 1.5 * speeds[:, None] * np.stack([np.sin(heading), np.cos(heading)], 1)
        outside = np.any(np.abs(ahead) > half, axis=1)
        goal[outside] = np.arctan2(-pos[outside, 0], -pos[outside, 1])   # towards the centre
        steep = field.normal_at(ahead[:, 0], ahead[:, 1])[:, 1] < cos_limit
        steep &= ~outside
        if steep.any():
            # turn towards whichever side is flatter
            side = []
            for sign in (1.0, -1.0):
                h = heading[steep] + sign * np.radians(60.0)
                probe = pos[steep] + 1.5 * speeds[steep, None] * np.stack([np.sin(h),
                                                                          np.cos(h)], 1)
                side.append(field.normal_at(probe[:, 0], probe[:, 1])[:, 1])
            goal[steep] = heading[steep] + np.where(side[0] >= side[1], 1.0, -1.0) * \
                np.radians(60.0)
        # near the edge a creature turns three times faster, so it never runs off
        limit = np.where(outside, 3.0 * max_turn, max_turn)
        turn = np.clip(_wrap(goal - heading), -limit, limit)
        heading = heading + turn
        pos = pos + speeds[:, None] / fps * np.stack([np.sin(heading), np.cos(heading)], 1)
        pos = np.clip(pos, -0.5 * field.size, 0.5 * field.size)
    y = field.height_at(out_pos[..., 0], out_pos[..., 1])
    positions = np.stack([out_pos[..., 0], y, out_pos[..., 1]], axis=-1)
    return Paths(positions, out_heading, field.normal_at(out_pos[..., 0], out_pos[..., 1]))


def _wrap(angle: np.ndarray) -> np.ndarray:
    return (angle + np.pi) % (2 * np.pi) - np.pi


def orientations(headings: np.ndarray, normals: np.ndarray) -> np.ndarray:
    """(..., 4) unit quaternions (w, x, y, z): turn to the heading about +Y, then tilt +Y onto
    the ground normal by the shortest rotation, so the body lies in the plane under it."""
    half = 0.5 * headings
    yaw = np.stack([np.cos(half), np.zeros_like(half), np.sin(half), np.zeros_like(half)], -1)
    up = np.array([0.0, 1.0, 0.0])
    axis = np.cross(np.broadcast_to(up, normals.shape), normals)
    sin = np.linalg.norm(axis, axis=-1, keepdims=True)
    cos = np.clip(normals[..., 1:2], -1.0, 1.0)
    angle = np.arctan2(sin, cos)
    axis = np.divide(axis, sin, out=np.zeros_like(axis), where=sin > 1e-12)
    tilt = np.concatenate([np.cos(0.5 * angle), axis * np.sin(0.5 * angle)], axis=-1)
    return _multiply(tilt, yaw)


def rotate(quats: np.ndarray, vectors: np.ndarray) -> np.ndarray:
    """(..., 3) vectors rotated by unit quaternions (..., 4) (w, x, y, z)."""
    w, u = quats[..., :1], quats[..., 1:]
    t = 2.0 * np.cross(u, vectors)
    return vectors + w * t + np.cross(u, t)


def _multiply(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    aw, ax, ay, az = np.moveaxis(a, -1, 0)
    bw, bx, by, bz = np.moveaxis(b, -1, 0)
    return np.stack([aw * bw - ax * bx - ay * by - az * bz,
                     aw * bx + ax * bw + ay * bz - az * by,
                     aw * by - ax * bz + ay * bw + az * bx,
                     aw * bz + ax * by - ay * bx + az * bw], axis=-1)


def ground_planes(field: Heightfield, positions: np.ndarray, headings: np.ndarray,
                  front: np.ndarray, back: np.ndarray, side: np.ndarray
                  ) -> tuple[np.ndarray, np.ndarray]:
    """The plane through the terrain under each creature's feet: heights sampled ahead
    (`front` metres), behind (`back`, negative) and to both sides (`side`) of each position
    (k, f, 3) along its heading (k, f) give its pitch and roll. Returns unit normals
    (k, f, 3) and the plane's height at the position (k, f)."""
    forward = np.stack([np.sin(headings), np.cos(headings)], -1)            # (k, f, 2)
    right = np.stack([np.cos(headings), -np.sin(headings)], -1)
    centre = positions[..., [0, 2]]

    def height(offset):
        p = centre + offset
        return field.height_at(p[..., 0], p[..., 1])

    f = front[:, None, None] * forward
    b = back[:, None, None] * forward
    s = side[:, None, None] * right
    h_front, h_back = height(f), height(b)
    h_right, h_left = height(s), height(-s)
    length = (front - back)[:, None]
    width = (2 * side)[:, None]
    pitch_slope = (h_front - h_back) / np.maximum(length, 1e-6)   # rise per metre forward
    roll_slope = (h_right - h_left) / np.maximum(width, 1e-6)     # rise per metre to the right
    # the plane's gradient in world x, z from its slopes along forward and right
    grad = pitch_slope[..., None] * forward + roll_slope[..., None] * right
    n = np.stack([-grad[..., 0], np.ones_like(pitch_slope), -grad[..., 1]], -1)
    n /= np.linalg.norm(n, axis=-1, keepdims=True)
    mid = 0.25 * (h_front + h_back + h_left + h_right)
    # the plane's height under the origin: the mean, moved along the slope by the centroid
    offset_forward = 0.5 * (front + back)[:, None]
    return n, mid - pitch_slope * offset_forward
