"""population stage: where each creature stands (Poisson-disk placement on the ground the
slope and altitude masks allow) and, with motion "run", its path across the terrain on every
frame of the shot.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass

import numpy as np

from bestiary.geometry.motion.clips import STANDING
from bestiary.geometry.world.terrain import Heightfield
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
    walk_share: float = 0.5          # of the moving creatures, the share that walk (not run)
    graze_share: float = 0.5         # of the standing ones, the share that graze (not idle)
    slope_limit: float = 25.0        # degrees: no placing, and no running, on steeper ground
    avoid_limit: int = 2000          # plan running paths around each other up to this many
    leg_ik_limit: int = 1000         # bend legs onto the ground in crowds up to this many
    altitude: tuple[float, float] = (0.0, 0.9)   # the band of relative height they live in


@register_stage(name="population", config=PopulationConfig,
                requires=("shot", "terrain", "species"), provides=("instances",),
                scope="world")
def population(ctx, cfg: PopulationConfig) -> None:
    """Place the creatures, the species taking turns, and give each its path over the
    terrain. Provides the instances (one dict per creature, in placement
    order: name, species, asset, scale, position, heading, look and, running or standing
    on its own legs, motion)."""
    shot, field, info = (ctx.artifacts[k] for k in ("shot", "terrain", "species"))
    with phase(f"world: population ({cfg.count} creatures)"):
        instances = place_population(ctx.streams["placement"], field, info, cfg)
        legs = len(instances) <= cfg.leg_ik_limit
        if not legs and cfg.leg_ik_limit:    # 0: asked for shared clips, no warning
            log.warning("world: %d creatures are more than population.leg_ik_limit (%d): they "
                        "share their species' clips, and their feet meet uneven ground only "
                        "as nearly as a rigid body can", len(instances), cfg.leg_ik_limit)
        if cfg.motion == "run":
            avoid = len(instances) <= cfg.avoid_limit
            if not avoid:
                log.warning("world: %d running creatures are more than population.avoid_limit "
                            "(%d): their paths are not planned around each other, and some "
                            "may pass through each other", len(instances), cfg.avoid_limit)
            run_across(instances, field, info, shot.frames, shot.fps, ctx.streams["motion"],
                       cfg.slope_limit, avoid=avoid, leg_ik=legs, walk_share=cfg.walk_share,
                       graze_share=cfg.graze_share)
        elif legs:
            stand_still(instances, field, info, shot.frames, ctx.streams["motion"],
                        cfg.graze_share)
    ctx.artifacts["instances"] = instances
    ctx.summary = (f"{len(instances)} of {cfg.count} creatures placed, "
                   f"{'running' if cfg.motion == 'run' else 'idle'}")


def place_population(rng: np.random.Generator, field: Heightfield, info: dict,
                     cfg: PopulationConfig) -> list[dict]:
    """Up to `count` creatures, the species taking turns, by Poisson-disk placement: each
    keeps `body_spacing` body lengths (at its largest scale) or at least `spacing` metres
    of room, larger species placed first, on ground within the slope and altitude masks.
    Each gets its own heading, scale, look and (later) phase."""
    from bestiary.geometry.world.terrain import poisson_disk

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


TURN_SLIDE = 0.03          # share of a stride a planted foot may slide as the body turns
TURN_RATES = (4.0, 60.0)   # degrees a second: the slowest and fastest turns


BODY_CIRCLES = 5   # circles along a body that the creatures steer by
# frames of the Gaussian that eases the body's plane and height over the ground: wider where
# the legs then reach the ground themselves (leg IK), since the body need not follow each step
STAND_SMOOTH = {False: 1.5, True: 3.0}
STAND_CHUNK = 500  # creatures stood on the ground at once (memory: about 100 KB each)


def body_circles(clip: dict) -> np.ndarray:
    """(BODY_CIRCLES, 2) a species' body as circles in a row along its length: each
    centre's offset ahead of the root and its radius (metres, unscaled), covering every
    body sphere of the run (bones, bone_radii) seen from above; without spheres, the
    footprint's."""
    bones, radii = clip.get("bones"), clip.get("bone_radii")
    if bones is None or not len(radii):
        front, back, half = clip["footprint"]
        bones = np.array([[[0.0, 0.0, front], [0.0, 0.0, back]]])
        radii = np.array([half, half])
    z, x = bones[..., 2].ravel(), bones[..., 0].ravel()
    r = np.tile(radii, len(bones))
    edges = np.linspace(z.min(), z.max(), BODY_CIRCLES + 1)
    out = []
    for lo, hi in zip(edges[:-1], edges[1:], strict=True):
        mid = 0.5 * (lo + hi)
        inside = (z >= lo - 1e-9) & (z <= hi + 1e-9)
        out.append((mid, float((np.hypot(x[inside], z[inside] - mid) + r[inside]).max())))
    return np.array(out)


