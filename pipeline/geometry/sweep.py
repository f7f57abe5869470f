"""The sweep mesher (TerraForm, B-Mesh): a quad cage of rings swept along the bones.

The skeleton is cut into chains at its branch joints (three or more bones) and its leaves.
Along each chain, rings of `ring_vertices` points circle the interpolated spheres, carried by
rotation-minimising frames (double reflection) so they never twist. A branch joint becomes
the convex hull of points on its sphere: one disc-shaped cap per chain plus filler points
between them. Every point lies on the sphere, so every point is a hull vertex, and because
the caps are kept apart each cap ring is a face of the hull. Dropping the cap faces leaves a
hole bounded by exactly the ring the chain's tube starts from. Tubes run strictly in front of
their cap plane, so they cannot cut back into the hull. Leaves end in hemispherical caps.

The cage is inflated so that its Catmull-Clark limit surface, not the cage itself, follows
the spheres: a regular ring of n points has a limit radius (2 + cos(2 pi / n)) / 3 of the
cage radius.

All arrays are float64 metres; rings are wound so the cage faces outward.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from bestiary.geometry.arrays import unique
from bestiary.geometry.skeleton import Skeleton


class SweepError(ValueError):
    """The sweep cannot make a sound cage here; `joints` names where."""

    def __init__(self, message: str, joints: list[str]):
        super().__init__(message)
        self.joints = joints


@dataclass(frozen=True)
class SweepParams:
    ring_vertices: int = 8         # points per ring (even, so mirrored rings match)
    ring_spacing: float = 1.2      # rings every this many radii along a bone
    node_inflation: float = 1.19   # hull sphere radius over joint radius, for the CC limit


@dataclass
class _Chain:
    joints: list[int]              # joint ids from the parent side to the child side
    centres: np.ndarray            # (k, 3) sample centres, metres
    radii: np.ndarray              # (k,) sample radii, metres
    owner: np.ndarray              # (k,) joint nearest each sample (for fault messages)
    at_joint: np.ndarray           # (k,) bool: the sample is a joint's own sphere


@dataclass
class _Cap:
    """Where a chain leaves a hull joint. A sphere cap is a disc on the joint's sphere; when
    sibling chains overlap near the joint (fanned tails, close fingers) the hull takes in
    their first `absorbed` samples and the cap is the ring of the next sample instead."""

    node: int                      # the hull joint
    node_centre: np.ndarray        # (3,) metres
    node_radius: float             # metres, inflated
    direction: np.ndarray          # (3,) unit normal of the cap plane, out along the chain
    half_angle: float              # sphere caps: radians on the joint's sphere
    outward: np.ndarray            # (k, 3) the chain's samples from the joint out, metres
    outward_radii: np.ndarray      # (k,) their radii, metres
    limit: float                   # ring radius over sample radius (the limit-surface factor)
    absorbed: int = 0              # samples taken into the hull; k means the whole chain
    locked: bool = False           # widened to clear the cap facing it; never shrunk
    ring: list[int] | None = None  # cage vertex ids, once the chain is swept

    @property
    def whole(self) -> bool:
        return self.absorbed >= len(self.outward_radii)

    def disc(self) -> tuple[np.ndarray, float]:
        """The cap ring's centre (3,) and radius, metres."""
        if self.absorbed == 0:
            return (self.node_centre + self.node_radius * math.cos(self.half_angle)
                    * self.direction, self.node_radius * math.sin(self.half_angle))
        return self.outward[self.absorbed], float(self.outward_radii[self.absorbed]) * self.limit

    def absorb_one(self) -> None:
        """Move the cap one sample further out; its plane follows the chain there."""
        self.absorbed += 1
        if self.whole:
            return
        k, out = self.absorbed, self.outward
        ahead = out[k + 1] if k + 1 < len(out) else out[k]
        d = ahead - out[k - 1]
        self.direction = d / np.linalg.norm(d)


