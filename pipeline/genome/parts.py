"""The part library and assembly genomes (no pxr).

A part is a skeleton subtree of one kind (body, head, arm, leg, tail) stored as a TOML file:
its joint rows (the part's root has no parent; limbs are stored one-sided, as the left
side) and, for bodies, named sockets where other parts attach. A library is a folder of
part files with an `index.toml` listing them.

An assembly genome (`format = "assembly"`) names a body part and the parts attached at its
sockets; `expand_assembly` turns it into ordinary skeleton rows: each limb hangs at its
socket's joint, its root on that joint's sphere in the socket's direction (so no one places
limbs by hand), mirrored on both sides where the socket is, with optional tweaks (angle,
scale, offset) per attachment.
"""

from __future__ import annotations

import copy
import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from bestiary.config import read_document, schema_problems, stable_hash
from bestiary.errors import GenomeError, InputError
from bestiary.genome.operators import subtree
from bestiary.genome.tree import skeleton_problems

KINDS = ("body", "head", "arm", "leg", "tail")
INDEX = "index.toml"
# the kind of limb a cut subtree becomes, from its root's roles
_KIND_OF_ROLE = (("leg", "leg"), ("foot", "leg"), ("arm", "arm"), ("hand", "arm"),
                 ("tail", "tail"), ("neck", "head"), ("head", "head"))


@dataclass(frozen=True)
class Part:
    """A checked part: `joints` rows (root first), `sockets` (bodies): name, joint, kind,
    offset (metres, in the joint's frame: the direction limbs leave in) and mirror."""

    name: str
    kind: str
    joints: list[dict]
    sockets: list[dict]
    path: Path
    lineage: list[str]
    operator: str

    @property
    def key(self) -> str:
        return stable_hash(["part", self.kind, self.joints, self.sockets])

    def doc(self) -> dict:
        out = {"format": "part", "name": self.name, "kind": self.kind}
        if self.lineage:
            out["lineage"] = list(self.lineage)
        if self.operator:
            out["operator"] = self.operator
        out["joints"] = self.joints
        if self.sockets:
            out["sockets"] = self.sockets
        return out


def kind_of(row: dict) -> str | None:
    roles = set(row.get("roles", []))
    return next((kind for role, kind in _KIND_OF_ROLE if role in roles), None)


def load_part(path: Path) -> Part:
    doc = read_document(path, error=GenomeError)
    _check_part(doc, path)
    return Part(doc["name"], doc["kind"], doc["joints"], doc.get("sockets", []), Path(path),
                list(doc.get("lineage", [])), doc.get("operator", ""))


def _check_part(doc: dict, path) -> None:
    """Raise GenomeError with every problem of a part document: its schema, then its tree."""
    problems = schema_problems(doc, "genome/part.schema.json", path)
    if not problems:
        problems += _part_problems(doc, path)
    if problems:
        raise GenomeError(problems)


def _part_problems(doc: dict, path) -> list[str]:
    problems = skeleton_problems(doc["joints"], path)
    names = {row["name"] for row in doc["joints"]}
    for i, socket in enumerate(doc.get("sockets", [])):
        if socket["joint"] not in names:
            problems.append(f"{path}: $.sockets[{i}].joint: no joint is named "
                            f"{socket['joint']!r}")
    seen = [s["name"] for s in doc.get("sockets", [])]
    for i, name in enumerate(seen):
        if name in seen[:i]:
            problems.append(f"{path}: $.sockets[{i}].name: duplicate socket {name!r}")
    return problems


# --- the library ------------------------------------------------------------------------


def read_index(library: Path) -> list[dict]:
    """The library's parts as index rows (name, kind, file, joints, sockets, hash)."""
    index = Path(library) / INDEX
    if not index.is_file():
        raise InputError(f"{index}: no part library here (no {INDEX}); "
                         f"`bestiary part save` makes one")
    doc = read_document(index, error=InputError)
    return list(doc.get("parts", []))


def starter_library() -> Path:
    """The starter part library that ships inside bestiary (read-only in a wheel)."""
    from bestiary.paths import CONFIG_DIR

    return CONFIG_DIR / "parts"


def user_library() -> Path:
    """Where `part save` and `part mutate` write by default: $BESTIARY_PARTS_DIR, else the
    user data folder (~/.local/share/bestiary/parts on Linux). Never the package itself."""
    import os

    import platformdirs

    env = os.environ.get("BESTIARY_PARTS_DIR", "").strip()
    if env:
        return Path(env).expanduser().resolve()
    return platformdirs.user_data_path("bestiary") / "parts"


