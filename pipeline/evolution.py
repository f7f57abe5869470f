"""Evolution's work behind `bestiary mutate | crossover | graft | evolve | part`
(cli/evolve.py): gated offspring, variety and the evolutionary search, over the operators
in genome/operators.py and the library in genome/parts.py.

Every offspring passes the gates (repaired, or rejected and drawn again), is written as a
skeleton genome that records its lineage (the parents' genome hashes, oldest first) and the
operator that made it, and builds through the same pipeline as any other genome (the asset's
CreatureAPI carries the lineage on). Same inputs and seed, same files.
"""

from __future__ import annotations

import importlib
from pathlib import Path

import numpy as np

from bestiary.config import read_document, schema_problems
from bestiary.errors import ConfigError, InputError
from bestiary.genome.formats import GenomeDoc, check_genome
from bestiary.genome.operators import (
    Edit,
    GateConfig,
    MutationConfig,
    crossover,
    gate,
    mutate,
)
from bestiary.genome.tree import ROLES, mirror_rows, tree_from_rows
from bestiary.geometry.skeleton import pose_tree
from bestiary.paths import CONFIG_DIR

ATTEMPTS = 50          # draws per offspring before giving up on the gates


LINEAGE_LIMIT = 64     # hashes the genome schema allows


def load_evolve_config(path: Path | None) -> tuple[MutationConfig, GateConfig]:
    """configs/evolve.toml (or `path`): [mutate] and [gates] tables, schema-checked."""
    path = path or CONFIG_DIR / "evolve.toml"
    doc = read_document(path, error=ConfigError)
    problems = schema_problems(doc, "config/evolve.schema.json", path)
    if problems:
        raise ConfigError(problems)
    return (MutationConfig(**doc.get("mutate", {})), GateConfig(**doc.get("gates", {})))


def genome_rows(genome: GenomeDoc) -> list[dict]:
    """The genome as skeleton rows (a body plan is expanded; an assembly already was)."""
    if genome.format == "bodyplan":
        from bestiary.genome.bodyplan import expand_bodyplan

        return expand_bodyplan(genome.doc)
    return [dict(row) for row in genome.doc["joints"]]


def tidy_rows(rows: list[dict]) -> list[dict]:
    """Rows with floats rounded to the micrometre, so genome files stay readable."""
    def clean(value):
        if isinstance(value, float):
            return round(value, 6) + 0.0
        if isinstance(value, list):
            return [clean(v) for v in value]
        return value
    return [{k: clean(v) for k, v in row.items()} for row in rows]


def offspring(name: str, seed: int, rows: list[dict], parents: list[GenomeDoc],
              operator: str) -> GenomeDoc:
    """A checked skeleton genome with its lineage: the first parent's lineage, then every
    parent's hash (oldest first, at most 64), and the operator that made it."""
    lineage = [*parents[0].doc.get("lineage", []), *(p.key for p in parents)]
    doc = {"format": "skeleton", "name": name, "seed": int(seed),
           "lineage": lineage[-LINEAGE_LIMIT:], "operator": operator[:200],
           "joints": tidy_rows(rows)}
    if "palette" in parents[0].doc:
        doc["palette"] = parents[0].doc["palette"]
    return check_genome(doc, f"<{name}>")


def describe_edits(op: str, seed: int, edits: list[Edit]) -> str:
    text = f"{op} seed={seed}"
    return text + (": " + "; ".join(str(e) for e in edits) if edits else "")


def gated_mutant(parent: GenomeDoc, name: str, seed: int, mcfg: MutationConfig,
                 gcfg: GateConfig) -> tuple[GenomeDoc | None, list[str]]:
    """Draw mutants of `parent` until one passes the gates (at most ATTEMPTS); returns it
    (or None) and the reasons the rejected draws failed."""
    rows = genome_rows(parent)
    rejected = []
    for attempt in range(ATTEMPTS):
        rng = np.random.default_rng([seed, attempt])
        child, edits = mutate(rows, rng, mcfg)
        if not edits:
            continue
        verdict = gate(child, gcfg, symmetric=mcfg.symmetric, parent=rows)
        if verdict.accepted:
            return offspring(name, seed, verdict.rows, [parent],
                             describe_edits("mutate", seed, edits + verdict.repairs)), rejected
        rejected += verdict.reasons
    return None, rejected


def child_name(base: str, suffix: str) -> str:
    return f"{base[:64 - len(suffix) - 1]}_{suffix}"


