"""SKEL rules: skeleton data no stock validator checks (usd-conventions section 3)."""

from __future__ import annotations

from pxr import Usd, UsdSkel

from pipeline.validators.base import Severity, rule


def _skeletons(stage: Usd.Stage):
    pred = Usd.TraverseInstanceProxies(Usd.PrimDefaultPredicate)
    for prim in stage.Traverse(pred):
        if prim.IsA(UsdSkel.Skeleton):
            yield UsdSkel.Skeleton(prim)


@rule("SKEL.001", Severity.FAILURE)
def joint_topology(stage: Usd.Stage):
    """Skeleton joints are unique relative paths, parents before children (3.2)."""
    for skel in _skeletons(stage):
        joints = skel.GetJointsAttr().Get() or []
        ok, why = UsdSkel.Topology(joints).Validate()
        if not ok:
            yield (f"<{skel.GetPath()}>", f"joint topology of {len(joints)} joints is invalid: "
                   f"{why}", "list joints parent-first with unique paths")


@rule("SKEL.002", Severity.FAILURE)
def bind_rest_sizes(stage: Usd.Stage):
    """bindTransforms and restTransforms have one entry per joint (3.3)."""
    for skel in _skeletons(stage):
        joints = len(skel.GetJointsAttr().Get() or [])
        for attr in (skel.GetBindTransformsAttr(), skel.GetRestTransformsAttr()):
            count = len(attr.Get() or [])
            if count != joints:
                yield (f"<{attr.GetPath()}>", f"{count} transforms for {joints} joints",
                       "author one transform per joint")
