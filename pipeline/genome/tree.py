"""JointTree: the genome's tree of spheres, in parent-first order, with mirrors expanded."""

from __future__ import annotations

from collections import Counter
from dataclasses import dataclass
from pathlib import Path

import numpy as np

ROLES = ("spine", "neck", "head", "leg", "foot", "arm", "hand", "finger", "tail", "jaw")
MAX_JOINTS = 4096


@dataclass(frozen=True, eq=False)
class JointTree:
    """A creature's joints, parents first (parents[i] < i; the root is 0 with parent -1).

    names: (n,) unique identifiers   parents: (n,) int64   offsets: (n, 3) float64, metres, in
    the parent's frame (the root's is its position)   radii: (n,) float64, metres
    rotations: (n, 3) float64, XYZ Euler degrees, local   roles: (n,) tuples of role tags
    """

    names: tuple[str, ...]
    parents: np.ndarray
    offsets: np.ndarray
    radii: np.ndarray
    rotations: np.ndarray
    roles: tuple[tuple[str, ...], ...]

    def __len__(self) -> int:
        return len(self.names)

    def children(self) -> list[list[int]]:
        """Child indices of each joint, in order."""
        kids: list[list[int]] = [[] for _ in self.names]
        for index, parent in enumerate(self.parents):
            if parent >= 0:
                kids[parent].append(index)
        return kids

    def to_rows(self) -> list[dict]:
        """The tree as genome `joints` rows (mirrors already expanded)."""
        rows = []
        for i, name in enumerate(self.names):
            row = {"name": name, "offset": [float(v) for v in self.offsets[i]],
                   "radius": float(self.radii[i]), "roles": list(self.roles[i])}
            if self.parents[i] >= 0:
                row["parent"] = self.names[self.parents[i]]
            if np.any(self.rotations[i]):
                row["rotation"] = [float(v) for v in self.rotations[i]]
            rows.append(row)
        return rows


def mirror_rows(rows: list[dict]) -> list[dict]:
    """Expand every joint marked `mirror = true` (and its subtree) into `_L` and `_R` copies.

    The given offsets are the left side (+X, the creature's left when it faces +Z); the right
    copy negates x, and the Y and Z Euler angles, which is the reflection through the YZ plane.
    Rows must already be checked (unique names, known parents, no cycles).
    """
    kids: dict[str, list[str]] = {row["name"]: [] for row in rows}
    for row in rows:
        if row.get("parent") is not None:
            kids[row["parent"]].append(row["name"])

    mirrored: set[str] = set()
    for row in rows:
        if row.get("mirror") and row["name"] not in mirrored:
            stack = [row["name"]]
            while stack:
                name = stack.pop()
                mirrored.add(name)
                stack.extend(kids[name])
    if not mirrored:
        return [dict(row) for row in rows]

    out = []
    for row in rows:
        name = row["name"]
        if name not in mirrored:
            out.append({k: v for k, v in row.items() if k != "mirror"})
            continue
        for side, sign in (("_L", 1.0), ("_R", -1.0)):
            copy = {k: v for k, v in row.items() if k != "mirror"}
            copy["name"] = name + side
            parent = row.get("parent")
            if parent in mirrored:
                copy["parent"] = parent + side
            offset = list(row["offset"])
            offset[0] *= sign
            copy["offset"] = offset
            if "rotation" in row:
                rx, ry, rz = row["rotation"]
                copy["rotation"] = [rx, ry * sign, rz * sign]
            out.append(copy)
    return out


