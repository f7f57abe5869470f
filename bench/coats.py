"""Coat measures (issue 43) over random body plans and the examples, read back from the
baked base colour maps of the LOD 0 skin (geometry/surface/coat_measures.py):

- seams: the share of edges with a colour jump over 0.15 on UV seam edges over the share
  on interior edges (target <= 1.1);
- countershading: the trunk's mean belly luminance over its back's (>= 1.3 on every look
  but the zebra's), and for the zebra the dark share under the belly over the back's
  ([0.8, 1.25]);
- stripe orientation (tiger, zebra): in degrees from across the chain, on the torso's and
  the legs' upper flanks, the stripes' mean direction (the gradients' structure tensor;
  target <= 25) and the stricter median of each face's angle;
- feature size over local width: per creature, the spread (largest over smallest) of the
  parts' ratios (<= 2), and the spread of the creatures' medians across plans of
  0.3 - 6 m;
- the bake's seconds at 1024^2, two looks (tiger, hippo), on the benchmark quadruped.

    python -m bench.coats --count 24
"""

from __future__ import annotations

import argparse

import numpy as np

from bench.common import Timer, emit

LOOKS = ("tiger", "zebra", "leopard", "giraffe", "hippo", "reptile", "insect")
STAGES = ("genome", "skeleton", "mesh", "smooth", "uv")


def measure(genome, res: int) -> dict:
    """{look: measures} for one genome's coats baked at res (the maps as the texture stage
    bakes them, before they are written as 8-bit PNGs)."""
    from bestiary.geometry.surface import coat_measures as cm
    from bestiary.geometry.surface.body_frame import body_frames
    from bestiary.geometry.surface.coats import bake_looks
    from bestiary.runner import run_artifacts
    from bestiary.stages.texture import look_palettes

    art = run_artifacts(genome, STAGES, ["mesh.triangle_budget=8000", "smooth.lod_budgets=[]",
                                         f"uv.resolution={res}"])
    mesh, atlas = art["mesh"], art["uv"]
    rng = np.random.default_rng(7)
    maps = bake_looks(mesh, atlas, art["skeleton"], look_palettes({}, LOOKS, rng), rng,
                      resolution=res, looks=LOOKS)
    tris = mesh.triangles()
    index = atlas.indices.reshape(-1, 3)
    frames = body_frames(mesh.points, art["skeleton"])
    out = {}
    for look, images in maps.items():
        image = images["basecolor"][0]
        args = (mesh.points, tris, atlas.values, index, image, frames)
        chains = frames.chain[tris[:, 0]]
        row = {**cm.seam_ratio(tris, atlas.values, index, image, chains),
               **cm.countershading(*args), **cm.feature_sizes(*args)}
        if look in ("tiger", "zebra"):
            row.update(cm.stripe_orientation(*args))
        out[look] = row
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--count", type=int, default=24)
    parser.add_argument("--seed", type=int, default=43)
    parser.add_argument("--resolution", type=int, default=512)
    parser.add_argument("--timing", type=int, default=3, help="bake repeats (0: none)")
    args = parser.parse_args()
    if args.timing:
        timing(args.timing)
    from bestiary.genome.bodyplan import random_bodyplan
    from bestiary.genome.formats import check_genome

    rng = np.random.default_rng(args.seed)
    rows = {look: [] for look in LOOKS}
    lengths = []
    for i in range(args.count):
        doc = random_bodyplan(rng, f"c{i}")
        # spread the plans over 0.3 - 6 m long bodies (a log-uniform scale)
        doc["scale"] = float(np.exp(rng.uniform(np.log(0.25), np.log(3.0))))
        genome = check_genome(doc, "<bench>")
        lengths.append(doc["scale"])
        for look, row in measure(genome, args.resolution).items():
            rows[look].append(row)
            emit("coats.plan", plan=i, scale=round(doc["scale"], 3), look=look, **row)
    for look, found in rows.items():
        emit("coats.look", look=look, creatures=len(found), **summary(look, found))


