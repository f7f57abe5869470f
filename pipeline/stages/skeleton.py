"""skeleton stage: world-space joints, bone frames and chain filling."""

from dataclasses import dataclass

from bestiary.geometry.skeleton import build_skeleton
from bestiary.registry import register_stage


@dataclass(frozen=True, kw_only=True)
class SkeletonConfig:
    fill_spacing: float = 0.5     # filled sphere centres at most this x the smaller radius apart
    max_fill_per_bone: int = 64   # cap on filled spheres per bone


@register_stage(name="skeleton", config=SkeletonConfig, requires=("genome",),
                provides=("skeleton",))
def skeleton(ctx, cfg: SkeletonConfig) -> None:
    """Pose the joint tree: world transforms, frames with a consistent twist, filled chains."""
    skel = build_skeleton(ctx.artifacts["genome"], cfg.fill_spacing, cfg.max_fill_per_bone)
    ctx.artifacts["skeleton"] = skel
    ctx.summary = f"{len(skel)} joints, {len(skel.spheres)} spheres"
