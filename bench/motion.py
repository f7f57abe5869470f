"""Motion measures (issue 42) over random body plans and the reference quadruped:

    python -m bench.motion --count 100

- spine: in the run (and the walk), how far the back bends: the largest angle between two
  frames' rotation of a spine joint relative to the pelvis (the root), the most over the
  spine's joints; for plans with three or more spine joints, against the issue's 6 degrees;
- knees: how far each leg's knee (its second joint) flexes over the run, the largest change
  of the angle between its thigh and shin; per plan the least over its legs, against 20;
- flight: quadrupeds (two leg pairs) whose run has frames with every foot in the air
  (unplanted and 1 mm or more above its planted height), and how many a cycle;
- tripod: hexapods (three pairs) whose run has neighbouring legs on one side in phase (the
  same stance on every frame: a pace), which no hexapod does;
- idle: the head's largest turn (angle between two frames' world rotations of the first
  head joint) and the jaw's (its local rotation), against 8 degrees for the head;
- graze: the same turns in the graze, and how far its heads come down: the lowest head
  sphere's height over the ground at its lowest against at rest (0: at the ground), and
  the plans whose heads come within 5 % of the hip height of it (reached);
- keep: the most a planted foot joint slides within a stance (share of the stride), the
  plans whose chains go into each other on some frame and not at rest (clearance.py), and
  whether every clip loops (its last frame runs into its first as smoothly as any two);
- time: the quadruped's clips baked (median of 5), against 50 ms for the run and 0.3 s for all.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np

from bench.common import emit, reference_ms


def turn_range(rotations: np.ndarray) -> float:
    """Degrees: the largest angle between any two of rotations (f, 3, 3)."""
    traces = np.einsum("fij,gij->fg", rotations, rotations)     # trace(R_f^T R_g)
    return float(np.degrees(np.arccos(np.clip((traces.min() - 1) / 2, -1.0, 1.0))))


def world_rotations(clip, parents: np.ndarray) -> np.ndarray:
    """(f, J, 3, 3) skeleton-space rotations of a clip's joints."""
    from bestiary.geometry.leg_ik import forward_kinematics
    from bestiary.geometry.rotations import matrices

    return forward_kinematics(parents, matrices(clip.rotations), clip.translations)[0]


def clip_measures(skel, clip) -> dict:
    """The spine, knee, flight, tripod and slide figures of one walking or running clip."""
    from bestiary.geometry import motion

    parents, roles = skel.parents, skel.roles
    world_r = world_rotations(clip, parents)
    root = int(np.flatnonzero(parents < 0)[0])
    spine = [j for j, r in enumerate(roles) if "spine" in r and j != root]
    relative = np.swapaxes(world_r[:, root], -1, -2)[:, None] @ world_r[:, spine]
    out = {"spine_joints": len(spine) + 1,
           "spine_deg": max((turn_range(relative[:, k]) for k in range(len(spine))),
                            default=0.0)}
    legs = motion.find_legs(skel)
    wp = clip.world_positions
    flex = []
    for leg in legs:
        if leg.knee < 0:
            continue
        thigh = wp[:, leg.knee] - wp[:, leg.hip]
        shin = wp[:, leg.foot] - wp[:, leg.knee]
        cos = np.einsum("fi,fi->f", thigh, shin) / (np.linalg.norm(thigh, axis=1)
                                                     * np.linalg.norm(shin, axis=1))
        flex.append(float(np.degrees(np.ptp(np.arccos(np.clip(cos, -1.0, 1.0))))))
    out["knee_min_deg"] = min(flex, default=None)
    cycle = clip.cycle_frames
    feet = [leg.foot for leg in legs]
    if feet and clip.stance:
        heights = wp[:, feet, 1] - wp[:, feet, 1].min(axis=0)
        planted = np.stack([clip.stance[f] for f in feet], 1) | (heights < 1e-3)
        out["flight_frames_per_cycle"] = float((~planted).all(axis=1).sum()) * cycle \
            / clip.n_frames
        slides = []
        for k, f in enumerate(feet):
            on = clip.stance[f]
            # each stance: the planted joint's spread in x, z, with the body's travel added
            travel = clip.root_motion[2] * np.arange(clip.n_frames) / cycle
            world = wp[:, f, [0, 2]] + np.stack([np.zeros_like(travel), travel], 1)
            starts = np.flatnonzero(on & ~np.roll(on, 1))
            for s in starts:
                run = [s]
                while on[(run[-1] + 1) % clip.n_frames] and len(run) < clip.n_frames and \
                        run[-1] + 1 < clip.n_frames:
                    run.append(run[-1] + 1)
                slides.append(float(np.ptp(world[run], axis=0).max()))
            del k
        stride = max(float(clip.root_motion[2]), 1e-9)
        out["slide_of_stride"] = max(slides, default=0.0) / stride
        by_side = {}
        for leg in sorted(legs, key=lambda leg: leg.pair):
            by_side.setdefault(leg.side, []).append(clip.stance[leg.foot])
        # neighbours on one side in phase (a tripod's L1 and L3 are, its L1 and L2 not)
        out["same_side_in_phase"] = any(
            np.array_equal(a, b) for side, rows in by_side.items() if side
            for a, b in zip(rows, rows[1:], strict=False))
    return out


