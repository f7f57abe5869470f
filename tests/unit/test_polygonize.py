"""Block-sparse marching cubes: blocks that see the same surface weld into one closed mesh."""

import numpy as np
import pytest

from bestiary.adapters.marching import marching_cubes
from bestiary.geometry.implicit import make_lattice, polygonize
from bestiary.geometry.mesh_checks import check_mesh


def _sphere_field(jitter: float):
    """A unit sphere's distance, with a per-block error of up to `jitter` metres: blocks
    sum different candidate sets, so the same lattice point can differ in its last bits."""

    def field(points, candidates):
        block_phase = np.sin(1e3 * points.mean(axis=0).sum())
        return np.linalg.norm(points, axis=1) - 1.0 + jitter * block_phase

    return field


@pytest.mark.parametrize("jitter", [0.0, 1e-9, 1e-7])
def test_blocks_weld_closed_even_when_their_values_differ_by_rounding(jitter):
    lo, hi = np.full((1, 3), -1.2), np.full((1, 3), 1.2)
    lattice = make_lattice(lo.min(axis=0), hi.max(axis=0), 0.05)
    points, tris, stats = polygonize(lattice, lo, hi, _sphere_field(jitter), block=8,
                                     marching_cubes=marching_cubes)
    assert stats["blocks_meshed"] > 20       # many block seams cross the surface
    report = check_mesh(points, np.full(len(tris), 3), tris.ravel(), intersections=False)
    assert report.sound, report.problems()
    assert report.genus == 0 and report.components == 1
    assert report.volume == pytest.approx(4.0 / 3.0 * np.pi, rel=0.01)


@pytest.mark.parametrize("graded", [False, True])
def test_screened_blocks_give_the_same_mesh_from_fewer_evaluations(graded):
    """Sub-blocks whose distance bracket keeps one sign are skipped; marching cubes must see
    exactly what a full evaluation shows it, on a uniform lattice and on a graded one (whose
    blocks and sub-blocks differ in size)."""
    centres = np.array([[0.0, 0.0, 0.0], [0.9, 0.2, 0.0], [-0.3, 0.8, 0.4]])
    radii = np.array([0.6, 0.35, 0.3])
    lo, hi = centres - radii[:, None] - 0.2, centres + radii[:, None] + 0.2
    lattice = (_graded(lo, hi, [-0.3, 0.8, 0.4], 0.015, 0.05) if graded else
               make_lattice(lo.min(axis=0), hi.max(axis=0), 0.03))

    def distances(points, candidates):
        return (np.linalg.norm(points[None] - centres[candidates, None], axis=2)
                - radii[candidates, None])

    def field(points, candidates):
        return distances(points, candidates).min(axis=0)

    def screen(points, candidates, half_diagonal):
        nearest = distances(points, candidates).min(axis=0)
        return candidates, nearest, nearest

    full = polygonize(lattice, lo, hi, field, block=8, marching_cubes=marching_cubes)
    screened = polygonize(lattice, lo, hi, field, block=8, screen=screen,
                          marching_cubes=marching_cubes)
    np.testing.assert_array_equal(full[0], screened[0])
    np.testing.assert_array_equal(full[1], screened[1])
    assert screened[2]["evaluated_points"] < 0.6 * full[2]["evaluated_points"]


def _graded(lo, hi, fine_at, fine, coarse):
    """A graded lattice over the box [lo, hi] with cells of `fine` metres within 0.3 of the
    point `fine_at` on each axis and `coarse` elsewhere."""
    from bestiary.geometry.implicit import graded_lattice

    return graded_lattice(lo.min(axis=0), hi.max(axis=0), np.array([fine_at]),
                          np.array([0.3]), np.array([fine]), coarse)


def test_a_graded_lattice_is_fine_where_asked_coarse_elsewhere_and_graded_between():
    lo, hi = np.full((1, 3), -1.2), np.full((1, 3), 1.2)
    lattice = _graded(lo, hi, [0.5, -0.4, 0.0], 0.02, 0.1)
    for axis, centre in zip(lattice.axes, [0.5, -0.4, 0.0], strict=True):
        widths, mids = np.diff(axis), 0.5 * (axis[1:] + axis[:-1])
        assert axis[0] < -1.2 and axis[-1] > 1.2
        assert np.all(widths[np.abs(mids - centre) < 0.3] <= 0.02 + 1e-12)
        assert widths.max() <= 0.1 + 1e-12 and widths.max() > 0.09
        ratio = widths[1:] / widths[:-1]
        assert np.all((ratio < 1.45) & (ratio > 1 / 1.45))   # no sliver beside a wide cell
    x = lattice.axes[0]
    np.testing.assert_array_equal(x, -x[::-1])               # mirror-symmetric, as uniform
    assert not np.any(x == 0.0)
    # fine on both sides of x = 0: the need at +0.5 is folded onto -0.5 too
    assert np.diff(x)[np.abs(0.5 * (x[1:] + x[:-1]) + 0.5) < 0.3].max() <= 0.02 + 1e-12


@pytest.mark.parametrize("jitter", [0.0, 1e-7])
def test_a_graded_lattice_welds_a_closed_sphere_with_its_fine_cells_where_asked(jitter):
    lo, hi = np.full((1, 3), -1.2), np.full((1, 3), 1.2)
    lattice = _graded(lo, hi, [0.0, 1.0, 0.0], 0.02, 0.08)
    points, tris, stats = polygonize(lattice, lo, hi, _sphere_field(jitter), block=8,
                                     marching_cubes=marching_cubes)
    assert stats["blocks_meshed"] > 20
    report = check_mesh(points, np.full(len(tris), 3), tris.ravel(), intersections=False)
    assert report.sound, report.problems()
    assert report.genus == 0 and report.components == 1
    assert report.volume == pytest.approx(4.0 / 3.0 * np.pi, rel=0.01)
    assert np.abs(np.linalg.norm(points, axis=1) - 1.0).max() < 0.01
    # the top (y near 1) is meshed on the fine cells, the bulk away from the fine slabs
    # (x, z near 0; y near 1) on the coarse ones
    edges = np.linalg.norm(points[tris] - points[np.roll(tris, 1, axis=1)], axis=2).max(axis=1)
    centres = points[tris].mean(axis=1)
    top = centres[:, 1] > 0.95
    bulk = (np.abs(centres[:, 0]) > 0.6) & (np.abs(centres[:, 2]) > 0.6) & (centres[:, 1] < 0.4)
    assert edges[top].max() < 0.035
    assert np.median(edges[bulk]) > 2.0 * np.median(edges[top])


def test_the_least_need_over_intervals_is_what_painting_them_one_by_one_gives():
    """_least_over_intervals splits each interval into aligned power-of-two blocks (a
    4,096-spike star has 260,000 of them); it must give exactly the painted minimum."""
    from bestiary.geometry.implicit import _least_over_intervals

    rng = np.random.default_rng(0)
    for _ in range(200):
        n, count = int(rng.integers(1, 300)), int(rng.integers(0, 60))
        first = rng.integers(0, n + 1, count)
        last = np.minimum(first + rng.integers(0, n, count), n)
        values = rng.random(count)
        painted = np.full(n, 2.0)
        for a, b, v in zip(first, last, values, strict=True):
            painted[a:b] = np.minimum(painted[a:b], v)
        np.testing.assert_array_equal(_least_over_intervals(n, first, last, values, 2.0),
                                      painted)
