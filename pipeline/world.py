"""`bestiary world`: species built through the creature pipeline (on the chosen executor), an
eroded terrain with its splat maps, rocks, and a population of instanced creatures running
across it (or standing idle), composed into OUT/world/:

    world.usda        /World (assembly): camera, sun, time range; refers to the rest
    terrain.usdc      /Terrain: mesh tiles bound to the baked ground colour
    terrain_color.png, terrain_splat.png   ground colour (sRGB), grass/dirt/rock/snow (raw)
    props.usdc        /Props/Rocks: a PointInstancer (when [props] rocks > 0)
    population.usdc   /World/Creatures and /World/Anims, sublayered by world.usda
"""

from __future__ import annotations

import logging
from dataclasses import dataclass, fields
from pathlib import Path

import numpy as np

from bestiary import __version__
from bestiary.cache import Entry, StageCache, code_identity, lookup_note
from bestiary.config import apply_overrides, as_plain, read_document, schema_problems, stable_hash
from bestiary.errors import ConfigError, InputError, StageError, ValidationFailed
from bestiary.genome.bodyplan import random_bodyplan
from bestiary.genome.formats import check_genome, load_genome
from bestiary.geometry.terrain import Heightfield, TerrainParams
from bestiary.progress import phase
from bestiary.runner import load_pipeline_config

log = logging.getLogger(__name__)

@dataclass(frozen=True, kw_only=True)
class TerrainConfig(TerrainParams):
    """[terrain]: the heightfield's shape and erosion (TerrainParams), and its baking."""

    tile: int = 128                  # quads per side of a terrain mesh tile
    splat_resolution: int = 1024     # texels per side of the splat and ground colour maps


@dataclass(frozen=True, kw_only=True)
class SpeciesConfig:
    """[species]: which creatures live here."""

    random: int = 0                  # random body plans drawn from the seed
    genomes: tuple[str, ...] = ()    # genome files, relative to the world config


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


@dataclass(frozen=True, kw_only=True)
class PropsConfig:
    """[props]: rocks scattered by a PointInstancer."""

    rocks: int = 0                   # how many
    rock_shapes: int = 4             # seeded rock meshes they are drawn from
    rock_size: tuple[float, float] = (0.15, 0.8)  # metres, smallest to largest


# One source of the world's defaults: these dataclasses (tests/test_world.py checks the
# schema's defaults against them).
WORLD_TABLES = {"terrain": TerrainConfig, "species": SpeciesConfig,
                "population": PopulationConfig, "props": PropsConfig}
DEFAULTS = {"seconds": 10.0, "fps": 24.0,
            **{table: as_plain(cls()) for table, cls in WORLD_TABLES.items()}}
TABLES = tuple(WORLD_TABLES)
TOP_KEYS = ("name", "seed", "seconds", "fps")


def world_overrides(overrides: list[str]) -> tuple[list[str], list[str]]:
    """Split `--set` overrides into the world's own (a world table or a top-level key) and
    the creature pipeline's (every other stage.key)."""
    world, creature = [], []
    for text in overrides:
        head = text.split("=", 1)[0].split(".", 1)[0].strip()
        (world if head in TABLES or head in TOP_KEYS else creature).append(text)
    return world, creature


def load_world_config(path: Path, overrides: list[str] = ()) -> dict:
    """Read and check a world config, then the `--set` overrides of world keys on top;
    defaults filled in, genome paths resolved."""
    doc = read_document(path, error=ConfigError)
    problems = schema_problems(doc, "config/world.schema.json", path)
    if problems:
        raise ConfigError(problems)
    if overrides:
        doc = apply_overrides(doc, list(overrides))
        problems = schema_problems(doc, "config/world.schema.json", "--set")
        if problems:
            raise ConfigError(problems)
    cfg = {**DEFAULTS, **{k: v for k, v in doc.items() if not isinstance(v, dict)}}
    for table in TABLES:
        cfg[table] = {**DEFAULTS[table], **doc.get(table, {})}
    ranges = [f"{path}: $.{key}: the first value must not exceed the second"
              for key, (lo, hi) in (("population.altitude", cfg["population"]["altitude"]),
                                    ("props.rock_size", cfg["props"]["rock_size"]))
              if lo > hi]
    if ranges:
        raise ConfigError(ranges)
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
                overrides: list[str] = (), executor=None, build=None) -> Path:
    """Build every species (on `executor`, an executor.ExecutorSpec; in-process by default;
    `build` stands in for executor.build_creature, see run_builds), the terrain and the
    population; return world.usda's path."""
    from bestiary.executor import ExecutorSpec, failure, run_builds
    from bestiary.progress import Heartbeat, Progress
    from bestiary.publish import Publication
    from bestiary.validators import Severity, check_file

    world_keys, creature_keys = world_overrides(list(overrides))
    cfg = load_world_config(config_path, world_keys)
    frames = int(np.ceil(cfg["seconds"] * cfg["fps"]))
    # clips long enough for the shot plus one cycle of per-instance phase (a user's own
    # animate.min_frames comes later and wins)
    pipeline = load_pipeline_config(None, [f"animate.min_frames={frames + 48}",
                                           *creature_keys])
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
    for outcome in run_builds(genomes, pipeline, out, cache_dir, executor or ExecutorSpec(),
                              progress.note, build):
        progress.update(outcome)
        if outcome.error:
            failed.append(outcome)
        else:
            assets[outcome.name] = outcome.version
    if failed:
        # the species that did build stay cached: a rerun continues from here
        raise failure([f"species {o.name}: {o.error}" for o in failed] +
                      [f"{len(assets)} of {len(genomes)} species built and cached; no world "
                       f"was written"], failed)
    versions = {genome.name: assets[genome.name] for genome in genomes}   # config order
    provenance = {"version": __version__, "code": code_identity(),
                  "config_hash": pipeline.hash(), "seed": cfg["seed"], "world": cfg["name"]}
    cache = StageCache(cache_dir) if cache_dir else None
    with Publication(Path(out) / "world") as publication:
        world_path = compose_world(cfg, rng, versions, publication.staging, provenance, frames,
                                   cache=cache)
        with phase("world: validating world.usda"), \
                Heartbeat("world: still validating world.usda", every=10.0):
            findings = check_file(world_path)
        failing = [f for f in findings if f.severity >= Severity.WARNING]
        if failing:
            final = str(Path(out) / "world")
            raise ValidationFailed([f.line().replace(str(publication.staging), final)
                                    for f in failing])
        publication.commit()
    return Path(out) / "world" / "world.usda"


