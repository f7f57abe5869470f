"""asset stage: author the creature's USD layers (interface + payload)."""

from dataclasses import dataclass

from pipeline.registry import register_stage


@dataclass(frozen=True, kw_only=True)
class AssetConfig:
    up_axis: str = "Y"         # stage up axis; bestiary generates Y-up geometry
    asset_version: str = "1"   # assetInfo version


@register_stage(name="asset", config=AssetConfig, requires=("skeleton",), provides=("asset",))
def asset(ctx, cfg: AssetConfig) -> None:
    """Write <name>.usda (interface) and <name>_payload.usdc (contents) to the staging folder."""
    from pipeline.usd.creature import creature_files, write_creature

    names = creature_files(ctx.name)
    for relative in (names.payload, names.interface):
        ctx.output_path(relative)
    files = write_creature(ctx.staging_dir, ctx.name, ctx.artifacts["skeleton"], ctx.provenance,
                           up_axis=cfg.up_axis, asset_version=cfg.asset_version)
    ctx.artifacts["asset"] = files
    ctx.summary = f"{files.interface}, {files.payload}"
