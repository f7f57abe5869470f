"""Art measures (issue 21): do random body plans stand, and does their idle live? Do the
creatures of a built world stand on its ground and keep out of each other's way?

    python -m bench.art --count 1000
    python -m bench.art --count 200 --skin 40      # plausibility, head shares on 40 skins
    python -m bench.art --count 200 --wild         # Parsley's uniform plans
    python -m bench.art --count 0 --world out/world/world.usda

- plausible (issue 41): the share of random plans (the body-plan prior's, or with --wild
  Parsley's) that read as animals by genome.prior.plausibility: at most 3 heads, 2 tails
  and 2 arm pairs, necks no longer than 1.2 torsos, legs tapering 1.3x or more from hip to
  ankle, the torso's widest radius 1.8x the thigh's or more; the medians of the taper and
  of that ratio; and over the first `--skin` of them, skinned (mesh, smooth), each head's
  share of the skin's area (3 % or more to pass) and of LOD 0's triangles (a face goes to
  the joint whose sphere it lies nearest);

- standing: the share of random body plans (with legs) whose centre of mass (the bones'
  round cones) lies inside the polygon of the soles with the margin the tests ask (2 % of
  the body's length; a biped's quarter foot radius), and the margins' spread;
- idle: over the first `--idle` of them, how far the head, tail and arms move and the body
  sways over the idle, as fractions of the body's length (the sway: of hip height; a part
  below 2 % of the body also counts as moving at 15 % of its own reach, the farthest its
  joints lie from where it leaves the body), against
  the 2 % floor of tests/stages/test_animate.py;
- legs: over those with two or more leg pairs, how many have neighbouring legs on one side
  that touch (bones sampled as round cones, below mid-thigh) at rest, on some frame of the
  run or of the idle, by how much (sections), the run's stride in hip heights (2.3 at
  full length; shorter where the legs would touch), and which gaits the runs use;
- chains: how many body plans have two different chains (arms, necks, tails, legs) whose
  bones, as round cones of the joints' radii, go into each other at rest beyond each
  chain's first bone (fused in the skin), by how much, and which roles; over the first
  `--idle`, the same on any frame of the run and of the idle;
- with --world, read back from the published world: the share of planted foot-frames whose
  foot joint is within 2 cm of its planted height over the terrain right under it, how far
  planted feet slide (in turns and on the straight, as fractions of the stride), and the
  pairs of creatures whose footprint rectangles overlap on some frame of the shot.
"""

from __future__ import annotations

import argparse

import numpy as np

from bench.common import emit
from bestiary.genome.prior import plausibility
from bestiary.geometry.clearance import chain_overlap
from bestiary.stages.mesh import MeshConfig