def compose_world(cfg: dict, rng: np.random.Generator, versions: dict[str, Path],
                  world_dir: Path, provenance: dict, frames: int, *,
                  cache: StageCache | None = None) -> Path:
    """Write the whole world into `world_dir` (a staging folder): a pinned copy of each
    species' published version under creatures/<name>/ (hard links where the file system
    allows), the terrain, the props, the population and world.usda. Returns world.usda.
    The terrain (its heightfield, maps and tiles) comes from `cache` when it holds it."""
    from bestiary.usd.world import species_info, write_world

    for name, version in versions.items():
        pin_creature(version, world_dir / "creatures" / name)
    terrain_rng, place_rng, props_rng, motion_rng = rng.spawn(4)
    field = build_terrain(terrain_rng, cfg["terrain"], world_dir, provenance, cache)
    rocks = cfg["props"]["rocks"]
    if rocks:
        with phase(f"world: props ({rocks} rocks)"):
            build_props(props_rng, field, cfg["props"], world_dir, provenance)
    with phase(f"world: population ({cfg['population']['count']} creatures)"):
        info = {name: species_info(world_dir / "creatures" / name / f"{name}.usda")
                for name in versions}
        instances = place_population(place_rng, field, info, cfg["population"])
        if cfg["population"]["motion"] == "run":
            _run_across(instances, field, info, frames, cfg["fps"], motion_rng,
                        cfg["population"]["slope_limit"])
    world_path = world_dir / "world.usda"
    half = 0.5 * field.size
    tallest = max((float(np.ptp([v[0][1] for v in i["extents"].values()] +
                                [v[1][1] for v in i["extents"].values()]))
                   for i in info.values() if i["extents"]), default=2.0)
    hint = ((-half, float(field.heights.min()), -half),
            (half, float(field.heights.max()) + 2.0 * tallest, half))
    with phase("world: composing world.usda and population.usdc"):
        write_world(world_path, instances, provenance, seconds=cfg["seconds"], fps=cfg["fps"],
                    size=field.size, props=bool(rocks), extents_hint=hint)
    log.info("world: %d creatures of %d species and %d rocks on a %d^2 terrain",
             len(instances), len(versions), rocks, field.resolution)
    return world_path


def pin_creature(version: Path, destination: Path) -> None:
    """Copy `version`, the creature version folder this world's build published, into the
    world (its own copy: rebuilding or deleting the creature later leaves the world as it
    was composed)."""
    from bestiary.publish import link_tree, locked, published_name

    target = published_name(version)
    with locked(target):     # a concurrent rebuild cannot retire the version meanwhile
        if not version.is_dir():
            raise StageError(f"{target}: was rebuilt by another run while this world was "
                             f"composed; run the world again")
        link_tree(version, destination)


def build_terrain(rng: np.random.Generator, table: dict, world_dir: Path, provenance: dict,
                  cache: StageCache | None = None) -> Heightfield:
    """Generate and erode the heightfield, bake the splat and ground colour maps, and write
    terrain.usdc as mesh tiles; return the heightfield (the query object for the rest).
    The work is a cache entry like a creature stage's (data and the three files, keyed on
    the terrain table, the generator's state, the provenance and the code identity): an
    unchanged world rerun reads it back instead of eroding again."""
    key = stable_hash(["world-terrain", table, rng.bit_generator.state, provenance,
                       code_identity()])
    entry = cache.get("terrain", key) if cache else None
    log.info("world: terrain %s", lookup_note(entry, key, cache))
    if entry is not None:
        with phase(f"world: terrain {table['resolution']}^2, maps and tiles from the cache"):
            world_dir.mkdir(parents=True, exist_ok=True)
            for name, data in entry.files.items():
                (world_dir / name).write_bytes(data)
        return entry.artifacts["field"]
    field = _make_terrain(rng, table, world_dir, provenance)
    if cache:
        cache.put("terrain", key, Entry(
            artifacts={"field": field}, summary="",
            files={name: (world_dir / name).read_bytes() for name in TERRAIN_FILES}))
    return field


