"""Mesh soundness checks, numpy only (used by the meshers, the tests, the benchmark and the
validator): boundary and non-manifold edges, non-manifold vertices, components, genus,
orientation, signed volume and self-intersections.
"""

from __future__ import annotations

import hashlib
from collections import OrderedDict
from contextlib import contextmanager
from dataclasses import dataclass, field

import numpy as np

from bestiary.geometry.arrays import cross, unique


@dataclass(frozen=True)
class MeshReport:
    """What `check_mesh` found. `sound` is the guarantee every skin must meet."""

    vertices: int
    faces: int
    boundary_edges: int
    nonmanifold_edges: int
    nonmanifold_vertices: int
    misoriented_edges: int
    components: int
    genus: int
    volume: float
    self_intersections: int
    degenerate_faces: int
    nonfinite_points: int = 0   # NaN or infinite coordinates: nothing geometric is judged
    bad_faces: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=np.int64),
                                  compare=False, repr=False)

    @property
    def sound(self) -> bool:
        return (self.boundary_edges == 0 and self.nonmanifold_edges == 0
                and self.nonmanifold_vertices == 0 and self.misoriented_edges == 0
                and self.components == 1 and self.volume > 0 and self.self_intersections == 0
                and self.degenerate_faces == 0 and self.nonfinite_points == 0)

    def problems(self) -> list[str]:
        """Human-readable list of what is wrong (empty when sound)."""
        if self.faces == 0:
            return ["no faces"]
        checks = [("boundary_edges", "boundary edges (holes)"),
                  ("nonmanifold_edges", "non-manifold edges"),
                  ("nonmanifold_vertices", "non-manifold vertices"),
                  ("misoriented_edges", "edges with inconsistent winding"),
                  ("self_intersections", "self-intersecting faces"),
                  ("degenerate_faces", "zero-area faces"),
                  ("nonfinite_points", "points not finite (NaN or infinite)")]
        out = [f"{getattr(self, key)} {text}" for key, text in checks if getattr(self, key)]
        if self.components != 1:
            out.append(f"{self.components} connected pieces (want 1)")
        if self.volume <= 0 and not self.nonfinite_points:
            out.append(f"signed volume {self.volume:.3g} (normals point inwards)")
        return out


def triangulate(counts: np.ndarray, indices: np.ndarray) -> np.ndarray:
    """(t, 3) triangles from a USD-style polygon list by fanning each face."""
    counts = np.asarray(counts, dtype=np.int64)
    indices = np.asarray(indices, dtype=np.int64)
    if counts.size and np.all(counts == 3):
        return indices.reshape(-1, 3)
    starts = np.r_[0, np.cumsum(counts)[:-1]]
    tris = [np.stack([indices[starts[counts >= k]],
                      indices[starts[counts >= k] + k - 2],
                      indices[starts[counts >= k] + k - 1]], axis=1)
            for k in range(3, int(counts.max(initial=3)) + 1)]
    return np.concatenate(tris) if tris else np.zeros((0, 3), dtype=np.int64)


def polygon_edges(counts: np.ndarray, indices: np.ndarray) -> np.ndarray:
    """(e, 2) directed edges of every polygon, in winding order."""
    counts = np.asarray(counts, dtype=np.int64)
    indices = np.asarray(indices, dtype=np.int64)
    starts = np.r_[0, np.cumsum(counts)[:-1]]
    position = np.arange(len(indices)) - np.repeat(starts, counts)
    nxt = np.where(position + 1 == np.repeat(counts, counts), np.repeat(starts, counts),
                   np.arange(len(indices)) + 1)
    return np.stack([indices, indices[nxt]], axis=1)


