"""`make bench`: run every benchmark at its default size, echo their JSON lines on stdout, and
write them as tables to bench/RESULTS.md (with the machine they ran on and the wall time).

    python -m bench.run [--results bench/RESULTS.md] [--quick]
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import time
from pathlib import Path

from bench.common import machine

# sized to finish inside 10 minutes on 2 cores; the full sweeps are their own commands
# (python -m bench.mesh --count 1000, python -m bench.surface --count 100, ...)
BENCHES = [["bench.build"], ["bench.mesh", "--count", "30", "--jobs", "2"], ["bench.animate"],
           ["bench.surface", "--count", "12"],
           ["bench.world", "--counts", "1000", "10000", "--terrain", "513"],
           ["bench.scaling"], ["bench.validate"], ["bench.cold", "--repeat", "3"], ["bench.floor"]]
QUICK = [["bench.build"], ["bench.scaling", "--quick"]]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--results", type=Path,
                        default=Path(__file__).resolve().parent / "RESULTS.md")
    parser.add_argument("--quick", action="store_true", help="a small subset (smoke run)")
    args = parser.parse_args()
    started = time.perf_counter()
    rows = []
    for bench in QUICK if args.quick else BENCHES:
        # stderr (progress) passes through; stdout is JSON lines, echoed and kept
        began = time.perf_counter()
        run = subprocess.run([sys.executable, "-m", *bench], check=True, text=True,
                             stdout=subprocess.PIPE)
        sys.stdout.write(run.stdout)
        sys.stdout.flush()
        rows += [json.loads(line) for line in run.stdout.splitlines() if line.startswith("{")]
        rows.append({"bench": "run.wall", "module": bench[0],
                     "seconds": round(time.perf_counter() - began, 1)})
    wall = time.perf_counter() - started
    args.results.write_text(tables(rows, wall))
    sys.stderr.write(f"bench: {len(rows)} results in {wall:.0f} s -> {args.results}\n")


def tables(rows: list[dict], wall: float) -> str:
    """Markdown: one table per benchmark name, a column per field."""
    m = machine()
    out = ["# Benchmark results", "",
           "Written by `make bench` (`python -m bench.run`); do not edit by hand. "
           f"Machine: {m['cpu']}, {m['cores']} cores, Python {m['python']}, {m['system']}. "
           f"Whole run: {wall:.0f} s wall.", ""]
    names = list(dict.fromkeys(row["bench"] for row in rows))
    for name in names:
        mine = [row for row in rows if row["bench"] == name]
        columns = list(dict.fromkeys(k for row in mine for k in row
                                     if k not in ("bench", "machine")))
        out += [f"## {name}", "", "| " + " | ".join(columns) + " |",
                "|" + "---|" * len(columns)]
        out += ["| " + " | ".join(_cell(row.get(c)) for c in columns) + " |" for row in mine]
        out.append("")
    return "\n".join(out)


def _cell(value) -> str:
    if isinstance(value, float):
        return f"{value:.4g}"
    if isinstance(value, dict):
        return ", ".join(f"{k} {_cell(v)}" for k, v in value.items())
    return "" if value is None else str(value)


if __name__ == "__main__":
    main()
