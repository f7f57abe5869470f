"""`bestiary mutate | crossover | graft | evolve | part`: the evolution commands, over the
operators in pipeline/genome/evolve.py and the library in pipeline/genome/parts.py.

Every offspring passes the gates (repaired, or rejected and drawn again), is written as a
skeleton genome that records its lineage (the parents' genome hashes, oldest first) and the
operator that made it, and builds through the same pipeline as any other genome (the asset's
CreatureAPI carries the lineage on). Same inputs and seed, same files.
"""

from __future__ import annotations

import importlib
import json
import sys
from dataclasses import fields
from pathlib import Path

import numpy as np
import tomli_w

from bestiary.config import read_document, schema_problems
from bestiary.errors import ConfigError, InputError
from bestiary.fileio import write_text_atomic
from bestiary.genome.evolve import (
    Edit,
    GateConfig,
    MutationConfig,
    crossover,
    gate,
    graft,
    mutate,
    subtree,
    topological,
)
from bestiary.genome.formats import GenomeDoc, check_genome, load_genome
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


def _tidy(rows: list[dict]) -> list[dict]:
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
           "joints": _tidy(rows)}
    if "palette" in parents[0].doc:
        doc["palette"] = parents[0].doc["palette"]
    return check_genome(doc, f"<{name}>")


def _describe(op: str, seed: int, edits: list[Edit]) -> str:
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
                             _describe("mutate", seed, edits + verdict.repairs)), rejected
        rejected += verdict.reasons
    return None, rejected


# --- the commands -----------------------------------------------------------------------


def _write(genome: GenomeDoc, out: Path) -> Path:
    target = out / f"{genome.name}.toml"
    write_text_atomic(target, f"# made by bestiary: {genome.doc['operator'][:90]}\n"
                              + tomli_w.dumps(genome.doc))
    return target


def _name(base: str, suffix: str) -> str:
    return f"{base[:64 - len(suffix) - 1]}_{suffix}"


def _check_out(out: Path, problems: list[str]) -> None:
    if out.exists() and not out.is_dir():
        problems.append(f"{out}: $: exists and is not a folder")


def _check_batch(args) -> None:
    """--count, --seed and -o of mutate and crossover, every problem at once."""
    problems = []
    if not 1 <= args.count <= 10_000:
        problems.append(f"--count: {args.count} is outside 1..10000")
    if args.seed < 0:
        problems.append(f"--seed: {args.seed} is negative")
    _check_out(args.out, problems)
    if problems:
        raise InputError(problems)


def cmd_mutate(args) -> int:
    _check_batch(args)
    parent = load_genome(args.genome)
    mcfg, gcfg = load_evolve_config(args.config)
    if args.asymmetric:
        mcfg = MutationConfig(**{f.name: getattr(mcfg, f.name) for f in fields(mcfg)}
                              | {"symmetric": False})
    children, failed = [], []
    for i in range(args.count):
        child, reasons = gated_mutant(parent, _name(parent.name, f"m{args.seed}_{i}"),
                                      args.seed * 100_003 + i, mcfg, gcfg)
        (children.append(child) if child else
         failed.append(f"{args.genome}: offspring {i}: no mutant passed the gates in "
                       f"{ATTEMPTS} draws (last: {reasons[-1] if reasons else 'no change'})"))
    if failed:
        raise InputError(failed)
    for child in children:
        sys.stdout.write(f"{_write(child, args.out)}\n")
    return 0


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
                             _describe("crossover", seed, edits + verdict.repairs)), rejected
        rejected += verdict.reasons
    return None, rejected


def cmd_crossover(args) -> int:
    _check_batch(args)
    first, second = load_genome(args.first), load_genome(args.second)
    _, gcfg = load_evolve_config(args.config)
    children = []
    for i in range(args.count):
        child, reasons = gated_crossover(first, second, _name(first.name, f"x{args.seed}_{i}"),
                                         args.seed * 100_003 + i, gcfg)
        if child is None:
            raise InputError(f"{args.first}: no crossover with {args.second} passed the gates "
                             f"in {ATTEMPTS} draws (last: {reasons[-1]})")
        children.append(child)
    for child in children:
        sys.stdout.write(f"{_write(child, args.out)}\n")
    return 0


