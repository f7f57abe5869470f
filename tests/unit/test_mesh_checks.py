"""The mesh-checks library against meshes whose answers are known."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from bestiary.geometry.mesh import vertex_normals
from bestiary.geometry.mesh_checks import check_mesh, inward_shells

CUBE_POINTS = np.array([[x, y, z] for x in (0, 1) for y in (0, 1) for z in (0, 1)], float)
CUBE_QUADS = np.array([[0, 1, 3, 2], [4, 6, 7, 5], [0, 4, 5, 1], [2, 3, 7, 6], [0, 2, 6, 4],
                       [1, 5, 7, 3]])


def quads(faces):
    return np.full(len(faces), 4), np.asarray(faces).ravel()


def test_cube_is_sound_with_unit_volume():
    report = check_mesh(CUBE_POINTS, *quads(CUBE_QUADS))
    assert report.sound and report.genus == 0 and report.components == 1
    assert report.volume == pytest.approx(1.0)


def test_hole_flip_and_split_are_each_found():
    holed = check_mesh(CUBE_POINTS, *quads(CUBE_QUADS[1:]))
    assert holed.boundary_edges == 4 and not holed.sound
    flipped = CUBE_QUADS.copy()
    flipped[0] = flipped[0][::-1]
    assert check_mesh(CUBE_POINTS, *quads(flipped)).misoriented_edges == 4
    inside_out = check_mesh(CUBE_POINTS, *quads(CUBE_QUADS[:, ::-1]))
    assert inside_out.volume < 0 and "normals point inwards" in " ".join(inside_out.problems())
    two = check_mesh(np.concatenate([CUBE_POINTS, CUBE_POINTS + 3]),
                     *quads(np.concatenate([CUBE_QUADS, CUBE_QUADS + 8])))
    assert two.components == 2


def test_bow_tie_vertex_is_non_manifold():
    p = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1], [-1, 0, 0], [0, -1, 0], [0, 0, -1.]])
    t = [[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3], [0, 4, 5], [0, 6, 4], [0, 5, 6], [4, 6, 5]]
    report = check_mesh(p, np.full(8, 3), np.ravel(t))
    assert report.nonmanifold_vertices == 1 and report.nonmanifold_edges == 0


def test_crossing_triangles_are_self_intersections():
    cubes = np.concatenate([CUBE_POINTS, CUBE_POINTS + [0.3, 0.37, 0.41]])
    report = check_mesh(cubes, *quads(np.concatenate([CUBE_QUADS, CUBE_QUADS + 8])))
    assert report.self_intersections > 0
    apart = check_mesh(np.concatenate([CUBE_POINTS, CUBE_POINTS + 2.0]),
                       *quads(np.concatenate([CUBE_QUADS, CUBE_QUADS + 8])))
    assert apart.self_intersections == 0


@settings(max_examples=30)
@given(st.lists(st.integers(-10, 10), min_size=12, max_size=12))  # ints: exact
def test_vertex_normals_are_unit_or_zero(coords):
    normals = vertex_normals(np.reshape(coords, (4, 3)), [[0, 1, 2], [0, 2, 3]])
    length = np.linalg.norm(normals, axis=1)
    assert np.all(np.isclose(length, 1.0) | (length == 0.0))


def test_unique_matches_numpy_on_integers_floats_and_empty_arrays():
    from bestiary.geometry.arrays import unique

    rng = np.random.default_rng(3)
    for values in (rng.integers(0, 50, 1000), rng.normal(size=(30, 3)).round(1),
                   np.zeros(0, dtype=np.int64), np.array([7, 7, 7])):
        np.testing.assert_array_equal(unique(values), np.unique(values))


def test_an_inner_inward_shell_is_found_as_a_void():
    # a unit cube with a small cube inside it, wound inwards: the wall of an empty pocket
    inner = 0.25 + 0.5 * CUBE_POINTS
    points = np.concatenate([CUBE_POINTS, inner])
    faces = np.concatenate([CUBE_QUADS, CUBE_QUADS[:, ::-1] + 8])
    tris = np.concatenate([faces[:, [0, 1, 2]], faces[:, [0, 2, 3]]])
    inward, pieces = inward_shells(points, tris)
    assert pieces == 1 and inward.tolist() == [False] * 6 + [True] * 6 + [False] * 6 + [True] * 6
