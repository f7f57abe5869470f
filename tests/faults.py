"""Faulty stand-ins for executor.build_creature, injected through run_builds(build=...) and
build_world(build=...): they pickle to worker processes (module-level functions bound with
functools.partial), and they fail only for the genome they name."""

from __future__ import annotations

import os
import time
from pathlib import Path

from bestiary.executor import build_creature


def crash_once(target: str, marker: str, genome, pipeline, out, cache_dir):
    """The worker building `target` dies the first time (leaving `marker`)."""
    if genome.name == target and not Path(marker).exists():
        Path(marker).write_text("crashed once\n")
        os._exit(13)
    return build_creature(genome, pipeline, out, cache_dir)


def crash_always(target: str, genome, pipeline, out, cache_dir):
    """The worker building `target` dies every time."""
    if genome.name == target:
        os._exit(13)
    return build_creature(genome, pipeline, out, cache_dir)


def hang(target: str, genome, pipeline, out, cache_dir):
    """Building `target` takes an hour."""
    if genome.name == target:
        time.sleep(3600)
    return build_creature(genome, pipeline, out, cache_dir)


def after_terrain(world_out: str, genome, pipeline, out, cache_dir):
    """Build only once the world's terrain (terrain.usdc) is in its staging folder under
    `world_out` (.world.versions/staging-*): proof that the terrain stage runs while the
    species build. Waits at most 60 s, then fails the build."""
    versions = Path(world_out) / ".world.versions"
    deadline = time.monotonic() + 60.0
    while not list(versions.glob("staging-*/terrain.usdc")):
        if time.monotonic() > deadline:
            raise RuntimeError("no terrain was made while the species built")
        time.sleep(0.05)
    return build_creature(genome, pipeline, out, cache_dir)


def after_pinned(world_out: str, first: str, genome, pipeline, out, cache_dir):
    """Build every genome but `first` only once `first` is pinned into the world's staging
    folder under `world_out`: proof that a species is pinned as its build arrives, while
    the others build. Waits at most 60 s, then fails the build."""
    if genome.name != first:
        versions = Path(world_out) / ".world.versions"
        deadline = time.monotonic() + 60.0
        while not list(versions.glob(f"staging-*/creatures/{first}/{first}.usda")):
            if time.monotonic() > deadline:
                raise RuntimeError(f"{first} was not pinned while the others built")
            time.sleep(0.05)
    return build_creature(genome, pipeline, out, cache_dir)


def damage_skin_after_build(target: str, genome, pipeline, out, cache_dir):
    """Build, then reverse the winding of one face of `target`'s first skin in its
    published payload: a file changed after its build validated it (a bad copy, a stray
    write), which the world that pins it must still find."""
    from pxr import Sdf

    outcome = build_creature(genome, pipeline, out, cache_dir)
    if genome.name == target:
        layer = Sdf.Layer.FindOrOpen(str(outcome.version / f"{target}_payload.usdc"))
        skins = []
        layer.Traverse(Sdf.Path.absoluteRootPath,
                       lambda path: skins.append(path) if path.IsPrimPath() and
                       layer.GetPrimAtPath(path).typeName == "Mesh" and
                       "faceVertexIndices" in layer.GetPrimAtPath(path).attributes else None)
        indices = layer.GetPrimAtPath(skins[0]).attributes["faceVertexIndices"]
        faces = list(indices.default)
        faces[0], faces[1] = faces[1], faces[0]
        indices.default = faces
        layer.Save()
    return outcome
