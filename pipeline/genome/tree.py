"""JointTree: the genome's tree of spheres, in parent-first order, with mirrors expanded."""

from __future__ import annotations

from dataclasses import dataclass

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