def default_libraries() -> list[Path]:
    """What an assembly that names no library, and `part list` without --library, read:
    the starter library, then the user's (when it has an index)."""
    user = user_library()
    return [starter_library()] + ([user] if (user / INDEX).is_file() else [])


def merged_index(libraries: list[Path]) -> dict[str, tuple[Path, dict]]:
    """name -> (library, index row) over `libraries`, the first library winning a name."""
    merged: dict[str, tuple[Path, dict]] = {}
    for library in libraries:
        for row in read_index(library):
            merged.setdefault(row["name"], (Path(library), row))
    return merged


def find_part(libraries: Path | list[Path], name: str) -> Part:
    libraries = [libraries] if isinstance(libraries, Path | str) else list(libraries)
    index = merged_index(libraries)
    if name in index:
        library, row = index[name]
        return load_part(library / row["file"])
    names = ", ".join(sorted(index)) or "none"
    where = ", ".join(str(Path(library) / INDEX) for library in libraries)
    raise InputError(f"{where}: no part named {name!r} (the library has: {names})")


def save_part(library: Path, part: Part, *, replace: bool = False) -> Path:
    """Write the part's file and add it to the index (atomically, sorted by kind and name)."""
    from tomli_w import dumps

    from bestiary.fileio import write_text_atomic

    library = Path(library)
    # checked as `load_part` will read it, before anything is written
    doc = part.doc()
    where = library / f"{part.kind}/{part.name}.toml"
    _check_part(doc, where)
    library.mkdir(parents=True, exist_ok=True)
    rows = read_index(library) if (library / INDEX).is_file() else []
    if any(r["name"] == part.name for r in rows) and not replace:
        raise InputError(f"{library / INDEX}: a part named {part.name!r} exists already; "
                         f"pick another --name or pass --replace")
    file = f"{part.kind}/{part.name}.toml"
    (library / part.kind).mkdir(exist_ok=True)
    write_text_atomic(library / file, f"# bestiary part ({part.kind})\n" + dumps(doc))
    rows = [r for r in rows if r["name"] != part.name] + [{
        "name": part.name, "kind": part.kind, "file": file, "joints": len(part.joints),
        "sockets": [s["name"] for s in part.sockets], "hash": part.key}]
    rows.sort(key=lambda r: (KINDS.index(r["kind"]), r["name"]))
    write_text_atomic(library / INDEX, "# the part library's index, kept by "
                                       "`bestiary part save`\n" + dumps({"parts": rows}))
    return library / file


def cut_part(rows: list[dict], joint: str, kind: str, name: str, *,
             cut: tuple[str, ...] = ()) -> Part:
    """A part from a genome's rows: `joint`'s subtree. For a body, the subtrees named in
    `cut` (or, when none are named, every limb: the subtrees whose roots first take a leg,
    arm, tail or neck/head role) are cut off and become its sockets."""
    names = subtree(rows, joint)
    by_name = {row["name"]: copy.deepcopy(row) for row in rows}
    if kind == "body":
        cuts = list(cut) or [n for n in names if n != joint and kind_of(by_name[n])
                             and kind_of(by_name[n]) != kind_of(by_name[by_name[n]["parent"]])]
        gone: set[str] = set()
        sockets = []
        for c in cuts:
            if c in gone:
                continue
            gone |= set(subtree(rows, c))
            row = by_name[c]
            sockets.append({"name": c, "joint": row["parent"],
                            "kind": kind_of(row) or "tail",
                            "offset": [float(v) for v in row["offset"]],
                            "mirror": bool(row.get("mirror", False))})
        kept = [by_name[n] for n in names if n not in gone]
        sockets = _pair_sockets(sockets)
    else:
        sockets = []
        kept = [by_name[n] for n in names]
    root = kept[0]
    root.pop("parent", None)
    if kind != "body":
        root.pop("mirror", None)     # limbs are stored one-sided; the socket mirrors them
    return Part(name, kind, kept, sockets, Path(f"<{name}>"), [], "")


def _pair_sockets(sockets: list[dict]) -> list[dict]:
    """Sockets that are mirror images of each other (same joint and kind, offsets reflected
    through x = 0), as a body plan's fanned tails and heads are, become one mirrored socket,
    named after its left (+x) one, so what is attached there stays symmetric."""
    out, used = [], set()
    for i, a in enumerate(sockets):
        if i in used:
            continue
        if a["offset"][0] > 1e-9 and not a["mirror"]:
            for j, b in enumerate(sockets):
                if j not in used and j != i and not b["mirror"] and b["joint"] == a["joint"] \
                        and b["kind"] == a["kind"] and np.allclose(
                            np.array(b["offset"]) * [-1, 1, 1], a["offset"], atol=1e-6):
                    used.add(j)
                    a = dict(a, mirror=True)
                    break
        used.add(i)
        out.append(a)
    return out