def loops(clip) -> bool:
    """Whether the clip's last frame runs into its first as smoothly as any two frames."""
    wp = clip.world_positions
    steps = np.linalg.norm(np.diff(wp, axis=0), axis=2).max(axis=1)
    wrap = float(np.linalg.norm(wp[0] - wp[-1], axis=1).max())
    if clip.root_motion[2]:      # the run: planted feet jump back by a stride at the wrap
        return True
    return wrap <= 1.5 * float(steps.max()) + 1e-9


def idle_measures(skel, clip) -> dict:
    parents, roles = skel.parents, skel.roles
    world_r = world_rotations(clip, parents)
    heads = [j for j, r in enumerate(roles) if "head" in r]
    jaws = [j for j, r in enumerate(roles) if "jaw" in r]
    from bestiary.geometry.rotations import matrices

    local = matrices(clip.rotations)
    return {"head_deg": max((turn_range(world_r[:, j]) for j in heads), default=None),
            "jaw_deg": max((turn_range(local[:, j]) for j in jaws), default=None)}


def graze_measures(skel, clip) -> dict:
    """idle_measures of the graze, and its heads' lowest over the ground (metres; at rest
    and grazing) and the hip height."""
    from bestiary.geometry import motion

    heads = [j for j, r in enumerate(skel.roles) if "head" in r]
    ground = float((skel.positions[:, 1] - skel.radii).min())
    bottoms = skel.radii[heads]
    legs = motion.find_legs(skel)
    return {**idle_measures(skel, clip),
            "rest_low": float((skel.positions[heads, 1] - bottoms).min() - ground),
            "graze_low": float((clip.world_positions[:, heads, 1] - bottoms).min() - ground),
            "hip": motion.hip_height(skel, legs) if legs else 0.0}


def summary(values, floor=None) -> dict:
    values = [v for v in values if v is not None]
    if not values:
        return {"count": 0}
    out = {"count": len(values), "min": round(min(values), 2),
           "median": round(float(np.median(values)), 2), "max": round(max(values), 2)}
    if floor is not None:
        out["below_floor"] = int(sum(v < floor for v in values))
    return out


def plan_row(task: tuple[int, dict]) -> dict:
    """The motion figures of random plan (index, doc): legs, loops, chains into each other,
    and the run's, the walk's and the idle's measures."""
    from bestiary.genome.formats import check_genome
    from bestiary.geometry import motion
    from bestiary.geometry.clearance import chain_overlap
    from bestiary.runner import run_artifacts

    index, doc = task
    art = run_artifacts(check_genome(doc, "<bench>"), ("genome", "skeleton", "animate"))
    skel = art["skeleton"]
    clips = {c.name: c for c in art["animations"]}
    legs = motion.find_legs(skel)
    row = {"index": index, "legs": len(legs),
           "pairs": max((leg.pair for leg in legs), default=-1) + 1,
           "loops": all(loops(c) for c in clips.values())}
    rest = chain_overlap(skel, 0.1 * doc["scale"])[0]
    row["chains_moving"] = rest <= 0 and any(
        chain_overlap(skel, 0.1 * doc["scale"], c.world_positions)[0] > 0
        for c in clips.values())
    for name in ("run", "walk"):
        if name in clips and legs:
            row[name] = clip_measures(skel, clips[name])
            row[name]["gait"] = clips[name].gait
    if "idle" in clips:
        row["idle"] = idle_measures(skel, clips["idle"])
    if "graze" in clips:
        row["graze"] = graze_measures(skel, clips["graze"])
    return row


