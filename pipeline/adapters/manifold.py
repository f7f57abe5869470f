"""manifold3d: robust boolean union of closed meshes.

Manifold guarantees that the union of closed, 2-manifold inputs is closed and 2-manifold,
whatever their overlaps (exact predicates with symbolic perturbation), which is what joining
a sweep's tubes at branch joints needs. Arrays in and out are float64 metres.
"""

from __future__ import annotations

import numpy as np

from bestiary.adapters import require


def union(pieces: list[tuple[np.ndarray, np.ndarray]], *, stage: str = "mesh"
          ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The union of closed triangle meshes [(points (n, 3), triangles (t, 3))].

    Returns points (m, 3), triangles (k, 3) wound outward, and for each output triangle the
    index of the input triangle it lies on, counted over all pieces in order.
    """
    m3 = require("manifold3d", stage, "mesh")
    solids, first = [], 0
    for points, triangles in pieces:
        mesh = m3.Mesh64(vert_properties=np.ascontiguousarray(points, dtype=np.float64),
                         tri_verts=np.ascontiguousarray(triangles, dtype=np.uint64),
                         face_id=np.arange(first, first + len(triangles), dtype=np.uint64))
        solid = m3.Manifold(mesh)
        if solid.status() != m3.Error.NoError:
            raise ValueError(f"piece {len(solids)} is not a closed 2-manifold: {solid.status()}")
        solids.append(solid)
        first += len(triangles)
    joined = m3.Manifold.batch_boolean(solids, m3.OpType.Add)
    out = joined.to_mesh64()
    return (np.array(out.vert_properties, dtype=np.float64)[:, :3],
            np.array(out.tri_verts, dtype=np.int64).reshape(-1, 3),
            np.array(out.face_id, dtype=np.int64))