# --- assembly ---------------------------------------------------------------------------


def expand_assembly(doc: dict, source: Path | str) -> tuple[list[dict], list[Part]]:
    """Skeleton rows for an assembly genome, and the parts it used. Problems (unknown parts
    or sockets, a part of the wrong kind in a socket) raise GenomeError naming the JSON
    path."""
    library = Path(doc.get("library", "")) if doc.get("library") else None
    base = Path(source).parent if Path(str(source)).exists() else Path.cwd()
    libraries = [(base / library).resolve()] if library else default_libraries()
    problems: list[str] = []

    index = {}
    try:
        index = merged_index(libraries)
    except InputError as exc:
        problems.append(f"{source}: $.library: {exc.problems[0]}")
    shown = " ".join(os.path.relpath(lib) if not os.path.relpath(lib).startswith("..")
                     else str(lib) for lib in libraries[:1])

    def part(name: str, at: str) -> Part | None:
        if name not in index:
            if index:
                problems.append(f"{source}: {at}: no part named {name!r} in {shown} "
                                f"(`bestiary part list --library {shown}` shows them)")
            return None
        try:
            return load_part(index[name][0] / index[name][1]["file"])
        except GenomeError as exc:
            problems.extend(exc.problems)
            return None

    body = part(doc["body"], "$.body")
    if body is not None and body.kind != "body":
        problems.append(f"{source}: $.body: part {body.name!r} is a {body.kind}, not a body")
    used = [body] if body else []
    rows = [copy.deepcopy(r) for r in body.joints] if body else []
    sockets = {s["name"]: s for s in body.sockets} if body else {}
    taken = {r["name"] for r in rows}
    for i, attach in enumerate(doc.get("attach", [])):
        at = f"$.attach[{i}]"
        socket = sockets.get(attach["socket"])
        if body is not None and socket is None:
            problems.append(f"{source}: {at}.socket: body {body.name!r} has no socket "
                            f"{attach['socket']!r} (it has: {', '.join(sockets) or 'none'})")
            continue
        limb = part(attach["part"], f"{at}.part")
        if limb is None or socket is None:
            continue
        if limb.kind != socket["kind"]:
            problems.append(f"{source}: {at}.part: {limb.name!r} is a {limb.kind} but socket "
                            f"{socket['name']!r} takes a {socket['kind']}")
            continue
        used.append(limb)
        rows += _attach(rows, limb, socket, attach, taken)
    if problems:
        raise GenomeError(problems)
    return rows, used


def _attach(body: list[dict], limb: Part, socket: dict, tweak: dict, taken: set[str]
            ) -> list[dict]:
    """The limb's rows hung at the socket: renamed `<socket>_<joint>`, scaled, its root on
    the socket joint's sphere in the socket's direction (plus the tweak offset), turned by
    the tweak angle, and mirrored when the socket is."""
    scale = float(tweak.get("scale", 1.0))
    joint = next(r for r in body if r["name"] == socket["joint"])
    direction = np.array(socket["offset"], dtype=np.float64)
    length = np.linalg.norm(direction)
    direction = direction / length if length > 0 else np.array([0.0, -1.0, 0.0])
    # on the socket joint's surface: the limb's root sphere half sunk into the body
    place = direction * float(joint["radius"]) + np.array(tweak.get("offset", [0, 0, 0]))
    renamed = {}
    out = []
    for row in limb.joints:
        new = copy.deepcopy(row)
        name = f"{socket['name']}_{row['name']}"[:58]
        while name in taken:
            name += "x"
        taken.add(name)
        renamed[row["name"]] = name
        new["name"] = name
        new["radius"] = float(row["radius"] * scale)
        new.pop("mirror", None)
        if row.get("parent") is None:
            new["parent"] = socket["joint"]
            new["offset"] = [float(v) for v in place]
            if socket.get("mirror"):
                new["mirror"] = True
                new["offset"][0] = abs(new["offset"][0])
            if "angle" in tweak:
                new["rotation"] = [float(a + b) for a, b in
                                   zip(row.get("rotation", [0, 0, 0]), tweak["angle"],
                                       strict=True)]
        else:
            new["parent"] = renamed[row["parent"]]
            new["offset"] = [float(v * scale) for v in row["offset"]]
        out.append(new)
    return out