def summary(look: str, found: list[dict]) -> dict:
    def values(key):
        return np.array([r[key] for r in found if r.get(key) is not None], dtype=np.float64)

    out = {}
    seams = values("seam_ratio")
    out["seam_ratio_median"] = round(float(np.median(seams)), 3)
    out["seam_ratio_p90"] = round(float(np.percentile(seams, 90)), 3)
    # pooled over the plans: a plan whose coat has almost no jumps either side (a hippo's
    # 0.0004) gives a ratio of noise, or of nothing over nothing
    pooled = values("seam_jump_share").mean() / max(values("interior_jump_share").mean(), 1e-9)
    out["seam_ratio_pooled"] = round(float(pooled), 3)
    counted = values("interior_jump_share") >= 0.005
    out["plans_with_jumps"] = int(counted.sum())
    if counted.any():
        out["seam_ratio_p90_with_jumps"] = round(float(np.percentile(seams[counted], 90)), 3)
        out["seam_ratio_max_with_jumps"] = round(float(seams[counted].max()), 3)
    by_part = values("seam_ratio_by_part")[counted]
    if len(by_part):
        out["seam_ratio_by_part_median"] = round(float(np.median(by_part)), 3)
        out["seam_ratio_by_part_p90"] = round(float(np.percentile(by_part, 90)), 3)
        out["seam_ratio_by_part_max"] = round(float(by_part.max()), 3)
    disagree = values("seam_disagree_share")
    out["seam_disagree_median"] = round(float(np.median(disagree)), 4)
    out["seam_disagree_p90"] = round(float(np.percentile(disagree, 90)), 4)
    shade = values("belly_over_back")
    out["belly_over_back_min"] = round(float(shade.min()), 3) if len(shade) else None
    out["belly_over_back_median"] = round(float(np.median(shade)), 3) if len(shade) else None
    if look == "zebra":
        dark = values("dark_share_belly_over_back")
        out["dark_belly_over_back_median"] = round(float(np.median(dark)), 3)
        out["dark_belly_over_back_range"] = [round(float(dark.min()), 3),
                                             round(float(dark.max()), 3)]
        out["dark_belly_over_back_within"] = int(((dark >= 0.8) & (dark <= 1.25)).sum())
    spread = values("feature_over_width_spread")
    median = values("feature_over_width_median")
    out["feature_spread_in_creature_median"] = round(float(np.median(spread)), 3)
    out["feature_spread_in_creature_p90"] = round(float(np.percentile(spread, 90)), 3)
    out["feature_over_width_across_plans"] = round(float(median.max() / median.min()), 3)
    for part in ("torso", "legs"):
        for kind in ("", "median_"):
            angles = values(f"{part}_{kind}degrees")
            if len(angles):
                out[f"{part}_{kind}degrees_median"] = round(float(np.median(angles)), 1)
                out[f"{part}_{kind}degrees_p90"] = round(float(np.percentile(angles, 90)), 1)
                out[f"{part}_{kind}within_25"] = int((angles <= 25).sum())
    return out


def timing(repeat: int) -> None:
    from bench.mesh import QUADRUPED
    from bestiary.genome.formats import check_genome
    from bestiary.geometry.surface.coats import bake_looks
    from bestiary.runner import run_artifacts
    from bestiary.stages.texture import look_palettes

    genome = check_genome(QUADRUPED, "<quadruped>")
    art = run_artifacts(genome, ("genome", "skeleton", "mesh", "smooth", "uv"),
                        ["mesh.triangle_budget=15000", "smooth.lod_budgets=[]"])
    looks = ("tiger", "hippo")
    times = []
    for _ in range(repeat):
        rng = np.random.default_rng(1)
        palettes = look_palettes({}, looks, rng)
        with Timer() as timer:
            bake_looks(art["mesh"], art["uv"], art["skeleton"], palettes, rng,
                       resolution=1024, looks=looks)
        times.append(timer.seconds)
    emit("coats.bake", looks=list(looks), resolution=1024,
         seconds_median=round(float(np.median(times)), 3))


if __name__ == "__main__":
    main()
