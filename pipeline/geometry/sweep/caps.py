"""Planning the disc-shaped caps where chains meet a branch joint's hull, kept apart so each is
a hull face."""

from __future__ import annotations

import math

import numpy as np

from bestiary.geometry.skeleton import Skeleton
from bestiary.geometry.sweep.chains import _keep
from bestiary.geometry.sweep.model import SweepError, SweepParams, _Cap, _Chain


def _plan_caps(skeleton: Skeleton, chains: list[_Chain], hull: np.ndarray,
               params: SweepParams, cc_limit: float) -> dict[tuple[int, int], _Cap]:
    """One cap per chain end at a hull joint, keyed (chain index, 0 start | 1 end).

    Samples buried in the joint's sphere are dropped first; a chain wholly buried in it
    (a finger inside its palm) is dropped entirely, which leaves the union unchanged.
    """
    caps: dict[tuple[int, int], _Cap] = {}
    for index, chain in enumerate(chains):
        for end in (0, 1):
            node = chain.joints[-end]
            if not hull[node]:
                continue
            _bury(chain, skeleton, node, end)
            if len(chain.radii) < 2:
                break
            centre, radius = skeleton.positions[node], float(skeleton.radii[node])
            outward = chain.centres[1:] if end == 0 else chain.centres[-2::-1]
            outward_radii = chain.radii[1:] if end == 0 else chain.radii[-2::-1]
            direction = (outward[0] - centre) / np.linalg.norm(outward[0] - centre)
            caps[(index, end)] = _Cap(
                node, centre, radius * params.node_inflation, direction,
                math.asin(min(0.97, outward_radii[0] * cc_limit
                              / (radius * params.node_inflation))),
                outward, outward_radii, cc_limit)
    by_node: dict[int, list[tuple[int, int]]] = {}
    for key, cap in caps.items():
        by_node.setdefault(cap.node, []).append(key)
    facing = [(caps[(i, 0)], caps[(i, 1)]) for i in range(len(chains))
              if (i, 0) in caps and (i, 1) in caps]
    for a, b in facing:
        _clear(a, b)
    for node, keys in by_node.items():
        node_caps = [caps[k] for k in keys]
        _absorb_overlaps(node_caps)
        if any(c.absorbed for c in node_caps) and not _settle(skeleton, node, node_caps,
                                                             params.ring_vertices):
            # Side-by-side branches (parallel fingers) cannot all be hull faces: caps would
            # leapfrog out to the tips. Keep plain sphere caps; if the tubes then touch, the
            # soundness check names the joints.
            for cap in node_caps:
                cap.absorbed = 0
                d = cap.outward[0] - cap.node_centre
                cap.direction = d / np.linalg.norm(d)
    # Separating caps shrinks them, which can make two caps across a short chain cross
    # again; widen and lock those, then separate the rest anew.
    for _ in range(8):
        for node, keys in by_node.items():
            _settle(skeleton, node, [caps[k] for k in keys], params.ring_vertices)
        if not any([_clear(a, b) for a, b in facing]):
            break
    for node, keys in by_node.items():
        for (index, end) in keys:
            if caps[(index, end)].whole and hull[chains[index].joints[-(1 - end)]]:
                raise SweepError(f"the chain from joint '{skeleton.names[node]}' is taken up "
                                 f"entirely by the branches around it", [skeleton.names[node]])
    return caps


def _settle(skeleton: Skeleton, node: int, caps: list[_Cap], n_ring: int) -> bool:
    """Separate the sphere caps and move out blocked caps until every cap ring can be a
    hull face; False if that takes a branch's caps more than two samples past where the
    overlaps put them."""
    start = [c.absorbed for c in caps]
    for _ in range(64):
        _separate(skeleton, node, [c for c in caps if c.absorbed == 0], n_ring)
        if not _absorb_blocking(caps):
            return True
        if any(c.absorbed > s + 2 or (c.whole and s < len(c.outward_radii))
               for c, s in zip(caps, start, strict=True)):
            return False
    return False


def _absorb_overlaps(caps: list[_Cap], window: int = 8) -> None:
    """Take the first samples of sibling chains into the joint's hull while their tubes
    would touch: every overlapping pair moves out together, so mirrored chains stay equal."""
    for _ in range(256):
        grow = np.zeros(len(caps), dtype=bool)
        for i in range(len(caps)):
            for j in range(i + 1, len(caps)):
                a, b = caps[i], caps[j]
                if a.whole or b.whole:
                    continue
                ka, kb = a.absorbed, b.absorbed
                ca, ra = a.outward[ka:ka + window], a.outward_radii[ka:ka + window]
                cb, rb = b.outward[kb:kb + window], b.outward_radii[kb:kb + window]
                gap = np.linalg.norm(ca[:, None] - cb[None], axis=2) - ra[:, None] - rb[None]
                touch = gap < 0.0
                # where the two tubes meet inside the joint's own sphere its hull holds them
                # apart already (the caps are separated); only contact outside it counts
                w = ra[:, None] / (ra[:, None] + rb[None])
                contact = ca[:, None] + w[..., None] * (cb[None] - ca[:, None])
                outside = np.linalg.norm(contact - a.node_centre, axis=2) > a.node_radius
                if np.any(touch & outside):
                    grow[i] = grow[j] = True
        if not grow.any():
            return
        for cap, more in zip(caps, grow, strict=True):
            if more:
                cap.absorb_one()


