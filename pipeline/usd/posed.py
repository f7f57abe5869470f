"""What a renderer needs from a composed stage at one time: every drawn mesh as world-space
triangles, posed by its skeleton where it is skinned (UsdSkel's own skinning), with its
bound UsdPreviewSurface read back as texture files or constants; and point instancers
expanded. Reading only: nothing here authors USD.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
from pxr import Sdf, Usd, UsdGeom, UsdShade, UsdSkel

PREDICATE = Usd.TraverseInstanceProxies(Usd.PrimDefaultPredicate)


@dataclass(frozen=True)
class Look:
    """A surface's material: a colour (linear RGB, 0..1) or a texture file for the diffuse
    colour, roughness and (tangent-space) normal, as UsdPreviewSurface holds them."""

    colour: tuple[float, float, float] = (0.5, 0.5, 0.5)
    colour_map: Path | None = None
    roughness: float = 0.6
    roughness_map: Path | None = None
    normal_map: Path | None = None


@dataclass(frozen=True)
class Surface:
    """One drawn mesh, triangulated. points (n, 3) float64 metres in world space, triangles
    (t, 3) int64, uv (n, 2) float64 (st, v up) or None; faceVarying st is split so that each
    point has one uv."""

    name: str
    points: np.ndarray
    triangles: np.ndarray
    uv: np.ndarray | None
    look: Look
    # (k, 4, 4) row-vector placements of a point instancer's prototype mesh, whose points
    # are then the prototype's own (posed_surfaces(expand=False)); None: points are placed
    instances: np.ndarray | None = None


def posed_surfaces(stage: Usd.Stage, time: float, *, expand: bool = True) -> list[Surface]:
    """Every visible mesh of the stage at `time` (a time code), skinned meshes posed by
    their skeletons, point instancers expanded (or, with `expand` false, each prototype
    mesh once with its placements in Surface.instances: 100,000 plants stay cheap)."""
    skinned = _skinned_points(stage, time)
    surfaces = []
    for prim in stage.Traverse(PREDICATE):
        imageable = UsdGeom.Imageable(prim)
        if not imageable or imageable.ComputeVisibility(time) == UsdGeom.Tokens.invisible:
            continue
        purpose = imageable.ComputePurpose()
        if purpose in (UsdGeom.Tokens.guide, UsdGeom.Tokens.proxy):
            continue
        if prim.IsA(UsdGeom.Mesh):
            path = prim.GetPath()
            points = skinned.get(path)
            if points is None:
                local = np.asarray(UsdGeom.Mesh(prim).GetPointsAttr().Get(time),
                                   dtype=np.float64)
                points = _transform(local, _world(prim, time))
            surface = _surface(prim, points, time)
            if surface is not None:
                surfaces.append(surface)
        elif prim.IsA(UsdGeom.PointInstancer):
            surfaces += _instanced(UsdGeom.PointInstancer(prim), time, expand)
    return surfaces


def _world(prim: Usd.Prim, time: float) -> np.ndarray:
    return np.array(UsdGeom.Xformable(prim).ComputeLocalToWorldTransform(Usd.TimeCode(time)),
                    dtype=np.float64)


def _transform(points: np.ndarray, matrix: np.ndarray) -> np.ndarray:
    """points (n, 3) by a USD (row-vector) 4x4 matrix."""
    return points @ matrix[:3, :3] + matrix[3, :3]


def _skinned_points(stage: Usd.Stage, time: float) -> dict[Sdf.Path, np.ndarray]:
    """World-space posed points of every skinned mesh, by prim path: UsdSkel's skinning in
    skeleton space, then the skeleton's own world transform."""
    out = {}
    cache = UsdSkel.Cache()
    for prim in stage.Traverse(PREDICATE):
        if not prim.IsA(UsdSkel.Root):
            continue
        root = UsdSkel.Root(prim)
        cache.Populate(root, PREDICATE)
        for binding in cache.ComputeSkelBindings(root, PREDICATE):
            query = cache.GetSkelQuery(binding.GetSkeleton())
            if not query:
                continue
            xforms = query.ComputeSkinningTransforms(Usd.TimeCode(time))
            skeleton_world = _world(binding.GetSkeleton().GetPrim(), time)
            for target in binding.GetSkinningTargets():
                mesh = UsdGeom.Mesh(target.GetPrim())
                if not mesh:
                    continue
                points = mesh.GetPointsAttr().Get(Usd.TimeCode(time))
                if points is None or not target.ComputeSkinnedPoints(xforms, points,
                                                                     Usd.TimeCode(time)):
                    continue
                out[target.GetPrim().GetPath()] = _transform(
                    np.asarray(points, dtype=np.float64), skeleton_world)
    return out