def cmd_graft(args) -> int:
    target, source = load_genome(args.target), load_genome(args.source)
    _, gcfg = load_evolve_config(args.config)
    source_rows, target_rows = genome_rows(source), genome_rows(target)
    problems = []
    names = {row["name"] for row in source_rows}
    joint = args.subtree if args.subtree in names else \
        next((args.subtree[:-2] for s in ("_L", "_R") if args.subtree.endswith(s)
              and args.subtree[:-2] in names), None)
    if joint is None:
        problems.append(f"{args.source}: --subtree: no joint is named {args.subtree!r}")
    at = args.at
    if at is not None and at not in {row["name"] for row in target_rows}:
        problems.append(f"{args.target}: --at: no joint is named {at!r}")
    if args.move and Path(args.target).resolve() != Path(args.source).resolve():
        problems.append("--move: moving takes a subtree within one genome (give the same "
                        "file twice); copy between genomes")
    elif args.move and joint is not None and at in subtree(source_rows, joint):
        problems.append(f"--at: {at!r} is inside the subtree being moved ({joint!r}); pick a "
                        f"joint outside it")
    if problems:
        raise InputError(problems)
    rows, edits = graft(target_rows, source_rows, joint, at=at, move=args.move)
    verdict = gate(rows, gcfg, parent=target_rows)
    if not verdict.accepted:
        raise InputError([f"{args.target}: the graft fails the gates: {r}"
                          for r in verdict.reasons])
    parents = [target] if target.key == source.key else [target, source]
    child = offspring(args.name or _name(target.name, "graft"), target.seed, verdict.rows,
                      parents, _describe("graft", 0, edits + verdict.repairs))
    sys.stdout.write(f"{_write(child, args.out)}\n")
    return 0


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
        child, _ = gated_mutant(seed_genome, _name(seed_genome.name, f"g0_{k}"),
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
            name = _name(seed_genome.name, f"g{generation}_{k}")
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


def cmd_evolve(args) -> int:
    problems = []
    if not 1 <= args.generations <= 1000:
        problems.append(f"--generations: {args.generations} is outside 1..1000")
    if not 2 <= args.population <= 1000:
        problems.append(f"--population: {args.population} is outside 2..1000")
    _check_out(args.out, problems)
    if problems:
        raise InputError(problems)
    parent = load_genome(args.genome)
    mcfg, gcfg = load_evolve_config(args.config)
    result = evolve(parent, args.generations, args.population, args.seed, mcfg, gcfg,
                    fitness_function(args.fitness))
    record = []
    for genome, fit in result:
        sys.stdout.write(f"{_write(genome, args.out)}\n")
        record.append({"name": genome.name, "hash": genome.key, "fitness": round(fit, 6),
                       "lineage": genome.doc.get("lineage", []),
                       "operator": genome.doc.get("operator", "")})
    write_text_atomic(args.out / "lineage.json", json.dumps(record, indent=2) + "\n")
    return 0


# --- parts ------------------------------------------------------------------------------


def cmd_part(args) -> int:
    from bestiary.genome.parts import (
        Part,
        cut_part,
        default_libraries,
        find_part,
        merged_index,
        save_part,
        starter_library,
        user_library,
    )

    # reads: --library alone, else the starter library then the user's; writes: --library,
    # else the user's own folder (never the package)
    reading = [args.library] if args.library else default_libraries()
    library = args.library or user_library()
    if args.part_command == "list":
        index = merged_index(reading)
        width = max((len(name) for name in index), default=4)
        for name, (where, r) in index.items():
            sockets = ", ".join(r.get("sockets", [])) or "-"
            origin = "" if args.library else \
                f"  ({'starter' if where == starter_library() else where})"
            sys.stdout.write(f"{name:<{width}}  {r['kind']:<5} {r['joints']:>4} joints  "
                             f"sockets: {sockets}{origin}\n")
        return 0
    def refuse_starter_name(name: str, flag: str) -> None:
        # the starter library wins a name (it is read first): a copy in yours would be hidden
        if not args.library and name in merged_index([starter_library()]):
            raise InputError(f"{flag}: {name!r} is a starter part (shipped with bestiary); "
                             f"choose another name")

    if args.part_command == "save":
        refuse_starter_name(args.name, "--name")
        genome = load_genome(args.genome)
        rows = genome_rows(genome)
        if args.joint not in {row["name"] for row in rows}:
            raise InputError(f"{args.genome}: --joint: no joint is named {args.joint!r} "
                             f"(joints: {', '.join(topological(rows)[:12])}, ...)")
        part = cut_part(rows, args.joint, args.kind, args.name, cut=tuple(args.cut))
        part = Part(part.name, part.kind, _tidy(part.joints), part.sockets, part.path,
                    [genome.key], f"cut from {genome.name} at {args.joint}")
        sys.stdout.write(f"{save_part(library, part, replace=args.replace)}\n")
        return 0
    # mutate: the part as a little genome through the operators, kept to count and ranges
    part = find_part(reading, args.name)
    mcfg, gcfg = load_evolve_config(args.config)
    limb_gates = GateConfig(**{f.name: getattr(gcfg, f.name) for f in fields(gcfg)}
                            | {"standing": False, "min_joints": 1})
    doc = check_genome({"format": "skeleton", "name": part.name, "seed": args.seed,
                        "joints": part.joints}, part.path)
    new_name = args.new_name or _name(part.name, f"m{args.seed}")
    refuse_starter_name(new_name, "--as")
    for attempt in range(ATTEMPTS):
        rng = np.random.default_rng([args.seed, attempt])
        rows, edits = mutate(part.joints, rng, mcfg)
        names = {row["name"] for row in rows}
        if not edits or any(s["joint"] not in names for s in part.sockets):
            continue                      # a body keeps the joints its sockets hang from
        verdict = gate(rows, limb_gates)
        if verdict.accepted:
            made = Part(new_name, part.kind, _tidy(verdict.rows), part.sockets, part.path,
                        [*part.lineage, doc.key][-LINEAGE_LIMIT:],
                        _describe("mutate", args.seed, edits)[:200])
            sys.stdout.write(f"{save_part(library, made, replace=args.replace)}\n")
            return 0
    raise InputError(f"{part.path}: no mutant of {part.name!r} passed the gates in "
                     f"{ATTEMPTS} draws")
