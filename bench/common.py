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


class Timer:
    def __enter__(self):
        self.start = time.perf_counter()
        return self

    def __exit__(self, *exc):
        self.seconds = time.perf_counter() - self.start