def _surface(prim: Usd.Prim, points: np.ndarray, time: float) -> Surface | None:
    """Triangulate the mesh's faces and split its points where a faceVarying st differs."""
    mesh = UsdGeom.Mesh(prim)
    counts = np.asarray(mesh.GetFaceVertexCountsAttr().Get(time) or [], dtype=np.int64)
    indices = np.asarray(mesh.GetFaceVertexIndicesAttr().Get(time) or [], dtype=np.int64)
    if not len(counts) or counts.sum() != len(indices) or len(points) == 0:
        return None
    uv_values, uv_of_corner = _st(prim, len(points), indices, len(indices), time)
    if mesh.GetSubdivisionSchemeAttr().Get() == UsdGeom.Tokens.catmullClark:
        # draw what Hydra draws: the posed cage refined twice (OpenSubdiv's rules), st
        # carried linearly within each face (the faceVaryingLinearInterpolation bestiary
        # authors with it)
        from bestiary.geometry.subdivision import catmull_clark_linear_uv

        corner_uv = uv_values[uv_of_corner] if uv_values is not None else \
            np.zeros((len(indices), 2))
        points, counts, indices, corner_uv = catmull_clark_linear_uv(points, counts, indices,
                                                                     corner_uv, 2)
        if uv_values is not None:
            uv_values, uv_of_corner = corner_uv, np.arange(len(indices))
    corners = _fan_corners(counts)                                    # (t, 3) corner ids
    if mesh.GetOrientationAttr().Get() == UsdGeom.Tokens.leftHanded:
        corners = corners[:, ::-1]
    point_of_corner = indices
    if uv_values is None:
        triangles = point_of_corner[corners]
        uv = None
    else:
        # one new vertex per distinct (point, uv) pair of the corners
        pairs = np.stack([point_of_corner, uv_of_corner], axis=1)
        unique, vertex_of_corner = np.unique(pairs, axis=0, return_inverse=True)
        vertex_of_corner = vertex_of_corner.reshape(-1)
        points = points[unique[:, 0]]
        uv = uv_values[unique[:, 1]]
        triangles = vertex_of_corner[corners]
    return Surface(str(prim.GetPath()), points, triangles, uv, _look(prim, time))


def _fan_corners(counts: np.ndarray) -> np.ndarray:
    """(t, 3) face-corner indices of a fan triangulation of polygons with `counts` corners."""
    starts = np.concatenate([[0], np.cumsum(counts)[:-1]])
    fans = counts - 2
    first = np.repeat(starts, fans)
    step = np.arange(fans.sum()) - np.repeat(np.cumsum(fans) - fans, fans)
    return np.stack([first, first + step + 1, first + step + 2], axis=1)


def _st(prim: Usd.Prim, n_points: int, indices: np.ndarray, n_corners: int, time: float):
    """(values (k, 2), index of each face corner (c,)) of the mesh's `st` primvar, or
    (None, None) when it has none."""
    primvar = UsdGeom.PrimvarsAPI(prim).GetPrimvar("st")
    if not primvar or not primvar.HasValue():
        return None, None
    values = np.asarray(primvar.Get(time), dtype=np.float64)
    index = np.asarray(primvar.GetIndices(time), dtype=np.int64) if primvar.IsIndexed() else \
        None
    interpolation = primvar.GetInterpolation()
    if interpolation == UsdGeom.Tokens.faceVarying:
        of_corner = index if index is not None else np.arange(n_corners)
    elif interpolation in (UsdGeom.Tokens.vertex, UsdGeom.Tokens.varying):
        of_point = index if index is not None else np.arange(n_points)
        of_corner = of_point[indices]
    else:
        return None, None
    if len(of_corner) != n_corners or (len(of_corner) and of_corner.max() >= len(values)):
        return None, None
    return values, of_corner


def _look(prim: Usd.Prim, time: float) -> Look:
    """The bound UsdPreviewSurface's diffuse colour, roughness and normal (files or
    constants); displayColor when nothing is bound."""
    material, _ = UsdShade.MaterialBindingAPI(prim).ComputeBoundMaterial()
    display = UsdGeom.PrimvarsAPI(prim).GetPrimvar("displayColor")
    colour = tuple(float(c) for c in np.asarray(display.Get(time))[0][:3]) \
        if display and display.HasValue() and len(display.Get(time)) else (0.5, 0.5, 0.5)
    if not material:
        return Look(colour=colour)
    shader = material.ComputeSurfaceSource()[0]
    if not shader:
        return Look(colour=colour)
    values, files = {}, {}
    for name in ("diffuseColor", "roughness", "normal"):
        shader_input = shader.GetInput(name)
        if not shader_input:
            continue
        source = shader_input.GetConnectedSources()[0]
        if source:
            texture = UsdShade.Shader(source[0].source.GetPrim())
            file_input = texture.GetInput("file")
            asset = file_input.Get(time) if file_input else None
            resolved = asset.resolvedPath if asset else ""
            if resolved:
                files[name] = Path(resolved)
        elif shader_input.Get(time) is not None:
            values[name] = shader_input.Get(time)
    diffuse = values.get("diffuseColor")
    return Look(colour=tuple(float(c) for c in diffuse) if diffuse is not None else colour,
                colour_map=files.get("diffuseColor"),
                roughness=float(values.get("roughness", 0.6)),
                roughness_map=files.get("roughness"), normal_map=files.get("normal"))


