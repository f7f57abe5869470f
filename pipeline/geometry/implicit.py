"""Block-sparse marching cubes over a field with compact support.

The lattice is cut into blocks of `block` cells. A primitive is evaluated only in the blocks
its bounding box touches, and (for distance fields, given a `screen`) only where it can
change the field; blocks and sub-blocks that a bracket of the field proves the surface
cannot reach are not evaluated at all. Memory and time follow the surface, not the bounding
box of the creature. Each block is meshed with scikit-image's topologically consistent
marching cubes (Lewiner), and the blocks are welded along their shared faces by lattice edge.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Lattice:
    """Grid points origin + index * spacing, index in [0, shape). x is centred on 0 so a
    mirror-symmetric skeleton sees a mirror-symmetric lattice."""

    origin: np.ndarray
    spacing: float
    shape: tuple[int, int, int]

    @property
    def points(self) -> int:
        return int(np.prod(self.shape))


def make_lattice(lo: np.ndarray, hi: np.ndarray, spacing: float) -> Lattice:
    """A lattice covering [lo, hi] (3,) with two cells of padding, symmetric about x = 0."""
    pad = 2.0 * spacing
    half_x = max(abs(lo[0]), abs(hi[0])) + pad
    nx = 2 * int(np.ceil(half_x / spacing)) + 2          # even: no lattice plane at x = 0
    origin = np.array([-(nx / 2 - 0.5) * spacing, lo[1] - pad, lo[2] - pad])
    ny = int(np.ceil((hi[1] - lo[1] + 2 * pad) / spacing)) + 1
    nz = int(np.ceil((hi[2] - lo[2] + 2 * pad) / spacing)) + 1
    return Lattice(origin=origin, spacing=float(spacing), shape=(nx, ny, nz))


def _block_pairs(lattice: Lattice, lo: np.ndarray, hi: np.ndarray, block: int):
    """(block ids, primitive ids): every block each primitive's box [lo, hi] (p, 3) touches."""
    nblocks = np.maximum((np.array(lattice.shape) - 2) // block + 1, 1)
    first = np.clip(np.floor((lo - lattice.origin) / lattice.spacing / block), 0,
                    nblocks - 1).astype(np.int64)
    last = np.clip(np.floor((hi - lattice.origin) / lattice.spacing / block), 0,
                   nblocks - 1).astype(np.int64)
    block_ids, prim_ids = [], []
    for prim, (lo_b, hi_b) in enumerate(zip(first, last, strict=True)):
        ix, iy, iz = np.meshgrid(*(np.arange(lo_b[a], hi_b[a] + 1) for a in range(3)),
                                 indexing="ij")
        ids = (ix * nblocks[1] + iy) * nblocks[2] + iz
        block_ids.append(ids.ravel())
        prim_ids.append(np.full(ids.size, prim))
    return np.concatenate(block_ids), np.concatenate(prim_ids), nblocks


def _edge_keys(local: np.ndarray, start: np.ndarray, shape: np.ndarray) -> np.ndarray:
    """One integer per marching-cubes vertex (v, 3), given in a block's index space: the
    lattice edge it lies on (its lower lattice point and axis 0-2), or for the vertex Lewiner's
    method adds inside an ambiguous cube, that cube (slot 3). No field value is zero, so an
    edge vertex has exactly one fractional coordinate. The blocks sharing a face weld by
    edge, never by position: their candidate primitives differ, so their sums can round
    differently and the same vertex can land a hair apart (holes, if welded by position)."""
    base = np.floor(local)
    fractional = (local != base).sum(axis=1)
    if np.any((fractional != 1) & (fractional != 3)):
        raise AssertionError("a marching-cubes vertex lies on a lattice face or point")
    slot = np.where(fractional == 1, np.argmax(local != base, axis=1), 3)
    corner = base.astype(np.int64) + start
    return ((corner[:, 0] * shape[1] + corner[:, 1]) * shape[2] + corner[:, 2]) * 4 + slot


# screen(points (m, 3), candidates (c,), half_diagonal) -> (candidates, lower (m,), upper (m,))
Screen = Callable[[np.ndarray, np.ndarray, float], tuple[np.ndarray, np.ndarray, np.ndarray]]


def polygonize(lattice: Lattice, lo: np.ndarray, hi: np.ndarray,
               field: Callable[[np.ndarray, np.ndarray], np.ndarray], *, block: int = 16,
               marching_cubes: Callable[[np.ndarray], tuple[np.ndarray, np.ndarray]],
               screen: Screen | None = None, sub_block: int = 4,
               ) -> tuple[np.ndarray, np.ndarray, dict]:
    """Mesh the zero level set of `field(points (n, 3), candidates) -> (n,)`.

    lo, hi: (p, 3) support boxes of the primitives; a primitive is passed as a candidate only
    for blocks its box touches. Returns points (v, 3) metres, triangles (t, 3) wound so their
    normals point outwards (towards positive field), and stats. `marching_cubes(values)`
    contours one block's samples (bestiary.adapters.marching.marching_cubes).

    `screen(points, candidates, half_diagonal)`, if given, is asked once per block, with the
    block's centre first in `points` and then its sub-blocks' centres. It returns the
    candidates that can change the field anywhere within `half_diagonal` of the centre (the
    rest are never evaluated there), and brackets the field at the points between two
    1-Lipschitz functions (for distance fields: the nearest distance, and that less the most
    a smooth union can subtract). Blocks, and then sub-blocks of `sub_block` cells, whose
    bracket keeps one sign farther than their half-diagonal (plus a cell's diagonal, for a
    sub-block) are not evaluated: no cube touching them can hold the surface, so marching
    cubes sees exactly what a full evaluation would show it.
    """
    block_ids, prim_ids, nblocks = _block_pairs(lattice, lo, hi, block)
    order = np.lexsort((prim_ids, block_ids))
    block_ids, prim_ids = block_ids[order], prim_ids[order]
    starts = np.flatnonzero(np.r_[True, block_ids[1:] != block_ids[:-1]])
    ends = np.r_[starts[1:], len(block_ids)]
    h = lattice.spacing
    shape = np.array(lattice.shape)
    half_diagonal = 0.5 * np.sqrt(3.0) * block * h
    # Index offsets of a whole block's lattice points, their sub-block, and the sub-block
    # centres (in cells from the block's first point); partial blocks at the lattice's far
    # edge take the leading part.
    local = np.stack(np.meshgrid(*[np.arange(block + 1)] * 3, indexing="ij"), axis=-1)
    subs = -(-block // sub_block)
    sub_of = np.minimum(local // sub_block, subs - 1)
    sub_of = (sub_of[..., 0] * subs + sub_of[..., 1]) * subs + sub_of[..., 2]
    sub_centres = (np.stack(np.meshgrid(*[np.arange(subs)] * 3, indexing="ij"), axis=-1)
                   .reshape(-1, 3) + 0.5) * sub_block
    # a sub-block point is left out only if every cube it is a corner of keeps one sign
    sub_reach = (0.5 * np.sqrt(3.0) * sub_block + np.sqrt(3.0)) * h

    def mesh_block(span: tuple[int, int]):
        """(points evaluated, mesh) of one block: the mesh is its vertices in lattice index
        space, their weld keys and its triangles, or None where the surface does not cross
        the block."""
        s, e = span
        bid = int(block_ids[s])
        candidates = prim_ids[s:e]
        b = np.array([bid // (nblocks[1] * nblocks[2]), (bid // nblocks[2]) % nblocks[1],
                      bid % nblocks[2]])
        start = b * block
        stop = np.minimum(start + block + 1, shape)
        size = tuple(stop - start)
        if min(size) < 2:
            return 0, None
        centre = lattice.origin + (start + block / 2.0) * h
        points = lattice.origin + (start + local[:size[0], :size[1], :size[2]]) * h
        if screen is None:
            values = field(points.reshape(-1, 3), candidates).reshape(size)
            evaluated = values.size
        else:
            candidates, lower, upper = screen(
                np.vstack([centre, lattice.origin + (start + sub_centres) * h]), candidates,
                half_diagonal)
            if lower[0] > half_diagonal or upper[0] < -half_diagonal:
                return 0, None              # the surface cannot reach into this block
            outside, inside = lower[1:] > sub_reach, upper[1:] < -sub_reach
            which = sub_of[:size[0], :size[1], :size[2]]
            values = np.where(outside[which], h, -h).astype(np.float64)
            active = ~(outside | inside)[which]
            if not active.any():
                return 0, None
            values[active] = field(points[active], candidates)
            evaluated = int(active.sum())
        # Keep vertices off the lattice points: a value of (almost) zero would put a vertex
        # on a corner and leave zero-area triangles. The shift is at most 1e-4 of a cell.
        tiny = np.abs(values) < 1e-4 * h
        values[tiny] = np.where(values[tiny] < 0.0, -1e-4 * h, 1e-4 * h)
        if values.min() >= 0.0 or values.max() <= 0.0:
            return evaluated, None
        v, f = marching_cubes(values)
        return evaluated, (v.astype(np.float64) + start, _edge_keys(v, start, shape), f)

    results = [mesh_block(span) for span in zip(starts.tolist(), ends.tolist(), strict=True)]
    verts, keys, faces, offset = [], [], [], 0
    evaluated = meshed = 0
    for count, block_mesh in results:
        evaluated += count
        if block_mesh is None:
            continue
        v, k, f = block_mesh
        verts.append(v)
        keys.append(k)
        faces.append(f + offset)
        offset += len(v)
        meshed += 1
    if not verts:
        return np.zeros((0, 3)), np.zeros((0, 3), dtype=np.int64), {"evaluated": evaluated}
    index_coords = np.concatenate(verts)
    tris = np.concatenate(faces).astype(np.int64)
    _, first, inverse = np.unique(np.concatenate(keys), return_index=True, return_inverse=True)
    tris = inverse.reshape(-1)[tris]
    tris = tris[(tris[:, 0] != tris[:, 1]) & (tris[:, 1] != tris[:, 2]) &
                (tris[:, 0] != tris[:, 2])]
    points = lattice.origin + index_coords[first] * h
    # skimage's default winding (gradient_direction="descent") already points the normals
    # away from the negative inside: checked by the signed volume in the tests.
    stats = {"evaluated_points": int(evaluated), "blocks_meshed": meshed,
             "lattice_points": lattice.points}
    return points, tris, stats