def _make_terrain(rng: np.random.Generator, table: dict, world_dir: Path, provenance: dict
                  ) -> Heightfield:
    from bestiary.adapters.images import write_png
    from bestiary.geometry.patterns import to_srgb
    from bestiary.geometry.terrain import generate, splat_colour, splat_weights, tiles
    from bestiary.usd.terrain import write_terrain

    params = TerrainParams(**{f.name: table[f.name] for f in fields(TerrainParams)})
    height_rng, colour_rng = rng.spawn(2)
    with phase(f"world: terrain {params.resolution}^2 (noise and erosion)") as fraction:
        field = generate(height_rng, params, progress=fraction)
    with phase(f"world: splat maps {table['splat_resolution']}^2 and terrain tiles"):
        weights = splat_weights(field, table["splat_resolution"])
        world_dir.mkdir(parents=True, exist_ok=True)
        write_png(world_dir / SPLAT_MAP, weights, colour_space="Raw", stage="terrain")
        write_png(world_dir / COLOUR_MAP, to_srgb(splat_colour(colour_rng, weights)),
                  colour_space="sRGB", stage="terrain")
        write_terrain(world_dir / "terrain.usdc", tiles(field, table["tile"]), provenance,
                      colour_map=COLOUR_MAP, splat_map=SPLAT_MAP)
    return field


COLOUR_MAP = "terrain_color.png"
SPLAT_MAP = "terrain_splat.png"
TERRAIN_FILES = (COLOUR_MAP, SPLAT_MAP, "terrain.usdc")


def build_props(rng: np.random.Generator, field: Heightfield, table: dict, world_dir: Path,
                provenance: dict) -> None:
    """props.usdc: `rocks` rocks drawn from `rock_shapes` seeded meshes."""
    from bestiary.geometry.props import rock_mesh, scatter_rocks
    from bestiary.usd.terrain import write_props

    shapes = [rock_mesh(r) for r in rng.spawn(table["rock_shapes"])]
    scatter = scatter_rocks(rng, field, table["rocks"], len(shapes),
                            size_range=tuple(table["rock_size"]))
    write_props(world_dir / "props.usdc", shapes, scatter, provenance)


def place_population(rng: np.random.Generator, field: Heightfield, info: dict, table: dict
                     ) -> list[dict]:
    """Up to `count` creatures, the species taking turns, by Poisson-disk placement: each
    keeps `body_spacing` body lengths (at its largest scale) or at least `spacing` metres
    of room, larger species placed first, on ground within the slope and altitude masks.
    Each gets its own heading, scale, look and (later) phase."""
    from bestiary.geometry.terrain import poisson_disk

    names = sorted(info)
    species = [names[k % len(names)] for k in range(table["count"])]
    jitter = table["scale_jitter"]
    length = {name: info[name]["footprint"][0] - info[name]["footprint"][1] for name in names}
    room = {name: 0.5 * max(table["spacing"], table["body_spacing"] * length[name] * (1 + jitter))
            for name in names}
    order = sorted(range(len(species)), key=lambda k: (-room[species[k]], k))
    span = float(field.heights.max() - field.heights.min()) or 1.0
    low, high = table["altitude"]
    cos_limit = np.cos(np.radians(table["slope_limit"]))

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


def _run_across(instances: list[dict], field: Heightfield, info: dict, frames: int, fps: float,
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
        phase = int(rng.integers(max(clip["cycle"], 1)))
        feet = clip["feet"]
        if feet.shape[1]:
            # the instance plays clip frame (f + phase): where would each foot land?
            local = feet[(np.arange(frames) + phase) % len(feet)] * scale      # (f, feet, 3)
            offsets = rotate(quats[k][:, None], local)                  # broadcast over feet
            world = placed[:, None] + offsets
            gap = world[..., 1] - field.height_at(world[..., 0], world[..., 2])
            # a planted foot joint sits its stance height above the sole (the skin's lowest
            # point); lift or lower the body so the lowest foot is exactly there
            clearance = (feet[..., 1].min(axis=0) - clip["low"]) * scale         # (feet,)
            placed[:, 1] += np.max(clearance[None] - gap, axis=1)
        # the run's extents on the instance's own timeline: every sample, `phase` frames on
        extents = [(t - phase, value) for t, value in sorted(clip["extents"].items())]
        row["payload"] = row["asset"].replace(".usda", "_payload.usdc")
        row["motion"] = {"translations": placed, "orientations": quats[k],
                         "offset": -float(phase), "speed": float(speeds[k]),
                         "extents": extents}
