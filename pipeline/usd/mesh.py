"""Author skin meshes (usd-conventions section 4)."""

from __future__ import annotations

import numpy as np
from pxr import Gf, Sdf, Usd, UsdGeom, Vt

from bestiary.geometry.mesh import Mesh, vertex_normals
from bestiary.usd.convert import vec3f_array


def author_mesh(stage: Usd.Stage, path: Sdf.Path, mesh: Mesh,
                display_color: tuple[float, float, float]) -> UsdGeom.Mesh:
    """A Mesh prim: points, topology, rightHanded winding, an extent, a constant displayColor,
    and either normals with subdivisionScheme none or catmullClark with no normals (4.1)."""
    prim = UsdGeom.Mesh.Define(stage, path)
    prim.CreatePointsAttr(vec3f_array(mesh.points))
    prim.CreateFaceVertexCountsAttr(Vt.IntArray.FromNumpy(mesh.face_counts.astype(np.int32)))
    prim.CreateFaceVertexIndicesAttr(Vt.IntArray.FromNumpy(mesh.face_indices.astype(np.int32)))
    prim.CreateOrientationAttr(UsdGeom.Tokens.rightHanded)
    prim.CreateDoubleSidedAttr(False)
    if mesh.subdivision == "catmullClark":
        prim.CreateSubdivisionSchemeAttr(UsdGeom.Tokens.catmullClark)
    else:
        prim.CreateSubdivisionSchemeAttr(UsdGeom.Tokens.none)
        prim.CreateNormalsAttr(vec3f_array(vertex_normals(mesh.points, mesh.triangles())))
        prim.SetNormalsInterpolation(UsdGeom.Tokens.vertex)
    prim.CreateExtentAttr(UsdGeom.PointBased.ComputeExtent(prim.GetPointsAttr().Get()))
    prim.CreateDisplayColorPrimvar(UsdGeom.Tokens.constant).Set(
        Vt.Vec3fArray([Gf.Vec3f(*display_color)]))
    return prim