def _labels(n: int, pairs: np.ndarray) -> np.ndarray:
    """Connected-component labels of n nodes joined by (p, 2) pairs.

    scipy's union-find when it is installed; otherwise numpy label propagation, which needs
    no more than the base install (for `bestiary validate`) but is slow on long chains.
    """
    labels = np.arange(n)
    if len(pairs) == 0:
        return labels
    try:
        from scipy.sparse import coo_matrix
        from scipy.sparse.csgraph import connected_components
    except ImportError:
        pass
    else:
        graph = coo_matrix((np.ones(len(pairs), dtype=np.int8), (pairs[:, 0], pairs[:, 1])),
                           shape=(n, n))
        return connected_components(graph, directed=False)[1].astype(np.int64)
    a, b = pairs[:, 0], pairs[:, 1]
    while True:
        low = np.minimum(labels[a], labels[b])
        new = labels.copy()
        np.minimum.at(new, a, low)
        np.minimum.at(new, b, low)
        new = new[new]  # pointer jumping
        if np.array_equal(new, labels):
            return labels
        labels = new


def component_count(n_vertices: int, counts, indices) -> int:
    """Connected pieces among the vertices faces use."""
    edges = polygon_edges(counts, indices)
    used = unique(np.asarray(indices))
    labels = _labels(n_vertices, edges)
    return int(unique(labels[used]).size)


def signed_volume(points: np.ndarray, triangles: np.ndarray) -> float:
    """Volume enclosed by a closed triangle mesh; positive when normals point outwards."""
    c = points[triangles]
    return float(np.einsum("ij,ij->i", c[:, 0], np.cross(c[:, 1], c[:, 2])).sum() / 6.0)


def inward_shells(points: np.ndarray, triangles: np.ndarray) -> tuple[np.ndarray, int]:
    """Which triangles (t,) bool belong to closed pieces of negative volume, and how many
    such pieces: the walls of empty pockets where overlapping parts enclose a void. A skin
    has no inner cavities, so callers drop them (which fills the pocket)."""
    inward = np.zeros(len(triangles), dtype=bool)
    if len(triangles) == 0:
        return inward, 0
    labels = _labels(len(points), np.concatenate([triangles[:, :2], triangles[:, 1:]]))
    face_label = labels[triangles[:, 0]]
    pieces = 0
    for label in unique(face_label):
        members = face_label == label
        if signed_volume(points, triangles[members]) < 0.0:
            inward |= members
            pieces += 1
    return inward, pieces


def _nonmanifold_vertices(n: int, triangles: np.ndarray) -> int:
    """How many vertices' incident triangles do not form one fan (joined through shared
    edges)."""
    return len(_nonmanifold_vertex_ids(n, triangles))


def _nonmanifold_vertex_ids(n: int, triangles: np.ndarray) -> np.ndarray:
    """The vertices whose incident triangles do not form one fan."""
    t = len(triangles)
    # half-edge k = 3 f + i runs from corner k (triangle f's corner i) to corner `head[k]`
    tail_vertex = triangles.ravel()
    k = np.arange(3 * t)
    head = k - k % 3 + (k % 3 + 1) % 3
    head_vertex = tail_vertex[head]
    key = np.minimum(tail_vertex, head_vertex) * n + np.maximum(tail_vertex, head_vertex)
    order = np.argsort(key, kind="stable")
    same = key[order[1:]] == key[order[:-1]]
    h1, h2 = order[:-1][same], order[1:][same]
    # two faces sharing an edge join their corners at each of its two vertices
    aligned = tail_vertex[h1] == tail_vertex[h2]          # misoriented neighbours
    pairs = np.concatenate([np.stack([h1, np.where(aligned, h2, head[h2])], axis=1),
                            np.stack([head[h1], np.where(aligned, head[h2], h2)], axis=1)])
    labels = _labels(3 * t, pairs)
    fans = unique(tail_vertex * (3 * t) + labels) // (3 * t)
    return np.flatnonzero(np.bincount(fans, minlength=n) > 1)


