"""texture stage: bake each look's procedural coat into base colour, normal and roughness
maps over the UV atlas (the bake itself is geometry/surface/coats.py). Maps are 8-bit PNGs written
with OpenImageIO: base colour in sRGB, normal and roughness raw.
"""

from __future__ import annotations

from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass

import numpy as np

from bestiary.errors import ConfigError
from bestiary.registry import register_stage

DEFAULT_LOOKS = ("tiger", "hippo")   # for a genome that names no looks of its own


@dataclass(frozen=True, kw_only=True)
class TextureConfig:
    resolution: int = 1024                       # texels per side (power of two, <= 4096)
    looks: tuple[str, ...] = ()    # presets, one look each, the first the default; empty: the
    # genome's own `looks` (a random plan wears its archetype's), else DEFAULT_LOOKS
    normal_strength: float = 6.0                 # slope of the normal map per unit of height
    write_tx: bool = False                       # also mipmapped .tx for offline renderers
    rd_steps: int = 3000                         # reaction-diffusion iterations on the mesh
    pattern_scale: float = 1.0                   # feature size: stripes, spots, webs, mottles


@dataclass(frozen=True)
class Look:
    """A baked coat, named after its preset: files maps "basecolor" | "normal" | "roughness"
    (and "occlusion" for a fur look) to paths relative to the creature folder."""

    name: str
    files: dict


@register_stage(name="texture", config=TextureConfig,
                requires=("mesh", "uv", "skeleton", "genome_doc"), provides=("looks",))
def texture(ctx, cfg: TextureConfig) -> None:
    """Bake every look of the config into maps beside the asset."""
    from bestiary.adapters import require
    from bestiary.adapters.images import make_tx, write_png
    from bestiary.geometry.surface.coats import bake_looks, threads_for

    atlas = ctx.artifacts.get("uv")
    if atlas is None:
        ctx.artifacts["looks"] = ()
        ctx.summary = "no UVs (a quad-dominant union): no textures"
        return
    # loaded here, not first in the writing threads, and a missing extra is said before the bake
    require("OpenImageIO", "texture", "textures")
    res = cfg.resolution
    if res & (res - 1) or not 64 <= res <= 4096:
        raise ConfigError(f"texture.resolution: {res} is not a power of two in 64..4096")
    mesh, skeleton = ctx.artifacts["mesh"], ctx.artifacts["skeleton"]
    if mesh.subdivision == "catmullClark":
        mesh, atlas = _limit_for_baking(mesh, atlas)
    elif not mesh.is_triangles:
        mesh, atlas = _fanned_for_baking(mesh, atlas)
    doc = ctx.artifacts["genome_doc"].doc
    chosen = cfg.looks or tuple(doc.get("looks", ())) or DEFAULT_LOOKS
    palettes = look_palettes(doc, chosen, ctx.rng)
    maps = bake_looks(mesh, atlas, skeleton, palettes, ctx.rng, resolution=res, looks=chosen,
                      normal_strength=cfg.normal_strength, rd_steps=cfg.rd_steps,
                      pattern_scale=cfg.pattern_scale,
                      skull=doc.get("skull") if ctx.artifacts["genome_doc"].format == "bodyplan"
                      else None)
    looks, writes = [], []
    for name, images in maps.items():
        files = {}
        for kind, (image, space) in images.items():
            relative = f"textures/{ctx.name}_{name}_{kind}.png"
            writes.append((ctx.output_path(relative), image, space))
            files[kind] = relative
        looks.append(Look(name, files))

    def write(job) -> None:
        path, image, space = job
        write_png(path, image, colour_space=space)
        if cfg.write_tx:
            make_tx(path, path.with_suffix(".tx"))

    # OpenImageIO's encoders release the GIL: the maps compress side by side
    with ThreadPoolExecutor(max_workers=threads_for(len(writes))) as pool:
        list(pool.map(write, writes))
    ctx.artifacts["looks"] = tuple(looks)
    ctx.summary = f"{len(looks)} looks ({', '.join(chosen)}) at {res}x{res}"


def _limit_for_baking(cage, atlas):
    """A cage's coat is baked on what a renderer draws: the cage refined twice with its st
    carried linearly in each face (faceVaryingLinearInterpolation "all"), as triangles with
    their own corner uvs. Returns that Mesh and an Atlas over its triangles."""
    from bestiary.geometry.mesh import Mesh
    from bestiary.geometry.surface.polygon_uv import refined_bake_mesh
    from bestiary.stages.uv import Atlas

    points, triangles, corner_uv = refined_bake_mesh(cage.points, cage.face_counts,
                                                     cage.face_indices, atlas.values,
                                                     atlas.indices)
    return (Mesh.from_triangles(points, triangles),
            Atlas(corner_uv.reshape(-1, 2), np.arange(3 * len(triangles)), atlas.stats))


def _fanned_for_baking(polygons, atlas):
    """A polygon mesh drawn as it is (a quad-dominant union) is baked on its fan
    triangulation, each triangle corner reading its polygon corner's uv."""
    from bestiary.geometry.mesh import Mesh
    from bestiary.geometry.surface.polygon_uv import corners_of_triangles
    from bestiary.stages.uv import Atlas

    corners = corners_of_triangles(polygons.face_counts)
    return (Mesh.from_triangles(polygons.points, polygons.triangles()),
            Atlas(atlas.values, atlas.indices[corners].reshape(-1), atlas.stats))


def look_palettes(doc: dict, looks: tuple[str, ...], rng: np.random.Generator) -> dict:
    """{look: palette}: the genome's `palette` colours where it gives them, the rest drawn
    from that animal's colour range (patterns.palette_for). Each look draws from a stream
    of its own (one draw from `rng`, then the look's name), so a look's colours do not
    depend on which other looks are baked with it."""
    import zlib

    from bestiary.geometry.surface.patterns import palette_for

    given = doc.get("palette", {})
    seed = int(rng.integers(2**63))
    return {look: palette_for(look, given, np.random.default_rng([seed, zlib.crc32(look.encode())]))
            for look in looks}
