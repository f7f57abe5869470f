"""AssetContext: what a stage sees while building one creature."""

from __future__ import annotations

import zlib
from collections.abc import Iterator, MutableMapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from bestiary.errors import StageError


def stage_rng(seed: int, stage_name: str) -> np.random.Generator:
    """The seeded generator a stage draws from: one stream per (seed, stage name), so caching
    one stage never shifts the random numbers of another."""
    return np.random.default_rng([int(seed), zlib.crc32(stage_name.encode("utf-8"))])


@dataclass(frozen=True)
class Shot:
    """What a world build starts from besides its species: the world's name and seed, the
    shot's length (seconds, at fps frames per second; frames = ceil(seconds x fps)) and the
    provenance every layer records."""

    name: str
    seed: int
    seconds: float
    fps: float
    frames: int
    provenance: dict


class DeclaredArtifacts(MutableMapping):
    """The artifacts one stage sees while it runs: it reads only what its registration
    declares (requires, uses, provides) and writes only what it provides. Anything else is a
    StageError naming the stage: a dependency the plan check cannot see is a bug."""

    def __init__(self, store: dict[str, Any], spec):
        self.store, self.spec = store, spec

    def _readable(self, key: str) -> None:
        if key not in self.spec.reads:
            raise StageError(f"stage '{self.spec.name}' reads artifact '{key}' without "
                             f"declaring it (requires= or uses= of its register_stage)")

    def __getitem__(self, key: str) -> Any:
        self._readable(key)
        return self.store[key]

    def __contains__(self, key: object) -> bool:
        self._readable(key)
        return key in self.store

    def _writable(self, key: str) -> None:
        if key not in self.spec.provides:
            raise StageError(f"stage '{self.spec.name}' writes artifact '{key}' that it does "
                             f"not provide (provides= of its register_stage)")

    def __setitem__(self, key: str, value: Any) -> None:
        self._writable(key)
        self.store[key] = value

    def __delitem__(self, key: str) -> None:
        self._writable(key)
        del self.store[key]

    def __iter__(self) -> Iterator[str]:
        return (key for key in self.store if key in self.spec.reads)

    def __len__(self) -> int:
        return sum(1 for _ in self)


@dataclass
class AssetContext:
    """One creature build.

    name: the creature (and asset) name.  seed: the genome seed.
    staging_dir: where stages write files; the runner moves them into `out_dir` only after
    every stage (validation included) has passed.
    artifacts: the in-memory values stages pass on ("genome", "skeleton", "mesh", ...).
    rng: the stage's own generator (bestiary.context.stage_rng), set before each stage.
    streams: a world build's named generators (see bestiary.world.STREAMS); empty for a
    creature.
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
    streams: dict[str, np.random.Generator] = field(default_factory=dict)

    def output_path(self, relative: str) -> Path:
        """A path in the staging folder for a file the stage writes; recorded for the runner."""
        if relative not in self.files:
            self.files.append(relative)
        path = self.staging_dir / relative
        path.parent.mkdir(parents=True, exist_ok=True)
        return path
