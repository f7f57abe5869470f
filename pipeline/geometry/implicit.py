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


@dataclass(frozen=True, eq=False)
class Lattice:
    """Grid points (axes[0][i], axes[1][j], axes[2][k]): three increasing coordinate arrays in
    metres, x mirror-symmetric about 0 with no plane at x = 0 (a mirror-symmetric skeleton
    sees a mirror-symmetric lattice). A uniform lattice (`spacing` > 0) is origin + index *
    spacing, and its points are computed that way; a graded one (spacing 0) has cells of
    different widths along each axis. Marching cubes works in index space either way, and an
    edge vertex mapped back along its own axis lands where interpolation in metres would put
    it, so a graded lattice welds as closed as a uniform one."""

    axes: tuple[np.ndarray, np.ndarray, np.ndarray]
    origin: np.ndarray
    spacing: float = 0.0

    @property
    def shape(self) -> tuple[int, int, int]:
        return tuple(len(axis) for axis in self.axes)

    @property
    def points(self) -> int:
        return int(np.prod(self.shape))

    @property
    def finest(self) -> float:
        """The narrowest cell width, metres."""
        return self.spacing or float(min(np.diff(axis).min() for axis in self.axes))

    @property
    def coarsest(self) -> float:
        """The widest cell width, metres."""
        return self.spacing or float(max(np.diff(axis).max() for axis in self.axes))

    def cell_of(self, points: np.ndarray) -> np.ndarray:
        """(p, 3) int index of the cell holding each point (p, 3); may lie off the lattice."""
        if self.spacing:
            return np.floor((points - self.origin) / self.spacing).astype(np.int64)
        return np.stack([np.searchsorted(axis, points[:, a], side="right") - 1
                         for a, axis in enumerate(self.axes)], axis=1)

    def cell_widths(self, points: np.ndarray) -> np.ndarray:
        """(p, 3) metres: the widths along each axis of the cell holding each point (p, 3),
        the nearest cell for a point off the lattice."""
        return np.stack([np.diff(axis)[np.clip(np.searchsorted(axis, points[:, a]) - 1, 0,
                                               len(axis) - 2)]
                         for a, axis in enumerate(self.axes)], axis=1)

    def positions(self, index_coords: np.ndarray) -> np.ndarray:
        """(v, 3) metres of (v, 3) fractional lattice indices, linear within each cell."""
        if self.spacing:
            return self.origin + index_coords * self.spacing
        out = np.empty_like(index_coords, dtype=np.float64)
        for a, axis in enumerate(self.axes):
            cell = np.clip(np.floor(index_coords[:, a]).astype(np.int64), 0, len(axis) - 2)
            out[:, a] = axis[cell] + (index_coords[:, a] - cell) * (axis[cell + 1] - axis[cell])
        return out

    def grid(self, start: np.ndarray, local: np.ndarray) -> np.ndarray:
        """Metres of the lattice points start + local, local (..., 3) int offsets."""
        if self.spacing:
            return self.origin + (start + local) * self.spacing
        return np.stack([self.axes[a][start[a] + local[..., a]] for a in range(3)], axis=-1)


def make_lattice(lo: np.ndarray, hi: np.ndarray, spacing: float) -> Lattice:
    """A uniform lattice covering [lo, hi] (3,) with two cells of padding, symmetric about
    x = 0."""
    pad = 2.0 * spacing
    half_x = max(abs(lo[0]), abs(hi[0])) + pad
    nx = 2 * int(np.ceil(half_x / spacing)) + 2          # even: no lattice plane at x = 0
    origin = np.array([-(nx / 2 - 0.5) * spacing, lo[1] - pad, lo[2] - pad])
    ny = int(np.ceil((hi[1] - lo[1] + 2 * pad) / spacing)) + 1
    nz = int(np.ceil((hi[2] - lo[2] + 2 * pad) / spacing)) + 1
    axes = tuple(origin[a] + np.arange(n) * spacing for a, n in enumerate((nx, ny, nz)))
    return Lattice(axes=axes, origin=origin, spacing=float(spacing))


