"""scikit-image's marching cubes, for the implicit mesher's blocks."""

from __future__ import annotations

import numpy as np

from bestiary.adapters import require


def marching_cubes(values: np.ndarray, *, stage: str = "mesh") -> tuple[np.ndarray, np.ndarray]:
    """The zero level set of `values` (nx, ny, nz), a field sampled on a lattice: vertices
    (v, 3) float in lattice units and triangles (t, 3) int, wound by scikit-image's default
    (gradient descent: normals towards positive values). Lewiner's method; degenerate
    triangles are kept, so neighbouring blocks meet vertex for vertex."""
    measure = require("skimage.measure", stage, "mesh")
    vertices, faces, _, _ = measure.marching_cubes(values, level=0.0, method="lewiner",
                                                   allow_degenerate=True)
    return vertices, faces
