"""MESH rules: topology, soundness of creature skins, normals and extents (section 4)."""

from __future__ import annotations

import numpy as np
from pxr import Usd, UsdGeom, UsdSkel, Vt

from bestiary.validators.base import Severity, options, prims, rule


def meshes(stage: Usd.Stage):
    """Every mesh, instance proxies included, but each instanced mesh once: 200 instances of
    a creature share one prototype, so its mesh is reported at the first proxy only."""
    seen = set()
    for prim in prims(stage):
        if not prim.IsA(UsdGeom.Mesh):
            continue
        if prim.IsInstanceProxy():
            source = prim.GetPrimInPrototype().GetPath()
            if source in seen:
                continue
            seen.add(source)
        yield UsdGeom.Mesh(prim)


def _vt_topology(mesh: UsdGeom.Mesh, time=None):
    """The mesh's points, face counts and face indices as USD returns them, or None when
    one is missing or authored as another type (usdValidation:AttributeTypeMismatch names
    that)."""
    time = Usd.TimeCode.Default() if time is None else time
    data = (mesh.GetPointsAttr().Get(time), mesh.GetFaceVertexCountsAttr().Get(time),
            mesh.GetFaceVertexIndicesAttr().Get(time))
    if not (isinstance(data[0], Vt.Vec3fArray) and isinstance(data[1], Vt.IntArray) and
            isinstance(data[2], Vt.IntArray)):
        return None
    return data


def _nonfinite_points(points) -> int:
    """How many of a mesh's points (USD's Vec3fArray) hold a NaN or infinite coordinate."""
    return int(np.count_nonzero(~np.isfinite(np.asarray(points)).all(axis=1))) if len(points) \
        else 0


def _valid_topology(data) -> tuple[bool, str]:
    """UsdGeom's topology check on _vt_topology's arrays (handed over as they are: a list
    conversion cost more than the check)."""
    points, counts, indices = data
    return UsdGeom.Mesh.ValidateTopology(indices, counts, len(points))


@rule("MESH.001", Severity.FAILURE)
def topology_valid(stage: Usd.Stage):
    """Mesh topology is valid: faces of at least 3 vertices, counts summing to the index
    list, every index naming a point; and every point is finite (4.2).

    A NaN or infinite point (a corrupt export) draws nothing or a spike to infinity, and
    no bound, extent or soundness proof can be computed over it.
    """
    for mesh in meshes(stage):
        data = _vt_topology(mesh)
        if data is None:
            yield (f"<{mesh.GetPath()}>", "points, faceVertexCounts or faceVertexIndices is "
                   "missing or not of its schema's type", "author all three as point3f[], "
                   "int[] and int[]")
            continue
        ok, why = _valid_topology(data)
        if not ok:
            points, counts, indices = (np.asarray(a) for a in data)
            bad = int(np.count_nonzero((indices < 0) | (indices >= len(points))))
            yield (f"<{mesh.GetPath()}>", f"topology invalid: {why} ({bad} of {len(indices)} "
                   f"indices out of range, {int(np.count_nonzero(counts < 3))} faces under 3 "
                   f"vertices)", "re-export the mesh")
            continue
        nonfinite = _nonfinite_points(data[0])
        if nonfinite:
            yield (f"<{mesh.GetPath()}>", f"{nonfinite} of {len(data[0])} points are not finite "
                   f"(NaN or infinite)", "re-export the mesh")


def is_creature_skin(mesh: UsdGeom.Mesh) -> bool:
    """A skin: bound to a skeleton, or anywhere below a prim carrying CreatureAPI."""
    if UsdSkel.BindingAPI(mesh.GetPrim()).GetSkeletonRel().GetTargets():
        return True
    prim = mesh.GetPrim().GetParent()
    while prim and not prim.IsPseudoRoot():
        if "CreatureAPI" in prim.GetAppliedSchemas():
            return True
        prim = prim.GetParent()
    return False


@rule("MESH.002", Severity.FAILURE)
def creature_skin_sound(stage: Usd.Stage):
    """A creature skin is closed, 2-manifold, one connected piece, wound outward and (unless
    the profile turns it off) free of self-intersections.

    Holes and folds show up as dark seams, break volume-based effects and simulation, and
    bake wrongly into textures.
    """
    for mesh in meshes(stage):
        if not is_creature_skin(mesh):
            continue
        data = _vt_topology(mesh)
        if data is None or not _valid_topology(data)[0] or _nonfinite_points(data[0]):
            continue   # MESH.001 reports it
        points, counts, indices = (np.asarray(data[0], dtype=np.float64),
                                   np.asarray(data[1]), np.asarray(data[2]))
        if mesh.GetOrientationAttr().Get() == UsdGeom.Tokens.leftHanded:
            indices = _flip(counts, indices)
        scheme = mesh.GetSubdivisionSchemeAttr().Get()
        report, surface = skin_report(points, counts, indices, scheme,
                                      intersections=options().mesh_intersections)
        if not report.sound:
            yield (f"<{mesh.GetPath()}>", f"{surface} is not sound: {'; '.join(report.problems())}",
                   "re-mesh it (bestiary build with mesh.mesher = \"implicit\")")


