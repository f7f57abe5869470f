"""Art measures (issue 21): do random body plans stand, and does their idle live?

    python -m bench.art --count 1000

- standing: the share of random body plans (with legs) whose centre of mass (the bones'
  round cones) lies inside the polygon of the soles with the margin the tests ask (2 % of
  the body's length; a biped's quarter foot radius), and the margins' spread;
- idle: over the first `--idle` of them, how far the head, tail and arms move and the body
  sways over the idle, as fractions of the body's length (the sway: of hip height), against
  the 2 % floor of tests/stages/test_animate.py;
- legs: over those with two or more leg pairs, how many have same-side legs whose joint
  spheres overlap on some frame of the run, and by how much (sections), the worst first.
"""

from __future__ import annotations

import argparse

import numpy as np

from bench.common import emit


def main() -> None:
    from bestiary.genome.bodyplan import random_bodyplan
    from bestiary.genome.formats import check_genome
    from bestiary.geometry import gait
    from bestiary.geometry.balance import bone_centre_of_mass, soles, support_depth
    from bestiary.runner import run_artifacts

    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--count", type=int, default=200)
    parser.add_argument("--idle", type=int, default=50)
    parser.add_argument("--seed", type=int, default=1)
    args = parser.parse_args()
    rng = np.random.default_rng(args.seed)
    margins, stood, idle = [], 0, {"head": [], "tail": [], "arm": [], "sway": []}
    clashes = []
    for i in range(args.count):
        doc = random_bodyplan(rng, f"r{i}")
        stages = ("genome", "skeleton", "animate") if i < args.idle else ("genome", "skeleton")
        art = run_artifacts(check_genome(doc, "<bench>"), stages)
        skel = art["skeleton"]
        legs = gait.find_legs(skel)
        length = float(np.ptp(skel.positions[:, 2]))
        if legs:
            need = 0.02 * length if len(legs) > 2 else \
                0.25 * min(skel.radii[j] for j, r in enumerate(skel.roles) if "foot" in r)
            depth = support_depth(soles(skel), bone_centre_of_mass(skel)[[0, 2]])
            margins.append((depth - need) / length)
            stood += int(depth >= need)
        if "animations" in art and len(legs) > 2:
            clashes.append(same_side_overlap(skel, legs, art["animations"][0])
                           / (0.1 * doc["scale"]))
        if "animations" in art:
            clip = next(c for c in art["animations"] if c.name == "idle")
            moved = np.linalg.norm(np.ptp(clip.world_positions, axis=0), axis=1) / length
            for role in ("head", "tail", "arm"):
                joints = [j for j, r in enumerate(skel.roles) if role in r]
                if joints:
                    idle[role].append(float(moved[joints].max()))
            if legs:
                idle["sway"].append(float(np.ptp(clip.world_positions[:, 0, 0]))
                                    / gait.hip_height(skel, legs))
    emit("art.standing", count=len(margins), standing=stood,
         share=round(stood / len(margins), 4),
         margin_over_need_p5=round(float(np.percentile(margins, 5)), 4),
         margin_over_need_median=round(float(np.median(margins)), 4))
    emit("art.idle", count=min(args.idle, args.count),
         **{f"{part}_min": round(min(v), 4) for part, v in idle.items() if v},
         **{f"{part}_median": round(float(np.median(v)), 4) for part, v in idle.items() if v},
         below_floor=int(sum(x < 0.02 for v in idle.values() for x in v)))
    emit("art.legs", count=len(clashes), overlapping=int(sum(c > 0 for c in clashes)),
         worst_sections=round(max(clashes, default=0.0), 3),
         median_sections=round(float(np.median(clashes)) if clashes else 0.0, 3))


def same_side_overlap(skeleton, legs, run) -> float:
    """The deepest overlap (metres) of two joint spheres of neighbouring legs on one side,
    over every frame of `run` (0 when they keep apart)."""
    wp, radii, worst = run.world_positions, skeleton.radii, 0.0
    for side in ("L", "R"):
        same = sorted((leg for leg in legs if leg.side == side), key=lambda leg: leg.pair)
        for a, b in zip(same, same[1:], strict=False):
            for ja in a.chain[1:]:
                for jb in b.chain[1:]:
                    gap = np.linalg.norm(wp[:, ja] - wp[:, jb], axis=1).min()
                    worst = max(worst, float(radii[ja] + radii[jb] - gap))
    return worst


if __name__ == "__main__":
    main()
