"""eyes stage: a pair of eyeballs on every head, and their iris texture.

The eyes are meshes of their own (geometry/eyes.py), set into the smoothed skin and later
bound rigidly to their head joint, with a wet material of their own (`Looks/Eye`) in every
look. The iris is one small sRGB PNG, `textures/<name>_eye_basecolor.png`.
"""

from __future__ import annotations

from dataclasses import dataclass

from bestiary.cache import allow_artifact_type
from bestiary.geometry.eyes import Eye
from bestiary.registry import register_stage

allow_artifact_type(Eye)


@dataclass(frozen=True, kw_only=True)
class EyesConfig:
    size: float = 0.21         # eyeball radius, as a share of the head joint's radius
    iris: str = "auto"         # auto | amber | gold | brown | dark | green | blue
    pupil: str = "auto"        # auto | round | slit | bar | compound
    resolution: int = 128      # iris texture, texels per side


@dataclass(frozen=True)
class EyeSet:
    """The eyes of one creature: eyes (Eye, ...) and the iris map's path relative to the
    creature folder ("" when the creature has no head)."""

    eyes: tuple
    texture: str
    pupil: str = ""          # the pupil painted (surface/irises.py PUPILS, or compound)
    iris: tuple = ()         # its iris colour, sRGB


allow_artifact_type(EyeSet)


@register_stage(name="eyes", config=EyesConfig, requires=("skeleton", "mesh"),
                provides=("eyes",), uses=("lods", "genome_doc"))
def eyes(ctx, cfg: EyesConfig) -> None:
    """Place two eyes on every head of the finest skin and paint their iris and pupil.

    The pupil is the config's `pupil`; with "auto", compound on heads with mandibles, else
    the body plan's `pupil`, else one drawn from the seed. The iris colour likewise: the
    config's `iris`, else the body plan's `iris`, else the seed's."""
    from bestiary.adapters.images import write_png
    from bestiary.geometry.eyes import place_eyes
    from bestiary.geometry.surface.irises import (
        COMPOUND,
        choose_iris,
        choose_pupil,
        eye_texture,
    )

    skin = (ctx.artifacts.get("lods") or (ctx.artifacts["mesh"],))[0]
    if skin.subdivision == "catmullClark":
        # set into what is drawn: a cage stands out of its limit surface
        from bestiary.geometry.mesh import Mesh
        from bestiary.geometry.subdivision import catmull_clark

        skin = Mesh(*catmull_clark(skin.points, skin.face_counts, skin.face_indices, 2))
    # the colours are drawn first, so that they do not depend on the number of heads
    iris, pupil = choose_iris(cfg.iris, ctx.rng), choose_pupil(cfg.pupil, ctx.rng)
    placed = tuple(place_eyes(ctx.artifacts["skeleton"], skin, size=cfg.size))
    if not placed:
        ctx.artifacts["eyes"] = EyeSet((), "")
        ctx.summary = "no head: no eyes"
        return
    doc = ctx.artifacts.get("genome_doc")
    if cfg.pupil == "auto" and any(eye.compound for eye in placed):
        pupil = COMPOUND       # a head with mandibles sees through facets
    elif cfg.pupil == "auto" and doc is not None and doc.doc.get("pupil"):
        pupil = doc.doc["pupil"]     # the body plan's own (a cat's slit, a deer's bar)
    if cfg.iris == "auto" and doc is not None and doc.doc.get("iris"):
        iris = choose_iris(doc.doc["iris"], ctx.rng)     # a deer's dark eye, a lizard's gold
    relative = f"textures/{ctx.name}_eye_basecolor.png"
    write_png(ctx.output_path(relative), eye_texture(cfg.resolution, iris, pupil, ctx.rng),
              colour_space="sRGB", stage="eyes")
    ctx.artifacts["eyes"] = EyeSet(placed, relative, pupil, tuple(iris))
    ctx.summary = (f"{len(placed)} eyes on {len(placed) // 2} heads, "
                   + ("compound" if pupil == COMPOUND else f"{pupil} pupils") +
                   f", {cfg.resolution}x{cfg.resolution} iris")
