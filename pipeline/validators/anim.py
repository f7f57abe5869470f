"""ANIM rules: SkelAnimations complete, matching, finite and looping (3.4)."""

from __future__ import annotations

import numpy as np
from pxr import Tf, Usd, UsdSkel

from bestiary.validators.base import Severity, file_memo, options, prims, rule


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


def _channels(stage: Usd.Stage):
    """(animation, attribute) for the translations, rotations and scales of every
    SkelAnimation, each channel whose samples (and joints) come from a layer spec not seen
    yet: an instance's own clip authors its rotations and reads its translations and scales
    from its species' clip, which are checked once."""
    seen = set()
    for anim in _animations(stage):
        joints = _source(anim.GetJointsAttr())
        for attr in (anim.GetTranslationsAttr(), anim.GetRotationsAttr(), anim.GetScalesAttr()):
            key = (_source(attr), joints)
            if key in seen and None not in key:
                continue
            seen.add(key)
            yield anim, attr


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
    for anim, attr in _channels(stage):
        # an asset's other variant combinations read the same channels from the same specs
        sources = (_source(attr), _source(anim.GetJointsAttr()))
        yield from _kept(("ANIM.002", str(attr.GetPath()), sources), sources,
                         lambda anim=anim, attr=attr: _channel_findings(anim, attr))


def _kept(key: tuple, sources: tuple, found) -> list:
    """The findings found() yields, kept in the file's memo (base.file_memo) under `key` for
    its other variant combinations where every one of `sources` (the specs they read) is
    known; made anew where one is not (None)."""
    if None in sources:
        return list(found())
    memo = file_memo()
    if key not in memo:
        memo[key] = list(found())
    return memo[key]


def _channel_findings(anim: UsdSkel.Animation, attr: Usd.Attribute):
    """ANIM.002's findings for one channel of `anim`."""
    joints = len(anim.GetJointsAttr().Get() or [])
    site = f"<{attr.GetPath()}>"
    if not attr.HasAuthoredValue():
        yield (site, "not authored", "author all three channels")
        return
    times = attr.GetTimeSamples() or [Usd.TimeCode.Default()]
    wrong = [t for t in times if len(attr.Get(t) or []) != joints]
    if wrong:
        yield (site, f"{len(wrong)} of {len(times)} samples do not have {joints} "
               f"entries (first has {len(attr.Get(wrong[0]) or [])})",
               "author one entry per joint")


@rule("ANIM.003", Severity.FAILURE)
def cycle_loops(stage: Usd.Stage):
    """An animation marked as a cycle (customData bestiary.cycleFrames = n) loops: it holds
    a whole number of n-frame cycles, every channel (translations, rotations, scales) repeats
    every n frames, and played round, its last pose leads into its first no further than
    one frame leads into the next (a single baked cycle is checked by that step alone).

    A clip that claims to loop but does not pops once per cycle in every player that loops
    it (a world's instances, a game engine's state machine). Third-party animations carry no
    cycleFrames: a profile with `loop_unmarked = true` (configs/validation/third_party.toml)
    treats each of them as one cycle over its authored range, so only the wrap is checked."""
    loop_unmarked = options().loop_unmarked
    for anim in _animations(stage):
        data = anim.GetPrim().GetCustomDataByKey("bestiary") or {}
        cycle = int(data.get("cycleFrames", 0) or 0)
        if cycle <= 0 and loop_unmarked:
            cycle = -1                  # one cycle over however many frames it holds
        # an asset's other variant combinations play the same clips from the same specs
        sources = tuple(_source(attr) for attr in (anim.GetTranslationsAttr(),
                                                   anim.GetRotationsAttr(), anim.GetScalesAttr()))
        yield from _kept(("ANIM.003", str(anim.GetPath()), cycle, sources), sources,
                         lambda anim=anim, cycle=cycle: _cycle_findings(anim, cycle))


def _cycle_findings(anim: UsdSkel.Animation, cycle: int):
    """ANIM.003's findings for one animation marked a `cycle`-frame cycle (0: not; -1: taken
    for one cycle over its authored frames, the profile's loop_unmarked)."""
    times = anim.GetRotationsAttr().GetTimeSamples()
    if cycle == 0 or len(times) < 2:
        return
    site = f"<{anim.GetPath()}>"
    fix = "bake whole cycles, or clear cycleFrames"
    marked = f"marked a {cycle}-frame cycle"
    if cycle < 0:
        cycle = len(times)
        marked = f"taken for a loop over its {cycle} authored frames (loop_unmarked)"
        fix = "key its last pose to lead into its first, or drop loop_unmarked for it"
    if len(times) % cycle:
        yield (site, f"{marked} but holds {len(times)} frames, "
               f"{len(times) / cycle:.3g} cycles: looped, it jumps", fix)
        return
    channels = [_samples(attr, times) for attr in (anim.GetTranslationsAttr(),
                                                   anim.GetRotationsAttr(),
                                                   anim.GetScalesAttr())]
    channels = [c for c in channels if c is not None]
    broken, worst = 0, 0.0
    for values in channels:          # (f, j, c): the pose one cycle on is the same
        gaps = _pose_gap(values[cycle:], values[:-cycle]) if len(values) > cycle else []
        broken += int(np.count_nonzero(np.asarray(gaps) > 1e-4))
        worst = max([worst, *gaps])
    if broken:
        yield (site, f"{marked} but {broken} samples differ from the "
               f"sample one cycle later (by up to {worst:.3g})", fix)
        return
    for values in channels:          # played round: last -> first is one more step
        steps = _pose_gap(values[1:], values[:-1])
        wrap = float(_pose_gap(values[:1], values[-1:])[0])
        if wrap > 2.0 * max(steps, default=0.0) + 1e-4:
            yield (site, f"{marked} but its last pose does not lead "
                   f"into its first: the wrap moves {wrap:.3g}, the largest frame step "
                   f"{max(steps, default=0.0):.3g}", fix)
            break