def planted_weights(feet: np.ndarray) -> np.ndarray:
    """(..., F, n) how planted each foot of feet (..., F, n, 3) (frames of one or more
    creatures) is: 1 on the ground, falling smoothly to 0.01 once it is a quarter of its
    lift up (so weights that follow it never jump)."""
    y = feet[..., 1]
    lift = (y - y.min(axis=-2, keepdims=True)) / np.maximum(
        np.ptp(y, axis=(-2, -1), keepdims=True), 1e-9)
    return np.clip(1.0 - 4.0 * lift, 0.0, 1.0) ** 2 + 0.01


def pivots(feet: np.ndarray) -> np.ndarray:
    """(F, 2) the weighted middle (x, z) of the planted feet of feet (F, n, 3): what the
    body turns about."""
    w = planted_weights(feet)
    return np.einsum("fn,fnd->fd", w, feet[..., [0, 2]]) / w.sum(axis=1, keepdims=True)


def turn_rate(clip: dict, fps: float) -> float:
    """Degrees a second a species may turn while running: it turns about the middle of its
    planted feet, so a foot r metres from there slides r x (turn in radians) over a stance;
    keep that within TURN_SLIDE of a stride for the farthest foot (the scale cancels)."""
    feet = clip["feet"]
    if not feet.shape[1] or clip["speed"] <= 0.0:
        return TURN_RATES[1]
    from bestiary.geometry.world.crowd import stance_mask

    planted = stance_mask(feet)
    stance_seconds = planted.mean(axis=0).max() * clip["cycle"] / fps
    spread = np.linalg.norm(feet[..., [0, 2]] - pivots(feet)[:, None], axis=-1)
    reach = float(spread[planted].max())
    stride = clip["speed"] * clip["cycle"] / fps
    rate = np.degrees(TURN_SLIDE * stride / max(stance_seconds * reach, 1e-9))
    return float(np.clip(rate, *TURN_RATES))


