"""ANIM rules: SkelAnimations complete, matching, finite and looping (3.4)."""

from __future__ import annotations

import numpy as np
from pxr import Tf, Usd, UsdSkel

from pipeline.validators.base import Severity, prims, rule


def _animations(stage: Usd.Stage):
    """Every SkelAnimation whose samples come from a layer spec not seen yet: a world refers
    to each species' clip from hundreds of instances and time-shifted phases, all reading
    the same samples, which are checked (and reported) once, at the first prim met."""
    seen = set()
    for prim in prims(stage):
        if not prim.IsA(UsdSkel.Animation):
            continue
        anim = UsdSkel.Animation(prim)
        key = tuple(_source(attr) for attr in (anim.GetTranslationsAttr(),
                                               anim.GetRotationsAttr(), anim.GetScalesAttr(),
                                               anim.GetJointsAttr()))
        if key in seen and None not in key:
            continue
        seen.add(key)
        yield anim


def _source(attr: Usd.Attribute):
    """(layer, spec path) of the strongest opinion of an attribute, or None."""
    stack = attr.GetPropertyStack()
    return (stack[0].layer.identifier, str(stack[0].path)) if stack else None


def _bindings(stage: Usd.Stage):
    """(skeleton, animation) pairs as UsdSkel resolves them (3.11)."""
    pred = Usd.TraverseInstanceProxies(Usd.PrimDefaultPredicate)
    for prim in prims(stage):
        if not prim.IsA(UsdSkel.Root):
            continue
        cache = UsdSkel.Cache()
        try:
            cache.Populate(UsdSkel.Root(prim), pred)
            bindings = cache.ComputeSkelBindings(UsdSkel.Root(prim), pred)
        except Tf.ErrorException:
            continue   # an invalid skeleton: the SKEL rules report it
        for binding in bindings:
            skel = binding.GetSkeleton()
            source = UsdSkel.BindingAPI(prim).GetAnimationSourceRel().GetTargets()
            for target in source:
                anim = UsdSkel.Animation(prim.GetStage().GetPrimAtPath(target))
                if anim:
                    yield skel, anim


@rule("ANIM.001", Severity.FAILURE)
def joints_match_skeleton(stage: Usd.Stage):
    """A SkelAnimation's joints are identical to its Skeleton's, in the same order (3.4).

    Sparse or reordered lists are legal USD, but some players ignore mismatched joints.
    """
    seen = set()
    for skel, anim in _bindings(stage):
        key = (str(skel.GetPath()), str(anim.GetPath()))
        if key in seen:
            continue
        seen.add(key)
        want = list(skel.GetJointsAttr().Get() or [])
        have = list(anim.GetJointsAttr().Get() or [])
        if want != have:
            differ = sum(1 for a, b in zip(want, have, strict=False) if a != b) + \
                abs(len(want) - len(have))
            yield (f"<{anim.GetPath()}>", f"{len(have)} joints against the Skeleton's "
                   f"{len(want)}; {differ} differ from <{skel.GetPath()}>",
                   "author the Skeleton's joints list on the animation")


@rule("ANIM.002", Severity.FAILURE)
def channels_complete(stage: Usd.Stage):
    """translations, rotations and scales are all authored, each with one entry per joint
    on every sample (3.4). Blender needs scales; Hydra has dropped geometry without them."""
    for anim in _animations(stage):
        joints = len(anim.GetJointsAttr().Get() or [])
        for attr in (anim.GetTranslationsAttr(), anim.GetRotationsAttr(),
                     anim.GetScalesAttr()):
            site = f"<{attr.GetPath()}>"
            if not attr.HasAuthoredValue():
                yield (site, "not authored", "author all three channels")
                continue
            times = attr.GetTimeSamples() or [Usd.TimeCode.Default()]
            wrong = [t for t in times if len(attr.Get(t) or []) != joints]
            if wrong:
                yield (site, f"{len(wrong)} of {len(times)} samples do not have {joints} "
                       f"entries (first has {len(attr.Get(wrong[0]) or [])})",
                       "author one entry per joint")


@rule("ANIM.003", Severity.FAILURE)
def cycle_loops(stage: Usd.Stage):
    """An animation marked as a cycle (customData bestiary.cycleFrames = n) repeats every n
    frames: the pose one cycle after any frame equals that frame's."""
    for anim in _animations(stage):
        data = anim.GetPrim().GetCustomDataByKey("bestiary") or {}
        cycle = int(data.get("cycleFrames", 0) or 0)
        attr = anim.GetRotationsAttr()
        times = attr.GetTimeSamples()
        if cycle <= 0 or len(times) <= cycle:
            continue
        broken = 0
        worst = 0.0
        for attr in (anim.GetTranslationsAttr(), anim.GetRotationsAttr()):
            for t in times:
                if t + cycle not in times:
                    break
                a = np.asarray(attr.Get(t), dtype=np.float64)
                b = np.asarray(attr.Get(t + cycle), dtype=np.float64)
                gap = float(np.abs(a - b).max()) if a.size else 0.0
                if gap > 1e-4:
                    broken += 1
                    worst = max(worst, gap)
        if broken:
            yield (f"<{anim.GetPath()}>", f"marked a {cycle}-frame cycle but {broken} samples "
                   f"differ from the sample one cycle later (by up to {worst:.3g})",
                   "bake whole cycles, or clear cycleFrames")


@rule("ANIM.004", Severity.FAILURE)
def channels_finite(stage: Usd.Stage):
    """No NaN or infinity in translations, rotations or scales on any sample."""
    for anim in _animations(stage):
        for attr in (anim.GetTranslationsAttr(), anim.GetRotationsAttr(),
                     anim.GetScalesAttr()):
            bad = 0
            times = attr.GetTimeSamples() or [Usd.TimeCode.Default()]
            for t in times:
                value = attr.Get(t)
                if value is not None and not np.all(np.isfinite(np.asarray(value,
                                                                          dtype=np.float64))):
                    bad += 1
            if bad:
                yield (f"<{attr.GetPath()}>", f"{bad} of {len(times)} samples hold NaN or "
                       f"infinity", "re-bake the animation")
