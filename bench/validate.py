"""Validation benchmark: `bestiary validate` on the default world (configs/world.toml, target
10 s on 2 cores) and on a full creature with and without its variant combinations.

    python -m bench.validate [--world out/world/world.usda] [--cache-dir DIR]

Without --world the default world is built first into a temporary folder (species from the
stage cache when they are there: about 1.5 minutes cold on 2 workers).
"""

from __future__ import annotations

import argparse
import tempfile
from pathlib import Path

from bench.common import Timer, emit, peak_rss_mb

REPO = Path(__file__).resolve().parent.parent


def mesh_rules_cache_clear() -> None:
    from bestiary.geometry import mesh_checks

    mesh_checks._REPORTS.clear()


def main() -> None:
    from bestiary.executor import ExecutorSpec
    from bestiary.genome.formats import load_genome
    from bestiary.runner import load_pipeline_config, run_iter
    from bestiary.validators import check_file
    from bestiary.validators.engine import variant_combinations
    from bestiary.world import build_world

    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--world", type=Path, help="an existing world.usda to validate")
    parser.add_argument("--cache-dir", type=Path, help="stage cache for the species")
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        world = args.world
        if world is None:
            world = build_world(REPO / "configs" / "world.toml", Path(tmp),
                                cache_dir=args.cache_dir, executor=ExecutorSpec("processes",
                                                                                jobs=2))
        mesh_rules_cache_clear()
        with Timer() as timer:
            findings = check_file(world)
        emit("validate.world", world=str(world), seconds=round(timer.seconds, 2),
             target_seconds=10.0, findings=len(findings), peak_rss_mb=round(peak_rss_mb(), 1))

        list(run_iter(load_genome(REPO / "configs" / "examples" / "lizard.toml"),
                      load_pipeline_config(None), Path(tmp) / "creature"))
        asset = Path(tmp) / "creature" / "creatures" / "lizard" / "lizard.usda"
        from pxr import Usd

        combinations = len(variant_combinations(Usd.Stage.Open(str(asset)))) + 1
        for variants in ("default", "all"):
            mesh_rules_cache_clear()     # the build's own validation checked these skins
            with Timer() as timer:
                found = check_file(asset, variants=variants)
            emit("validate.creature", creature="lizard", variants=variants,
                 combinations=1 if variants == "default" else combinations,
                 seconds=round(timer.seconds, 3), findings=len(found))


if __name__ == "__main__":
    main()