def _instanced(instancer: UsdGeom.PointInstancer, time: float, expand: bool = True
               ) -> list[Surface]:
    """A point instancer's prototypes, placed at every instance: one surface per
    prototype mesh, all its instances merged (or, unexpanded, with their placements)."""
    xforms = instancer.ComputeInstanceTransformsAtTime(Usd.TimeCode(time), Usd.TimeCode(time))
    proto_of = np.asarray(instancer.GetProtoIndicesAttr().Get(time) or [], dtype=np.int64)
    if xforms is None or not len(proto_of):
        return []
    mats = np.array(xforms, dtype=np.float64)                                  # (i, 4, 4)
    world = _world(instancer.GetPrim(), time)
    out = []
    stage = instancer.GetPrim().GetStage()
    for k, target in enumerate(instancer.GetPrototypesRel().GetTargets()):
        chosen = np.flatnonzero(proto_of == k)
        root = stage.GetPrimAtPath(target)
        if not len(chosen) or not root:
            continue
        for prim in Usd.PrimRange(root, Usd.PrimAllPrimsPredicate):
            if not prim.IsA(UsdGeom.Mesh):
                continue
            local = np.asarray(UsdGeom.Mesh(prim).GetPointsAttr().Get(time), dtype=np.float64)
            # the mesh within its prototype, then each instance, then the instancer
            in_proto = np.array(UsdGeom.Xformable(prim).ComputeLocalToWorldTransform(
                Usd.TimeCode(time)), dtype=np.float64) @ np.linalg.inv(
                    np.array(UsdGeom.Xformable(root).ComputeLocalToWorldTransform(
                        Usd.TimeCode(time)), dtype=np.float64))
            one = _surface(prim, local, time)
            if one is None:
                continue
            base = _transform(one.points, in_proto)
            if not expand:
                out.append(Surface(f"{prim.GetPath()}[{len(chosen)}]", base, one.triangles,
                                   one.uv, one.look, instances=mats[chosen] @ world))
                continue
            placed = [_transform(base, mats[i] @ world) for i in chosen]
            n = len(base)
            triangles = np.concatenate([one.triangles + i * n for i in range(len(chosen))])
            uv = None if one.uv is None else np.tile(one.uv, (len(chosen), 1))
            out.append(Surface(f"{prim.GetPath()}[{len(chosen)}]", np.concatenate(placed),
                               triangles, uv, one.look))
    return out


def shot_range(stage: Usd.Stage) -> tuple[float, float]:
    """(start, end) time codes of the stage, (1, 1) when it has none."""
    if stage.HasAuthoredTimeCodeRange():
        return float(stage.GetStartTimeCode()), float(stage.GetEndTimeCode())
    return 1.0, 1.0


def select_variants(stage: Usd.Stage, selection: dict[str, str]) -> None:
    """Make `selection` (variant set -> variant) on the default prim, in the session layer
    (the files are not touched)."""
    root = stage.GetDefaultPrim()
    with Usd.EditContext(stage, stage.GetSessionLayer()):
        for name, value in selection.items():
            root.GetVariantSets().GetVariantSet(name).SetVariantSelection(value)


def variant_names(stage: Usd.Stage, name: str) -> list[str]:
    """The variants of the default prim's set `name` ([] when it has none)."""
    root = stage.GetDefaultPrim()
    if not root or not root.GetVariantSets().HasVariantSet(name):
        return []
    return list(root.GetVariantSets().GetVariantSet(name).GetVariantNames())


def run_data(stage: Usd.Stage, prim: str = "Anim") -> dict:
    """The bestiary customData of the default prim's `Anim` (its run in the variant
    selected: gait, cycleFrames, ...), or of its child `prim`; {} without one."""
    root = stage.GetDefaultPrim()
    anim = root.GetChild(prim) if root else None
    return dict((anim.GetCustomDataByKey("bestiary") or {}) if anim else {})


def run_cycle_frames(stage: Usd.Stage, clip: str = "run") -> list[float]:
    """The time codes of one cycle of the default prim's run (its `Anim`, whose bestiary
    customData holds cycleFrames), within the stage's range; of the walk's (`Walk`) for
    `clip` walk, and the whole range for any other clip."""
    from bestiary.usd.creature import ANIM_PRIM

    start, end = shot_range(stage)
    data = run_data(stage, ANIM_PRIM[clip]) if clip in ("run", "walk") else {}
    cycle = int(data.get("cycleFrames") or end - start + 1)
    return [start + k for k in range(max(1, min(cycle, int(end - start) + 1)))]