def run_across(instances: list[dict], field: Heightfield, info: dict, frames: int, fps: float,
               rng: np.random.Generator, slope_limit: float, avoid: bool = True,
               leg_ik: bool = True, walk_share: float = 0.0, graze_share: float = 0.0
               ) -> None:
    """Give every instance a gait (about `walk_share` of those whose species has a walk
    walk, the others run), a path over the terrain at its species' speed in that gait
    (stride x cycle frequency, scaled with the instance, so the feet do not skate) and a
    phase offset into its cycle. Paths turn about the middle of the planted feet, no faster
    than keeps their slide within TURN_SLIDE of a stride, and (with `avoid`) are planned around each
    other: one that finds no path clear of the others stands still instead, on its own
    legs (as stand_still does, playing its idle or, about `graze_share` of them, its
    graze), where it was placed or on the nearest
    spot where no one passes (routes.walk's can_stand; with `leg_ik` and an idle only);
    one that cannot, and whose body then touches another's on some frame, is left out of
    `instances` (with a warning). On every frame the body
    stands on the plane through the terrain under its planted feet (routes.stand_on),
    without popping as feet land and lift; with `leg_ik`, each creature's legs are then
    bent onto the terrain right under its feet and its planted feet held in place
    (geometry/leg_ik.py): motion["legs"] holds the joints re-solved and their rotations on
    every shot frame; a walker's motion["clip"] is "walk"."""
    from bestiary.geometry.world.crowd import with_walks
    from bestiary.geometry.world.routes import walk

    # a walker plays its species' walk: its figures under "<species>:walk" (crowd.with_walks)
    gaits = with_walks(info)
    walking = rng.random(len(instances)) < walk_share
    keys = [f"{row['species']}:walk" if go and f"{row['species']}:walk" in gaits
            else row["species"] for row, go in zip(instances, walking, strict=True)]
    starts = np.array([[row["position"][0], row["position"][2]] for row in instances])
    headings = np.radians([row["heading"] for row in instances])
    scales = np.array([row["scale"] for row in instances])
    speeds = np.array([gaits[key]["speed"] for key in keys]) * scales
    box = np.array([gaits[key]["footprint"] for key in keys]) * scales[:, None]
    circles = {name: body_circles(clip) for name, clip in gaits.items()}
    bodies = np.stack([circles[key] for key in keys]) * scales[:, None, None]
    rate_of = {name: turn_rate(clip, fps) for name, clip in gaits.items()}
    turn_rates = np.array([rate_of[key] for key in keys])
    phases = np.array([int(rng.integers(max(gaits[key]["cycle"], 1))) for key in keys])
    # each plays clip frame (f + phase): the middle of its planted feet there
    pivot_of = {name: pivots(clip["feet"]) if clip["feet"].shape[1] else
                np.zeros((max(len(clip["feet"]), 1), 2)) for name, clip in gaits.items()}
    centres = np.stack([pivot_of[key][(np.arange(frames) + phase) % len(pivot_of[key])]
                        * row["scale"]
                        for row, key, phase in zip(instances, keys, phases, strict=True)])
    # one that finds no way through may stand and watch, on its own legs, if it has an idle
    can_stand = np.array([leg_ik and info[row["species"]]["idle"] is not None
                          for row in instances], dtype=bool)
    paths = walk(field, starts, headings, speeds, frames, fps, rng, slope_limit=slope_limit,
                 turn_rate=turn_rates, bodies=bodies if avoid else None, pivots=centres,
                 can_stand=can_stand)
    # the runners are stood on the ground and their legs bent for the run; those that stand
    # get their idle below
    running = np.flatnonzero(~paths.standing)
    species = np.array(keys)[running]
    placed, quats = _stand(field, gaits, species, paths.positions[running],
                           paths.headings[running], phases[running], scales[running],
                           box[running], smooth=STAND_SMOOTH[leg_ik])
    # they turn head first, not as boards on a turntable (turns)
    legs = _bend_legs(field, gaits, species, phases[running], placed, quats, scales[running],
                      frames, turns=(paths.headings[running], fps)) if leg_ik else {}
    for n, k in enumerate(running):
        row, clip = instances[k], gaits[keys[k]]
        phase_frames = int(phases[k])
        # the run's extents on the instance's own timeline: every sample, `phase` frames on
        extents = [(t - phase_frames, value) for t, value in sorted(clip["extents"].items())]
        row["payload"] = row["asset"].replace(".usda", "_payload.usdc")
        row["motion"] = {"translations": placed[n], "orientations": quats[n],
                         "offset": -float(phase_frames), "speed": float(speeds[k]),
                         "extents": legs[n].pop("extents") if n in legs else extents,
                         **({"legs": legs[n]} if n in legs else {}),
                         **({"clip": "walk"} if keys[k] != row["species"] else {})}
    standing = np.flatnonzero(paths.standing)
    if len(standing):
        log.info("world: %d of %d running creatures found no way clear of the others and "
                 "stand where they are, idle", len(standing), len(instances))
        for k in standing:     # where it stands: its start, or the nearest spot with room
            instances[k]["position"] = [float(v) for v in paths.positions[k, 0]]
        stand_still([instances[k] for k in standing], field, info, frames, rng, graze_share)
    if avoid and not paths.clear.all():
        _leave_out_touching(instances, gaits, ~paths.clear, phases)


