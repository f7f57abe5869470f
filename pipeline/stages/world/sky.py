"""sky stage: the shot's light and cameras. A procedural lat-long sky (sky.png) on a dome
light, a sun 30-45 degrees up, an establishing camera at eye height that sees the horizon,
and a camera that follows a running creature; all in sky.usdc, which world.usda sublayers.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from bestiary.geometry.motion.clips import STANDING
from bestiary.progress import phase
from bestiary.registry import register_stage

SKY_LAYER = "sky.usdc"
SKY_TEXTURE = "sky.png"
FAR_CLIP = 40000.0     # metres: past the far landscape's edge from anywhere on it


@dataclass(frozen=True, kw_only=True)
class SkyConfig:
    """[sky]: the sun, the sky dome and the cameras."""

    sun_elevation: float = 38.0      # degrees above the horizon
    sun_azimuth: float = 60.0        # degrees about +Y from +Z towards +X (behind the
                                     # establishing camera, to its right)
    sun_intensity: float = 3.0       # the distant light's intensity
    dome_intensity: float = 1.0      # the sky dome's intensity
    resolution: int = 1024           # texels across the lat-long sky (height: half)
    eye_height: float = 1.7          # metres: the establishing camera above the ground
    focal_length: float = 20.0       # mm on a 36 mm sensor: the establishing camera's lens
    follow_distance: float = 3.0     # metres the follow camera trails beyond 2 body lengths


@register_stage(name="sky", config=SkyConfig,
                requires=("shot", "terrain", "species", "instances"), provides=("sky",),
                scope="world")
def sky(ctx, cfg: SkyConfig) -> None:
    """Bake the sky texture and write sky.usdc: the dome and the sun, an establishing camera
    and one that follows a creature. Provides the layer's name."""
    from bestiary.adapters.images import write_png
    from bestiary.geometry.surface.patterns import to_srgb
    from bestiary.geometry.world.sky import direction, sky_radiance
    from bestiary.usd.sky import write_sky

    shot, field = ctx.artifacts["shot"], ctx.artifacts["terrain"]
    sun = direction(cfg.sun_azimuth, cfg.sun_elevation)
    with phase(f"world: sky {cfg.resolution}x{cfg.resolution // 2} and cameras"):
        # 8-bit sRGB is enough for a sky this smooth; its brightest glow stays under 1
        radiance = np.clip(sky_radiance(cfg.resolution, sun), 0.0, 1.0)
        write_png(ctx.output_path(SKY_TEXTURE), to_srgb(radiance), colour_space="sRGB",
                  stage="sky")
        cameras = {"Establishing": {"focal": cfg.focal_length,
                                    "matrices": establishing(field, cfg.eye_height)}}
        follow = follow_camera(field, ctx.artifacts["instances"], ctx.artifacts["species"],
                               cfg.follow_distance)
        if follow is not None:
            cameras["Follow"] = {"focal": 35.0, "matrices": follow}
        write_sky(ctx.output_path(SKY_LAYER), shot.provenance, texture=SKY_TEXTURE, sun=sun,
                  sun_intensity=cfg.sun_intensity, dome_intensity=cfg.dome_intensity,
                  cameras=cameras, time_range=(1.0, max(2.0, shot.seconds * shot.fps)),
                  fps=shot.fps, far=FAR_CLIP)
    ctx.artifacts["sky"] = SKY_LAYER
    ctx.summary = (f"sun {cfg.sun_elevation:g} deg up, {len(cameras)} cameras "
                   f"({', '.join(cameras)})")


def establishing(field, eye_height: float) -> np.ndarray:
    """(4, 4) the establishing camera: `eye_height` metres over the ground near the terrain's
    +Z edge, looking across it towards -Z and a little down, so that the crowd fills the
    lower frame and the horizon runs across its upper third."""
    from bestiary.geometry.world.sky import look_at

    z = 0.42 * field.size
    ground = float(field.height_at(np.array([0.0]), np.array([z]))[0])
    eye = np.array([0.0, ground + eye_height, z])
    reach = field.size
    target = eye + np.array([0.0, -np.tan(np.radians(4.0)) * reach, -reach])
    return look_at(eye, target)


def follow_camera(field, instances: list[dict], info: dict, distance: float
                  ) -> np.ndarray | None:
    """(f, 4, 4) a camera trailing the running or walking creature that travels furthest nearest the
    middle of the terrain, `distance` metres plus two of its body lengths behind it and
    above the ground by 1.6 m plus half a body length; None when no creature runs."""
    from bestiary.geometry.world.sky import follow_path, look_at

    best, best_score, body = None, -np.inf, 1.0
    for row in instances:
        motion = row.get("motion")
        if not motion or "translations" not in motion or motion.get("clip") in STANDING:
            continue
        path = np.asarray(motion["translations"], dtype=np.float64)
        travel = float(np.linalg.norm(path[-1, [0, 2]] - path[0, [0, 2]]))
        score = travel - 0.2 * float(np.linalg.norm(path[len(path) // 2, [0, 2]]))
        if travel > 1.0 and score > best_score:
            forward, backward, _ = info[row["species"]]["footprint"]
            best, best_score, body = path, score, (forward - backward) * float(row["scale"])
    if best is None:
        return None
    eyes, targets = follow_path(best, field.height_at, back=distance + 2.0 * body,
                                up=1.6 + 0.5 * body)
    targets = targets + np.array([0.0, 0.3 * body, 0.0])
    return np.stack([look_at(e, t) for e, t in zip(eyes, targets, strict=True)])