def graded_lattice(lo: np.ndarray, hi: np.ndarray, centres: np.ndarray, reach: np.ndarray,
                   widths: np.ndarray, coarsest: float, grading: float = 0.3) -> Lattice:
    """A lattice covering [lo, hi] (3,) whose cells are at most `widths[i]` (s,) metres wide
    along each axis wherever a point lies within `reach[i]` (s,) of `centres[i]` (s, 3) on
    that axis, and at most `coarsest` elsewhere; a cell grows at most `grading` of its
    width on the next (and shrinks about as fast), so no cell is a sliver beside a wide one.
    Each axis is graded on its own (a rectilinear lattice): a thin part refines thin slabs
    through the body, which cost little, and the body's bulk keeps wide cells. Two cells of
    padding; x symmetric about 0 with no plane at x = 0."""
    widths = np.minimum(widths, coarsest)
    axes = []
    for a in range(3):
        if a == 0:
            # the two sides' needs folded onto x >= 0, then marched out from a cell centred on 0
            half = max(abs(lo[0]), abs(hi[0]))
            need = _width_profile(0.0, half, np.abs(centres[:, 0]), reach, widths, coarsest,
                                  grading)
            right = _march(need, 0.5 * _cell_width(need, 0.0, need(0.0), span=0.5), half)
            axes.append(np.concatenate([-right[::-1], right]))
        else:
            need = _width_profile(lo[a], hi[a], centres[:, a], reach, widths, coarsest, grading)
            axes.append(_march(need, lo[a] - 2.0 * need(lo[a]), hi[a]))
    return Lattice(axes=tuple(axes), origin=np.array([axis[0] for axis in axes]))


@dataclass(frozen=True, eq=False)
class _WidthProfile:
    """The widest cell allowed along one axis, sampled: coordinates t (n,) metres, increasing,
    and the width allowed at each (n,) metres; called at x it interpolates."""

    t: np.ndarray
    widths: np.ndarray

    def __call__(self, x: float) -> float:
        return float(np.interp(x, self.t, self.widths))

    def narrowest(self, x0: float, x1: float, initial: float) -> float:
        """The least sampled width in [x0, x1], or `initial` if it is less."""
        inside = self.widths[np.searchsorted(self.t, x0, side="left"):
                             np.searchsorted(self.t, x1, side="right")]
        return float(inside.min(initial=initial))


def _width_profile(lo: float, hi: float, centres: np.ndarray, reach: np.ndarray,
                   widths: np.ndarray, coarsest: float, grading: float) -> _WidthProfile:
    """The widest cell allowed at each coordinate along one axis: the least width of the
    intervals centres +- reach covering it, `coarsest` elsewhere, made `grading`-Lipschitz
    (a lower envelope of cones: cells grow at most that fraction of their distance away from
    a fine one). Sampled at a quarter of the finest width."""
    step = 0.25 * float(widths.min(initial=coarsest))
    t0 = lo - 3.0 * coarsest
    t = t0 + step * np.arange(int(np.ceil((hi - lo + 6.0 * coarsest) / step)) + 1)
    first = np.clip(np.floor((centres - reach - t0) / step).astype(np.int64), 0, len(t))
    last = np.clip(np.ceil((centres + reach - t0) / step).astype(np.int64) + 1, 0, len(t))
    need = _least_over_intervals(len(t), first, last, widths, coarsest)
    ahead = np.minimum.accumulate(need - grading * t) + grading * t
    behind = (np.minimum.accumulate((need + grading * t)[::-1]) - grading * t[::-1])[::-1]
    return _WidthProfile(t, np.minimum(ahead, behind))


def _least_over_intervals(n: int, first: np.ndarray, last: np.ndarray, values: np.ndarray,
                          fill: float) -> np.ndarray:
    """(n,) at each index the least of `values` (s,) over the intervals [first, last) (s,)
    that cover it, `fill` where none does. Each interval is split into its O(log n) aligned
    power-of-two blocks, as a segment tree does, so a 4,096-spike star's 260,000 intervals
    take one pass per level rather than one Python step each."""
    levels = max(int(n - 1).bit_length(), 0) + 1
    a, b = first.astype(np.int64), last.astype(np.int64)
    tables = []
    for level in range(levels):
        table = np.full((n >> level) + 2, fill)
        odd = (a < b) & (a & 1 == 1)
        np.minimum.at(table, a[odd], values[odd])
        a = a + odd
        odd = (a < b) & (b & 1 == 1)
        np.minimum.at(table, b[odd] - 1, values[odd])
        b = b - odd
        tables.append(table)
        a, b = a >> 1, b >> 1
    index = np.arange(n)
    least = np.full(n, fill)
    for level, table in enumerate(tables):
        least = np.minimum(least, table[index >> level])
    return least


def _march(need: _WidthProfile, start: float, stop: float) -> np.ndarray:
    """Coordinates from `start` until two cells past `stop`, each cell as wide as `need`
    allows anywhere within it."""
    coords = [start]
    while coords[-1] < stop or len(coords) < 3 or coords[-1] < stop + 2.0 * need(stop):
        coords.append(coords[-1] + _cell_width(need, coords[-1], need(coords[-1])))
    return np.array(coords)


