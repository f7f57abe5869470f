"""The benchmarks still run: each prints its JSON lines (figures are not asserted; targets
live in bench/README.md). bench.world once imported a props builder that had moved, and
nothing ran it."""

import json
import subprocess
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]


def test_bench_world_runs_at_a_small_size():
    done = subprocess.run([sys.executable, "-m", "bench.world", "--counts", "20",
                           "--seconds", "1", "--terrain", "33", "--rocks", "10"],
                          cwd=REPO, capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr[-2000:]
    lines = [json.loads(line) for line in done.stdout.splitlines() if line.startswith("{")]
    assert {line["bench"] for line in lines} == {"world.terrain", "world.props",
                                                 "world.compose"}
    compose = next(line for line in lines if line["bench"] == "world.compose")
    assert compose["instances"] == 20 and compose["paths_planned"] is True
