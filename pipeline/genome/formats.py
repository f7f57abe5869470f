"""Load and check genome files. Every problem is reported at once as `file: $.path: message`.

Formats (the `format` key): `skeleton` (a tree of spheres), `bodyplan` (Parsley's parameters)
and `assembly` (library parts at a body's sockets; expanded to skeleton rows here, so its
hash covers the parts' contents as well).
The JSON Schemas in schemas/genome/ check types and ranges; the checks here cover what a schema
cannot: unique names, known parents, one root, no cycles, non-zero bones, finite numbers and the
joint count after mirrors are expanded.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from bestiary.config import non_finite_problems, read_document, schema_problems, stable_hash
from bestiary.errors import GenomeError, InputError
from bestiary.genome.parts import expand_assembly
from bestiary.genome.tree import skeleton_problems

FORMATS = ("skeleton", "bodyplan", "assembly")


@dataclass(frozen=True)
class GenomeDoc:
    """A checked genome. `doc` is the parsed document; `key` hashes it (the cache root key)."""

    path: str
    format: str
    name: str
    seed: int
    doc: dict[str, Any]
    key: str


def load_genome(path: Path | str) -> GenomeDoc:
    """Read and check a genome file; raise GenomeError with every problem found."""
    path = Path(path)
    doc = read_document(path, error=GenomeError)
    return check_genome(doc, path)



def load_genomes(paths) -> list[GenomeDoc]:
    """load_genome for every path; raise one InputError with the problems of all of them."""
    genomes, problems = [], []
    for path in paths:
        try:
            genomes.append(load_genome(path))
        except InputError as exc:
            problems += exc.problems
    if problems:
        raise InputError(problems)
    return genomes


def check_genome(doc: dict[str, Any], source: Path | str) -> GenomeDoc:
    """Check an already parsed genome document; raise GenomeError with every problem."""
    fmt = doc.get("format")
    if fmt not in FORMATS:
        raise GenomeError(f"{source}: $.format: {fmt!r} is not one of {list(FORMATS)}")
    non_finite = non_finite_problems(doc, source)
    flagged = {line.split(": ", 2)[1] for line in non_finite}
    problems = [line for line in schema_problems(doc, f"genome/{fmt}.schema.json", source)
                if line.split(": ", 2)[1] not in flagged]  # one line per bad number
    problems += non_finite
    if fmt == "assembly" and not problems:
        rows, _ = expand_assembly(doc, source)      # raises with every located problem
        doc = {**doc, "joints": rows}
        problems += [f"{source}: $.attach: the assembled skeleton: {line.split(': ', 2)[2]}"
                     for line in skeleton_problems(rows, source)]
    if fmt == "skeleton" and not problems:
        problems += skeleton_problems(doc["joints"], source)
    if not problems:
        problems += size_problems(doc, source)
    if problems:
        raise GenomeError(sorted(set(problems), key=problems.index))
    return GenomeDoc(path=str(source), format=fmt, name=doc["name"], seed=int(doc.get("seed", 0)),
                     doc=doc, key=stable_hash(["genome", doc]))


MIN_LARGEST_RADIUS = 1e-4   # metres: below ~1e-5 m the mesher's lattice finds no surface
MAX_REACH = 1000.0          # metres from the origin to the farthest joint
MIN_RADIUS = 1e-9           # metres: any joint (1e-20 m still meshes, 1e-300 m does not)


def size_problems(doc: dict[str, Any], source: Path | str) -> list[str]:
    """A creature the pipeline can build: its largest sphere at least 0.1 mm, none under a
    nanometre, and no joint farther than 1 km from the origin (offsets of 1e308 overflow
    every later sum)."""
    if doc["format"] == "bodyplan":
        from bestiary.genome.bodyplan import expand_bodyplan

        rows, where = expand_bodyplan(doc), "$.scale"
    else:
        rows = doc["joints"]
        where = "$.joints" if doc["format"] == "skeleton" else "$.attach"
    reach: dict[str, float] = {}
    problems = []
    for i, row in enumerate(rows):   # parents come first in checked rows
        own = math.hypot(*row["offset"])
        reach[row["name"]] = reach.get(row.get("parent"), 0.0) + own
        if reach[row["name"]] > MAX_REACH and not problems:
            at = f"{where}[{i}].offset" if where == "$.joints" else where
            problems.append(f"{source}: {at}: joint {row['name']!r} lies {reach[row['name']]:.4g}"
                            f" m from the origin; bestiary builds creatures within "
                            f"{MAX_REACH:g} m")
        if row["radius"] < MIN_RADIUS and where == "$.joints":
            problems.append(f"{source}: $.joints[{i}].radius: {row['radius']:.3g} m is below "
                            f"{MIN_RADIUS:g} m; its square would underflow in the mesher")
    largest = max(row["radius"] for row in rows)
    if largest < MIN_LARGEST_RADIUS:
        scale = f" (scale {doc.get('scale', 1.0):g})" if where == "$.scale" else ""
        problems.append(f"{source}: {where}: the largest joint radius is {largest:.3g} m"
                        f"{scale}; bestiary builds creatures whose largest joint is at least "
                        f"{MIN_LARGEST_RADIUS * 1000:g} mm")
    return problems