def stand_still(instances: list[dict], field: Heightfield, info: dict, frames: int,
                rng: np.random.Generator, graze_share: float = 0.0) -> None:
    """Standing creatures stood on the ground where they were placed: each tilted to the
    plane under its feet and its legs bent onto the terrain (as run_across does for
    runners), on its own phase of its species' idle or, about `graze_share` of them (seeded,
    each its own), of its graze, so a herd keeps variety; one whose head would go more than
    GRAZE_SINK into the ground there (uphill of its feet) idles instead. Gives each
    instance of a species with a legged idle or graze a motion (translations, orientations,
    offset, speed 0, extents, legs, clip "idle" | "graze"); the others keep their fixed
    place."""
    from bestiary.geometry.world.crowd import body_sink, own_bones, posed_bones

    species = np.array([row["species"] for row in instances])
    if not len(instances):
        return
    grazing = rng.random(len(instances)) < graze_share
    # each one's clip: the one drawn, else the other its species has ("": neither)
    clips = np.array([next((c for c in (("graze", "idle") if go else ("idle", "graze"))
                            if info[name].get(c) is not None), "")
                      for name, go in zip(species, grazing, strict=True)])
    standing = clips != ""
    if not standing.any():
        return
    scales = np.array([row["scale"] for row in instances])
    positions = np.repeat(np.array([row["position"] for row in instances])[:, None], frames, 1)
    headings = np.repeat(np.radians([row["heading"] for row in instances])[:, None], frames, 1)
    box = np.array([info[name]["footprint"] for name in species]) * scales[:, None]
    lows = np.array([info[name]["low"] for name in species])
    stands = {}
    for name, clip in sorted({(n, c) for n, c in zip(species, clips, strict=True) if c} |
                             {(n, "idle") for n in species if info[n].get("idle")}):
        rig = info[name][clip]["rig"]
        stands[f"{name}:{clip}"] = {**info[name], "rig": rig, "feet": rig.pose[1][:, rig.feet],
                                    "extents": info[name][clip]["extents"],
                                    "bones": posed_bones(info[name], rig.pose[1])}
    # each its own phase, as far as its clip runs past the shot
    phases = np.array([rng.integers(max(len(info[name][clip]["rig"].rotations) - frames, 0)
                                    + 1) if clip else 0
                       for name, clip in zip(species, clips, strict=True)], dtype=np.int64)

    placed, quats, legs = {}, {}, {}

    def stand(which: np.ndarray) -> None:
        """Stand instances `which` (indices) on their clips: placed, quats and legs."""
        keys = np.array([f"{name}:{clip}" for name, clip in
                         zip(species[which], clips[which], strict=True)])
        moves, turns = _stand(field, stands, keys, positions[which], headings[which],
                              phases[which], scales[which], box[which],
                              smooth=STAND_SMOOTH[True], lows=lows[which])
        bent = _bend_legs(field, stands, keys, phases[which], moves, turns, scales[which],
                          frames, bake_all=True)
        for n, k in enumerate(which.tolist()):
            placed[k], quats[k] = moves[n], turns[n]
            legs.pop(k, None)
            if n in bent:
                legs[k] = bent[n]

    stand(np.flatnonzero(standing))
    # a grazer whose head goes into the ground where it stands idles there instead
    sunk = []
    for k in legs:
        if clips[k] == "graze":
            grazer, rig = stands[f"{species[k]}:graze"], info[species[k]]["graze"]["rig"]
            clip_frames = (np.arange(frames) + phases[k]) % len(rig.rotations)
            bones = own_bones(grazer, rig, legs[k], clip_frames)
            if body_sink(placed[k], quats[k], bones, grazer, float(scales[k]),
                         field.height_at) > GRAZE_SINK and info[species[k]].get("idle"):
                sunk.append(k)
    if sunk:
        clips[sunk] = "idle"
        stand(np.array(sunk))
    for k, row in enumerate(instances):
        if k in legs:
            row["payload"] = row["asset"].replace(".usda", "_payload.usdc")
            row["motion"] = {"translations": placed[k], "orientations": quats[k],
                             "offset": -float(phases[k]), "speed": 0.0,
                             "clip": str(clips[k]),
                             "extents": legs[k].pop("extents"), "legs": legs[k]}


GRAZE_SINK = 0.02   # metres a grazing head may go into the ground (a muzzle in the grass)


