"""population stage: where each creature stands (Poisson-disk placement on the ground the
slope and altitude masks allow) and, with motion "run", its path across the terrain on every
frame of the shot.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass

import numpy as np

from bestiary.geometry.terrain import Heightfield
from bestiary.progress import phase
from bestiary.registry import register_stage

log = logging.getLogger(__name__)


@dataclass(frozen=True, kw_only=True)
class PopulationConfig:
    """[population]: how many creatures, where, and how they move."""

    count: int = 100                 # creatures, the species taking turns
    spacing: float = 1.5             # metres of room each keeps at least
    body_spacing: float = 1.5        # ...or this many of its body lengths, if more
    scale_jitter: float = 0.15       # each instance scaled by 1 +- this
    motion: str = "run"              # run across the terrain, or idle in place
    slope_limit: float = 25.0        # degrees: no placing, and no running, on steeper ground
    altitude: tuple[float, float] = (0.0, 0.9)   # the band of relative height they live in


@register_stage(name="population", config=PopulationConfig,
                requires=("shot", "terrain", "species"), provides=("instances",),
                scope="world")
def population(ctx, cfg: PopulationConfig) -> None:
    """Place the creatures, the species taking turns, and give each its path over the
    terrain. Provides the instances (one dict per creature, in placement
    order: name, species, asset, scale, position, heading, look and, running, motion)."""
    shot, field, info = (ctx.artifacts[k] for k in ("shot", "terrain", "species"))
    with phase(f"world: population ({cfg.count} creatures)"):
        instances = place_population(ctx.streams["placement"], field, info, cfg)
        if cfg.motion == "run":
            run_across(instances, field, info, shot.frames, shot.fps, ctx.streams["motion"],
                       cfg.slope_limit)
    ctx.artifacts["instances"] = instances
    ctx.summary = (f"{len(instances)} of {cfg.count} creatures placed, "
                   f"{'running' if cfg.motion == 'run' else 'idle'}")


def place_population(rng: np.random.Generator, field: Heightfield, info: dict,
                     cfg: PopulationConfig) -> list[dict]:
    """Up to `count` creatures, the species taking turns, by Poisson-disk placement: each
    keeps `body_spacing` body lengths (at its largest scale) or at least `spacing` metres
    of room, larger species placed first, on ground within the slope and altitude masks.
    Each gets its own heading, scale, look and (later) phase."""
    from bestiary.geometry.terrain import poisson_disk

    names = sorted(info)
    species = [names[k % len(names)] for k in range(cfg.count)]
    jitter = cfg.scale_jitter
    length = {name: info[name]["footprint"][0] - info[name]["footprint"][1] for name in names}
    room = {name: 0.5 * max(cfg.spacing, cfg.body_spacing * length[name] * (1 + jitter))
            for name in names}
    order = sorted(range(len(species)), key=lambda k: (-room[species[k]], k))
    span = float(field.heights.max() - field.heights.min()) or 1.0
    low, high = cfg.altitude
    cos_limit = np.cos(np.radians(cfg.slope_limit))

    def allowed(x, z):
        altitude = (field.height_at(x, z) - field.heights.min()) / span
        return (field.normal_at(x, z)[..., 1] >= cos_limit) & (altitude >= low) & \
            (altitude <= high)

    spots, chosen = poisson_disk(rng, np.array([room[species[k]] for k in order]),
                                 field.size, allowed)
    if len(spots) < len(species):
        log.warning("world: room for %d of %d creatures (spacing, body_spacing and the slope "
                    "and altitude masks leave no more); a larger terrain.size fits more",
                    len(spots), len(species))
    instances = []
    for (x, z), k in sorted(zip(spots, (order[c] for c in chosen), strict=True),
                            key=lambda pair: pair[1]):
        name = species[k]
        scale = float(1.0 + rng.uniform(-1, 1) * jitter)
        looks = info[name]["looks"]
        look = looks[int(rng.integers(len(looks)))] if looks else None
        ground = float(field.height_at(np.array(x), np.array(z)))
        instances.append({"name": f"{name}_{k:04d}", "scale": scale, "species": name,
                          "spacing": 2.0 * room[name],
                          "asset": f"./creatures/{name}/{name}.usda",
                          "position": (float(x), ground - info[name]["low"] * scale, float(z)),
                          "heading": float(rng.uniform(0.0, 360.0)), "look": look})
    return instances


def run_across(instances: list[dict], field: Heightfield, info: dict, frames: int, fps: float,
               rng: np.random.Generator, slope_limit: float) -> None:
    """Give every instance a path over the terrain at its species' speed (stride x cycle
    frequency, scaled with the instance, so the feet do not skate), its body tilted to the
    plane under its feet, a phase offset into its run cycle, and on every frame the height
    that puts its lowest foot on the terrain itself (so no foot sinks into a bump and the
    planted one does not float over a hollow)."""
    from bestiary.geometry.routes import ground_planes, orientations, rotate, walk

    starts = np.array([[row["position"][0], row["position"][2]] for row in instances])
    headings = np.radians([row["heading"] for row in instances])
    speeds = np.array([info[row["species"]]["speed"] * row["scale"] for row in instances])
    paths = walk(field, starts, headings, speeds, frames, fps, rng, slope_limit=slope_limit)
    # pitch and roll to the plane under the feet: sampled over most of the body's footprint
    box = np.array([info[row["species"]]["footprint"] for row in instances]) * \
        np.array([row["scale"] for row in instances])[:, None]
    normals, ground = ground_planes(field, paths.positions, paths.headings, 0.8 * box[:, 0],
                                    0.8 * box[:, 1], 0.8 * box[:, 2])
    quats = orientations(paths.headings, normals)
    for k, row in enumerate(instances):
        clip = info[row["species"]]
        scale = row["scale"]
        placed = paths.positions[k].copy()
        placed[:, 1] = ground[k] - clip["low"] * scale
        phase_frames = int(rng.integers(max(clip["cycle"], 1)))
        feet = clip["feet"]
        if feet.shape[1]:
            # the instance plays clip frame (f + phase): where would each foot land?
            local = feet[(np.arange(frames) + phase_frames) % len(feet)] * scale  # (f, feet, 3)
            offsets = rotate(quats[k][:, None], local)                  # broadcast over feet
            world = placed[:, None] + offsets
            gap = world[..., 1] - field.height_at(world[..., 0], world[..., 2])
            # a planted foot joint sits its stance height above the sole (the skin's lowest
            # point); lift or lower the body so the lowest foot is exactly there
            clearance = (feet[..., 1].min(axis=0) - clip["low"]) * scale         # (feet,)
            placed[:, 1] += np.max(clearance[None] - gap, axis=1)
        # the run's extents on the instance's own timeline: every sample, `phase` frames on
        extents = [(t - phase_frames, value) for t, value in sorted(clip["extents"].items())]
        row["payload"] = row["asset"].replace(".usda", "_payload.usdc")
        row["motion"] = {"translations": placed, "orientations": quats[k],
                         "offset": -float(phase_frames), "speed": float(speeds[k]),
                         "extents": extents}
