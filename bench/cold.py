"""Whole-asset builds as a farm runs them: `bestiary build` in a fresh process each time
(interpreter start and imports included), default config, no stage cache.

    python -m bench.cold [--repeat 3] [--random 30]

One line for the anchor 30-joint quadruped (bench/quadruped30.toml, a copy of
../shared/bench/quadruped30.toml): the median wall time next to the sum of its stage times,
so that start-up and import cost shows as the difference. With --random N, one line for N
random body plans (`bestiary random --count N --seed 1`): median and p95 wall per asset.
The bestiary package is byte-compiled first, as a wheel's install does.
With --world, one line for `make world`'s command (configs/world.toml, --jobs 2) on an empty
stage cache, then run again unchanged into the same folder.
Targets (issue 20): quadruped <= 1.0 s wall; random median <= 2.0 s, p95 <= 5 s; the world
cold <= 60 s, an unchanged rerun <= 5 s.
"""

from __future__ import annotations

import argparse
import re
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from bench.common import emit, reference_ms

REPO = Path(__file__).resolve().parent.parent
QUADRUPED = REPO / "bench" / "quadruped30.toml"
STAGE_LINE = re.compile(r"^\[\d+/\d+\] \S+ (\w+)\s+([0-9.]+) s")
BESTIARY = Path(sys.executable).parent / "bestiary"


def compile_bytecode() -> Path:
    """Byte-compile the bestiary package that `bestiary` imports, as pip does when it
    installs the wheel on a farm node; returns its folder. From a source checkout under
    PYTHONDONTWRITEBYTECODE (or a read-only one) every fresh process would otherwise compile
    the modules that changed since their bytecode was written (40 of them cost a build
    0.05 s), which no installed bestiary pays."""
    python = str(BESTIARY.parent / "python")
    where = subprocess.run([python, "-c", "import bestiary; print(bestiary.__path__[0])"],
                           capture_output=True, text=True, check=True).stdout.strip()
    subprocess.run([python, "-m", "compileall", "-q", where], check=True, capture_output=True)
    return Path(where)


def build_once(genome: Path, out: Path) -> tuple[float, dict[str, float]]:
    """Wall seconds of one fresh-process build, and each stage's own seconds."""
    started = time.perf_counter()
    run = subprocess.run([str(BESTIARY), "build", str(genome), "-o", str(out), "--no-cache"],
                         capture_output=True, text=True)
    wall = time.perf_counter() - started
    if run.returncode != 0:
        raise SystemExit(f"{genome}: bestiary build failed ({run.returncode}):\n{run.stderr}")
    stages = {m.group(1): float(m.group(2))
              for m in map(STAGE_LINE.match, run.stderr.splitlines()) if m}
    return wall, stages


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--repeat", type=int, default=3, help="quadruped builds (median)")
    parser.add_argument("--random", type=int, default=0, help="random body plans to build")
    parser.add_argument("--world", action="store_true",
                        help="also build the default world cold and again (about 80 s)")
    args = parser.parse_args()
    compile_bytecode()
    with tempfile.TemporaryDirectory(prefix="bench-cold-") as tmp:
        runs = [build_once(QUADRUPED, Path(tmp) / f"q{k}") for k in range(args.repeat)]
        walls = [wall for wall, _ in runs]
        best = runs[int(np.argsort(walls)[len(walls) // 2])][1]
        emit("cold.quadruped30", wall_s=round(float(np.median(walls)), 3),
             walls_s=[round(w, 3) for w in walls], stage_sum_s=round(sum(best.values()), 3),
             start_and_imports_s=round(float(np.median(walls)) - sum(best.values()), 3),
             stages_s={k: round(v, 3) for k, v in best.items()}, target_s=1.0,
             reference_ms=reference_ms())
        if args.random:
            folder = Path(tmp) / "genomes"
            subprocess.run([str(BESTIARY), "random", "--count", str(args.random), "--seed", "1",
                            "-o", str(folder), "-q"], check=True, capture_output=True)
            runs = [build_once(g, Path(tmp) / "r") for g in sorted(folder.glob("*.toml"))]
            walls = [wall for wall, _ in runs]
            stage_medians = {name: round(float(np.median([s.get(name, 0.0) for _, s in runs])), 3)
                             for name in runs[0][1]}
            emit("cold.random", count=len(walls), median_s=round(float(np.median(walls)), 3),
                 p95_s=round(float(np.percentile(walls, 95)), 3),
                 worst_s=round(max(walls), 3), stage_medians_s=stage_medians,
                 targets={"median_s": 2.0, "p95_s": 5.0}, reference_ms=reference_ms())
        if args.world:
            emit("cold.world", **world_twice(Path(tmp)), targets={"cold_s": 60.0, "rerun_s": 5.0},
                 reference_ms=reference_ms())


def world_twice(tmp: Path) -> dict:
    """Wall seconds of `bestiary world configs/world.toml --jobs 2` on an empty cache, then
    of the same command again (nothing changed), and the stage lines the second printed."""
    command = [str(BESTIARY), "world", str(REPO / "configs" / "world.toml"), "-o",
               str(tmp / "world"), "--jobs", "2", "--cache-dir", str(tmp / "world-cache")]
    walls, last = [], None
    for _ in range(2):
        started = time.perf_counter()
        last = subprocess.run(command, capture_output=True, text=True)
        walls.append(round(time.perf_counter() - started, 2))
        if last.returncode != 0:
            raise SystemExit(f"bestiary world failed ({last.returncode}):\n{last.stderr}")
    return {"cold_s": walls[0], "rerun_s": walls[1],
            "rerun_up_to_date": "world: up to date" in last.stderr}


if __name__ == "__main__":
    main()
