"""AssetContext: what a stage sees while building one creature."""

from __future__ import annotations

import zlib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np


def stage_rng(seed: int, stage_name: str) -> np.random.Generator:
    """The seeded generator a stage draws from: one stream per (seed, stage name), so caching
    one stage never shifts the random numbers of another."""
    return np.random.default_rng([int(seed), zlib.crc32(stage_name.encode("utf-8"))])


@dataclass
class AssetContext:
    """One creature build.

    name: the creature (and asset) name.  seed: the genome seed.
    staging_dir: where stages write files; the runner moves them into `out_dir` only after
    every stage (validation included) has passed.
    artifacts: the in-memory values stages pass on ("genome", "skeleton", "mesh", ...).
    """

    name: str
    seed: int
    out_dir: Path
    staging_dir: Path
    artifacts: dict[str, Any] = field(default_factory=dict)
    provenance: dict[str, Any] = field(default_factory=dict)
    rng: np.random.Generator | None = None
    summary: str = ""
    files: list[str] = field(default_factory=list)

    def output_path(self, relative: str) -> Path:
        """A path in the staging folder for a file the stage writes; recorded for the runner."""
        if relative not in self.files:
            self.files.append(relative)
        path = self.staging_dir / relative
        path.parent.mkdir(parents=True, exist_ok=True)
        return path
