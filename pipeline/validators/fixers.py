"""Safe repairs for `bestiary fix CODE PATH`: stage metadata, extents and weight
normalisation. A repair goes into a new layer that sublayers the original (so the original
stays untouched and the fix is reviewable), or into the file itself with --in-place.
Fixers never run in CI."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from pxr import Sdf, Usd, UsdGeom, UsdPhysics, UsdSkel, Vt

from pipeline.errors import InputError
from pipeline.validators.base import prims
from pipeline.validators.engine import open_stage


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
    from pipeline.validators.skel import _animated_frames

    count = _author_extents(stage, UsdSkel.Root, _animated_frames,
                            UsdGeom.Boundable.ComputeExtentFromPlugins)
    return f"extents of {count} SkelRoots"


def _weights(stage: Usd.Stage) -> str:
    count = 0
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
            continue
        raw = np.asarray(w, dtype=np.float64).reshape(-1, k)
        if np.any(raw.sum(axis=1) <= 0):
            raise InputError(f"<{prim.GetPath()}>: points with no weight at all cannot be "
                             f"normalised safely; re-bind the mesh")
        UsdSkel.SortInfluences(i, w, k)
        UsdSkel.NormalizeWeights(w, k)
        weights.Set(w)
        indices.Set(i)
        count += 1
    return f"sorted and normalised the weights of {count} prims"


FIXERS = {"STAGE.002": _units, "STAGE.004": _time_codes, "MESH.004": _mesh_extents,
          "SKEL.006": _skel_extents, "SKEL.004": _weights}


def apply_fix(code: str, path: Path, *, in_place: bool = False, out: Path | None = None
              ) -> tuple[Path, str]:
    """Repair what `code` finds in `path`; returns the layer written and what changed."""
    if code not in FIXERS:
        raise InputError(f"fix: {code}: no safe repair for this code (repairable: "
                         f"{', '.join(sorted(FIXERS))})")
    path = Path(path)
    stage, _ = open_stage(path)
    if in_place:
        target = path
    else:
        target = out or path.with_name(f"{path.stem}.fixed.usda")
        if target.resolve() == path.resolve():
            raise InputError(f"fix: {target}: would overwrite the input; use --in-place")
        layer = Sdf.Layer.CreateNew(str(target))
        relative = Path(path).resolve().relative_to(target.resolve().parent) \
            if target.resolve().parent in path.resolve().parents else None
        layer.subLayerPaths.append(f"./{relative}" if relative else str(path.resolve()))
        source = stage.GetRootLayer()
        if source.defaultPrim:
            layer.defaultPrim = source.defaultPrim
        for key in ("upAxis", "metersPerUnit", "kilogramsPerUnit", "timeCodesPerSecond",
                    "framesPerSecond", "startTimeCode", "endTimeCode"):
            if source.pseudoRoot.HasInfo(key):
                layer.pseudoRoot.SetInfo(key, source.pseudoRoot.GetInfo(key))
        layer.Save()
        stage = Usd.Stage.Open(layer)
    stage.SetEditTarget(stage.GetRootLayer())
    changed = FIXERS[code](stage)
    stage.GetRootLayer().Save()
    return target, changed
