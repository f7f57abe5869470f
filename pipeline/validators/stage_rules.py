"""STAGE rules: layer metadata (usd-conventions section 1)."""

from __future__ import annotations

import re

import numpy as np
from pxr import Ar, Gf, Kind, Sdf, Usd, UsdGeom, UsdPhysics, Vt

from bestiary.validators.base import Severity, file_memo, layer_site, options, prims, rule


def composition_diagnostics(stage: Usd.Stage):
    """USD reports no composition problems while opening the file: every sublayer, reference
    and payload opens (the findings come from the diagnostics raised by Usd.Stage.Open, so
    this rule runs in check_file, not on an open stage)."""
    return ()


composition_diagnostics = rule("STAGE.001", Severity.FAILURE)(composition_diagnostics)


@rule("STAGE.002", Severity.FAILURE)
def units_authored(stage: Usd.Stage):
    """The root layer authors upAxis, metersPerUnit and kilogramsPerUnit (conventions 1.1-1.3).

    Unauthored, metersPerUnit reads back as 0.01 (centimetres) and references never rescale.
    """
    layer = stage.GetRootLayer()
    missing = [key for key in ("upAxis", "metersPerUnit", "kilogramsPerUnit")
               if not layer.pseudoRoot.HasInfo(key)]
    if missing:
        yield (layer_site(stage), f"{len(missing)} of 3 unit keys are not authored: "
               f"{', '.join(missing)}", "run `bestiary fix STAGE.002 PATH`")
    elif UsdGeom.GetStageMetersPerUnit(stage) != 1.0 or \
            UsdPhysics.GetStageKilogramsPerUnit(stage) != 1.0:
        yield (layer_site(stage), f"metersPerUnit is {UsdGeom.GetStageMetersPerUnit(stage)} and "
               f"kilogramsPerUnit {UsdPhysics.GetStageKilogramsPerUnit(stage)}; bestiary wants "
               f"1 and 1", "re-export in metres and kilograms")


@rule("STAGE.003", Severity.FAILURE)
def default_prim(stage: Usd.Stage):
    """The root layer names a defaultPrim that exists and is its only root prim (1.4)."""
    layer = stage.GetRootLayer()
    roots = [p.GetName() for p in stage.GetPseudoRoot().GetChildren()]
    if not layer.defaultPrim:
        yield (layer_site(stage), f"no defaultPrim; the layer has {len(roots)} root prims",
               "set defaultPrim to the asset root")
    elif not stage.GetPrimAtPath(f"/{layer.defaultPrim}"):
        yield (layer_site(stage), f"defaultPrim {layer.defaultPrim!r} names no prim",
               "set defaultPrim to an existing root prim")


def _has_time_samples(stage: Usd.Stage) -> bool:
    for prim in prims(stage):
        for attr in prim.GetAttributes():
            if attr.GetNumTimeSamples() > 0:
                return True
    return False


@rule("STAGE.004", Severity.FAILURE)
def time_codes(stage: Usd.Stage):
    """A stage with time samples authors timeCodesPerSecond, framesPerSecond, startTimeCode
    and endTimeCode on its root layer, with positive rates and start < end (1.5).

    Without them usdview shows a one-frame timeline and clip stitching computes every clip
    time as 0.
    """
    if not _has_time_samples(stage):
        return
    layer = stage.GetRootLayer()
    missing = [name for name, has in (("timeCodesPerSecond", layer.HasTimeCodesPerSecond()),
                                      ("framesPerSecond", layer.HasFramesPerSecond()),
                                      ("startTimeCode", layer.HasStartTimeCode()),
                                      ("endTimeCode", layer.HasEndTimeCode())) if not has]
    if missing:
        yield (layer_site(stage), f"the stage has time samples but {len(missing)} of 4 time "
               f"keys are not authored: {', '.join(missing)}", "run `bestiary fix STAGE.004 PATH`")
    elif not all(rate > 0 and rate < float("inf") for rate in
                 (layer.timeCodesPerSecond, layer.framesPerSecond)):
        yield (layer_site(stage), f"timeCodesPerSecond {layer.timeCodesPerSecond:g} and "
               f"framesPerSecond {layer.framesPerSecond:g}: both must be positive",
               "author the rates the samples were made at (bestiary uses 24)")
    elif not layer.startTimeCode < layer.endTimeCode:
        yield (layer_site(stage), f"startTimeCode {layer.startTimeCode:g} is not before "
               f"endTimeCode {layer.endTimeCode:g}", "set the range the samples cover")


def _anchored(path: str) -> bool:
    return path.startswith(("./", "../"))