def _cell_width(need: _WidthProfile, x: float, width: float, span: float = 1.0) -> float:
    """The widest cell from x that `need` allows over the `span` of it that lies ahead of x
    (a half, for the cell centred on x = 0)."""
    for _ in range(3):                      # the narrowest need within the cell
        width = min(width, need.narrowest(x, x + span * width, width), need(x + span * width))
    return width


def _block_pairs(lattice: Lattice, lo: np.ndarray, hi: np.ndarray, block: int):
    """(block ids, primitive ids): every block each primitive's box [lo, hi] (p, 3) touches."""
    nblocks = np.maximum((np.array(lattice.shape) - 2) // block + 1, 1)
    if lattice.spacing:
        def block_of(x):
            return np.floor((x - lattice.origin) / lattice.spacing / block).astype(np.int64)
    else:
        def block_of(x):
            return lattice.cell_of(x) // block
    first = np.clip(block_of(lo), 0, nblocks - 1)
    last = np.clip(block_of(hi), 0, nblocks - 1)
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
    h = lattice.finest
    shape = np.array(lattice.shape)
    # Index offsets of a whole block's lattice points, their sub-block, and the sub-block
    # centres (in cells from the block's first point); partial blocks at the lattice's far
    # edge take the leading part.
    local = np.stack(np.meshgrid(*[np.arange(block + 1)] * 3, indexing="ij"), axis=-1)
    subs = -(-block // sub_block)
    sub_of = np.minimum(local // sub_block, subs - 1)
    sub_of = (sub_of[..., 0] * subs + sub_of[..., 1]) * subs + sub_of[..., 2]
    sub_centres = (np.stack(np.meshgrid(*[np.arange(subs)] * 3, indexing="ij"), axis=-1)
                   .reshape(-1, 3) + 0.5) * sub_block
    if lattice.spacing:
        half_diagonal = 0.5 * np.sqrt(3.0) * block * h
        # a sub-block point is left out only if every cube it is a corner of keeps one sign
        sub_reach = (0.5 * np.sqrt(3.0) * sub_block + np.sqrt(3.0)) * h

        def frame(start, size):
            return (lattice.origin + (start + block / 2.0) * h, half_diagonal,
                    lattice.origin + (start + sub_centres) * h, sub_reach)
    else:
        def frame(start, size):
            return _graded_frame(lattice, start, size, sub_block, subs)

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
        centre, half_diagonal, sub_centre_points, reach = frame(start, size)
        points = lattice.grid(start, local[:size[0], :size[1], :size[2]])
        if screen is None:
            values = field(points.reshape(-1, 3), candidates).reshape(size)
            evaluated = values.size
        else:
            candidates, lower, upper = screen(
                np.vstack([centre, sub_centre_points]), candidates, half_diagonal)
            if lower[0] > half_diagonal or upper[0] < -half_diagonal:
                return 0, None              # the surface cannot reach into this block
            outside, inside = lower[1:] > reach, upper[1:] < -reach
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
    points = lattice.positions(index_coords[first])
    # skimage's default winding (gradient_direction="descent") already points the normals
    # away from the negative inside: checked by the signed volume in the tests.
    stats = {"evaluated_points": int(evaluated), "blocks_meshed": meshed,
             "lattice_points": lattice.points}
    return points, tris, stats


def _graded_frame(lattice: Lattice, start: np.ndarray, size: tuple, sub_block: int, subs: int):
    """A graded block's centre and half-diagonal (metres, over its own points), and its
    sub-blocks' centres (subs^3, 3) and reaches (subs^3,): how far from each centre any cube
    that has a corner among the sub-block's points can extend."""
    centre, half, sub_c, sub_r = [], [], [], []
    for a, axis in enumerate(lattice.axes):
        lo, hi = axis[start[a]], axis[start[a] + size[a] - 1]
        centre.append(0.5 * (lo + hi))
        half.append(0.5 * (hi - lo))
        first = start[a] + sub_block * np.arange(subs)
        last = np.minimum(first + sub_block - 1, start[a] + size[a] - 1)
        last[-1] = start[a] + size[a] - 1           # the last sub-block takes the far face
        first = np.minimum(first, last)
        c = 0.5 * (axis[first] + axis[last])
        below = axis[np.maximum(first - 1, 0)]
        above = axis[np.minimum(last + 1, len(axis) - 1)]
        sub_c.append(c)
        sub_r.append(np.maximum(c - below, above - c))
    grid = np.meshgrid(*[np.arange(subs)] * 3, indexing="ij")
    sub_centres = np.stack([sub_c[a][grid[a].ravel()] for a in range(3)], axis=1)
    sub_reach = np.sqrt(sum(sub_r[a][grid[a].ravel()] ** 2 for a in range(3)))
    return np.array(centre), float(np.linalg.norm(half)), sub_centres, sub_reach
