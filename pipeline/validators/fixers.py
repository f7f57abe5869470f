"""Safe repairs for `bestiary fix CODE PATH`: stage metadata, extents and weight
normalisation. A repair goes into a new layer that sublayers the original (so the original
stays untouched and the fix is reviewable), or into the file itself with --in-place.
Fixers never run in CI."""

from __future__ import annotations

import os
import shutil
from pathlib import Path

import numpy as np
from pxr import Gf, Kind, Sdf, Usd, UsdGeom, UsdPhysics, UsdSkel, Vt

from bestiary.errors import InputError
from bestiary.validators.base import options, prims


def _units(stage: Usd.Stage) -> str:
    layer = stage.GetRootLayer()
    done = []
    composed = {"metersPerUnit": UsdGeom.GetStageMetersPerUnit(stage),
                "kilogramsPerUnit": UsdPhysics.GetStageKilogramsPerUnit(stage)}
    for layer_of in stage.GetLayerStack():
        for key in ("metersPerUnit", "kilogramsPerUnit"):
            if layer_of.pseudoRoot.HasInfo(key) and composed[key] != 1.0:
                raise InputError(f"{layer_of.identifier}: @{key}@: authored as "
                                 f"{composed[key]}; rescaling is not a safe repair")
    if not layer.pseudoRoot.HasInfo("upAxis"):
        UsdGeom.SetStageUpAxis(stage, UsdGeom.GetStageUpAxis(stage) or UsdGeom.Tokens.y)
        done.append("upAxis")
    if not layer.pseudoRoot.HasInfo("metersPerUnit"):
        UsdGeom.SetStageMetersPerUnit(stage, 1.0)
        done.append("metersPerUnit = 1")
    if not layer.pseudoRoot.HasInfo("kilogramsPerUnit"):
        UsdPhysics.SetStageKilogramsPerUnit(stage, 1.0)
        done.append("kilogramsPerUnit = 1")
    return "authored " + (", ".join(done) if done else "nothing (already authored)")


def _time_codes(stage: Usd.Stage) -> str:
    samples = []
    for prim in prims(stage):
        for attr in prim.GetAttributes():
            times = attr.GetTimeSamples()
            if times:
                samples += [times[0], times[-1]]
    if not samples:
        return "nothing to do: the stage has no time samples"
    layer = stage.GetRootLayer()
    fps = layer.timeCodesPerSecond if layer.HasTimeCodesPerSecond() else 24.0
    stage.SetTimeCodesPerSecond(fps)
    stage.SetFramesPerSecond(layer.framesPerSecond if layer.HasFramesPerSecond() else fps)
    start, end = min(samples), max(samples)
    stage.SetStartTimeCode(start)
    stage.SetEndTimeCode(end if end > start else start + 1)
    return f"time range {start:g}..{max(end, start + 1):g} at {fps:g} fps"


def _author_extents(stage: Usd.Stage, schema, times_of, extent_at) -> int:
    """Author every `schema` prim's extent on the default time and on each of `times_of(prim)`
    with `extent_at(boundable, time)`; returns how many prims."""
    count = 0
    for prim in stage.Traverse():
        if not prim.IsA(schema):
            continue
        boundable = UsdGeom.Boundable(prim)
        attr = boundable.CreateExtentAttr()
        for t in [Usd.TimeCode.Default()] + [Usd.TimeCode(f) for f in times_of(prim)]:
            value = extent_at(boundable, t)
            if value is not None:
                attr.Set(value, t)
        count += 1
    return count


def _mesh_extents(stage: Usd.Stage) -> str:
    def extent_at(boundable, t):
        points = UsdGeom.Mesh(boundable.GetPrim()).GetPointsAttr().Get(t)
        return UsdGeom.PointBased.ComputeExtent(points) if points is not None else None

    count = _author_extents(stage, UsdGeom.Mesh,
                            lambda p: UsdGeom.Mesh(p).GetPointsAttr().GetTimeSamples(),
                            extent_at)
    return f"extents of {count} meshes"