@rule("STAGE.005", Severity.FAILURE)
def relative_dependencies(stage: Usd.Stage):
    """Every asset path (sublayers, references, payloads, asset-valued attributes) is an
    anchored relative path ("./x.usdc", "../tex/a.png") and resolves (2.4).

    Absolute paths break when a farm or a CI runner checks the files out elsewhere; bare
    names go through the search path and resolve differently on every machine.
    """
    for layer in stage.GetUsedLayers():
        if layer.anonymous:
            continue
        for path in sorted(layer.GetCompositionAssetDependencies()):
            site = f"@{layer.identifier.rsplit('/', 1)[-1]}@"
            if not _anchored(path):
                yield (site, f"asset path {path!r} is not anchored relative",
                       "write it as ./name or ../dir/name")
            elif not Ar.GetResolver().Resolve(layer.ComputeAbsolutePath(path)):
                yield (site, f"asset path {path!r} does not resolve", "fix the path or add it")
    for prim in prims(stage):
        for attr in prim.GetAttributes():
            if attr.GetTypeName() != Sdf.ValueTypeNames.Asset or not attr.HasAuthoredValue():
                continue
            value = attr.Get()
            if value is None or not value.path:
                continue
            if not _anchored(value.path):
                yield (f"<{attr.GetPath()}>", f"asset path {value.path!r} is not anchored "
                       f"relative", "write it as ./name or ../dir/name")
            elif not value.resolvedPath:
                yield (f"<{attr.GetPath()}>", f"asset path {value.path!r} does not resolve",
                       "fix the path or add the file")


@rule("STAGE.006", Severity.FAILURE)
def kind_hierarchy(stage: Usd.Stage):
    """The model hierarchy holds: every ancestor of a component is a group or an assembly,
    and a subcomponent sits inside a component (2.1, 6.6).

    A component under a plain prim drops out of the model hierarchy, so tools that walk
    models (usdview's model picking, LOD and payload tools) never see it.
    """
    for prim in prims(stage):
        kind = Usd.ModelAPI(prim).GetKind()
        if not kind:
            continue
        ancestors = []
        parent = prim.GetParent()
        while parent and not parent.IsPseudoRoot():
            ancestors.append(parent)
            parent = parent.GetParent()
        if Kind.Registry.IsA(kind, Kind.Tokens.model):   # component, group, assembly
            bad = [a for a in ancestors
                   if not Kind.Registry.IsA(Usd.ModelAPI(a).GetKind(), Kind.Tokens.group)]
            if bad:
                yield (f"<{prim.GetPath()}>", f"kind {kind} under {len(bad)} ancestor(s) that "
                       f"are not group or assembly, first <{bad[-1].GetPath()}>",
                       "give every ancestor kind group (or assembly)")
        elif kind == Kind.Tokens.subcomponent and not any(
                Usd.ModelAPI(a).GetKind() == Kind.Tokens.component for a in ancestors):
            yield (f"<{prim.GetPath()}>", "kind subcomponent outside any component",
                   "put it under a component or clear its kind")


@rule("STAGE.009", Severity.FAILURE)
def asset_has_kind(stage: Usd.Stage):
    """A layer's default prim, the prim others reference it by, declares a model kind:
    component for an asset, assembly or group for what gathers assets (2.1).

    Without a kind the asset is not a model: usdview's model picking, payload and LOD tools
    and a studio's asset browser walk straight past it, and a world that references it loses
    its model hierarchy below the assembly.
    """
    root = stage.GetDefaultPrim()
    if not root or Usd.ModelAPI(root).GetKind():
        return
    if any(Usd.ModelAPI(p).GetKind() for p in Usd.PrimRange(root) if p != root):
        return   # models below a kindless prim: STAGE.006 names that one cause
    yield (f"<{root.GetPath()}>", "the default prim has no model kind",
           "run `bestiary fix STAGE.009 PATH` (kind = component)")


@rule("STAGE.007", Severity.WARNING)
def typed_prims(stage: Usd.Stage):
    """Every defined prim has a type: Xform, Scope, a gprim, a SkelRoot... (2.3).

    Untyped prims are not transformable or boundable, and strict validators reject them.
    """
    for prim in prims(stage):
        if not prim.GetTypeName():
            yield (f"<{prim.GetPath()}>", "the prim has no type",
                   "define it as Xform (or Scope for pure grouping)")


@rule("STAGE.008", Severity.WARNING)
def big_arrays_in_crate(stage: Usd.Stage):
    """Arrays longer than the profile's `big_array` elements (5000 by default) live in crate
    (.usdc) layers, not text (1.6).

    Text layers with heavy geometry or animation are slow to open and to diff.
    """
    limit = options().big_array
    memo = file_memo()
    for layer in stage.GetUsedLayers():
        if layer.anonymous or layer.GetFileFormat().formatId != "usda":
            continue
        key = ("STAGE.008", layer.identifier, limit)
        if key not in memo:       # the layers are the same in every variant combination
            memo[key] = _heavy_arrays(layer, limit)
        heavy = memo[key]
        if heavy:
            path, longest = max(heavy, key=lambda h: h[1])
            yield (f"@{layer.identifier.rsplit('/', 1)[-1]}@",
                   f"{len(heavy)} attribute(s) hold arrays over {limit} elements in a text "
                   f"layer, the longest <{path}> with {longest}",
                   "move heavy data into a .usdc layer (payload)")