def tree_from_rows(rows: list[dict]) -> JointTree:
    """Build a JointTree from checked, mirror-expanded rows, sorting parents first."""
    index_of = {row["name"]: i for i, row in enumerate(rows)}
    kids: list[list[int]] = [[] for _ in rows]
    roots = []
    for i, row in enumerate(rows):
        parent = row.get("parent")
        if parent is None:
            roots.append(i)
        else:
            kids[index_of[parent]].append(i)
    order, stack = [], list(reversed(roots))
    while stack:  # depth-first, children in file order
        i = stack.pop()
        order.append(i)
        stack.extend(reversed(kids[i]))
    new_index = {old: new for new, old in enumerate(order)}
    parents = np.array([new_index[index_of[rows[i]["parent"]]] if rows[i].get("parent")
                        is not None else -1 for i in order], dtype=np.int64)
    return JointTree(
        names=tuple(rows[i]["name"] for i in order),
        parents=parents,
        offsets=np.array([rows[i]["offset"] for i in order], dtype=np.float64).reshape(-1, 3),
        radii=np.array([rows[i]["radius"] for i in order], dtype=np.float64),
        rotations=np.array([rows[i].get("rotation", [0.0, 0.0, 0.0]) for i in order],
                           dtype=np.float64).reshape(-1, 3),
        roles=tuple(tuple(rows[i].get("roles", ())) for i in order),
    )


def skeleton_problems(rows: list[dict], source: Path | str) -> list[str]:
    """Semantic checks on schema-valid joint rows."""
    problems: list[str] = []
    first_at: dict[str, int] = {}
    for i, row in enumerate(rows):
        name = row["name"]
        if name in first_at:
            problems.append(f"{source}: $.joints[{i}].name: duplicate joint name {name!r} "
                            f"(first at $.joints[{first_at[name]}])")
        else:
            first_at[name] = i
    roots = [i for i, row in enumerate(rows) if row.get("parent") is None]
    for i, row in enumerate(rows):
        parent = row.get("parent")
        if parent is not None and parent not in first_at:
            problems.append(f"{source}: $.joints[{i}].parent: no joint is named {parent!r}")
        if parent == row["name"]:
            problems.append(f"{source}: $.joints[{i}].parent: joint {parent!r} is its own parent")
        if parent is not None and sum(v * v for v in row["offset"]) == 0.0:
            problems.append(f"{source}: $.joints[{i}].offset: zero-length bone from {parent!r} "
                            f"to {row['name']!r}; give the joint a non-zero offset")
    if len(roots) > 1:
        names = ", ".join(repr(rows[i]["name"]) for i in roots)
        problems.append(f"{source}: $.joints: {len(roots)} joints have no parent ({names}); "
                        f"a skeleton has exactly one root")
    problems += _cycle_problems(rows, first_at, source)
    if not roots and not problems:
        problems.append(f"{source}: $.joints: no joint is the root (every joint has a parent)")
    if not problems:
        expanded = len(mirror_rows(rows))
        if expanded > MAX_JOINTS:
            problems.append(f"{source}: $.joints: {expanded} joints after mirroring; the limit "
                            f"is {MAX_JOINTS}")
        counts = Counter(r["name"] for r in mirror_rows(rows))
        for name in sorted(n for n, count in counts.items() if count > 1):
            problems.append(f"{source}: $.joints: mirroring makes the name {name!r} twice; "
                            f"rename the joint that already ends in _L or _R")
    return problems


def _cycle_problems(rows: list[dict], first_at: dict[str, int], source) -> list[str]:
    """One problem per cycle in the parent links, naming the joints on it."""
    parent_of = {row["name"]: row.get("parent") for row in rows}
    state: dict[str, int] = {}  # 1 visiting, 2 done
    problems = []
    for start in parent_of:
        path, name = [], start
        while name is not None and name in parent_of and state.get(name) is None:
            state[name] = 1
            path.append(name)
            name = parent_of[name]
        if name is not None and state.get(name) == 1:
            loop = path[path.index(name):]
            where = first_at[loop[0]]
            problems.append(f"{source}: $.joints[{where}].parent: cycle in the joint tree: "
                            + " -> ".join(loop + [loop[0]]))
        for visited in path:
            state[visited] = 2
    return problems