def _skel_extents(stage: Usd.Stage) -> str:
    """Per-frame SkelRoot extents that hold the skin in every `lod` variant (the union of
    what the boundable plugin computes in each), so every variant combination is clean."""
    from bestiary.validators.skel import _animated_frames

    def extent_at(boundable, t):
        prim = boundable.GetPrim()
        lods = prim.GetVariantSets().GetVariantSet("lod") \
            if prim.GetVariantSets().HasVariantSet("lod") else None
        if lods is None:
            return UsdGeom.Boundable.ComputeExtentFromPlugins(boundable, t)
        boxes, session = [], stage.GetSessionLayer()
        for level in lods.GetVariantNames():
            with Usd.EditContext(stage, session):
                lods.SetVariantSelection(level)
            box = UsdGeom.Boundable.ComputeExtentFromPlugins(UsdGeom.Boundable(prim), t)
            if box:
                boxes.append(np.array(box))
        session.Clear()
        if not boxes:
            return None
        return Vt.Vec3fArray([Gf.Vec3f(*map(float, np.min([b[0] for b in boxes], axis=0))),
                              Gf.Vec3f(*map(float, np.max([b[1] for b in boxes], axis=0)))])

    count = _author_extents(stage, UsdSkel.Root, _animated_frames, extent_at)
    return f"extents of {count} SkelRoots"


def _weights(stage: Usd.Stage) -> str:
    count = resized = 0
    for prim in stage.Traverse():
        binding = UsdSkel.BindingAPI(prim)
        weights = binding.GetJointWeightsPrimvar()
        indices = binding.GetJointIndicesPrimvar()
        if not (weights and weights.HasAuthoredValue() and indices and
                indices.HasAuthoredValue()):
            continue
        k = weights.GetElementSize()
        w = Vt.FloatArray(weights.Get())
        i = Vt.IntArray(indices.Get())
        if len(w) % k or len(i) != len(w):
            raise InputError(f"<{prim.GetPath()}>: {len(i)} joint indices and {len(w)} "
                             f"weights for elementSize {k}; re-bind the mesh")
        raw = np.asarray(w, dtype=np.float64).reshape(-1, k)
        if np.any(raw.sum(axis=1) <= 0):
            raise InputError(f"<{prim.GetPath()}>: points with no weight at all cannot be "
                             f"normalised safely; re-bind the mesh")
        UsdSkel.SortInfluences(i, w, k)
        limit = options().max_influences
        if k > limit:   # keep each point's strongest influences (sorted first), as USD does
            UsdSkel.ResizeInfluences(i, k, limit)
            UsdSkel.ResizeInfluences(w, k, limit)
            k = limit
            resized += 1
        UsdSkel.NormalizeWeights(w, k)
        if weights.GetElementSize() != k:
            weights.SetElementSize(k)
            indices.SetElementSize(k)
        weights.Set(w)
        indices.Set(i)
        count += 1
    return (f"sorted and normalised the weights of {count} prims"
            + (f" ({resized} resized to {options().max_influences} influences)"
               if resized else ""))


def _bind_transforms(stage: Usd.Stage) -> str:
    """Identity geomBindTransform on every skinned mesh without one (inherited counts):
    what UsdSkel already assumes, so the skinning does not change."""
    count = 0
    for prim in stage.Traverse():
        binding = UsdSkel.BindingAPI(prim)
        indices = binding.GetJointIndicesPrimvar()
        if not (prim.IsA(UsdGeom.PointBased) and indices and indices.HasAuthoredValue()):
            continue
        inherited = UsdGeom.PrimvarsAPI(prim).FindPrimvarWithInheritance(
            "skel:geomBindTransform")
        if inherited and inherited.HasAuthoredValue():
            continue
        binding.CreateGeomBindTransformAttr(Gf.Matrix4d(1.0))
        count += 1
    return f"authored an identity geomBindTransform on {count} skinned meshes"


