"""Mesh benchmark: soundness, volume ratio, time and memory of the implicit mesher over random
genomes (body plans from `bestiary random`, plus jittered hand skeletons), and the time of
a 30-joint quadruped at the default budget.

    python -m bench.mesh [--count N] [--seed S]
"""

from __future__ import annotations

import argparse

import numpy as np

from bench.common import Timer, emit, peak_rss_mb
from pipeline.genome.bodyplan import random_bodyplan
from pipeline.genome.formats import check_genome
from pipeline.geometry.mesh_checks import check_mesh
from pipeline.geometry.skin import union_volume
from pipeline.runner import run_artifacts

QUADRUPED = {"format": "bodyplan", "name": "quadruped", "heads": 1, "tails": 1, "leg_pairs": 2,
             "arm_pairs": 0, "neck_length": 3, "torso_length": 4, "tail_length": 4}


def jittered_hand(rng: np.random.Generator, name: str) -> dict:
    """A palm with 3-6 jittered fingers of 2-4 joints: the branchy case meshers fail on."""
    joints = [{"name": "wrist", "offset": [0.0, 0.5, 0.0], "radius": 0.035},
              {"name": "palm", "parent": "wrist", "offset": [0.0, 0.0, 0.07], "radius": 0.045}]
    fingers = int(rng.integers(3, 7))
    for f in range(fingers):
        x = (f - (fingers - 1) / 2) * 0.024 * rng.uniform(0.9, 1.2)
        parent = "palm"
        for k in range(int(rng.integers(2, 5))):
            name_k = f"f{f}_{k}"
            offset = [x * (1.3 if k == 0 else 0.15) + rng.normal(0, 0.002), rng.normal(0, 0.004),
                      (0.05 if k == 0 else 0.03) * rng.uniform(0.8, 1.2)]
            joints.append({"name": name_k, "parent": parent, "offset": offset,
                           "radius": float(0.009 - 0.0007 * k)})
            parent = name_k
    return {"format": "skeleton", "name": name, "joints": joints}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--count", type=int, default=1000)
    parser.add_argument("--seed", type=int, default=1)
    args = parser.parse_args()
    stages = ("genome", "skeleton", "mesh")
    quad = check_genome(QUADRUPED, "<quadruped>")
    times = []
    for _ in range(5):
        art = run_artifacts(quad, stages)
        times.append(art["results"][2].seconds)
    emit("mesh.quadruped", joints=len(art["skeleton"]), triangles=len(art["mesh"].face_counts),
         mesh_seconds_min=min(times), mesh_seconds_median=float(np.median(times)),
         target_seconds=0.150)

    rng = np.random.default_rng(args.seed)
    rows = []
    for i in range(args.count):
        doc = (random_bodyplan(rng, f"r{i}") if i % 4 else jittered_hand(rng, f"h{i}"))
        genome = check_genome(doc, "<bench>")
        with Timer() as timer:
            try:
                art = run_artifacts(genome, stages)
                mesh = art["mesh"]
                report = check_mesh(mesh.points, mesh.face_counts, mesh.face_indices)
                sound = report.sound
                ratio = report.volume / union_volume(art["skeleton"], samples=400_000)
            except Exception as exc:  # a failure is a data point here, not a crash
                sound, ratio = False, float("nan")
                emit("mesh.failure", genome=doc["name"], error=str(exc)[:300])
        rows.append((sound, ratio, timer.seconds))
    sound = np.array([r[0] for r in rows])
    ratios = np.array([r[1] for r in rows])
    seconds = np.array([r[2] for r in rows])
    emit("mesh.random", mesher="implicit", count=args.count,
         sound_share=float(sound.mean()), volume_ratio_median=float(np.nanmedian(ratios)),
         volume_ratio_worst=float(ratios[np.nanargmax(np.abs(ratios - 1.0))]),
         seconds_median=float(np.median(seconds)),
         seconds_p95=float(np.percentile(seconds, 95)), peak_rss_mb=peak_rss_mb())


if __name__ == "__main__":
    main()