def _samples(attr: Usd.Attribute, times: list[float]) -> np.ndarray | None:
    """(f, j, c) float64 samples of an array attribute at `times`, or None when any is
    missing or ragged (ANIM.002 reports those)."""
    values = [attr.Get(t) for t in times]
    if any(v is None for v in values) or len({len(v) for v in values}) != 1:
        return None
    return np.array([np.asarray(v, dtype=np.float64).reshape(len(v), -1) for v in values])


def _pose_gap(a: np.ndarray, b: np.ndarray) -> list[float]:
    """Per frame, the largest difference between poses a and b (f, j, c); for quaternions
    (c = 4) q and -q are one rotation, so per joint the nearer of the two counts."""
    diff = np.abs(a - b)
    if a.shape[-1] == 4:
        flipped = np.abs(a + b)
        nearer = diff.max(axis=-1) <= flipped.max(axis=-1)
        diff = np.where(nearer[..., None], diff, flipped)
    if not diff.size:
        return [0.0] * len(diff)
    return diff.reshape(len(diff), -1).max(axis=1).tolist()   # one pass, not one per frame


@rule("ANIM.004", Severity.FAILURE)
def channels_finite(stage: Usd.Stage):
    """No NaN or infinity in translations, rotations or scales on any sample; rotations are
    unit quaternions and no scale is zero.

    UsdSkel builds each joint's matrix from its quaternion as it is: one of length 2 scales
    the limb fourfold, and a zero scale folds every point the joint moves onto one spot.
    """
    memo = file_memo()
    for _, attr in _channels(stage):
        source = _source(attr)
        if source is None:
            found = _faulty_samples(attr)
        else:
            if ("ANIM.004", source) not in memo:
                memo["ANIM.004", source] = _faulty_samples(attr)
            found = memo["ANIM.004", source]
        for bad, times, what in found:
            yield (f"<{attr.GetPath()}>", f"{bad} of {times} samples {what}",
                   "re-bake the animation")


UNIT_TOLERANCE = 1e-3   # |q| - 1 a quaternion may be off by (half precision keeps 1e-3)


def _count(rows, test, width: int) -> int:
    """How many samples `test` ((samples, n) -> (samples,) bool) flags: rows stacked as one
    array, or a list of rows of changing lengths (`width` divides a whole row)."""
    if not isinstance(rows, list):
        return int(np.count_nonzero(test(rows))) if rows.size else 0
    return sum(bool(test(r[None])[0]) for r in rows if r.size and r.size % width == 0)


def _faulty_samples(attr: Usd.Attribute) -> list[tuple[int, int, str]]:
    """(samples at fault, samples, what is wrong) for a channel: NaN or infinity; then, for
    rotations, quaternions off unit length, and for scales, a zero component. The samples
    are read once, stacked into one array where they are all alike."""
    times = attr.GetTimeSamples() or [Usd.TimeCode.Default()]
    values = [np.asarray(v) for v in map(attr.Get, times) if v is not None]
    if not values:
        return []
    if len({v.shape for v in values}) == 1 and values[0].dtype.kind == "f":
        rows = np.stack(values).astype(np.float64).reshape(len(values), -1)
    else:
        rows = [v.astype(np.float64).ravel() for v in values]
    finite = np.array([np.isfinite(r).all() for r in rows]) if isinstance(rows, list) else \
        np.isfinite(rows).all(axis=1)
    if not finite.all():
        return [(int(np.count_nonzero(~finite)), len(times), "hold NaN or infinity")]
    name = attr.GetName()
    if name == "rotations" and not all(v.ndim == 2 and v.shape[1] == 4 for v in values):
        return []     # not quaternions: usdValidation:AttributeTypeMismatch names it
    if name == "rotations":
        def off_unit(r):          # (samples, 4k) -> (samples,) a quaternion off unit length
            return np.any(np.abs(np.linalg.norm(r.reshape(len(r), -1, 4), axis=2) - 1)
                          > UNIT_TOLERANCE, axis=1)
        off = _count(rows, off_unit, 4)
        return [(off, len(times), "hold quaternions that are not of unit length")] if off else []
    if name == "scales":
        flat = _count(rows, lambda r: np.any(np.abs(r) < 1e-6, axis=1), 1)
        return [(flat, len(times), "hold a zero scale")] if flat else []
    return []
