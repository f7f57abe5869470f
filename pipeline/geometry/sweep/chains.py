"""Cutting the skeleton into chains at its hull joints and sampling spheres along them."""

from __future__ import annotations

import math

import numpy as np

from bestiary.geometry.skeleton import Skeleton
from bestiary.geometry.sweep.model import _Chain


def _hull_joints(skeleton: Skeleton, degree: np.ndarray, max_turn: float | None = None
                 ) -> np.ndarray:
    """(n,) bool: joints closed by a hull rather than swept through. Branch joints, joints
    where the skeleton bends sharply (a sweep would pinch there), and leaves much fatter
    than their neighbour (a dome would miss the front of the sphere). With `max_turn`
    (radians), also a joint wherever a chain has turned that far since the last one, so no
    tube can coil back into itself (a curled tail)."""
    parents, pos, rad = skeleton.parents, skeleton.positions, skeleton.radii
    hull = degree >= 3
    neighbours: list[list[int]] = [[] for _ in parents]
    for child in np.flatnonzero(parents >= 0):
        neighbours[child].append(int(parents[child]))
        neighbours[parents[child]].append(int(child))
    for joint, near in enumerate(neighbours):
        if len(near) == 2:
            a, b = (pos[k] - pos[joint] for k in near)
            cos = a @ b / (np.linalg.norm(a) * np.linalg.norm(b))
            hull[joint] = cos > math.cos(math.radians(110.0))   # a bend of over 70 degrees
        elif len(near) == 1:
            other = near[0]
            gap = np.linalg.norm(pos[other] - pos[joint])
            hull[joint] = rad[joint] > 1.2 * rad[other] or gap + rad[other] <= rad[joint]
    if max_turn is not None:
        _split_coils(parents, pos, hull, max_turn)
    return hull


def _split_coils(parents: np.ndarray, pos: np.ndarray, hull: np.ndarray,
                 max_turn: float) -> None:
    """Mark as hull joints the pass-through joints where the turning since the chain's last
    hull joint (or root) would exceed `max_turn` radians. Joints are in parent-first order."""
    turned = np.zeros(len(parents))
    for joint in range(len(parents)):
        parent = parents[joint]
        if parent < 0 or parents[parent] < 0 or hull[parent]:
            continue
        a, b = pos[parent] - pos[parents[parent]], pos[joint] - pos[parent]
        cos = a @ b / max(np.linalg.norm(a) * np.linalg.norm(b), 1e-300)
        turned[joint] = turned[parent] + math.acos(min(1.0, max(-1.0, cos)))
        if turned[joint] > max_turn:
            hull[parent] = True
            turned[joint] = math.acos(min(1.0, max(-1.0, cos)))


def _chains(skeleton: Skeleton, degree: np.ndarray, hull: np.ndarray,
            spacing: float) -> list[_Chain]:
    """Chains between hull joints and leaves, each from its parent side, sampled."""
    parents = skeleton.parents
    children: list[list[int]] = [[] for _ in parents]
    for child in np.flatnonzero(parents >= 0):
        children[parents[child]].append(int(child))

    def walk(start: int, child: int) -> list[int]:
        path = [start, child]
        while degree[path[-1]] == 2 and not hull[path[-1]]:
            path.append(children[path[-1]][0])
        return path

    paths = []
    root = int(np.flatnonzero(parents < 0)[0])
    if degree[root] == 2 and not hull[root]:  # a root in mid-chain: one chain runs through it
        first, second = children[root]
        paths.append(walk(root, first)[::-1] + walk(root, second)[1:])
    for joint in range(len(parents)):
        if degree[joint] != 2 or hull[joint]:
            paths.extend(walk(joint, child) for child in children[joint])
    return [_sample(skeleton, path, spacing, hull) for path in paths]


def _sample(skeleton: Skeleton, path: list[int], spacing: float, hull: np.ndarray) -> _Chain:
    """Spheres along the chain's bones, every `spacing` mean radii, joints included."""
    pos, rad = skeleton.positions, skeleton.radii
    centres, radii = [pos[path[0]][None]], [rad[path[:1]]]
    owner, at_joint = [np.array(path[:1])], [np.array([True])]
    for a, b in zip(path[:-1], path[1:], strict=True):
        length = float(np.linalg.norm(pos[b] - pos[a]))
        steps = max(1, math.ceil(length / (spacing * 0.5 * (rad[a] + rad[b]))))
        t = np.arange(1, steps + 1) / steps
        centres.append(pos[a] + t[:, None] * (pos[b] - pos[a]))
        radii.append(rad[a] + t * (rad[b] - rad[a]))
        owner.append(np.where(t < 0.5, a, b))
        at_joint.append(t == 1.0)
    chain = _Chain(path, np.concatenate(centres), np.concatenate(radii),
                   np.concatenate(owner).astype(np.int64), np.concatenate(at_joint))
    fixed = (bool(hull[path[0]]), bool(hull[path[-1]]))
    _keep(chain, _uncontained(chain.centres, chain.radii, fixed))
    return chain


def _uncontained(centres: np.ndarray, radii: np.ndarray, fixed: tuple[bool, bool]) -> np.ndarray:
    """(k,) bool: samples to keep once those inside a neighbouring sample are dropped (they
    add no volume and would fold the tube back: a child inside its parent). Ends at a
    branch joint are `fixed`."""
    keep = list(range(len(radii)))
    changed = True
    while changed and len(keep) > 1:
        changed = False
        for i, k in enumerate(keep):
            if (i == 0 and fixed[0]) or (i == len(keep) - 1 and fixed[1]):
                continue
            for j in (i - 1, i + 1):
                if 0 <= j < len(keep):
                    other = keep[j]
                    gap = float(np.linalg.norm(centres[k] - centres[other]))
                    if gap + radii[k] <= radii[other] * (1 + 1e-9):
                        del keep[i]
                        changed = True
                        break
            if changed:
                break
    mask = np.zeros(len(radii), dtype=bool)
    mask[keep] = True
    return mask


def _keep(chain: _Chain, mask: np.ndarray) -> None:
    chain.centres, chain.radii = chain.centres[mask], chain.radii[mask]
    chain.owner, chain.at_joint = chain.owner[mask], chain.at_joint[mask]
