"""Shared benchmark helpers: the machine description and JSON-line output."""

from __future__ import annotations

import json
import os
import platform
import resource
import sys
import time


def machine() -> dict:
    """The machine a figure comes from."""
    return {"cpu": platform.processor() or platform.machine(), "cores": os.cpu_count(),
            "python": platform.python_version(), "system": platform.system()}


def emit(bench: str, **fields) -> None:
    """One JSON line on stdout."""
    sys.stdout.write(json.dumps({"bench": bench, **fields, "machine": machine()}) + "\n")
    sys.stdout.flush()


def peak_rss_mb() -> float:
    """Peak resident memory of this process so far, in MB."""
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


def reference_ms() -> float:
    """Milliseconds for a fixed numpy workload (the median of five): on a shared VM the same
    code runs up to a third slower for seconds at a time, and this shows when it did."""
    import numpy as np

    values = np.linspace(0.0, 1.0, 200_000)
    times = []
    for _ in range(5):
        start = time.perf_counter()
        for _ in range(50):
            np.sqrt(values * values + 1.0).sum()
        times.append(time.perf_counter() - start)
    return 1000.0 * float(np.median(times))


class Timer:
    def __enter__(self):
        self.start = time.perf_counter()
        return self

    def __exit__(self, *exc):
        self.seconds = time.perf_counter() - self.start