def nonmanifold_places(n: int, triangles: np.ndarray) -> np.ndarray:
    """The vertices (of n) where a triangle mesh (t, 3) is not a closed 2-manifold: the ends
    of edges without exactly two faces, and vertices whose faces form more than one fan."""
    edges = np.sort(np.concatenate([triangles[:, [0, 1]], triangles[:, [1, 2]],
                                    triangles[:, [2, 0]]]), axis=1)
    keys, counts = np.unique(edges[:, 0] * n + edges[:, 1], return_counts=True)
    odd = keys[counts != 2]
    return unique(np.concatenate([odd // n, odd % n, _nonmanifold_vertex_ids(n, triangles)]))


def touching_vertex_faces(points: np.ndarray, triangles: np.ndarray,
                          relative: float = 1e-6) -> np.ndarray:
    """Triangles (indices) with a corner that lies on another point of the mesh, within
    `relative` x the median edge length: where two sheets of a skin touch at a point or along
    an edge. MeshLab's crossing test does not count those (the faces share a position, not a
    vertex), so a proof that trusts its zero asks the exact test about these faces too.

    Eight grids of cell 2 eps, each shifted by eps along some axes, so every pair within eps
    shares a cell of one of them."""
    tris = np.asarray(triangles, dtype=np.int64)
    if len(tris) == 0:
        return np.zeros(0, dtype=np.int64)
    used = unique(tris)
    p = np.asarray(points, dtype=np.float64)[used]
    edges = np.linalg.norm(p[np.searchsorted(used, tris[:, 0])]
                           - p[np.searchsorted(used, tris[:, 1])], axis=1)
    eps = relative * float(np.median(edges))
    if eps <= 0.0:
        return np.zeros(0, dtype=np.int64)
    touching = np.zeros(len(used), dtype=bool)
    mix = np.array([0x9E3779B97F4A7C15, 0xC2B2AE3D27D4EB4F, 0x165667B19E3779F9], dtype=np.uint64)
    for shift in np.array([[x, y, z] for x in (0, 1) for y in (0, 1) for z in (0, 1)]):
        cells = np.floor((p - p.min(axis=0)) / (2.0 * eps) + 0.5 * shift).astype(np.int64)
        # a hash of the cell: two cells that collide only add suspects for the exact test
        with np.errstate(over="ignore"):
            keys = np.bitwise_xor.reduce(cells.astype(np.uint64) * mix, axis=1)
        order = np.argsort(keys, kind="stable")
        same = keys[order][1:] == keys[order][:-1]
        touching[order[1:][same]] = touching[order[:-1][same]] = True
    if not touching.any():
        return np.zeros(0, dtype=np.int64)
    flagged = np.zeros(int(used.max()) + 1, dtype=bool)
    flagged[used[touching]] = True
    return np.flatnonzero(flagged[tris].any(axis=1))


PAIR_CHUNK = 1 << 18   # candidate pairs tested at once: memory stays bounded (about 250 MB)
BIG_CELLS = 4          # a triangle wider than this many grid cells is paired apart


def fan_folds(points: np.ndarray, triangles: np.ndarray) -> np.ndarray:
    """Triangles (indices, ascending) that lap over a triangle they share exactly one corner
    with (a fold in a fan), by self_intersecting_faces' exact narrow phase on those pairs
    only. MeshLab's crossing test misses some (a random body plan's 800-triangle LOD had
    five such pairs in one claw tip; MESH.002 found them), so a proof that trusts its zero
    asks this too. About 0.05 s for 12,000 triangles."""
    tris = np.asarray(triangles, dtype=np.int64)
    t = len(tris)
    if t < 2:
        return np.zeros(0, dtype=np.int64)
    vertex, face = tris.ravel(), np.repeat(np.arange(t), 3)
    order = np.argsort(vertex, kind="stable")
    vertex, face = vertex[order], face[order]
    starts = np.flatnonzero(np.r_[True, vertex[1:] != vertex[:-1]])
    sizes = np.diff(np.r_[starts, len(vertex)])
    corners = np.asarray(points, dtype=np.float64)[tris]
    hits = [np.zeros(0, dtype=np.int64)]
    for n in unique(sizes[sizes > 1]):
        first = starts[sizes == n]
        i, j = np.triu_indices(n, 1)
        step = max(1, PAIR_CHUNK // len(i))               # vertices whose pairs fit a chunk
        for s in range(0, len(first), step):
            around = face[first[s:s + step][:, None] + np.arange(n)]          # (g, n)
            a, b = around[:, i].ravel(), around[:, j].ravel()
            # edge neighbours meet at two vertices (and twice here): the narrow phase skips
            # them; the pairs that share one corner are what it decides
            hits.append(_crossing_pairs(np.minimum(a, b), np.maximum(a, b), tris, corners))
    return unique(np.concatenate(hits))


def self_intersecting_faces(points: np.ndarray, triangles: np.ndarray,
                            among: np.ndarray | None = None) -> np.ndarray:
    """Indices of triangles that cross or touch a triangle they share no vertex with, or
    lap over a triangle they share one corner with (a fold in a fan). With `among` (k,)
    triangle indices, only pairs of those are tested (the faces a faster test suspects).

    Broad phase: a uniform grid over triangle bounding boxes, cells about as wide as most
    triangles; the few triangles much wider than a cell (a point flung far off by a corrupt
    file) are paired by their boxes instead. Narrow phase: each edge of one triangle against
    the other triangle (Moller-Trumbore), both ways, edges and corners included; coplanar
    contact is not counted. Candidate pairs go through in chunks of PAIR_CHUNK, so memory
    stays bounded however the triangles crowd.
    """
    if among is not None:
        among = np.asarray(among, dtype=np.int64)
        return among[self_intersecting_faces(points, triangles[among])]
    if len(triangles) < 2:
        return np.zeros(0, dtype=np.int64)
    c = points[triangles]                                        # (t, 3, 3)
    lo, hi = c.min(axis=1), c.max(axis=1)
    hits = [np.zeros(0, dtype=np.int64)]
    for a, b in _candidate_pairs(lo, hi):
        hits.append(_crossing_pairs(a, b, triangles, c))
    return unique(np.concatenate(hits))


def _candidate_pairs(lo: np.ndarray, hi: np.ndarray):
    """Chunks (a, b) of triangle index pairs, a < b, whose boxes (lo, hi (t, 3)) overlap:
    every such pair at least once, each chunk at most PAIR_CHUNK long."""
    t = len(lo)
    extent = (hi - lo).max(axis=1)
    size = float(np.ptp(np.concatenate([lo, hi]), axis=0).max())
    # cells about one triangle wide, so a triangle touches at most 2 x 2 x 2 cells
    cell = max(float(np.percentile(extent, 90)), 1e-9 * size, 1e-12)
    big = extent > BIG_CELLS * cell
    small = np.flatnonzero(~big)
    base = lo.min(axis=0)
    ilo = np.floor((lo[small] - base) / cell).astype(np.int64)
    span = np.floor((hi[small] - base) / cell).astype(np.int64) - ilo + 1
    dims = ilo.max(axis=0, initial=0) + span.max(axis=0, initial=1) + 1
    tri_ids, cell_ids = [], []
    for ox in range(int(span[:, 0].max(initial=0))):
        for oy in range(int(span[:, 1].max(initial=0))):
            for oz in range(int(span[:, 2].max(initial=0))):
                inside = (span[:, 0] > ox) & (span[:, 1] > oy) & (span[:, 2] > oz)
                cells = ilo[inside] + (ox, oy, oz)
                tri_ids.append(small[inside])
                cell_ids.append((cells[:, 0] * dims[1] + cells[:, 1]) * dims[2] + cells[:, 2])
    tri = np.concatenate(tri_ids) if tri_ids else np.zeros(0, dtype=np.int64)
    cid = np.concatenate(cell_ids) if cell_ids else np.zeros(0, dtype=np.int64)
    order = np.argsort(cid, kind="stable")
    cid, tri = cid[order], tri[order]
    starts = np.flatnonzero(np.r_[True, cid[1:] != cid[:-1]]) if len(cid) else cid
    sizes = np.diff(np.r_[starts, len(cid)])

    def overlapping(keys):
        a, b = keys // t, keys % t
        keep = np.all((lo[a] <= hi[b]) & (lo[b] <= hi[a]), axis=1)
        return a[keep], b[keep]

    # the cells' pairs: groups of one size at a time, so many groups' pairs are deduplicated
    # together, a chunk of groups at once when they would pass PAIR_CHUNK
    keys, held = [], 0
    for n in unique(sizes[sizes > 1]):
        first = starts[sizes == n]
        i, j = np.triu_indices(n, 1)
        step = max(1, PAIR_CHUNK // len(i))                 # groups whose pairs fit a chunk
        for s in range(0, len(first), step):
            groups = tri[first[s:s + step][:, None] + np.arange(n)]
            for k in range(0, len(i), PAIR_CHUNK):        # one crowded cell, in slices
                gi, gj = groups[:, i[k:k + PAIR_CHUNK]], groups[:, j[k:k + PAIR_CHUNK]]
                keys.append((np.minimum(gi, gj) * t + np.maximum(gi, gj)).ravel())
                held += keys[-1].size
                if held >= PAIR_CHUNK:
                    yield overlapping(unique(np.concatenate(keys)))
                    keys, held = [], 0
    if keys:
        yield overlapping(unique(np.concatenate(keys)))
    # a wide triangle against every triangle its box meets, a block of them at a time
    wide = np.flatnonzero(big)
    step = max(1, PAIR_CHUNK // t)
    for s in range(0, len(wide), step):
        block = wide[s:s + step]
        meets = np.all((lo[block][:, None] <= hi[None]) & (lo[None] <= hi[block][:, None]),
                       axis=2)                                   # (block, t)
        a, b = np.nonzero(meets)
        a = block[a]
        # a pair of two wide triangles is met from both: keep it once
        keep = (a != b) & ~(big[b] & (b < a))
        yield np.minimum(a, b)[keep], np.maximum(a, b)[keep]


def _crossing_pairs(a: np.ndarray, b: np.ndarray, triangles: np.ndarray, c: np.ndarray
                    ) -> np.ndarray:
    """The triangles among pairs (a, b) (k,) whose boxes overlap that cross (the narrow
    phase of self_intersecting_faces); c (t, 3, 3) the triangles' corners."""
    same = triangles[a][:, :, None] == triangles[b][:, None, :]       # (k, 3 of a, 3 of b)
    shared = same.sum(axis=(1, 2))
    keep = shared == 0
    one = shared == 1           # two triangles on one edge can only cross lying flat on it
    if one.any():
        # Sharing corner v, B (v, b1, b2) meets A's plane only at v when b1 and b2 lie strictly
        # on one side of it, and then the two cannot cross: most fan neighbours, kept out of
        # the narrow phase
        ia = np.flatnonzero(one)
        # each triangle's plane and size once, not once for every neighbour it is paired with
        normals = cross(c[:, 1] - c[:, 0], c[:, 2] - c[:, 0])
        lengths = np.linalg.norm(normals, axis=1)
        size = np.abs(c).max(axis=(1, 2))
        pa, pb = a[ia], b[ia]
        apart = (_free_corners_one_side(c[pb], ~same[ia].any(axis=1), c[pa, 0], normals[pa],
                                        lengths[pa], size[pb])
                 | _free_corners_one_side(c[pa], ~same[ia].any(axis=2), c[pb, 0], normals[pb],
                                          lengths[pb], size[pa]))
        keep[ia[~apart]] = True
    a, b, same, shared = a[keep], b[keep], same[keep], shared[keep]
    ca, cb = c[a], c[b]
    one = shared == 1
    if one.any():
        # Two triangles of a fan meet at their shared corner, and a fold laps one over the
        # other (MeshLab selects some of those, not all: see fan_folds; the edge tests alone
        # select none): pull the shared corner of each a millionth of the way to its
        # centroid, so the corner no longer counts as a contact but a fold still crosses.
        ca, cb = ca.copy(), cb.copy()
        for corners, side in ((ca, same.any(axis=2)), (cb, same.any(axis=1))):
            pick = one[:, None] & side                                   # (k, 3)
            centroid = np.repeat(corners.mean(axis=1, keepdims=True), 3, axis=1)
            corners[pick] += 1e-6 * (centroid[pick] - corners[pick])
    hit = np.zeros(len(a), dtype=bool)
    for x, y in ((ca, cb), (cb, ca)):
        for e0, e1 in ((0, 1), (1, 2), (2, 0)):
            hit |= _segment_hits_triangle(x[:, e0], x[:, e1], y)
    return np.concatenate([a[hit], b[hit]])


def _free_corners_one_side(tri: np.ndarray, free: np.ndarray, corner: np.ndarray,
                           normal: np.ndarray, length: np.ndarray, size: np.ndarray
                           ) -> np.ndarray:
    """(m,) whether the two `free` corners (m, 3) bool of each triangle `tri` (m, 3, 3) lie
    strictly on one side, beyond rounding, of the other triangle's plane: through `corner`
    (m, 3) with `normal` (m, 3) of norm `length` (m,); `size` (m,) the largest coordinate of
    `tri`, by magnitude."""
    side = np.einsum("mkj,mj->mk", tri - corner[:, None], normal)[free].reshape(-1, 2)
    eps = 1e-9 * length * (size + 1.0)
    return (side[:, 0] * side[:, 1] > 0) & (np.abs(side).min(axis=1) > eps)


def _segment_hits_triangle(p0: np.ndarray, p1: np.ndarray, tri: np.ndarray) -> np.ndarray:
    """(k,) whether segment p0-p1 (k, 3) meets triangle tri (k, 3, 3), its edges and corners
    included. Only pairs that share no vertex are tested, and two such triangles of a sound
    skin never even touch, so a contact is a crossing: counting only strictly inside hits
    missed every crossing that passes through an edge, as on a mirror plane where a left and a
    right sphere meet (MeshLab found 172 faces there, this test none)."""
    eps = 1e-12
    d = p1 - p0
    e1, e2 = tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]
    pvec = np.cross(d, e2)
    det = np.einsum("ij,ij->i", e1, pvec)
    ok = np.abs(det) > eps
    inv = np.where(ok, 1.0 / np.where(ok, det, 1.0), 0.0)
    tvec = p0 - tri[:, 0]
    u = np.einsum("ij,ij->i", tvec, pvec) * inv
    qvec = np.cross(tvec, e1)
    v = np.einsum("ij,ij->i", d, qvec) * inv
    s = np.einsum("ij,ij->i", e2, qvec) * inv
    tol = 1e-9
    meets = ok & (u >= -tol) & (v >= -tol) & (u + v <= 1 + tol) & (s >= -tol) & (s <= 1 + tol)
    # a corner of one triangle on a corner of the other is two vertices at one place, not a
    # crossing (MeshLab agrees); a corner on the other's edge or face still counts
    at_end = (s <= tol) | (s >= 1 - tol)
    at_corner = ((u <= tol) & (v <= tol)) | ((u >= 1 - tol) & (v <= tol)) | \
        ((u <= tol) & (v >= 1 - tol))
    hits = meets & ~(at_end & at_corner)
    # a segment in the triangle's plane (an edge lying on the other triangle's edge, as where
    # two mirrored halves meet) is decided in that plane
    flat = ~ok & (np.abs(np.einsum("ij,ij->i", tvec, np.cross(e1, e2))) <=
                  1e-9 * np.linalg.norm(e1, axis=1) * np.linalg.norm(e2, axis=1)
                  * np.maximum(np.linalg.norm(d, axis=1), 1e-300))
    if flat.any():
        hits[flat] = _coplanar_hits(p0[flat], p1[flat], tri[flat])
    return hits


def _coplanar_hits(p0: np.ndarray, p1: np.ndarray, tri: np.ndarray) -> np.ndarray:
    """(k,) whether segment p0-p1 (k, 3), lying in the plane of triangle tri (k, 3, 3),
    overlaps it along a stretch of positive length (corner-on-corner contact is not)."""
    normal = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    drop = np.argmax(np.abs(normal), axis=1)
    keep = np.array([[1, 2], [0, 2], [0, 1]])[drop]                          # (k, 2)
    rows = np.arange(len(p0))[:, None]
    a, b = p0[rows, keep], p1[rows, keep]                                    # (k, 2)
    corners = tri[rows[:, :, None], np.arange(3)[None, :, None], keep[:, None, :]]  # (k, 3, 2)
    scale = np.maximum(np.linalg.norm(b - a, axis=1), 1e-300)
    tol = 1e-9 * scale

    def cross2(o, p, q):
        return (p[..., 0] - o[..., 0]) * (q[..., 1] - o[..., 1]) - \
            (p[..., 1] - o[..., 1]) * (q[..., 0] - o[..., 0])

    # clip the segment's parameter range [0, 1] against the triangle's three half-planes
    lo, hi = np.zeros(len(a)), np.ones(len(a))
    area = cross2(corners[:, 0], corners[:, 1], corners[:, 2])
    sign = np.where(area >= 0, 1.0, -1.0)
    for i in range(3):
        c0, c1 = corners[:, i], corners[:, (i + 1) % 3]
        fa = sign * cross2(c0, c1, a) / np.maximum(np.linalg.norm(c1 - c0, axis=1), 1e-300)
        fb = sign * cross2(c0, c1, b) / np.maximum(np.linalg.norm(c1 - c0, axis=1), 1e-300)
        # inside where f >= -tol; f(t) = fa + t (fb - fa)
        slope = fb - fa
        with np.errstate(divide="ignore", invalid="ignore"):
            t = (-tol - fa) / slope
        rising, falling = slope > 0, slope < 0
        lo = np.where(rising, np.maximum(lo, t), lo)
        hi = np.where(falling, np.minimum(hi, t), hi)
        outside = (slope == 0) & (fa < -tol)
        hi = np.where(outside, -1.0, hi)
    return (hi - lo) * scale > 1e-6 * scale


def check_mesh(points: np.ndarray, counts: np.ndarray, indices: np.ndarray, *,
               intersections: bool = True, suspects: np.ndarray | None = None) -> MeshReport:
    """Every soundness measure of a polygon mesh (USD face counts and indices). `suspects`:
    the crossing search tests only pairs of these triangles (of the triangulation)."""
    points = np.asarray(points, dtype=np.float64)
    counts = np.asarray(counts, dtype=np.int64)
    indices = np.asarray(indices, dtype=np.int64)
    if not len(counts):
        return MeshReport(vertices=0, faces=0, boundary_edges=0, nonmanifold_edges=0,
                          nonmanifold_vertices=0, misoriented_edges=0, components=0, genus=0,
                          volume=0.0, self_intersections=0, degenerate_faces=0)
    edges = polygon_edges(counts, indices)
    n = max(len(points), 1)
    undirected = np.minimum(edges[:, 0], edges[:, 1]) * n + np.maximum(edges[:, 0], edges[:, 1])
    uniq, inverse, per_edge = np.unique(undirected, return_inverse=True, return_counts=True)
    forward = edges[:, 0] < edges[:, 1]
    forward_count = np.bincount(inverse, weights=forward, minlength=len(uniq))
    manifold = per_edge == 2
    misoriented = int(np.count_nonzero(manifold & (forward_count != 1)))
    triangles = triangulate(counts, indices)
    used = unique(indices)
    components = component_count(len(points), counts, indices)
    euler = len(used) - len(uniq) + len(counts)
    nonfinite = int(np.count_nonzero(~np.isfinite(points[used]).all(axis=1)))
    if nonfinite:
        # a corrupt file: areas, volume and crossings mean nothing (and the crossing grid
        # cannot be laid over NaN), so only the topology is judged
        degenerate, volume, bad = 0, float("nan"), np.zeros(0, dtype=np.int64)
    else:
        c = points[triangles]
        area2 = np.linalg.norm(np.cross(c[:, 1] - c[:, 0], c[:, 2] - c[:, 0]), axis=1)
        typical = float(np.median(area2)) if len(area2) else 0.0
        degenerate = int(np.count_nonzero(area2 <= 1e-10 * typical))
        volume = signed_volume(points, triangles)
        bad = (self_intersecting_faces(points, triangles, suspects) if intersections
               else np.zeros(0, int))
    return MeshReport(
        vertices=int(len(used)), faces=int(len(counts)),
        boundary_edges=int(np.count_nonzero(per_edge == 1)),
        nonmanifold_edges=int(np.count_nonzero(per_edge > 2)),
        nonmanifold_vertices=_nonmanifold_vertices(len(points), triangles),
        misoriented_edges=misoriented, components=components,
        genus=int(components - euler // 2), volume=volume,
        self_intersections=int(len(bad)), degenerate_faces=degenerate,
        nonfinite_points=nonfinite, bad_faces=bad)


def small_component_points(points: np.ndarray, face_counts: np.ndarray,
                           face_indices: np.ndarray) -> np.ndarray:
    """(k, 3) the points of every connected component but the largest (where a skin broke
    into pieces)."""
    labels = _labels(len(points), polygon_edges(face_counts, face_indices))
    used = unique(face_indices)
    ids, counts = np.unique(labels[used], return_counts=True)
    small = ids[np.argsort(counts)][:-1]
    return points[used[np.isin(labels[used], small)]]


# Judgements remembered by content. Walking an asset's variant combinations re-validates the
# same skins (the lod set only switches which are active), the validate stage judges the
# LOD 0 the smooth stage has just proven, a world re-validates its species' skins, and the
# self-intersection test is most of a validation's time.
_REPORTS: OrderedDict = OrderedDict()  # (digest, intersections) -> MeshReport, most recent last
_REPORTS_KEPT = 1024          # reports are small (counts, no arrays when sound): about 1 MB
_KEEPERS: list[dict] = []     # reports_kept's open collections


def judged(points: np.ndarray, counts: np.ndarray, indices: np.ndarray, *,
           intersections: bool = True) -> MeshReport:
    """check_mesh, remembered by the mesh's content (skin_digest): the same arrays, the
    same report. Pass them as USD hands them over (points (n, 3) float64 from float32,
    counts and indices int32) for a judgement the validator's MESH.002 will find again."""
    key = (skin_digest(points, counts, indices), intersections)
    if key in _REPORTS:
        _REPORTS.move_to_end(key)
        report = _REPORTS[key]
    else:
        report = check_mesh(points, counts, indices, intersections=intersections)
        _remember({key: report})
    if report.sound:
        for kept in _KEEPERS:
            kept[key] = report
    return report


def skin_digest(points: np.ndarray, counts: np.ndarray, indices: np.ndarray) -> str:
    """sha256 of a mesh's points, face counts and face indices, each as its bytes (so dtype
    and order count): equal digests, equal judgements."""
    digest = hashlib.sha256()
    for array in (points, counts, indices):
        digest.update(np.ascontiguousarray(array).tobytes())
    return digest.hexdigest()


@contextmanager
def reports_kept():
    """Collect, while the block runs, every sound judgement `judged` reaches in this process
    (computed or remembered): yields the dict it fills, (digest, intersections) ->
    MeshReport. A species build hands its collection to the world that ordered it
    (adopt_reports), which then need not judge the same skins again."""
    kept: dict = {}
    _KEEPERS.append(kept)
    try:
        yield kept
    finally:
        _KEEPERS.remove(kept)


def adopt_reports(reports: dict) -> None:
    """Remember judgements another process of this run reached with the same code (the
    caller checks the code's identity). They are keyed by the meshes' content, so a skin
    changed since (a damaged or replaced file) has another digest and is judged afresh:
    what is validated is still the file as published, not a record of it."""
    _remember({key: report for key, report in reports.items() if report.sound})


def _remember(reports: dict) -> None:
    """Put reports in _REPORTS as the most recent, dropping the oldest past _REPORTS_KEPT."""
    for key, report in reports.items():
        _REPORTS[key] = report
        _REPORTS.move_to_end(key)
    while len(_REPORTS) > _REPORTS_KEPT:
        _REPORTS.popitem(last=False)
