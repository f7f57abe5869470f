"""What a crowd on the terrain looks like from outside, frame by frame (no pxr here): where
the planted feet are against the ground, how far they slide while planted, and which bodies
overlap. The world stage steers by these, and the benchmarks and tests measure them.

Shapes: k instances, f frames of the shot, n stance joints (feet) per species, F frames of
a species' run clip. Metres, +Y up, headings in radians about +Y with 0 facing +Z.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial import cKDTree

from bestiary.geometry.routes import rotate

STANCE_TOLERANCE = 1e-3   # metres: a foot joint this close to its lowest height is planted


def stance_mask(feet: np.ndarray) -> np.ndarray:
    """(F, n) bool: which clip frames each stance joint is planted on, from feet (F, n, 3)
    skeleton-space positions (the run holds a planted foot at its lowest height)."""
    return feet[..., 1] <= feet[..., 1].min(axis=0) + STANCE_TOLERANCE


def feet_in_world(translations: np.ndarray, orientations: np.ndarray, feet: np.ndarray,
                  phase: int, scale: float) -> np.ndarray:
    """(f, n, 3) world positions of an instance's stance joints on every shot frame: its root
    translations (f, 3) and unit quaternions (f, 4) (w, x, y, z), playing clip frame
    (frame + phase) % F of feet (F, n, 3) at `scale`."""
    frames = len(translations)
    local = feet[(np.arange(frames) + phase) % len(feet)] * scale
    return translations[:, None] + rotate(orientations[:, None], local)


def stance_slides(world_feet: np.ndarray, planted: np.ndarray) -> np.ndarray:
    """(stances,) metres: how far each planted foot moves over the ground (x, z) from
    touch-down to lift-off, for world_feet (f, n, 3) and planted (f, n) bool. A stance cut
    by the shot's ends counts for the frames it has."""
    out = []
    for j in range(planted.shape[1]):
        on = np.concatenate([[False], planted[:, j], [False]])
        starts = np.flatnonzero(on[1:] & ~on[:-1])
        ends = np.flatnonzero(~on[1:] & on[:-1])
        for a, b in zip(starts, ends, strict=True):
            track = world_feet[a:b, j, [0, 2]]
            out.append(float(np.linalg.norm(track - track[0], axis=1).max()))
    return np.array(out)


def body_boxes(centres: np.ndarray, headings: np.ndarray, footprint: np.ndarray
               ) -> np.ndarray:
    """(k, f, 4, 2) corners (x, z) of each body's footprint rectangle on each frame: centres
    (k, f, 2), headings (k, f), footprint (k, 3) (forward reach, backward reach (negative),
    half width), already scaled."""
    forward = np.stack([np.sin(headings), np.cos(headings)], -1)          # (k, f, 2)
    right = np.stack([np.cos(headings), -np.sin(headings)], -1)
    front, back, half = (footprint[:, k, None, None] for k in range(3))
    corners = [front * forward + half * right, front * forward - half * right,
               back * forward - half * right, back * forward + half * right]
    return centres[:, :, None] + np.stack(corners, axis=2)


def overlapping_pairs(centres: np.ndarray, headings: np.ndarray, footprint: np.ndarray,
                      margin: float = 0.0) -> tuple[set[tuple[int, int]], int]:
    """(the pairs of instances whose footprint rectangles, grown by `margin` metres, overlap
    on some frame, the most pairs overlapping on one frame). Candidate pairs come from a
    k-d tree of bounding circles; each is then decided by the separating-axis test."""
    boxes = body_boxes(centres, headings, footprint + np.array([margin, -margin, margin]))
    reach = np.hypot(np.maximum(footprint[:, 0], -footprint[:, 1]), footprint[:, 2]) + margin
    pairs: set[tuple[int, int]] = set()
    most = 0
    for f in range(centres.shape[1]):
        tree = cKDTree(centres[:, f])
        near = tree.query_pairs(2.0 * float(reach.max()), output_type="ndarray")
        if not len(near):
            continue
        a, b = near[:, 0], near[:, 1]
        close = np.linalg.norm(centres[a, f] - centres[b, f], axis=1) <= reach[a] + reach[b]
        a, b = a[close], b[close]
        hit = _rectangles_overlap(boxes[a, f], boxes[b, f])
        most = max(most, int(hit.sum()))
        pairs.update(zip(a[hit].tolist(), b[hit].tolist(), strict=True))
    return pairs, most


def _rectangles_overlap(p: np.ndarray, q: np.ndarray) -> np.ndarray:
    """(m,) bool: whether convex quadrilaterals p[i] and q[i] (m, 4, 2) overlap, by the
    separating-axis test on both rectangles' edge normals."""
    hit = np.ones(len(p), dtype=bool)
    for shape in (p, q):
        for e in range(2):   # a rectangle has two edge directions
            edge = shape[:, e + 1] - shape[:, e]
            axis = np.stack([-edge[:, 1], edge[:, 0]], -1)
            sp = np.einsum("mcd,md->mc", p, axis)
            sq = np.einsum("mcd,md->mc", q, axis)
            hit &= (sp.max(1) >= sq.min(1)) & (sq.max(1) >= sp.min(1))
    return hit