def _absorb_blocking(caps: list[_Cap]) -> bool:
    """Move out every cap that has anything else of the hull (another cap's ring, or a
    sample the hull took in) in front of its plane, so each cap ring stays a face of the
    hull. All blocked caps move at once, so mirrored caps stay equal. Returns whether any
    moved."""
    discs = [None if c.whole else c.disc() for c in caps]
    blocked = []
    for i, cap in enumerate(caps):
        if discs[i] is None:
            continue
        centre = discs[i][0]
        for j, other in enumerate(caps):
            if j == i:
                continue
            k = other.absorbed
            taken = other.outward[:k] - centre
            reach = np.max(taken @ cap.direction + other.outward_radii[:k] * other.limit,
                           initial=-np.inf)
            if discs[j] is not None:
                c2, r2 = discs[j]
                tilt = float(np.linalg.norm(np.cross(other.direction, cap.direction)))
                reach = max(reach, float((c2 - centre) @ cap.direction) + r2 * tilt)
            if reach > -1e-3 * discs[i][1]:
                blocked.append(cap)
                break
    for cap in blocked:
        cap.absorb_one()
    return bool(blocked)


def _clear(a: _Cap, b: _Cap) -> bool:
    """Widen two sphere caps that face each other across a short chain (overlapping joint
    spheres, as on a dense spine) until their planes are a fifth of the gap apart, so a
    tube fits; returns whether they changed."""
    if a.absorbed or b.absorbed:
        return False
    gap = float(np.linalg.norm(b.node_centre - a.node_centre))
    reach = a.node_radius * math.cos(a.half_angle) + b.node_radius * math.cos(b.half_angle)
    if reach <= 0.9 * gap:
        return False
    for cap in (a, b):
        cap.half_angle = math.acos(math.cos(cap.half_angle) * 0.8 * gap / reach)
        cap.locked = True
    return True


def _bury(chain: _Chain, skeleton: Skeleton, node: int, end: int) -> None:
    """Drop the samples next to `node` (end 0 or 1 of the chain) that its sphere contains."""
    centre, radius = skeleton.positions[node], skeleton.radii[node]
    inside = np.linalg.norm(chain.centres - centre, axis=1) + chain.radii <= radius * (1 + 1e-9)
    order = range(1, len(inside)) if end == 0 else range(len(inside) - 2, -1, -1)
    keep = np.ones(len(inside), dtype=bool)
    for k in order:
        if not inside[k]:
            break
        keep[k] = False
    _keep(chain, keep)


def _separate(skeleton: Skeleton, node: int, caps: list[_Cap], n_ring: int) -> None:
    """Shrink cap half-angles until every two caps of a joint are a margin apart, so each
    cap ring stays a face of the joint's hull. Every cap shrinks by its worst clash at once,
    so mirrored caps stay equal whatever their order."""
    if len(caps) < 2:
        return
    dirs = np.array([cap.direction for cap in caps])
    gap = np.arccos(np.clip(dirs @ dirs.T, -1.0, 1.0))
    np.fill_diagonal(gap, np.inf)
    room = gap - np.minimum(0.1, 0.3 * gap)
    if room.min() <= 0.02:
        raise SweepError(f"two branches leave joint '{skeleton.names[node]}' in almost the "
                         f"same direction", [skeleton.names[node]])
    angles = np.array([cap.half_angle for cap in caps])
    locked = np.array([cap.locked for cap in caps])
    for _ in range(64):
        total = angles[:, None] + angles[None, :]
        if np.all(total <= room * (1 + 1e-9)):
            break
        # a locked cap keeps its angle and its partner takes the whole cut
        free_share = np.where(locked[None, :], 1.0, angles[:, None] / total)
        need = np.maximum(total - room, 0.0) * free_share
        need[locked] = 0.0
        angles = angles - need.max(axis=1)
        if np.any(angles <= 0.02):
            raise SweepError(f"the branches at joint '{skeleton.names[node]}' leave no room for "
                             f"one another", [skeleton.names[node]])
    for cap, angle in zip(caps, angles, strict=True):
        cap.half_angle = float(angle)