def main() -> None:
    from bestiary.genome.formats import check_genome
    from bestiary.genome.prior import load_prior, random_plan
    from bestiary.geometry import motion
    from bestiary.geometry.balance import bone_centre_of_mass, soles, support_depth
    from bestiary.runner import run_artifacts

    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--count", type=int, default=200)
    parser.add_argument("--idle", type=int, default=50)
    parser.add_argument("--seed", type=int, default=1)
    parser.add_argument("--world", help="a built world.usda to measure")
    parser.add_argument("--wild", action="store_true", help="Parsley's uniform plans")
    parser.add_argument("--skin", type=int, default=20,
                        help="plans skinned for the head shares (default 20)")
    parser.add_argument("--head-weight", type=float, default=MeshConfig.head_weight,
                        help="mesh.head_weight for the skinned plans (default: the mesh "
                        f"stage's, {MeshConfig.head_weight:g}; 1: off)")
    parser.add_argument("--only-plausible", action="store_true",
                        help="measure plausibility only (no rig, no animation)")
    args = parser.parse_args()
    if args.world:
        world_measures(args.world)
    if not args.count:
        return
    prior = load_prior()
    plausibility_figures(prior, args)
    if args.only_plausible:
        return
    rng = np.random.default_rng(args.seed)
    margins, stood, idle = [], 0, {"head": [], "tail": [], "arm": [], "sway": []}
    own = []     # (moved over the body's length, moved over the part's own reach) per part
    clashes, strides, gaits = [], [], {}
    fused: list[tuple[float, tuple[str, str]]] = []   # per plan: worst chain overlap, roles
    moving = []   # per plan with clips: the same over the run's frames and the idle's
    for i in range(args.count):
        doc = random_plan(rng, f"r{i}", prior, wild=args.wild)
        stages = ("genome", "skeleton", "animate") if i < args.idle else ("genome", "skeleton")
        art = run_artifacts(check_genome(doc, "<bench>"), stages)
        skel = art["skeleton"]
        legs = motion.find_legs(skel)
        length = float(np.ptp(skel.positions[:, 2]))
        fused.append(chain_overlap(skel, 0.1 * doc["scale"]))
        if "animations" in art:
            moving.append([chain_overlap(skel, 0.1 * doc["scale"], clip.world_positions)
                           for clip in art["animations"][:2]])
        if legs:
            need = 0.02 * length if len(legs) > 2 else \
                0.25 * min(skel.radii[j] for j, r in enumerate(skel.roles) if "foot" in r)
            depth = support_depth(soles(skel), bone_centre_of_mass(skel)[[0, 2]])
            margins.append((depth - need) / length)
            stood += int(depth >= need)
        if "animations" in art and len(legs) > 2:
            run, still = art["animations"][0], art["animations"][1]
            section = 0.1 * doc["scale"]
            clashes.append([-motion.leg_clearance(skel, legs, wp) / section
                            for wp in (skel.positions[None], run.world_positions,
                                       still.world_positions)])
            h = motion.hip_height(skel, legs)
            strides.append(run.root_motion[2] / h)
            gaits[run.gait] = gaits.get(run.gait, 0) + 1
        if "animations" in art:
            clip = next(c for c in art["animations"] if c.name == "idle")
            moved = np.linalg.norm(np.ptp(clip.world_positions, axis=0), axis=1) / length
            for role in ("head", "tail", "arm"):
                joints = [j for j, r in enumerate(skel.roles) if role in r]
                if joints:
                    idle[role].append(float(moved[joints].max()))
                    own.append((float(moved[joints].max()), own_motion(skel, role, moved,
                                                                       length)))
            if legs:
                idle["sway"].append(float(np.ptp(clip.world_positions[:, 0, 0]))
                                    / motion.hip_height(skel, legs))
    emit("art.standing", count=len(margins), standing=stood,
         share=round(stood / len(margins), 4),
         margin_over_need_p5=round(float(np.percentile(margins, 5)), 4),
         margin_over_need_median=round(float(np.median(margins)), 4))
    emit("art.idle", count=min(args.idle, args.count),
         **{f"{part}_min": round(min(v), 4) for part, v in idle.items() if v},
         **{f"{part}_median": round(float(np.median(v)), 4) for part, v in idle.items() if v},
         below_body_floor=int(sum(x < 0.02 for v in idle.values() for x in v)),
         # the floor: 2 % of the body's length, or 15 % of the part's own reach: a stub
         # tail or short arms (5-7 % of the body) are judged by the eye against their size
         below_floor=int(sum(body < 0.02 and reach < 0.15 for body, reach in own)))
    overlaps = [gap for gap, _ in fused if gap > 0]
    emit("art.chains", count=len(fused), overlapping=len(overlaps),
         worst_sections=round(max(overlaps, default=0.0), 3),
         by_roles=_by_roles(fused),
         animated=len(moving),
         **{f"overlapping_{clip}": sum(1 for row in moving if row[k][0] > 0)
            for k, clip in enumerate(("run", "idle"))},
         **{f"by_roles_{clip}": _by_roles([row[k] for row in moving])
            for k, clip in enumerate(("run", "idle"))},
         # fused at rest already, or only once moving
         overlapping_moving_not_at_rest=sum(
             1 for rest, row in zip(fused, moving, strict=False)
             if rest[0] <= 0 and max(gap for gap, _ in row) > 0))
    clashes = np.array(clashes).reshape(-1, 3)
    emit("art.legs", count=len(clashes),
         **{f"touching_{when}": int((clashes[:, k] > 0).sum())
            for k, when in enumerate(("rest", "run", "idle"))},
         worst_sections=round(float(clashes.max(initial=-np.inf)), 3),
         stride_per_hip_height_min=round(min(strides, default=0.0), 3),
         stride_per_hip_height_median=round(float(np.median(strides)) if strides else 0.0, 3),
         gaits=dict(sorted(gaits.items())))


