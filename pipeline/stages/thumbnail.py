"""thumbnail stage (optional): a picture of the staged asset where USD asset browsers look
for one, rendered with Mitsuba 3 (the render extra). Not in the default stage list; add it
after `asset` and before `validate`:

    bestiary build lizard.toml --set 'stages=["genome", "skeleton", "mesh", "smooth", "eyes",
        "uv", "texture", "rig", "animate", "asset", "thumbnail", "validate"]'

The picture follows Omniverse's convention, `.thumbs/256x256/<name>.usda.png` beside the
asset, and is published with it (it is part of the version's digest and file list).
"""

from __future__ import annotations

from dataclasses import dataclass

from bestiary.registry import register_stage


@dataclass(frozen=True, kw_only=True)
class ThumbnailConfig:
    spp: int = 16            # samples per pixel of the 256^2 picture


@register_stage(name="thumbnail", config=ThumbnailConfig, requires=("asset",),
                provides=("thumbnail",))
def thumbnail(ctx, cfg: ThumbnailConfig) -> None:
    """Render the staged asset's default look from a 3/4 view into .thumbs/256x256/."""
    from bestiary.adapters import require
    from bestiary.render import render_thumbnail, thumbnail_path

    require("mitsuba", "thumbnail", "render")     # before any work: exit 2 with the pip line
    interface = ctx.artifacts["asset"].interface
    relative = thumbnail_path(interface)
    render_thumbnail(ctx.staging_dir / interface, ctx.output_path(relative), spp=cfg.spp)
    ctx.artifacts["thumbnail"] = relative
    ctx.summary = f"{relative} at {cfg.spp} samples per pixel"