def skin_report(points: np.ndarray, counts: np.ndarray, indices: np.ndarray, scheme: str, *,
                intersections: bool):
    """MESH.002's judgement of a skin (points (n, 3), USD face counts and indices, wound
    right-handed): the mesh_checks report on the mesh, and for a Catmull-Clark skin also on
    what a renderer draws from it, its limit (two steps by OpenSubdiv's rules, as the mesh
    stage proves it). Returns the report and which surface it judged ("the skin" or "the
    skin's Catmull-Clark limit")."""
    from bestiary.geometry.mesh_checks import judged

    report = judged(points, counts, indices, intersections=intersections)
    if not report.sound or scheme != UsdGeom.Tokens.catmullClark:
        return report, "the skin"
    from bestiary.geometry.subdivision import catmull_clark

    limit = catmull_clark(points, counts, indices, 2)
    return judged(*limit, intersections=intersections), "the skin's Catmull-Clark limit"


def _flip(counts: np.ndarray, indices: np.ndarray) -> np.ndarray:
    out, start = indices.copy(), 0
    for c in counts:
        out[start:start + c] = indices[start:start + c][::-1]
        start += c
    return out


@rule("MESH.003", Severity.FAILURE)
def normals_match_scheme(stage: Usd.Stage):
    """A mesh with subdivisionScheme none authors normals; a subdivision mesh does not
    (renderers ignore them there and compute the limit normals) (4.1)."""
    for mesh in meshes(stage):
        scheme = mesh.GetSubdivisionSchemeAttr().Get()
        primvar = UsdGeom.PrimvarsAPI(mesh.GetPrim()).GetPrimvar("normals")
        has = mesh.GetNormalsAttr().HasAuthoredValue() or (primvar and primvar.HasAuthoredValue())
        if scheme == UsdGeom.Tokens.none and not has:
            yield (f"<{mesh.GetPath()}>", "subdivisionScheme is none but no normals are "
                   "authored, so it renders faceted", "author vertex normals")
        elif scheme != UsdGeom.Tokens.none and has:
            yield (f"<{mesh.GetPath()}>", f"subdivisionScheme is {scheme} and normals are "
                   f"authored; renderers ignore them", "remove the normals or set scheme none")


@rule("MESH.004", Severity.FAILURE)
def extent_matches_points(stage: Usd.Stage):
    """Every mesh authors an extent equal to the bounds of its points, on every time sample
    of the points (4.3)."""
    for mesh in meshes(stage):
        points_attr, extent_attr = mesh.GetPointsAttr(), mesh.GetExtentAttr()
        if not extent_attr.HasAuthoredValue():
            yield (f"<{mesh.GetPath()}>", "no extent is authored",
                   "run `bestiary fix MESH.004 PATH`")
            continue
        times = points_attr.GetTimeSamples()[:200] or [Usd.TimeCode.Default()]
        stale = 0
        worst = 0.0
        for t in times:
            points = points_attr.Get(t)
            extent = extent_attr.Get(t)
            if not isinstance(points, Vt.Vec3fArray) or not isinstance(extent, Vt.Vec3fArray) \
                    or len(extent) != 2 or not len(points):
                # missing or mistyped (AttributeTypeMismatch) or no points (MESH.001)
                continue
            want = np.array(UsdGeom.PointBased.ComputeExtent(points))
            have = np.array(extent)
            size = max(float(np.abs(want[1] - want[0]).max()), 1e-9)
            error = float(np.abs(want - have).max()) / size
            if error > 1e-5:
                stale += 1
                worst = max(worst, error)
        if stale:
            yield (f"<{mesh.GetPath()}>", f"the extent differs from the points' bounds on "
                   f"{stale} of {len(times)} samples (by up to {worst:.2%} of the size)",
                   "run `bestiary fix MESH.004 PATH`")


@rule("MESH.005", Severity.FAILURE)
def primvar_sizes(stage: Usd.Stage):
    """Normals and every array primvar of a mesh hold as many elements as their interpolation
    asks: one (constant), one per face (uniform), per point (vertex, varying) or per face
    corner (faceVarying); an indexed primvar's indices count them and name its values (4.2).
    `st` is UV.002's, and the skinning primvars SKEL.003's and SKEL.004's.

    USD reads a short or long array without complaint, and renderers then read past its end
    or drop it, each in their own way.
    """
    for mesh in meshes(stage):
        data = _vt_topology(mesh)
        if data is None or not _valid_topology(data)[0]:
            continue   # MESH.001 reports it
        wanted = {"constant": 1, "uniform": len(data[1]), "vertex": len(data[0]),
                  "varying": len(data[0]), "faceVarying": len(data[2])}
        normals = mesh.GetNormalsAttr()
        arrays = [(normals, normals.Get(), None, 1, mesh.GetNormalsInterpolation())] \
            if normals.HasAuthoredValue() else []
        for primvar in UsdGeom.PrimvarsAPI(mesh.GetPrim()).GetPrimvarsWithAuthoredValues():
            name = primvar.GetPrimvarName()
            if not primvar.GetTypeName().isArray or name == "st" or name.startswith("skel:"):
                continue
            arrays.append((primvar.GetAttr(), primvar.Get(),
                           primvar.GetIndices() if primvar.IsIndexed() else None,
                           max(primvar.GetElementSize(), 1), primvar.GetInterpolation()))
        for attr, value, indices, size, interpolation in arrays:
            want = wanted.get(interpolation)
            if want is None or value is None:
                continue
            site = f"<{attr.GetPath()}>"
            have = len(indices) if indices is not None else len(value) / size
            if have != want:
                counted = "indices" if indices is not None else "elements"
                yield (site, f"{have:g} {counted} for {want} {interpolation} elements",
                       "re-export the mesh")
            elif indices is not None and len(indices):
                at = np.asarray(indices)
                bad = int(np.count_nonzero((at < 0) | (at >= len(value) // size)))
                if bad:
                    yield (site, f"{bad} of {len(at)} indices outside "
                           f"0..{len(value) // size - 1}", "re-export the mesh")
