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


def test_screened_blocks_give_the_same_mesh_from_fewer_evaluations():
    """Sub-blocks whose distance bracket keeps one sign are skipped; marching cubes must see
    exactly what a full evaluation shows it."""
    centres = np.array([[0.0, 0.0, 0.0], [0.9, 0.2, 0.0], [-0.3, 0.8, 0.4]])
    radii = np.array([0.6, 0.35, 0.3])
    lo, hi = centres - radii[:, None] - 0.2, centres + radii[:, None] + 0.2
    lattice = make_lattice(lo.min(axis=0), hi.max(axis=0), 0.03)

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
