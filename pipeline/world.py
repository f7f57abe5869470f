"""`bestiary world`: species built through the creature pipeline (on the chosen executor), a
terrain, and a population of instanced creatures running across it (or standing idle),
composed into OUT/world/world.usda with the heavy population in population.usdc.

Still to come: erosion and a splat texture, terrain tiles, props, and foot IK against the
terrain itself.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

from pipeline import __version__
from pipeline.config import read_document, schema_problems
from pipeline.errors import ConfigError, InputError, StageError, ValidationFailed
from pipeline.genome.bodyplan import random_bodyplan
from pipeline.genome.formats import check_genome, load_genome
from pipeline.geometry.terrain import fbm_heightfield, poisson_disk
from pipeline.runner import load_pipeline_config

DEFAULTS = {"seconds": 10.0, "fps": 24.0,
            "terrain": {"resolution": 129, "size": 60.0, "height": 3.0},
            "species": {"random": 0, "genomes": []},
            "population": {"count": 100, "spacing": 1.5, "scale_jitter": 0.15,
                           "motion": "run", "slope_limit": 25.0}}


def load_world_config(path: Path) -> dict:
    """Read and check a world config; defaults filled in, genome paths resolved."""
    doc = read_document(path, error=ConfigError)
    problems = schema_problems(doc, "config/world.schema.json", path)
    if problems:
        raise ConfigError(problems)
    cfg = {**DEFAULTS, **{k: v for k, v in doc.items() if not isinstance(v, dict)}}
    for table in ("terrain", "species", "population"):
        cfg[table] = {**DEFAULTS[table], **doc.get(table, {})}
    genomes, missing = [], []
    for i, relative in enumerate(cfg["species"]["genomes"]):
        genome_path = (Path(path).parent / relative).resolve()
        (genomes if genome_path.is_file() else missing).append((i, genome_path))
    if missing:
        raise ConfigError([f"{path}: $.species.genomes[{i}]: no such file {p}"
                           for i, p in missing])
    cfg["species"]["paths"] = [p for _, p in genomes]
    if not genomes and not cfg["species"]["random"]:
        raise ConfigError(f"{path}: $.species: list genomes or set random > 0")
    return cfg


def build_world(config_path: Path, out: Path, *, cache_dir: Path | None,
                overrides: list[str] = (), executor=None) -> Path:
    """Build every species (on `executor`, an executor.ExecutorSpec; in-process by default),
    the terrain and the population; return world.usda's path."""
    from pipeline.executor import ExecutorSpec, Progress, run_builds
    from pipeline.usd.world import species_info, write_terrain, write_world
    from pipeline.validators import Severity, check_file

    cfg = load_world_config(config_path)
    frames = int(np.ceil(cfg["seconds"] * cfg["fps"]))
    # clips long enough for the shot plus one cycle of per-instance phase (a user's own
    # animate.min_frames comes later and wins)
    pipeline = load_pipeline_config(None, [f"animate.min_frames={frames + 48}",
                                           *list(overrides)])
    rng = np.random.default_rng(cfg["seed"])
    genomes, problems = [], []
    for genome_path in cfg["species"]["paths"]:
        try:
            genomes.append(load_genome(genome_path))
        except InputError as exc:
            problems += exc.problems
    if problems:
        raise InputError(problems)
    for i in range(cfg["species"]["random"]):
        plan = random_bodyplan(rng, f"{cfg['name']}_species{i:02d}")
        genomes.append(check_genome(plan, f"<{config_path} random species {i}>"))
    assets, failed = {}, []
    progress = Progress(len(genomes))
    for outcome in run_builds(genomes, pipeline, out, cache_dir, executor or ExecutorSpec()):
        progress.update(outcome)
        if outcome.error:
            failed.append(f"species {outcome.name}: {outcome.error}")
        else:
            assets[outcome.name] = outcome.asset
    if failed:
        # the species that did build stay cached: a rerun continues from here
        raise StageError(failed + [f"{len(assets)} of {len(genomes)} species built and "
                                   f"cached; no world was written"])
    assets = {genome.name: assets[genome.name] for genome in genomes}   # config order

    terrain_cfg = cfg["terrain"]
    field = fbm_heightfield(rng, terrain_cfg["resolution"], terrain_cfg["size"],
                            terrain_cfg["height"])
    provenance = {"version": __version__, "config_hash": pipeline.hash(),
                  "seed": cfg["seed"], "world": cfg["name"]}
    world_dir = out / "world"
    write_terrain(world_dir / "terrain.usdc", field, provenance)

    population = cfg["population"]
    spots = poisson_disk(rng, population["count"], terrain_cfg["size"], population["spacing"])
    info = {name: species_info(path) for name, path in assets.items()}
    names = sorted(assets)
    instances = []
    for k, (x, z) in enumerate(spots):
        species = names[k % len(names)]
        scale = float(1.0 + rng.uniform(-1, 1) * population["scale_jitter"])
        looks = info[species]["looks"]
        look = looks[int(rng.integers(len(looks)))] if looks else None
        ground = float(field.height_at(np.array(x), np.array(z)))
        instances.append({"name": f"{species}_{k:04d}", "scale": scale, "species": species,
                          "asset": f"../creatures/{species}/{species}.usda",
                          "position": (float(x), ground - info[species]["low"] * scale, float(z)),
                          "heading": float(rng.uniform(0.0, 360.0)), "look": look})
    if population["motion"] == "run":
        _run_across(instances, field, info, frames, cfg["fps"], rng,
                    population["slope_limit"])
    world_path = world_dir / "world.usda"
    write_world(world_path, instances, provenance, seconds=cfg["seconds"], fps=cfg["fps"],
                size=terrain_cfg["size"])
    failing = [f for f in check_file(world_path) if f.severity >= Severity.WARNING]
    if failing:
        raise ValidationFailed([f.line() for f in failing])
    sys.stderr.write(f"world: {len(instances)} creatures of {len(names)} species on a "
                     f"{terrain_cfg['resolution']}^2 terrain\n")
    return world_path


def _run_across(instances: list[dict], field, info: dict, frames: int, fps: float,
                rng: np.random.Generator, slope_limit: float) -> None:
    """Give every instance a path over the terrain at its species' speed (stride x cycle
    frequency, scaled with the instance, so the feet do not skate), its root on the ground
    and tilted to it on every frame, and a phase offset into its run cycle."""
    from pipeline.geometry.paths import ground_planes, orientations, walk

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
        drop = info[row["species"]]["low"] * row["scale"]
        placed = paths.positions[k].copy()
        placed[:, 1] = ground[k] - drop
        clip = info[row["species"]]
        phase = int(rng.integers(max(clip["cycle"], 1)))
        # the run's extents on the instance's own timeline: every sample, `phase` frames on
        extents = [(t - phase, value) for t, value in sorted(clip["extents"].items())]
        row["payload"] = row["asset"].replace(".usda", "_payload.usdc")
        row["motion"] = {"translations": placed, "orientations": quats[k],
                         "offset": -float(phase), "speed": float(speeds[k]),
                         "extents": extents}