def plausibility_figures(prior, args) -> None:
    """The art.plausible figures (see the module's docstring)."""
    from bestiary.genome.bodyplan import expand_bodyplan
    from bestiary.genome.formats import check_genome
    from bestiary.genome.prior import random_plan

    rng = np.random.default_rng(args.seed)
    passed, tapers, ratios, skins, kinds = 0, [], [], [], {}
    for i in range(args.count):
        doc = random_plan(rng, f"r{i}", prior, wild=args.wild)
        measures = plausibility(expand_bodyplan(doc))
        kind = doc.get("archetype", "parsley")
        kinds.setdefault(kind, [0, 0])
        kinds[kind][0] += 1
        if measures["leg_taper"] is not None:
            tapers.append(measures["leg_taper"])
            ratios.append(measures["torso_over_thigh"])
        if i < args.skin:
            shares = head_shares(check_genome(doc, "<bench>"), args.head_weight)
            skins.append((measures["plausible"] and min(a for a, _ in shares) >= 0.03,
                          measures["heads"], shares))
            measures["plausible"] &= skins[-1][0]
        passed += int(measures["plausible"])
        kinds[kind][1] += int(measures["plausible"])
    one = [s[0][1] for _, heads, s in skins if heads == 1]
    many = [t for _, heads, s in skins if heads > 1 for _, t in s]
    emit("art.plausible", count=args.count, prior="parsley" if args.wild else "archetypes",
         head_weight=args.head_weight,
         plausible=passed, share=round(passed / max(args.count, 1), 4),
         leg_taper_median=round(float(np.median(tapers)), 3) if tapers else None,
         leg_taper_min=round(float(np.min(tapers)), 3) if tapers else None,
         torso_over_thigh_median=round(float(np.median(ratios)), 3) if ratios else None,
         skinned=len(skins), skinned_plausible=sum(1 for ok, _, _ in skins if ok),
         head_area_share_min=round(min((a for _, _, s in skins for a, _ in s),
                                       default=0.0), 4),
         head_triangle_share_one_head_median=round(float(np.median(one)), 4) if one else None,
         head_triangle_share_one_head_min=round(float(np.min(one)), 4) if one else None,
         head_triangle_share_per_head_many_min=round(float(np.min(many)), 4) if many else None,
         by_archetype={k: f"{v[1]}/{v[0]}" for k, v in sorted(kinds.items())})


def head_shares(genome, head_weight: float = 1.0) -> list[tuple[float, float]]:
    """(share of the skin's area, share of LOD 0's faces) of each head: the faces whose
    centre lies nearest (by distance to the sphere) a joint of that head's chain (the head
    joint and the head-role joints below it)."""
    from bestiary.geometry.mesh_checks import triangulate
    from bestiary.runner import run_artifacts

    art = run_artifacts(genome, ("genome", "skeleton", "mesh", "smooth"),
                        [f"mesh.head_weight={head_weight}"])
    skel, mesh = art["skeleton"], art["lods"][0]
    tris = triangulate(mesh.face_counts, mesh.face_indices)
    corners = mesh.points[tris]
    centres = corners.mean(axis=1)
    areas = 0.5 * np.linalg.norm(np.cross(corners[:, 1] - corners[:, 0],
                                          corners[:, 2] - corners[:, 0]), axis=1)
    gaps = np.linalg.norm(centres[:, None] - skel.positions[None], axis=-1) - skel.radii[None]
    nearest = gaps.argmin(axis=1)
    roles = skel.roles
    parents = skel.parents
    head_of = np.full(len(parents), -1)
    for j in range(len(parents)):
        if "head" in roles[j]:
            head_of[j] = j if parents[j] < 0 or "head" not in roles[parents[j]] \
                else head_of[parents[j]]
    # a face counts once per triangle of its polygon: the triangles' share is the faces'
    out = []
    for head in sorted(set(head_of[head_of >= 0])):
        mine = head_of[nearest] == head
        out.append((float(areas[mine].sum() / areas.sum()), float(mine.mean())))
    return out or [(0.0, 0.0)]