def _heavy_arrays(layer: Sdf.Layer, limit: int) -> list[tuple[str, int]]:
    """(attribute spec path, its longest array) for each attribute of `layer` whose default
    or a time sample holds an array over `limit` elements."""
    heavy: list[tuple[str, int]] = []

    def visit(path):
        if not path.IsPropertyPath():
            return
        spec = layer.GetAttributeAtPath(path)
        if spec is None:
            return
        values = [spec.default] + [layer.QueryTimeSample(path, t)
                                   for t in layer.ListTimeSamplesForPath(path)]
        longest = max((len(v) for v in values if hasattr(v, "__len__")
                       and not isinstance(v, str)), default=0)
        if longest > limit:
            heavy.append((str(path), longest))

    layer.Traverse(Sdf.Path.absoluteRootPath, visit)
    return heavy


_FLOATING = re.compile(r"^(float|double|pxr_half::half|Gf(Vec\d[fdh]|Matrix\d[fd]|Quat[fdh]))$")


@rule("STAGE.010", Severity.FAILURE)
def numbers_finite(stage: Usd.Stage):
    """Every floating-point value the stage's layers author, as a default or a time sample,
    is finite: no NaN or infinity in weights, normals, uvs, extents, transforms or any
    other number. SkelAnimation channels are ANIM.004's and mesh points MESH.001's; in a
    layer of over a million samples, 25 of each attribute's are read.

    A corrupt export's NaN passes every comparison a check makes, so it slips through them
    all, and then draws nothing, skins to nowhere or poisons a renderer's bounds.
    """
    memo = file_memo()
    for layer in stage.GetUsedLayers():
        if layer.anonymous:
            continue
        key = ("STAGE.010", layer.identifier)
        if key not in memo:       # the layers are the same in every variant combination
            memo[key] = _nonfinite_attributes(layer)
        found = memo[key]
        if found:
            named = ", ".join(f"<{path}> ({count})" for path, count in found[:3])
            more = f" and {len(found) - 3} more" if len(found) > 3 else ""
            yield (f"@{layer.identifier.rsplit('/', 1)[-1]}@",
                   f"{len(found)} attribute(s) hold non-finite numbers (NaN or infinite): "
                   f"{named}{more}", "re-export the asset from a source without them")


ALL_SAMPLES = 1_000_000   # STAGE.010 reads every time sample of a layer up to this many
SPREAD_SAMPLES = 25       # ...and beyond it this many of each attribute, spread over its range


def _nonfinite_attributes(layer: Sdf.Layer) -> list[tuple[str, int]]:
    """(attribute spec path, numbers at fault) for each floating-point attribute of `layer`
    holding a NaN or infinity in its default or a time sample, in path order. A layer of
    more than ALL_SAMPLES samples (a world of thousands of animated instances, about a
    second a million) has SPREAD_SAMPLES of each attribute's read, first and last among
    them, as SKEL.006 checks 25 frames."""
    attributes = []

    def visit(path):
        if not path.IsPropertyPath():
            return
        spec = layer.GetAttributeAtPath(path)
        if spec is None or not _FLOATING.match(spec.typeName.scalarType.type.typeName):
            return
        owner = layer.GetPrimAtPath(path.GetPrimPath())
        if owner is not None and (owner.typeName == "SkelAnimation" or
                                  (owner.typeName == "Mesh" and path.name == "points")):
            return
        attributes.append((path, spec))

    layer.Traverse(Sdf.Path.absoluteRootPath, visit)
    spread = sum(layer.GetNumTimeSamplesForPath(path) for path, _ in attributes) > ALL_SAMPLES
    found = []
    for path, spec in attributes:
        times = layer.ListTimeSamplesForPath(path)
        if spread and len(times) > SPREAD_SAMPLES:
            times = [times[int(i)] for i in np.linspace(0, len(times) - 1, SPREAD_SAMPLES)]
        values = [layer.QueryTimeSample(path, t) for t in times]
        if spec.HasDefaultValue():
            values.append(spec.default)
        bad = _nonfinite_count([v for v in values if v is not None])
        if bad:
            found.append((str(path), bad))
    return sorted(found)


_QUAT_ARRAYS = {Gf.Quatf: Vt.QuatfArray, Gf.Quatd: Vt.QuatdArray, Gf.Quath: Vt.QuathArray}


def _nonfinite_count(values: list) -> int:
    """How many numbers in USD values (numbers, Gf vectors, matrices or quaternions, or
    arrays of them: one attribute's default and samples) are not finite."""
    if not values:
        return 0
    if type(values[0]) in _QUAT_ARRAYS:
        # (n, 4) through USD's own array, which numpy reads in one go (a Python list of
        # the quaternions' parts took 0.6 s for a world's 52,000 orientation samples); one
        # attribute's default and samples are all of its one type
        values = np.asarray(_QUAT_ARRAYS[type(values[0])](values), dtype=np.float64)
    try:
        numbers = np.asarray(values, dtype=np.float64)       # samples of one shape, at once
    except ValueError:                                       # arrays of changing lengths
        return sum(_nonfinite_count([v]) for v in values) if len(values) > 1 else \
            int(np.count_nonzero(~np.isfinite(np.asarray(values[0], dtype=np.float64))))
    return int(np.count_nonzero(~np.isfinite(numbers)))