def sweep_cage(skeleton: Skeleton, params: SweepParams = SweepParams()
               ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The cage: points (n, 3), face_counts (f,) of 3 and 4, face_indices (sum counts,).

    Raises SweepError, naming the joints, where no sound cage can be made.
    """
    n_ring = params.ring_vertices
    cc_limit = _ring_limit(n_ring)
    builder = _Builder(n_ring)
    parents = skeleton.parents
    if len(parents) == 1:
        builder.sphere(skeleton.positions[0], float(skeleton.radii[0]) * cc_limit)
        return builder.arrays()
    degree = np.bincount(parents[parents >= 0], minlength=len(parents)) + (parents >= 0)
    hull = _hull_joints(skeleton, degree)
    chains = _chains(skeleton, degree, hull, params.ring_spacing)
    caps = _plan_caps(skeleton, chains, hull, params, cc_limit)
    for index, chain in enumerate(chains):
        _sweep_chain(builder, skeleton, chain, caps.get((index, 0)), caps.get((index, 1)),
                     cc_limit)
    by_node: dict[int, list[_Cap]] = {}
    for cap in caps.values():
        by_node.setdefault(cap.node, []).append(cap)
    for node in sorted(by_node):
        _hull_node(builder, skeleton, node, by_node[node], params)
    return builder.arrays()


def _ring_limit(n_ring: int) -> float:
    """Cage radius over limit radius of a ring of `n_ring` points under Catmull-Clark (a
    regular polygon's cubic B-spline limit sits at (2 + cos(2 pi / n)) / 3 of it)."""
    if n_ring < 4 or n_ring % 2:
        raise ValueError(f"ring_vertices must be even and >= 4, not {n_ring}")
    return 3.0 / (2.0 + math.cos(2.0 * math.pi / n_ring))


def calibrated_cage(skeleton: Skeleton, volume: float, params: SweepParams = SweepParams()
                    ) -> tuple[tuple, tuple, float, float]:
    """The cage whose Catmull-Clark limit (two steps, OpenSubdiv's rules) holds `volume` m^3
    most closely, over the hull spheres' inflation. How far a hull's limit sinks below its
    cage depends on how many branches it joins and how they part, so no one inflation
    suits a three-joint blob, a hand and a quadruped alike (their limits hold 0.97, 0.96 and
    0.95 of the skeleton at 1.19, and a change of 0.08 moves them by 19 %, 8 % and 3.5 %).
    The volume grows with the inflation, so a secant step from two trials finds it.

    Returns the cage and its two-step limit (each points, face_counts, face_indices), the
    cage's inflation and its limit's volume over `volume`. Raises SweepError where even the
    first trial has no cage."""
    from dataclasses import replace

    from bestiary.geometry.mesh_checks import signed_volume, triangulate
    from bestiary.geometry.subdivision import catmull_clark

    trials: dict[float, tuple[float, tuple, tuple]] = {}

    def trial(inflation: float) -> float:
        cage = sweep_cage(skeleton, replace(params, node_inflation=inflation))
        limit = catmull_clark(*cage, 2)
        ratio = signed_volume(limit[0], triangulate(limit[1], limit[2])) / volume
        trials[inflation] = (ratio, cage, limit)
        return ratio

    first = params.node_inflation
    ratio = trial(first)
    if abs(ratio - 1.0) > 0.01 and len(skeleton.parents) > 1:
        second = first + (0.08 if ratio < 1.0 else -0.08)
        try:
            slope = (trial(second) - ratio) / (second - first)
            if slope > 1e-3:
                guess = float(np.clip(first + (1.0 - ratio) / slope, *_INFLATION_RANGE))
                if min(abs(guess - k) for k in trials) > 1e-3:
                    trial(guess)
        except SweepError:      # another inflation can crowd the hulls; keep what worked
            pass
    best = min(trials, key=lambda k: abs(trials[k][0] - 1.0))
    ratio, cage, limit = trials[best]
    return cage, limit, best, ratio


_INFLATION_RANGE = (1.05, 1.45)


def sweep_union(skeleton: Skeleton, params: SweepParams = SweepParams(), levels: int = 2
                ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The sweep joined by a boolean union instead of hulls: every chain becomes a closed
    tube (rings on rotation-minimising frames, rounded ends), every hull joint a sphere,
    each piece is refined `levels` times by Catmull-Clark, and manifold3d unites them.

    Hulls cannot join branches that overlap side by side (fanned tails, crowded fingers);
    a union joins anything, and it is closed and 2-manifold by construction. The pieces are
    refined before they are joined because a union's creases fold when subdivided after it.
    Returns points (n, 3), face_counts (f,) (quads, with triangles along the seams) and
    face_indices; a polygon mesh to draw as it is (subdivisionScheme none).
    """
    from bestiary.adapters.manifold import union
    from bestiary.geometry.mesh_checks import inward_shells, triangulate
    from bestiary.geometry.subdivision import catmull_clark

    n_ring = params.ring_vertices
    cc_limit = _ring_limit(n_ring)
    parents = skeleton.parents
    degree = np.bincount(parents[parents >= 0], minlength=len(parents)) + (parents >= 0)
    hull = (_hull_joints(skeleton, degree, max_turn=math.radians(150.0))
            if len(parents) > 1 else np.ones(1, dtype=bool))
    cages = [] if len(parents) == 1 else [
        _closed_tube(skeleton, chain, hull, n_ring, cc_limit)
        for chain in _chains(skeleton, degree, hull, params.ring_spacing)]
    for joint in np.flatnonzero(hull):
        builder = _Builder(n_ring)
        builder.quad_sphere(skeleton.positions[joint], float(skeleton.radii[joint]))
        cages.append(builder.arrays())
    pieces, quads = [], []
    for points, counts, indices in cages:
        points, counts, indices = catmull_clark(points, counts, indices, levels)
        quad = indices.reshape(-1, 4) if levels else None
        pieces.append((points, triangulate(counts, indices) if quad is None else
                       np.concatenate([quad[:, [0, 1, 2]], quad[:, [0, 2, 3]]])))
        quads.append(quad)
    points, triangles, source = union(pieces)
    # pieces fanned around a joint (tails) can enclose an empty pocket: fill it
    inward, _ = inward_shells(points, triangles)
    triangles, source = triangles[~inward], source[~inward]
    keep, triangles = _weld_specks(points, triangles, 1e-4 * float(skeleton.radii.min()))
    source = source[keep]
    triangles = flip_needles(points, triangles)
    return _requad(points, triangles, source, pieces, quads)


def _closed_tube(skeleton: Skeleton, chain: _Chain, hull: np.ndarray, n_ring: int,
                 cc_limit: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """One chain as a closed cage: rings along it and a dome at each end. An end at a hull
    joint starts a little inside that joint's sphere (97 % of its radius), so the sphere
    covers the dome and the two surfaces never coincide."""
    builder = _Builder(n_ring)
    last = len(chain.radii) - 1
    girth = _cross_section(chain.centres, chain.radii) / chain.radii
    stations = []
    for k in range(last + 1):
        radius = float(chain.radii[k]) * cc_limit * float(girth[k])
        end = k in (0, last)
        if end and hull[chain.joints[0] if k == 0 else chain.joints[-1]]:
            radius *= 0.97
        stations.append(_Station(chain.centres[k], radius, None,
                                 not end and not chain.at_joint[k], int(chain.owner[k])))
    # stations on top of one another (a zero-length bone) would make zero-area quads
    merged = [stations[0]]
    for station in stations[1:]:
        if np.linalg.norm(station.centre - merged[-1].centre) > 1e-3 * station.radius:
            merged.append(station)
        elif station.radius > merged[-1].radius:
            merged[-1] = station
    if len(merged) == 1:        # the whole chain is one sphere
        builder.quad_sphere(merged[0].centre, merged[0].radius / cc_limit)
        return builder.arrays()
    stations = _untangle(merged, skeleton)
    rings = _rings(builder, stations)
    first, final = stations[0], stations[-1]
    builder.dome(rings[0], first.centre, first.radius, -first.tangent, behind=True)
    builder.dome(rings[-1], final.centre, final.radius, final.tangent, behind=False)
    for a, b in zip(rings[:-1], rings[1:], strict=True):
        builder.band(a, b)
    return builder.arrays()


def _weld_specks(points: np.ndarray, triangles: np.ndarray, eps: float
                 ) -> tuple[np.ndarray, np.ndarray]:
    """Weld the ends of edges shorter than `eps` metres: where two pieces barely graze, a
    union leaves specks of triangles a ten-thousandth of a radius across. A speck whose weld
    would pinch the surface (an edge of three faces, or two fans at a point) is left as it
    is. Returns which triangles remain (t,) bool and the triangles (t', 3) over the same
    points."""
    from bestiary.geometry.mesh_checks import _labels, nonmanifold_places

    edges = np.concatenate([triangles[:, [0, 1]], triangles[:, [1, 2]], triangles[:, [2, 0]]])
    short = np.linalg.norm(points[edges[:, 0]] - points[edges[:, 1]], axis=1) < eps
    if not short.any():
        return np.ones(len(triangles), dtype=bool), triangles
    labels = _labels(len(points), edges[short])
    first = np.full(int(labels.max()) + 1, len(points), dtype=np.int64)
    np.minimum.at(first, labels, np.arange(len(points)))    # each speck keeps its first point
    allowed = np.ones(len(first), dtype=bool)
    before = set(nonmanifold_places(len(points), triangles).tolist())
    for _ in range(8):
        target = np.where(allowed[labels], first[labels], np.arange(len(points)))
        welded = target[triangles]
        keep = ((welded[:, 0] != welded[:, 1]) & (welded[:, 1] != welded[:, 2])
                & (welded[:, 0] != welded[:, 2]))
        pinched = [v for v in nonmanifold_places(len(points), welded[keep]).tolist()
                   if v not in before]
        if not pinched:
            return keep, welded[keep]
        allowed[labels[pinched]] = False
    return np.ones(len(triangles), dtype=bool), triangles


def flip_needles(points: np.ndarray, triangles: np.ndarray, rounds: int = 4) -> np.ndarray:
    """Flip the longest edge of each needle (a triangle whose corners are all but collinear,
    as a union leaves along its seams) with the triangle across it: the two new triangles
    cover the same ground, so the surface does not move. Returns triangles (t, 3)."""
    tris = np.array(triangles, dtype=np.int64)
    n = max(len(points), 1)
    for _ in range(rounds):
        c = points[tris]
        area2 = np.linalg.norm(np.cross(c[:, 1] - c[:, 0], c[:, 2] - c[:, 0]), axis=1)
        needles = np.flatnonzero(area2 <= 1e-8 * float(np.median(area2)))
        if not len(needles):
            break
        directed = np.concatenate([tris[:, [0, 1]], tris[:, [1, 2]], tris[:, [2, 0]]])
        keys = directed[:, 0] * n + directed[:, 1]
        order = np.argsort(keys)
        sorted_keys = keys[order]
        existing = set((np.minimum(directed[:, 0], directed[:, 1]) * n
                        + np.maximum(directed[:, 0], directed[:, 1])).tolist())
        touched: set[int] = set()
        for t in needles.tolist():
            if t in touched:
                continue
            corners = tris[t]
            lengths = [np.linalg.norm(points[corners[(k + 1) % 3]] - points[corners[k]])
                       for k in range(3)]
            k = int(np.argmax(lengths))
            a, b, apex = corners[k], corners[(k + 1) % 3], corners[(k + 2) % 3]
            where = np.searchsorted(sorted_keys, b * n + a)     # the twin edge b -> a
            if where >= len(sorted_keys) or sorted_keys[where] != b * n + a:
                continue
            other = int(order[where] % len(tris))
            if other in touched:
                continue
            far = int(np.setdiff1d(tris[other], [a, b])[0])
            if min(apex, far) * n + max(apex, far) in existing:
                continue                                       # the flip would double an edge
            tris[t] = [apex, a, far]
            tris[other] = [apex, far, b]
            existing.add(min(apex, far) * n + max(apex, far))
            touched.update((t, other))
    return tris


def _cross_section(centres: np.ndarray, radii: np.ndarray) -> np.ndarray:
    """(k,) radius of the union of round cones between consecutive spheres (k, 3), (k,), in
    the plane through each centre normal to the chain. Next to a fatter sphere it is wider
    than the sphere: the cone's surface meets that plane at r / cos(a), sin(a) being the
    taper dr/dl (a palm-to-finger cone would otherwise lose a third of its girth), or, inside
    the fatter sphere's cap, at that sphere's own section."""
    out = radii.copy()
    for step in (1, -1):
        near = np.roll(np.arange(len(radii)), -step)
        valid = np.ones(len(radii), dtype=bool)
        valid[-1 if step == 1 else 0] = False
        r, rn = radii, radii[near]
        length = np.linalg.norm(centres[near] - centres, axis=1)
        fatter = valid & (rn > r) & (length > 0)
        sine = np.where(fatter, (rn - r) / np.where(length > 0, length, 1.0), 0.0)
        cone = fatter & (sine < 1.0) & (length >= rn * sine)
        cosine = np.sqrt(np.maximum(1.0 - sine**2, 1e-12))
        cap = fatter & ~cone
        section = np.where(cone, r / cosine,
                           np.where(cap, np.sqrt(np.maximum(rn**2 - length**2, 0.0)), r))
        out = np.maximum(out, section)
    return out


def _requad(points: np.ndarray, triangles: np.ndarray, source: np.ndarray,
            pieces: list[tuple[np.ndarray, np.ndarray]], quads: list[np.ndarray | None]
            ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Put back together the quads the union left whole: both halves survive, with all four
    of their original corners. Everything the union cut stays triangles."""
    offsets = np.cumsum([0] + [len(p) for p, _ in pieces])
    originals = np.concatenate([p for p, _ in pieces])
    # output vertex -> input vertex, by exact position (the union copies untouched ones)
    together = np.concatenate([originals, points])
    _, first, inverse = np.unique(together, axis=0, return_index=True, return_inverse=True)
    inverse = inverse.reshape(-1)
    origin = first[inverse[len(originals):]]
    origin[origin >= len(originals)] = -1                 # a new vertex on a seam
    # each input triangle's global quad id (or -1) and half
    quad_of, tri_first = [], 0
    for (_, tris), quad in zip(pieces, quads, strict=True):
        count = len(tris)
        if quad is None:
            quad_of.append(np.full(count, -1))
        else:
            q = np.arange(len(quad)) + tri_first // 2
            quad_of.append(np.concatenate([q, q]))
        tri_first += count
    quad_of = np.concatenate(quad_of)
    all_quads = np.concatenate([q + o for q, o in zip(quads, offsets, strict=False)
                                if q is not None]) if any(q is not None for q in quads) \
        else np.zeros((0, 4), dtype=np.int64)
    qid = quad_of[source]
    # a quad is whole when exactly two output triangles come from it and every one of its
    # corners is an output vertex
    present = np.bincount(qid[qid >= 0], minlength=len(all_quads))
    corner_out = np.full(len(originals), -1, dtype=np.int64)
    seen = origin >= 0
    corner_out[origin[seen]] = np.flatnonzero(seen)
    whole = (present == 2) & np.all(corner_out[all_quads] >= 0, axis=1)
    # ...and its two triangles use exactly those corners
    tri_ok = (qid >= 0) & whole[np.maximum(qid, 0)]
    if tri_ok.any():
        corners = corner_out[all_quads[qid[tri_ok]]]                 # (k, 4)
        uses = np.all(np.any(triangles[tri_ok][:, :, None] == corners[:, None, :], axis=2),
                      axis=1)
        bad = unique(qid[tri_ok][~uses])
        whole[bad] = False
        tri_ok = (qid >= 0) & whole[np.maximum(qid, 0)]
    kept_quads = corner_out[all_quads[whole]]
    rest = triangles[~tri_ok]
    counts = np.concatenate([np.full(len(kept_quads), 4), np.full(len(rest), 3)])
    indices = np.concatenate([kept_quads.reshape(-1), rest.reshape(-1)])
    used = np.zeros(len(points), dtype=bool)
    used[indices] = True
    remap = np.cumsum(used) - 1
    return points[used], counts.astype(np.int64), remap[indices].astype(np.int64)


# ---------------------------------------------------------------- chains and their samples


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


# ---------------------------------------------------------------- branch-joint caps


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


# ---------------------------------------------------------------- sweeping a chain


def _reference_normal(tangent: np.ndarray) -> np.ndarray:
    """A first ring normal that mirrors with the skeleton: world X (or Y) made normal."""
    ref = np.array([1.0, 0.0, 0.0]) if abs(tangent[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    n = ref - (ref @ tangent) * tangent
    return n / np.linalg.norm(n)


def _transport(normal: np.ndarray, x0, t0, x1, t1) -> np.ndarray:
    """Carry `normal` from (x0, t0) to (x1, t1) by double reflection (Wang et al. 2008)."""
    v1 = x1 - x0
    c1 = v1 @ v1
    if c1 > 1e-24:
        normal = normal - (2.0 / c1) * (v1 @ normal) * v1
        t0 = t0 - (2.0 / c1) * (v1 @ t0) * v1
    v2 = t1 - t0
    c2 = v2 @ v2
    if c2 > 1e-24:
        normal = normal - (2.0 / c2) * (v2 @ normal) * v2
    normal = normal - (normal @ t1) * t1
    return normal / np.linalg.norm(normal)


@dataclass
class _Station:
    centre: np.ndarray
    radius: float
    tangent: np.ndarray | None     # None until the tangents are set
    movable: bool                  # may be dropped to untangle a bend
    joint: int                     # nearest joint, for fault messages
    cap: bool = False              # a cap ring on a branch joint's sphere


def _sweep_chain(builder: _Builder, skeleton: Skeleton, chain: _Chain, start: _Cap | None,
                 end: _Cap | None, cc_limit: float) -> None:
    """Rings along one chain, bands between them, domes at leaves, cap rings at hulls."""
    if any(cap is not None and cap.whole for cap in (start, end)) or \
            (len(chain.radii) < 2 and (start is not None or end is not None)):
        return  # taken up by its hull joint, which covers it
    # chain samples the caps own: the joint's own sphere, the absorbed ones and the cap's
    first = 0 if start is None else 1 + start.absorbed + (start.absorbed > 0)
    stop = len(chain.radii) - (0 if end is None else 1 + end.absorbed + (end.absorbed > 0))
    stations = []
    girth = _cross_section(chain.centres, chain.radii) / chain.radii
    for k in range(first, stop):
        leaf_end = (k == 0 and start is None) or (k == len(chain.radii) - 1 and end is None)
        stations.append(_Station(chain.centres[k], float(chain.radii[k] * girth[k]) * cc_limit,
                                 None,
                                 not leaf_end and not chain.at_joint[k], int(chain.owner[k])))
    if start is not None:
        centre, radius = start.disc()
        stations.insert(0, _Station(centre, radius, start.direction, False, start.node,
                                    cap=True))
    if end is not None:
        centre, radius = end.disc()
        stations.append(_Station(centre, radius, -end.direction, False, end.node, cap=True))
    stations = _untangle(stations, skeleton)
    rings = _rings(builder, stations)
    if start is not None:
        start.ring = rings[0]
    else:
        s = stations[0]
        builder.dome(rings[0], s.centre, s.radius, -s.tangent, behind=True)
    if end is not None:
        end.ring = rings[-1]
    else:
        s = stations[-1]
        builder.dome(rings[-1], s.centre, s.radius, s.tangent, behind=False)
    for a, b in zip(rings[:-1], rings[1:], strict=True):
        builder.band(a, b)


def _rings(builder: _Builder, stations: list[_Station]) -> list[list[int]]:
    """One ring per station, its frame carried along by rotation-minimising transport."""
    normal = _reference_normal(stations[0].tangent)
    rings = []
    for i, s in enumerate(stations):
        if i:
            prev = stations[i - 1]
            normal = _transport(normal, prev.centre, prev.tangent, s.centre, s.tangent)
        rings.append(builder.ring(s.centre, s.radius, s.tangent, normal))
    return rings


def _set_tangents(stations: list[_Station]) -> None:
    """Interior rings face the bisector of their two bones; cap rings keep theirs."""
    for i, s in enumerate(stations):
        if s.cap:
            continue
        prev = stations[i - 1].centre if i > 0 else None
        nxt = stations[i + 1].centre if i + 1 < len(stations) else None
        if prev is None:
            d = nxt - s.centre
        elif nxt is None:
            d = s.centre - prev
        else:
            a, b = s.centre - prev, nxt - s.centre
            d = a / np.linalg.norm(a) + b / np.linalg.norm(b)
            if np.linalg.norm(d) < 1e-9:
                d = b
        s.tangent = d / np.linalg.norm(d)


def _untangle(stations: list[_Station], skeleton: Skeleton) -> list[_Station]:
    """Drop rings that would cross a neighbour (sharp bends, steep tapers) until none do."""
    while True:
        _set_tangents(stations)
        clash = None
        for i in range(len(stations) - 1):
            a, b = stations[i], stations[i + 1]
            s = float(np.linalg.norm(np.cross(a.tangent, b.tangent)))
            step = b.centre - a.centre
            if step @ a.tangent - 1.05 * b.radius * s <= 1e-9 * b.radius or \
                    step @ b.tangent - 1.05 * a.radius * s <= 1e-9 * a.radius:
                clash = (i, i + 1)
                break
        if clash is None:
            return stations
        a, b = (stations[k] for k in clash)
        movable = [k for k in clash if stations[k].movable]
        if not movable:
            movable = [k for k in clash if not stations[k].cap
                       and 0 < k < len(stations) - 1]
        if not movable:
            names = sorted({skeleton.names[a.joint], skeleton.names[b.joint]})
            raise SweepError(f"the tube folds on itself between joints "
                             f"{', '.join(repr(n) for n in names)}", names)
        drop = min(movable, key=lambda k: stations[k].radius)
        del stations[drop]


# ---------------------------------------------------------------- branch-joint hulls


def _hull_node(builder: _Builder, skeleton: Skeleton, node: int, caps: list[_Cap],
               params: SweepParams) -> None:
    """Close a hull joint: the convex hull of its cap rings and of filler points on its
    sphere and on the samples it took in, minus the cap faces, wound outward. Filler stays
    behind every cap plane, so each cap ring is a face; filler the hull does not use (inside
    an overlap) is never added to the cage."""
    from scipy.spatial import ConvexHull

    delta = 2.0 * math.pi / params.ring_vertices
    unit = _sphere_points(delta)
    spheres = [(caps[0].node_centre, caps[0].node_radius)]
    for cap in caps:
        spheres += list(zip(cap.outward[:cap.absorbed],
                            cap.outward_radii[:cap.absorbed] * params.node_inflation, strict=True))
    filler = np.concatenate([c + r * unit for c, r in spheres])
    keep = np.ones(len(filler), dtype=bool)
    for cap in caps:
        if cap.whole:
            continue
        centre, radius = cap.disc()
        if cap.absorbed == 0:   # stay clear of the disc by half a filler step
            keep &= unit_dirs(filler, cap.node_centre) @ cap.direction < \
                math.cos(cap.half_angle + 0.5 * delta)
        keep &= (filler - centre) @ cap.direction < -0.25 * delta * radius
    rings = [cap.ring for cap in caps if not cap.whole]
    ring_ids = np.array([i for ring in rings for i in ring], dtype=np.int64)
    points = np.concatenate([builder.points_array()[ring_ids], filler[keep]])
    hull = ConvexHull(points)
    n_ring = len(ring_ids)
    used = np.zeros(len(points), dtype=bool)
    used[hull.vertices] = True
    if not used[:n_ring].all():
        raise SweepError(f"the hull at joint '{skeleton.names[node]}' swallows a branch's ring",
                         [skeleton.names[node]])
    # cage ids: rings keep theirs, used filler is added now, in order
    new_ids = np.full(len(points), -1, dtype=np.int64)
    new_ids[:n_ring] = ring_ids
    extra = np.flatnonzero(used[n_ring:]) + n_ring
    new_ids[extra] = builder.add_points(points[extra])
    ring_of = np.full(len(points), -1)
    ring_of[:n_ring] = np.repeat(np.arange(len(rings)), [len(r) for r in rings])
    tris = hull.simplices
    cap_face = (ring_of[tris[:, 0]] >= 0) & (ring_of[tris[:, 0]] == ring_of[tris[:, 1]]) & \
        (ring_of[tris[:, 1]] == ring_of[tris[:, 2]])
    tris, normals = tris[~cap_face], hull.equations[~cap_face, :3]
    corners = points[tris]
    facing = np.einsum("ij,ij->i", np.cross(corners[:, 1] - corners[:, 0],
                                            corners[:, 2] - corners[:, 0]), normals)
    builder.add_faces(new_ids[np.where((facing < 0)[:, None], tris[:, ::-1], tris)])


def unit_dirs(points: np.ndarray, centre: np.ndarray) -> np.ndarray:
    """(m, 3) unit directions from `centre` to `points`."""
    d = points - centre
    return d / np.maximum(np.linalg.norm(d, axis=1, keepdims=True), 1e-300)


def _sphere_points(delta: float) -> np.ndarray:
    """(m, 3) unit vectors about `delta` radians apart, mirror-symmetric in x."""
    rows = max(2, round(math.pi / delta))
    out = []
    for j in range(rows):
        lat = -0.5 * math.pi + (j + 0.5) * math.pi / rows
        count = max(3, round(2.0 * math.pi * math.cos(lat) / delta))
        phi = 2.0 * math.pi * (np.arange(count) + 0.5) / count
        out.append(np.column_stack([math.cos(lat) * np.sin(phi), np.full(count, math.sin(lat)),
                                    math.cos(lat) * np.cos(phi)]))
    return np.concatenate(out)


# ---------------------------------------------------------------- the growing cage


class _Builder:
    """Accumulates cage points and faces (quads and triangles), wound outward."""

    def __init__(self, n_ring: int):
        self.points: list[np.ndarray] = []
        self.count = 0
        self.faces: list[np.ndarray] = []
        phi = 2.0 * math.pi * np.arange(n_ring) / n_ring
        self.cos, self.sin = np.cos(phi)[:, None], np.sin(phi)[:, None]

    def add_points(self, pts: np.ndarray) -> list[int]:
        pts = np.asarray(pts, dtype=np.float64).reshape(-1, 3)
        ids = list(range(self.count, self.count + len(pts)))
        self.points.append(pts)
        self.count += len(pts)
        return ids

    def points_array(self) -> np.ndarray:
        if not self.points:
            return np.zeros((0, 3))
        if len(self.points) != 1:
            self.points = [np.concatenate(self.points)]
        return self.points[0]

    def add_faces(self, faces: np.ndarray) -> None:
        self.faces.append(np.asarray(faces, dtype=np.int64))

    def ring(self, centre, radius, tangent, normal) -> list[int]:
        """Points counter-clockwise about `tangent`, starting at `normal`."""
        binormal = np.cross(tangent, normal)
        return self.add_points(centre + radius * (self.cos * normal + self.sin * binormal))

    def band(self, a: list[int], b: list[int]) -> None:
        """Quads between ring a and ring b, b further along the rings' tangent."""
        a, b = np.array(a), np.array(b)
        self.add_faces(np.column_stack([a, np.roll(a, -1), np.roll(b, -1), b]))

    def dome(self, ring: list[int], centre, radius: float, outward, *, behind: bool) -> None:
        """A rounded cap on `ring` (about `centre`): a ring at 45 degrees, then a pole fan.
        `behind`: the dome lies against the ring's tangent (a chain's first ring)."""
        pts = self.points_array()[ring]
        # the fan at the pole is an extraordinary vertex; its limit point sits deeper than a
        # regular ring's, so the dome reaches a little further
        half, reach = math.sqrt(0.5), _DOME_REACH
        mid = np.array(self.add_points(centre + (pts - centre) * half * reach
                                       + radius * half * reach * outward))
        pole = self.add_points(centre + radius * reach * outward)[0]
        ring, poles = np.array(ring), np.full(len(ring), pole)
        if behind:
            self.add_faces(np.column_stack([mid, np.roll(mid, -1), np.roll(ring, -1), ring]))
            self.add_faces(np.column_stack([poles, np.roll(mid, -1), mid]))
        else:
            self.add_faces(np.column_stack([ring, np.roll(ring, -1), np.roll(mid, -1), mid]))
            self.add_faces(np.column_stack([mid, np.roll(mid, -1), poles]))

    def quad_sphere(self, centre, radius: float) -> None:
        """A closed all-quad sphere cage (a cube's faces in 2 x 2 quads, pushed onto the
        sphere), sized so its Catmull-Clark limit holds the sphere's volume (its radius
        stays within 2 % of `radius`). Mirror-symmetric in every axis."""
        points, quads = _cube_sphere()
        ids = np.array(self.add_points(centre + radius * _CUBE_SPHERE_LIMIT * points))
        self.add_faces(ids[quads])

    def sphere(self, centre, radius: float) -> None:
        up = np.array([0.0, 1.0, 0.0])
        equator = self.ring(centre, radius, up, np.array([0.0, 0.0, 1.0]))
        self.dome(equator, centre, radius, up, behind=False)
        self.dome(equator, centre, radius, -up, behind=True)

    def arrays(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        counts = np.concatenate([np.full(len(f), f.shape[1]) for f in self.faces])
        indices = np.concatenate([f.reshape(-1) for f in self.faces])
        return self.points_array(), counts.astype(np.int64), indices.astype(np.int64)


# Cage radius over limit radius of the cube sphere (five Catmull-Clark steps, equal volume).
_CUBE_SPHERE_LIMIT = 1.1945
# How much further than its radius a dome's mid ring and pole reach in the cage: the pole is
# an extraordinary vertex, whose limit sits deeper than a regular ring's.
_DOME_REACH = 1.10


def _cube_sphere() -> tuple[np.ndarray, np.ndarray]:
    """Unit points (26, 3) and outward quads (24, 4) of a cube split 2 x 2 on each face."""
    grid = np.array([[x, y, z] for x in (-1, 0, 1) for y in (-1, 0, 1) for z in (-1, 0, 1)
                     if (x, y, z) != (0, 0, 0)], dtype=np.float64)
    index = {tuple(p): i for i, p in enumerate(grid.astype(int))}
    quads = []
    for axis in range(3):
        u, v = [a for a in range(3) if a != axis]
        for sign in (-1, 1):
            for a in (-1, 0):
                for b in (-1, 0):
                    quad = []
                    for da, db in ((0, 0), (1, 0), (1, 1), (0, 1)):
                        corner = [0, 0, 0]
                        corner[axis], corner[u], corner[v] = sign, a + da, b + db
                        quad.append(index[tuple(corner)])
                    c = grid[quad]
                    if np.cross(c[1] - c[0], c[2] - c[0]) @ c.mean(axis=0) < 0:
                        quad.reverse()
                    quads.append(quad)
    return grid / np.linalg.norm(grid, axis=1, keepdims=True), np.array(quads, dtype=np.int64)