def gated_crossover(first: GenomeDoc, second: GenomeDoc, name: str, seed: int,
                    gcfg: GateConfig) -> tuple[GenomeDoc | None, list[str]]:
    """Draw crossovers of `first` with `second` until one passes the gates (at most
    ATTEMPTS); returns it (or None) and the reasons the rejected draws failed."""
    rows1, rows2 = genome_rows(first), genome_rows(second)
    rejected = []
    for attempt in range(ATTEMPTS):
        rows, edits = crossover(rows1, rows2, np.random.default_rng([seed, attempt]))
        verdict = gate(rows, gcfg, parent=rows1)
        if verdict.accepted:
            return offspring(name, seed, verdict.rows, [first, second],
                             describe_edits("crossover", seed, edits + verdict.repairs)), rejected
        rejected += verdict.reasons
    return None, rejected


def descriptor(genome: GenomeDoc) -> np.ndarray:
    """What variety is measured on: size (joints, total bone, mean and largest radius),
    shape (the bound's extent) and make-up (the share of each role)."""
    tree = tree_from_rows(mirror_rows(genome_rows(genome)))
    positions, _ = pose_tree(tree)
    bones = float(np.linalg.norm(tree.offsets[1:], axis=1).sum())
    roles = [sum(role in r for r in tree.roles) / len(tree) for role in ROLES]
    span = positions.max(axis=0) - positions.min(axis=0)
    return np.array([np.log(len(tree)), np.log1p(bones), tree.radii.mean(), tree.radii.max(),
                     *span, *roles])


def variety(genomes: list[GenomeDoc]) -> list[float]:
    """The default fitness: each genome's mean distance to the others, over descriptors
    scaled by their spread in the population (so no one measure dominates)."""
    d = np.array([descriptor(g) for g in genomes])
    spread = d.std(axis=0)
    d = d / np.where(spread > 1e-12, spread, 1.0)
    distance = np.linalg.norm(d[:, None] - d[None], axis=-1)
    return [float(v) for v in distance.sum(axis=1) / max(len(genomes) - 1, 1)]


def fitness_function(spec: str | None):
    """`module:function` taking a list of GenomeDocs, returning one score each (higher is
    fitter); None gives `variety`."""
    if not spec:
        return variety
    module, _, name = spec.partition(":")
    try:
        return getattr(importlib.import_module(module), name)
    except (ImportError, AttributeError, ValueError) as exc:
        raise InputError(f"--fitness: cannot load {spec!r} ({exc}); give module:function") \
            from exc


def evolve(seed_genome: GenomeDoc, generations: int, size: int, seed: int,
           mcfg: MutationConfig, gcfg: GateConfig, score=variety,
           crossover_rate: float = 0.25) -> list[tuple[GenomeDoc, float]]:
    """A steady elitist search: each generation breeds `size` offspring (crossover of two
    tournament winners with `crossover_rate`, else a mutant of one), every one through the
    gates, then keeps the `size` fittest of parents and offspring together."""
    rng = np.random.default_rng(seed)
    population = [seed_genome]
    k = 0
    while len(population) < size:
        child, _ = gated_mutant(seed_genome, child_name(seed_genome.name, f"g0_{k}"),
                                int(rng.integers(2**31)), mcfg, gcfg)
        k += 1
        if child is not None:
            population.append(child)
        if k > size * ATTEMPTS:
            raise InputError(f"{seed_genome.path}: no mutant passes the gates")
    scores = score(population)
    for generation in range(1, generations + 1):
        children = []
        def pick(population=population, scores=scores):   # a tournament of two
            a, b = rng.integers(len(population), size=2)
            return population[a] if scores[a] >= scores[b] else population[b]

        for k in range(size):
            name = child_name(seed_genome.name, f"g{generation}_{k}")
            draw = int(rng.integers(2**31))
            if rng.random() < crossover_rate:
                first, second = pick(), pick()
                if first.key != second.key:
                    child, _ = gated_crossover(first, second, name, draw, gcfg)
                    if child is not None:
                        children.append(child)
                        continue
            child, _ = gated_mutant(pick(), name, draw, mcfg, gcfg)
            if child is not None:
                children.append(child)
        pool = population + children
        pool_scores = score(pool)
        best = sorted(range(len(pool)), key=lambda i: (-pool_scores[i], pool[i].name))[:size]
        population = [pool[i] for i in best]
        scores = [pool_scores[i] for i in best]
    return list(zip(population, scores, strict=True))