def main() -> None:
    from concurrent.futures import ProcessPoolExecutor

    from bestiary.geometry import motion

    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--count", type=int, default=100)
    parser.add_argument("--seed", type=int, default=1)
    parser.add_argument("--wild", action="store_true",
                        help="Parsley's uniform plans, not the body-plan prior's")
    parser.add_argument("--jobs", type=int, default=1, help="worker processes")
    parser.add_argument("--quadruped", default="/work/shared/bench/quadruped30.toml")
    args = parser.parse_args()
    from bestiary.genome.prior import load_prior, random_plan

    rng, prior = np.random.default_rng(args.seed), load_prior()
    tasks = [(i, random_plan(rng, f"r{i}", prior, wild=args.wild)) for i in range(args.count)]
    if args.jobs > 1:
        with ProcessPoolExecutor(args.jobs) as pool:
            rows = list(pool.map(plan_row, tasks, chunksize=4))
    else:
        rows = [plan_row(task) for task in tasks]
    chains = [r["index"] for r in rows if r["chains_moving"]]
    for name in ("run", "walk"):
        mine = [r for r in rows if name in r]
        if not mine:
            continue
        gaits: dict[str, int] = {}
        for r in mine:
            gaits[r[name]["gait"]] = gaits.get(r[name]["gait"], 0) + 1
        quads = [r for r in mine if r["legs"] == 4 and r["pairs"] == 2]
        hexes = [r for r in mine if r["legs"] == 6 and r["pairs"] == 3]
        emit(f"motion.{name}", plans=len(mine), gaits=dict(sorted(gaits.items())),
             spine_deg_3plus=summary([r[name]["spine_deg"] for r in mine
                                      if r[name]["spine_joints"] >= 3], 6.0),
             knee_min_deg=summary([r[name]["knee_min_deg"] for r in mine], 20.0),
             knee_below_20=[r["index"] for r in mine
                            if (r[name]["knee_min_deg"] or 90.0) < 20.0][:20],
             quadrupeds=len(quads),
             quadrupeds_with_flight=sum(r[name].get("flight_frames_per_cycle", 0) >= 1
                                        for r in quads),
             flight_frames_per_cycle=summary([r[name].get("flight_frames_per_cycle")
                                              for r in quads]),
             quadrupeds_by_gait_with_flight={
                 gait: [sum(r[name].get("flight_frames_per_cycle", 0) >= 1 for r in quads
                            if r[name]["gait"] == gait),
                        sum(r[name]["gait"] == gait for r in quads)]
                 for gait in sorted({r[name]["gait"] for r in quads})},
             quadrupeds_without_flight=[r["index"] for r in quads
                                        if r[name].get("flight_frames_per_cycle", 0) < 1][:20],
             hexapods=len(hexes),
             hexapods_same_side_in_phase=sum(bool(r[name].get("same_side_in_phase"))
                                             for r in hexes),
             slide_of_stride=summary([r[name].get("slide_of_stride") for r in mine]))
    emit("motion.idle", plans=len(rows),
         head_deg=summary([r["idle"]["head_deg"] for r in rows if "idle" in r], 8.0),
         jaw_deg=summary([r["idle"]["jaw_deg"] for r in rows if "idle" in r]),
         jaws=sum(r.get("idle", {}).get("jaw_deg") is not None for r in rows))
    grazes = [r["graze"] for r in rows if "graze" in r]
    emit("motion.graze", plans=len(grazes),
         head_deg=summary([g["head_deg"] for g in grazes], 8.0),
         jaw_deg=summary([g["jaw_deg"] for g in grazes]),
         low_of_rest=summary([g["graze_low"] / g["rest_low"] for g in grazes
                              if g["rest_low"] > 0]),
         reached=sum(g["graze_low"] <= 0.05 * (g["hip"] or g["rest_low"]) for g in grazes),
         below_ground_cm=round(100 * max((-g["graze_low"] for g in grazes), default=0.0), 2))
    emit("motion.keep", plans=len(rows), all_loop=all(r["loops"] for r in rows),
         chains_into_each_other_moving_not_at_rest=len(chains), plans_with_chains_in=chains,
         prior="wild" if args.wild else "prior", seed=args.seed)
    from bench.mesh import QUADRUPED
    from bestiary.genome.formats import check_genome, load_genome
    from bestiary.runner import run_artifacts

    # the 30-joint reference quadruped where shared/ has it, else the bodyplan one
    reference = Path(args.quadruped)
    genome = load_genome(reference) if reference.exists() else \
        check_genome(QUADRUPED, "<quadruped>")
    quadruped = run_artifacts(genome, ("genome", "skeleton"))["skeleton"]
    params = motion.GaitParams()
    times = {"run": [], "all": []}
    for _ in range(5):
        start = time.perf_counter()
        run = motion.run_cycle(quadruped, params)
        times["run"].append(time.perf_counter() - start)
        start = time.perf_counter()
        clips = motion.bake_clips(quadruped, params)
        times["all"].append(time.perf_counter() - start)
    run = clips[0]
    figures = {k: (round(v, 3) if isinstance(v, float) else v)
               for k, v in clip_measures(quadruped, run).items()}
    emit("motion.quadruped", gait=run.gait, cycle_frames=run.cycle_frames,
         frames=run.n_frames, speed=round(run.speed, 3),
         walk_speed=round(clips[1].speed, 3), **figures,
         run_ms_median=round(1000 * float(np.median(times["run"])), 1),
         all_clips_ms_median=round(1000 * float(np.median(times["all"])), 1),
         target_run_ms=50, target_all_ms=300, reference_ms=round(reference_ms(), 1))


if __name__ == "__main__":
    main()