def own_motion(skel, role: str, moved: np.ndarray, length: float) -> float:
    """The most any one chain of `role` moves over the clip (moved (J,): each joint's motion
    in body lengths), as a share of that chain's own reach: its joints' farthest from the
    chain's first joint, where it leaves the body (not from the spine joint it hangs on:
    across a fan of stub tails, that is mostly the fan's own breadth)."""
    from bestiary.geometry.skeleton import descends, first_of_role

    parents, positions, best = skel.parents, skel.positions, 0.0
    for root in first_of_role(skel, role):
        chain = [j for j in range(len(parents)) if descends(parents, j, root)]
        reach = float(np.linalg.norm(positions[chain] - positions[root], axis=1).max())
        if reach > 1e-9:
            best = max(best, float(moved[chain].max()) * length / reach)
    return best


def _by_roles(found: list[tuple[float, tuple[str, str]]]) -> dict[str, int]:
    """How many of chain_overlap's results overlap, by the two chains' roles."""
    return {"-".join(k): sum(1 for gap, roles in found if gap > 0 and roles == k)
            for k in sorted({roles for gap, roles in found if gap > 0})}


def world_measures(path: str) -> None:
    """Feet on the ground, slides and overlaps of the creatures of a published world."""
    from bestiary.geometry.world import crowd
    from bestiary.usd.world import read_crowd

    runs, info, height = read_crowd(path)
    emit_crowd("art.world", crowd.crowd_figures(runs, info, height, 24.0), len(runs))


def emit_crowd(name: str, figures: dict, creatures: int) -> None:
    gaps, slides = np.abs(figures["gaps"]), figures["slides"]

    def share(values, limit):   # None for a crowd with nothing of the kind (no stances)
        return round(float((values > limit).mean()), 4) if len(values) else None

    def top(values, q=100.0):
        return round(float(np.percentile(values, q)), 4) if len(values) else None

    emit(name, creatures=creatures, foot_frames=len(gaps),
         within_2cm=None if not len(gaps) else round(1.0 - share(gaps, 0.02), 4),
         gap_p95_cm=None if not len(gaps) else round(top(gaps, 95) * 100, 2),
         gap_worst_cm=None if not len(gaps) else round(top(gaps) * 100, 2),
         stances=len(slides), slide_over_5pct_of_stride=share(slides, 0.05),
         slide_p95_of_stride=top(slides, 95), slide_worst_of_stride=top(slides),
         footprints_overlapping=len(figures["pairs"]),
         footprints_most_at_once=figures["most_at_once"],
         bodies_touching=len(figures["touching"]), bodies_most_at_once=figures["most_touching"],
         pop_cm_per_frame2=round(figures["pop"] * 100, 2),
         sinking_over_5cm=int((figures["sinks"] > 0.05).sum()),
         sink_worst_cm=round(float(figures["sinks"].max(initial=0.0)) * 100, 1),
         **knee_figures(figures["knee_steps"], figures["knee_folds"]))


def knee_figures(steps: np.ndarray, folds: np.ndarray) -> dict:
    """The legs of creatures with their own clips whose knees snap (a one-frame change over
    10 degrees more than the clip's own) or fold deeper than the clip's deepest (by over
    1 degree), and the worst of each."""
    return {"own_legs": len(steps), "knee_snaps_over_10deg": int((steps > 10.0).sum()),
            "knee_step_excess_worst_deg": round(float(steps.max(initial=0.0)), 1),
            "knees_folding_deeper": int((folds > 1.0).sum()),
            "knee_fold_excess_worst_deg": round(float(folds.max(initial=0.0)), 1)}


if __name__ == "__main__":
    main()
