"""fast-simplification (pyvista's wrapper of the Fast Quadric Mesh Simplification library):
a quick first collapse of a dense marching-cubes skin, at about a tenth of MeshLab's guarded
collapse's time. It guarantees neither topology nor well-shaped triangles, so
bestiary.geometry.decimation proves what it returns and leaves the last collapses, where the
triangles' shape is decided, to MeshLab.

Arrays in and out: points (n, 3) float64, triangles (t, 3) int64; inputs are not modified.
"""

from __future__ import annotations

import numpy as np

from bestiary.adapters import drop_unused_points, require

AGGRESSIVENESS = 5.0   # the library's threshold schedule (default 7): of 42 dense random
# skins taken to 48,000 triangles, 11 had a thin part pinched at 5, 24 at 7


def decimate(points: np.ndarray, triangles: np.ndarray, target_faces: int, *,
             stage: str = "mesh", preserve_border: bool = False
             ) -> tuple[np.ndarray, np.ndarray]:
    """Quadric edge collapse to `target_faces` triangles (deterministic: no randomness, one
    thread); `preserve_border` collapses no edge at an open border, so the border's points
    stay exactly where they were. Vertices no triangle uses are dropped."""
    if len(triangles) <= target_faces:
        return np.array(points, dtype=np.float64), np.array(triangles, dtype=np.int64)
    fs = require("fast_simplification", stage, "mesh")
    p, t = fs.simplify(np.ascontiguousarray(points, dtype=np.float64),
                       np.ascontiguousarray(triangles, dtype=np.int32),
                       target_count=int(target_faces), agg=AGGRESSIVENESS,
                       preserve_border=preserve_border)
    return drop_unused_points(np.asarray(p, dtype=np.float64), np.asarray(t, dtype=np.int64))