def _stand(field: Heightfield, info: dict, species: np.ndarray, positions: np.ndarray,
           headings: np.ndarray, phases: np.ndarray, scales: np.ndarray, box: np.ndarray, *,
           smooth: float, lows: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """(root positions (k, f, 3), orientations (k, f, 4)) of creatures at positions (k, f, 3)
    and headings (k, f), each playing its clip (info[species]["feet"]) `phase` frames on:
    tilted to the plane over most of its footprint box (k, 3) (scaled), set its skin's low
    point (lows (k,), else info's) on it, then stood on the terrain under its feet
    (routes.stand_on, eased over `smooth` frames), a species' creatures a chunk at a time.
    Species not in info keep the footprint's plane."""
    from bestiary.geometry.world.routes import ground_planes, orientations, stand_on

    frames = positions.shape[1]
    normals, ground = ground_planes(field, positions, headings, 0.8 * box[:, 0],
                                    0.8 * box[:, 1], 0.8 * box[:, 2])
    if lows is None:
        lows = np.array([info[name]["low"] for name in species])
    placed = positions.copy()
    placed[..., 1] = ground - lows[:, None] * scales[:, None]
    quats = orientations(headings, normals)
    for name, clip in info.items():
        feet = clip["feet"]
        mine = np.flatnonzero(species == name)
        if not feet.shape[1] or not len(mine):
            continue
        # a planted foot joint sits its stance height above the sole (the skin's lowest
        # point); creatures of a species stand on the ground together, a chunk at a time
        rest = feet[..., 1].min(axis=0) - clip["low"]                            # (feet,)
        for chunk in np.array_split(mine, max(1, len(mine) // STAND_CHUNK)):
            frame = (np.arange(frames)[None] + phases[chunk][:, None]) % len(feet)
            local = feet[frame] * scales[chunk, None, None, None]          # (g, f, feet, 3)
            placed[chunk], quats[chunk] = stand_on(
                field, placed[chunk], headings[chunk], local, planted_weights(local),
                rest[None] * scales[chunk, None], normals[chunk], ground[chunk],
                smooth=smooth)
    return placed, quats


def _leave_out_touching(instances: list[dict], gaits: dict, blocked: np.ndarray,
                        phases: np.ndarray) -> None:
    """Leave out of `instances` (in place) the creatures whose paths were planned blocked
    (blocked (k,) bool) and whose bodies touch another's on some frame (crowd.touching, on
    each one's own run where it has one; only the blocked and the creatures whose
    footprints meet one's are posed): of a touching pair the blocked one goes, the later
    one if both are. gaits: crowd.with_walks of the species' info."""
    from bestiary.geometry.world.crowd import footprint_pairs, own_bones, touching

    def key(row: dict) -> str:     # a walker's figures are its walk's
        walking = row["motion"].get("clip") == "walk"
        return f"{row['species']}:walk" if walking else row["species"]

    runs = [{"species": key(row), "scale": row["scale"], "phase": int(phases[k]),
             "translations": row["motion"]["translations"],
             "orientations": row["motion"]["orientations"]} for k, row in enumerate(instances)]
    # only the blocked, and those whose footprints meet one's, are posed and confirmed
    near = blocked.copy()
    for a, b in footprint_pairs(runs, gaits):
        if blocked[a] or blocked[b]:
            near[[a, b]] = True
    chosen = np.flatnonzero(near)
    runs = [runs[k] for k in chosen]
    for k, run in zip(chosen, runs, strict=True):
        motion, clip = instances[k]["motion"], gaits[key(instances[k])]
        if "legs" in motion:
            # a creature that stands plays its idle or graze, from its own phase
            idle = motion.get("clip") in STANDING
            rig = clip[motion["clip"]]["rig"] if idle else clip["rig"]
            phase = int(-motion["offset"]) if idle else int(phases[k])
            frames = (np.arange(len(motion["translations"])) + phase) % len(rig.rotations)
            run["bones"] = own_bones(clip, rig, motion["legs"], frames)
    out: set[int] = set()
    for i, j in sorted(touching(runs, gaits, among=blocked[chosen])):
        a, b = int(chosen[i]), int(chosen[j])
        if a in out or b in out or not (blocked[a] or blocked[b]):
            continue
        out.add(a if blocked[a] and not blocked[b] else b)
    if out:
        log.warning("world: %d of %d running creatures found no path clear of the others "
                    "and would run through them; they are left out (a larger terrain.size, "
                    "or fewer creatures, fits them)", len(out), len(instances))
        instances[:] = [row for k, row in enumerate(instances) if k not in out]


IK_CHUNK = 64   # creatures whose legs are solved at once (memory: about 2 MB each)


def _bend_legs(field: Heightfield, info: dict, species: np.ndarray, phases: np.ndarray,
               placed: np.ndarray, quats: np.ndarray, scales: np.ndarray, frames: int,
               bake_all: bool = False, turns: tuple[np.ndarray, float] | None = None
               ) -> dict[int, dict]:
    """{instance: {"joints": (m,) the legs' hips, knees and feet, "rotations": (frames, m, 4)
    their joint-local rotations (w, x, y, z), "extents": [(frame, (2, 3))] the SkelRoot's
    extent on every frame its clip has, as UsdSkel computes it for the bent legs}} for the
    instances of species whose clip names its legs and whose rigid stance leaves a planted
    foot more than BAKE_TOLERANCE from the ground or its spot, or a tail or an arm that far
    in the ground (those are lifted clear; the others keep the shared clip; with
    `bake_all`, none does), stood at placed (k, f, 3) (which come down where a leg needs it
    to reach the ground) and quats (k, f, 4). With `turns` (headings (k, f), fps), each
    leads its turns with its heads (leg_ik.turn_heads), and one that turns is baked.
    info: per species, species_info with the rig, feet, extents and bones of the clip
    played."""
    from bestiary.geometry.leg_ik import joint_bounds, lift_chains, plant_feet, turn_heads

    out: dict[int, dict] = {}
    for name, clip in info.items():
        rig = clip.get("rig")
        mine = np.flatnonzero(species == name)
        if rig is None or not len(mine):
            continue
        rest = clip["feet"][..., 1].min(axis=0) - clip["low"]                  # (feet,)
        # the skin's reach beyond the joints: the run's extents less its joints' boxes
        joints_box = np.stack([rig.pose[1].min(axis=1), rig.pose[1].max(axis=1)], axis=1)
        clip_times = sorted(clip["extents"])
        extents = np.array([clip["extents"][t] for t in clip_times])
        reach = np.stack([(joints_box[:, 0] - extents[:, 0]).max(axis=0),
                          (extents[:, 1] - joints_box[:, 1]).max(axis=0)])      # (2, 3)
        root = int(np.flatnonzero(rig.parents < 0)[0])
        for chunk in np.array_split(mine, -(-len(mine) // IK_CHUNK)):
            frame = (np.arange(frames)[None] + phases[chunk][:, None]) % len(rig.rotations)
            roots, joints, rotations, _, need = plant_feet(
                rig, frame, placed[chunk], quats[chunk], scales[chunk], field.height_at, rest)
            lifted, lifts, sinks = lift_chains(
                rig, rig.chains.tolist(), clip["bones"], clip["bone_radii"], clip["bone_joint"],
                frame, roots, quats[chunk], scales[chunk], field.height_at)
            joints = np.concatenate([joints, lifted])
            rotations = np.concatenate([rotations, lifts], axis=-2)
            turning = np.zeros(len(chunk), dtype=bool)
            if turns is not None:
                headings = turns[0][chunk]
                heads, looks = turn_heads(rig, frame, headings, turns[1])
                keep = ~np.isin(heads, joints)
                joints = np.concatenate([joints, heads[keep]])
                rotations = np.concatenate([rotations, looks[..., keep, :]], axis=-2)
                turning = np.ptp(np.unwrap(headings, axis=1), axis=1) > 1e-6
            boxes = joint_bounds(rig, frame, joints, rotations) + \
                (reach + EXTENT_SLACK) * np.array([[-1.0], [1.0]])
            for n, k in enumerate(chunk):
                if not bake_all and need[n] <= BAKE_TOLERANCE and \
                        sinks[n] <= BAKE_TOLERANCE and not turning[n]:
                    continue
                placed[k] = roots[n]
                # before and after the shot the run's translations go on under the held
                # first and last poses: the skeleton shifts with its root joint
                times = sorted(set(range(1, frames + 1)) |
                               {int(t) - int(phases[k]) for t in clip_times})
                held = np.clip(np.array(times) - 1, 0, frames - 1)
                shift = rig.translations[np.clip(np.array(times) - 1 + phases[k], 0,
                                                 len(rig.rotations) - 1), root] - \
                    rig.translations[frame[n, held], root]
                out[int(k)] = {"joints": joints, "rotations": rotations[n],
                               "extents": list(zip(times, (boxes[n, held] + shift[:, None])
                                                   .astype(np.float32), strict=True))}
    return out


BAKE_TOLERANCE = 0.005   # metres: a rigid stance whose planted feet all stay this near, and
# whose tails and arms stay out of the ground, keeps the shared run (its own would cost 16
# bytes a joint a frame in population.usdc)
EXTENT_SLACK = 1e-4   # metres an extent is grown by, past float32 rounding
