"""Build benchmark: per-stage times and peak memory of the example creatures and of a 30-joint
quadruped (a body plan), cold versus a cached rebuild (which still validates: `validate` is
never cached), and the size of the cache entries.

    python -m bench.build
"""

from __future__ import annotations

import tempfile
from pathlib import Path

from bench.common import Timer, emit, peak_rss_mb
from bestiary.cache import StageCache
from bestiary.genome.formats import load_genome
from bestiary.paths import CONFIG_DIR
from bestiary.runner import load_pipeline_config, run_iter


def main() -> None:
    from bench.scaling import body_plan
    from bestiary.genome.formats import check_genome

    pipeline = load_pipeline_config(None)
    genomes = [load_genome(CONFIG_DIR / "examples" / f"{name}.toml")
               for name in ("lizard", "hydra")]
    genomes.append(check_genome(body_plan(0.0, "quadruped30"), "<bench>"))
    for genome in genomes:
        name = genome.name
        with tempfile.TemporaryDirectory() as tmp:
            cache = StageCache(Path(tmp) / "cache")
            with Timer() as cold:
                results = list(run_iter(genome, pipeline, Path(tmp) / "a", cache))
            with Timer() as warm:
                cached = list(run_iter(genome, pipeline, Path(tmp) / "b", cache))
            cache_bytes = cache.info()["bytes"]
        joints = int(next(r.summary for r in results if r.name == "skeleton").split()[0])
        emit("build.stages", creature=name, joints=joints,
             stages={r.name: round(r.seconds, 4) for r in results},
             cold_seconds=round(cold.seconds, 3), cached_seconds=round(warm.seconds, 3),
             all_cached=all(r.cached for r in cached if r.name != "validate"),
             cached_validate_seconds=round(next(r.seconds for r in cached
                                                if r.name == "validate"), 3),
             cache_mb=round(cache_bytes / 1e6, 2), peak_rss_mb=round(peak_rss_mb(), 1))


if __name__ == "__main__":
    main()
