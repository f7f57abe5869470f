"""WORLD rules: assemblies of creatures on a terrain (usd-conventions section 6)."""

from __future__ import annotations

import numpy as np
from pxr import Kind, Usd, UsdGeom, UsdSkel

from pipeline.validators.base import Severity, options, rule


def _world(stage: Usd.Stage):
    root = stage.GetDefaultPrim()
    if root and Usd.ModelAPI(root).GetKind() == Kind.Tokens.assembly:
        return root
    return None


def _creatures(world: Usd.Prim):
    group = world.GetChild("Creatures")
    return list(group.GetChildren()) if group else []


def _terrain_points(world: Usd.Prim) -> np.ndarray | None:
    terrain = world.GetChild("Terrain")
    if not terrain:
        return None
    for prim in Usd.PrimRange(terrain, Usd.TraverseInstanceProxies(Usd.PrimDefaultPredicate)):
        if prim.IsA(UsdGeom.Mesh):
            xf = np.array(UsdGeom.Xformable(prim).ComputeLocalToWorldTransform(
                Usd.TimeCode.Default()))
            points = np.asarray(UsdGeom.Mesh(prim).GetPointsAttr().Get(), dtype=np.float64)
            return np.c_[points, np.ones(len(points))] @ xf
    return None


@rule("WORLD.001", Severity.FAILURE)
def creatures_on_the_ground(stage: Usd.Stage):
    """Every creature stands on the terrain at every frame: the bottom of its bound lies
    between the lowest ground under its footprint (less a quarter of its height, which the
    SkelRoot extent's padding may take) and the highest ground under it plus the profile's
    `ground_tolerance` (0.05 m)."""
    world = _world(stage)
    ground = _terrain_points(world) if world else None
    if ground is None:
        return
    tol = options().ground_tolerance
    start, end = stage.GetStartTimeCode(), stage.GetEndTimeCode()
    frames = sorted({start, 0.5 * (start + end), end}) if stage.HasAuthoredTimeCodeRange() \
        else [Usd.TimeCode.Default()]
    for prim in _creatures(world):
        cache = [UsdGeom.BBoxCache(Usd.TimeCode(t), [UsdGeom.Tokens.default_]) for t in frames]
        bad = []
        for t, bbox in zip(frames, cache, strict=True):
            box = bbox.ComputeWorldBound(prim).ComputeAlignedRange()
            if box.IsEmpty():
                continue
            lo, hi = np.array(box.GetMin()), np.array(box.GetMax())
            under = ground[(ground[:, 0] >= lo[0]) & (ground[:, 0] <= hi[0]) &
                           (ground[:, 2] >= lo[2]) & (ground[:, 2] <= hi[2]), 1]
            if not len(under):
                centre = 0.5 * (lo + hi)
                near = np.argmin(np.linalg.norm(ground[:, [0, 2]] - centre[[0, 2]], axis=1))
                under = ground[[near], 1]
            height = hi[1] - lo[1]
            if lo[1] > under.max() + tol or lo[1] < under.min() - 0.25 * height - tol:
                bad.append((t, lo[1] - under.max()))
        if bad:
            t, gap = bad[0]
            yield (f"<{prim.GetPath()}>", f"off the ground on {len(bad)} of {len(frames)} "
                   f"checked frames (at {t:g} its bottom is {gap:+.3f} m from the ground)",
                   "place it with the terrain's height under its footprint")


@rule("WORLD.002", Severity.WARNING)
def prototype_count(stage: Usd.Stage):
    """Instancing stays shared: at most the profile's `max_prototypes` (64) prototypes.

    Every distinct set of instance-affecting opinions (variant selections, overrides under an
    instance) makes a new prototype and costs memory like a separate asset.
    """
    if not _world(stage):
        return
    count = len(stage.GetPrototypes())
    if count > options().max_prototypes:
        yield (f"<{stage.GetDefaultPrim().GetPath()}>", f"{count} instance prototypes, over "
               f"{options().max_prototypes}", "share variant selections across instances")


@rule("WORLD.003", Severity.FAILURE)
def creature_references_resolve(stage: Usd.Stage):
    """Every creature in the world resolves to a creature asset: its reference composes into
    a typed SkelRoot (or model) with children."""
    world = _world(stage)
    if not world:
        return
    for prim in _creatures(world):
        arcs = prim.GetPrimStack()
        has_reference = any(spec.referenceList.GetAddedOrExplicitItems() or
                            spec.referenceList.prependedItems for spec in arcs)
        resolved = prim.IsA(UsdSkel.Root) or (prim.GetTypeName() and prim.GetChildren()
                                              if not prim.IsInstance() else
                                              prim.GetPrototype().GetChildren())
        if not has_reference or not resolved:
            yield (f"<{prim.GetPath()}>", "the creature does not resolve to an asset"
                   + ("" if has_reference else " (no reference)"),
                   "reference ../creatures/<name>/<name>.usda and build it")
