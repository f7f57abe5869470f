"""The exact union volume of cones and spheres (the sweep's volume gate and the benchmark's
volume ratio) against closed forms."""

import math

import numpy as np
import pytest

from bestiary.geometry.skin import low_discrepancy_points, union_volume


class Bones:
    """The three arrays union_volume reads, as a skeleton carries them."""

    def __init__(self, positions, radii, parents):
        self.positions = np.asarray(positions, dtype=np.float64)
        self.radii = np.asarray(radii, dtype=np.float64)
        self.parents = np.asarray(parents, dtype=np.int64)


def capsule(length: float, radius: float) -> float:
    return math.pi * radius ** 2 * length + 4.0 / 3.0 * math.pi * radius ** 3


def test_a_lone_sphere():
    bones = Bones([[0.0, 0.0, 0.0]], [0.3], [-1])
    assert union_volume(bones, samples=200_000) == pytest.approx(4 / 3 * math.pi * 0.027,
                                                                 rel=2e-3)


def test_a_capsule_and_a_chain_count_their_overlaps_once():
    straight = Bones([[0, 0, 0], [1, 0, 0]], [0.2, 0.2], [-1, 0])
    assert union_volume(straight, samples=200_000) == pytest.approx(capsule(1.0, 0.2),
                                                                   rel=3e-3)
    # two capsules end to end share the sphere between them: one capsule twice as long
    chain = Bones([[0, 0, 0], [1, 0, 0], [2, 0, 0]], [0.2, 0.2, 0.2], [-1, 0, 1])
    assert union_volume(chain, samples=200_000) == pytest.approx(capsule(2.0, 0.2), rel=3e-3)


def test_two_overlapping_spheres_by_the_lens_formula():
    # a cone between spheres of radius r whose centres are d apart, one sphere holding the
    # other when d <= |ra - rb|: here a sphere of 0.5 and one of 0.3 inside it, 0.1 apart
    held = Bones([[0, 0, 0], [0.1, 0, 0]], [0.5, 0.3], [-1, 0])
    assert union_volume(held, samples=200_000) == pytest.approx(4 / 3 * math.pi * 0.125,
                                                                rel=2e-3)


def test_the_points_fill_the_cube_evenly_and_repeat_by_seed():
    a = low_discrepancy_points(4096, np.random.default_rng(0))
    b = low_discrepancy_points(4096, np.random.default_rng(0))
    assert np.array_equal(a, b)
    assert a.min() >= 0.0 and a.max() < 1.0
    # the 512 sub-cubes of side 1/8 hold 8 of the 4096 points each, give or take 1.8 (4-12);
    # independent uniform points give or take 2.8 (Poisson: sqrt 8)
    cells = np.floor(a * 8).astype(int)
    counts = np.bincount((cells[:, 0] * 8 + cells[:, 1]) * 8 + cells[:, 2], minlength=512)
    assert counts.std() < 2.0 and counts.min() >= 3
