"""asset stage: author the creature's USD layers (interface + payload)."""

from dataclasses import dataclass

from bestiary.registry import register_stage


@dataclass(frozen=True, kw_only=True)
class AssetConfig:
    up_axis: str = "Y"         # stage up axis; bestiary generates Y-up geometry
    asset_version: str = "1"   # assetInfo version


@register_stage(name="asset", config=AssetConfig, requires=("skeleton",), provides=("asset",),
                uses=("mesh", "lods", "weights", "animations", "uv", "looks", "eyes"))
def asset(ctx, cfg: AssetConfig) -> None:
    """Write <name>.usda (interface) and <name>_payload.usdc (contents) to the staging folder."""
    from bestiary.usd.creature import CreatureData, creature_files, write_creature

    names = creature_files(ctx.name)
    for relative in (names.payload, names.interface):
        ctx.output_path(relative)
    lods = ctx.artifacts.get("lods") or ((ctx.artifacts["mesh"],) if "mesh" in ctx.artifacts
                                         else ())
    hue = float(ctx.rng.uniform(0.05, 0.15))  # earthy: a seeded hue between red and yellow
    weights = tuple((w.joint_indices, w.joint_weights) for w in ctx.artifacts.get("weights", ()))
    clips = tuple(ctx.artifacts.get("animations", ()))
    atlas = ctx.artifacts.get("uv")
    looks = tuple((look.name, look.files) for look in ctx.artifacts.get("looks", ()))
    eyes = ctx.artifacts.get("eyes")
    data = CreatureData(skeleton=ctx.artifacts["skeleton"], lods=tuple(lods),
                        display_color=_earthy(hue), weights=weights, clips=clips,
                        fps=clips[0].fps if clips else 24.0,
                        atlas=(atlas.values, atlas.indices) if atlas is not None else None,
                        lod_atlases=atlas.lods if atlas is not None else (),
                        looks=looks, eyes=eyes.eyes if eyes else (),
                        eye_texture=eyes.texture if eyes else "")
    files = write_creature(ctx.staging_dir, ctx.name, data, ctx.provenance,
                           up_axis=cfg.up_axis, asset_version=cfg.asset_version)
    ctx.artifacts["asset"] = files
    ctx.summary = f"{files.interface}, {files.payload}"


def _earthy(hue: float) -> tuple[float, float, float]:
    """A muted linear-RGB colour of the given hue (0..1), for the displayColor fallback."""
    import colorsys

    return tuple(round(c, 4) for c in colorsys.hsv_to_rgb(hue, 0.45, 0.55))