def _kind(stage: Usd.Stage) -> str:
    """kind = component on a default prim that has none and holds no models (with models
    below it, choosing between group and assembly is the author's call: STAGE.006)."""
    root = stage.GetDefaultPrim()
    Usd.ModelAPI(root).SetKind(Kind.Tokens.component)
    return f"kind = component on <{root.GetPath()}>"


FIXERS = {"STAGE.002": _units, "STAGE.004": _time_codes, "MESH.004": _mesh_extents,
          "SKEL.006": _skel_extents, "SKEL.004": _weights, "SKEL.007": _bind_transforms,
          "STAGE.009": _kind}
BINARY = {"SKEL.004"}   # repairs that author per-point arrays: their layer is a crate file


def apply_fix(code: str, path: Path, *, in_place: bool = False, out: Path | None = None
              ) -> tuple[Path | None, str]:
    """Repair what `code` finds in `path`; returns the layer written (None when there was
    nothing to fix, and nothing was written) and what changed.

    The repair is written to a temporary file beside its target and validated there; only a
    repair after which `code` finds nothing (and the new layer passes STAGE.005 and
    STAGE.008: relative paths, big arrays in a crate file) replaces or creates the target.
    Otherwise ValidationFailed (exit 1) says what is left, and nothing is written."""
    from bestiary.errors import ValidationFailed
    from bestiary.fileio import atomic_path
    from bestiary.validators.engine import check_file

    if code not in FIXERS:
        raise InputError(f"fix: {code}: no safe repair for this code (repairable: "
                         f"{', '.join(sorted(FIXERS))})")
    path = Path(path)
    if not check_file(path, select=[code]):   # every variant, as validate checks
        return None, f"nothing to fix: {code} finds nothing in {path}; nothing was written"
    suffix = ".usdc" if code in BINARY else ".usda"
    target = path if in_place else Path(out or path.with_name(f"{path.stem}.fixed{suffix}"))
    if not in_place and target.resolve() == path.resolve():
        raise InputError(f"fix: {target}: would overwrite the input; use --in-place")
    with atomic_path(target) as scratch:
        if in_place:
            shutil.copyfile(path, scratch)
            stage = Usd.Stage.Open(str(scratch))
        else:
            stage = _overlay(path, scratch, target)
        stage.SetEditTarget(stage.GetRootLayer())
        changed = FIXERS[code](stage)
        stage.GetRootLayer().Save()
        left = check_file(scratch, select=[code, "STAGE.005", "STAGE.008"])   # every variant
        if left:
            first = left[0]
            raise ValidationFailed(
                f"fix: {code}: after the repair {len(left)} finding(s) remain in {target} "
                f"(first: {first.code} {first.at} {first.message}); nothing was written"
                + ("; big arrays belong in a .usdc: give -o a .usdc path"
                   if first.code == "STAGE.008" else ""))
    stale = Sdf.Layer.Find(str(target))   # a layer USD still holds from before the swap
    if stale is not None:
        stale.Reload(force=True)
    return target, changed


def _overlay(path: Path, scratch: Path, target: Path) -> Usd.Stage:
    """A new layer at `scratch` (to become `target`) that sublayers `path` by a path relative
    to `target`'s folder and copies its stage metadata."""
    source = Sdf.Layer.FindOrOpen(str(path))
    if source is None:
        raise InputError(f"{path}: @{path.name}@: USD cannot open it")
    layer = Sdf.Layer.CreateNew(str(scratch))
    relative = os.path.relpath(path.resolve(), target.resolve().parent)
    layer.subLayerPaths.append(relative if relative.startswith("..") else f"./{relative}")
    if source.defaultPrim:
        layer.defaultPrim = source.defaultPrim
    for key in ("upAxis", "metersPerUnit", "kilogramsPerUnit", "timeCodesPerSecond",
                "framesPerSecond", "startTimeCode", "endTimeCode"):
        if source.pseudoRoot.HasInfo(key):
            layer.pseudoRoot.SetInfo(key, source.pseudoRoot.GetInfo(key))
    layer.Save()
    return Usd.Stage.Open(layer)
