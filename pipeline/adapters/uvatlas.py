"""xatlas: UV atlases with padding for a triangle mesh, without touching its points."""

from __future__ import annotations

import numpy as np

from bestiary.adapters import require

SMALLEST_UNSCALED = 0.05   # metres of bounding-box diagonal


def atlas(points: np.ndarray, triangles: np.ndarray, *, resolution: int, padding: int,
          max_cost: float = 0.5, iterations: int = 1, stage: str = "uv") -> dict:
    """Charts packed into the unit square. Returns uv values (m, 2) float64 in [0, 1], indices
    (t, 3) into them per triangle corner (so seams split uvs, never points), chart count,
    utilisation (covered share of the atlas) and the atlas size in texels."""
    xatlas = require("xatlas", stage, "uv")
    points = np.asarray(points, dtype=np.float64)
    diagonal = float(np.linalg.norm(np.ptp(points, axis=0))) if len(points) else 1.0
    if 0.0 < diagonal < SMALLEST_UNSCALED:
        # xatlas's tolerances are absolute: on a creature a few centimetres long they merge
        # whole charts (and it fails). uvs do not change with scale, so unwrap it enlarged.
        points = points * (1.0 / diagonal)
    built = xatlas.Atlas()
    built.add_mesh(np.ascontiguousarray(points, dtype=np.float32),
                   np.ascontiguousarray(triangles, dtype=np.uint32))
    charts = xatlas.ChartOptions()
    # A chart stops growing at this distortion cost. xatlas's default (2) grows few, large
    # charts slowly; 0.5 makes more, flatter charts that pack tighter, in a quarter the time.
    charts.max_cost = float(max_cost)
    # refinement passes: none grows each chart once, three times faster than xatlas's one
    # pass here, with more, flatter charts
    charts.max_iterations = int(iterations)
    pack = xatlas.PackOptions()
    pack.resolution = int(resolution)
    pack.padding = int(padding)
    pack.bilinear = True
    pack.blockAlign = False
    built.generate(charts, pack)
    _, indices, uvs = built[0]
    return {"uv": np.asarray(uvs, dtype=np.float64), "indices": np.asarray(indices, np.int64),
            "charts": int(built.chart_count), "utilization": float(built.utilization),
            "size": (int(built.width), int(built.height))}
