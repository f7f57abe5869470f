"""The numpy self-intersection test that `validate` uses (it must not import pymeshlab),
against MeshLab's on symmetric and random meshes (issue 17)."""

import numpy as np
import pytest
from conftest import EXAMPLES

from bestiary.genome.formats import load_genome
from bestiary.geometry.mesh import Mesh
from bestiary.geometry.mesh_checks import check_mesh, self_intersecting_faces
from bestiary.runner import run_artifacts

pymeshlab = pytest.importorskip("pymeshlab")


def meshlab_faces(points: np.ndarray, triangles: np.ndarray) -> set[int]:
    ms = pymeshlab.MeshSet()
    ms.add_mesh(pymeshlab.Mesh(points, triangles))
    ms.compute_selection_by_self_intersections_per_face()
    return set(np.flatnonzero(ms.current_mesh().face_selection_array()).tolist())


def icosphere(subdiv: int = 3) -> tuple[np.ndarray, np.ndarray]:
    ms = pymeshlab.MeshSet()
    ms.create_sphere(subdiv=subdiv)
    return ms.current_mesh().vertex_matrix(), ms.current_mesh().face_matrix()


def pair(points, triangles, moved):
    return np.vstack([points, moved]), np.vstack([triangles, triangles + len(points)])


@pytest.mark.parametrize("axis", [0, 1, 2])
def test_two_spheres_meeting_on_a_mirror_plane_are_found(axis):
    """Offset along an axis, the spheres meet on a plane of symmetry where the crossings pass
    through shared edges and corners: the strict test found none of MeshLab's 168-172."""
    points, triangles = icosphere()
    offset = np.zeros(3)
    offset[axis] = 1.0
    both = pair(points, triangles, points + offset)
    ours = set(self_intersecting_faces(*both).tolist())
    theirs = meshlab_faces(*both)
    assert len(theirs) > 150
    assert ours <= theirs and len(ours) >= 0.8 * len(theirs)
    # where the two differ it is corners meeting corners, which MeshLab takes both ways
    report = check_mesh(both[0], np.full(len(both[1]), 3), both[1].ravel())
    assert not report.sound and report.self_intersections == len(ours)


def test_the_two_tests_agree_face_for_face_on_random_overlapping_spheres():
    points, triangles = icosphere()
    rng = np.random.default_rng(17)
    for _ in range(12):
        q = rng.normal(size=4)
        q /= np.linalg.norm(q)
        w, x, y, z = q
        rotation = np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                             [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                             [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])
        moved = points @ rotation.T * rng.uniform(0.5, 1.2) + rng.uniform(-1.5, 1.5, 3)
        both = pair(points, triangles, moved)
        assert set(self_intersecting_faces(*both).tolist()) == meshlab_faces(*both)


def test_a_creature_skin_and_its_mirror_image_overlapping():
    """A lizard's skin, mirrored through its own mirror plane and nudged along x: MESH.002's
    test finds what MeshLab finds."""
    mesh: Mesh = run_artifacts(load_genome(EXAMPLES / "lizard.toml"),
                               ("genome", "skeleton", "mesh"),
                               ["mesh.triangle_budget=3000"])["mesh"]
    triangles = mesh.triangles()
    mirrored = mesh.points * np.array([-1.0, 1.0, 1.0]) + np.array([0.03, 0.0, 0.0])
    both = pair(mesh.points, triangles, mirrored)
    both = (both[0], np.vstack([triangles, triangles[:, ::-1] + len(mesh.points)]))
    ours = set(self_intersecting_faces(*both).tolist())
    assert ours and ours == meshlab_faces(*both)


def test_cubes_sharing_face_planes_are_found_where_meshlab_sees_none():
    """Two unit cubes offset by half a side: every crossing is coplanar or edge on face, a
    case MeshLab's test passes over; the numpy test decides such pairs in their plane."""
    ms = pymeshlab.MeshSet()
    ms.create_cube()
    points, triangles = ms.current_mesh().vertex_matrix(), ms.current_mesh().face_matrix()
    both = pair(points, triangles, points + np.array([0.5, 0.0, 0.0]))
    assert meshlab_faces(*both) == set()
    assert len(self_intersecting_faces(*both)) > 0


def test_a_triangle_lapping_over_a_fan_neighbour_is_a_crossing_but_touching_at_the_corner_is_not():
    """issue 22: two triangles that share one corner were never tested, so a fold in a fan
    (MeshLab selected three such faces on a smoothed sweep skin) passed MESH.002."""
    points = np.array([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0],
                       [0.3, 0.3, -0.5], [0.3, 0.3, 0.5],             # through A's middle
                       [-1.0, 0.0, 0.2], [0.0, -1.0, 0.2]])           # only at the corner
    lapping = np.array([[0, 1, 2], [0, 3, 4]])
    assert sorted(self_intersecting_faces(points, lapping).tolist()) == [0, 1]
    touching = np.array([[0, 1, 2], [0, 5, 6]])
    assert len(self_intersecting_faces(points, touching)) == 0
    beside = np.array([[0, 1, 2], [0, 2, 5]])                        # an edge's two faces
    assert len(self_intersecting_faces(points, beside)) == 0


def test_the_search_among_suspects_finds_the_same_crossings_within_them():
    """`among` (the faces MeshLab suspects, in the stage's proof) restricts the pairs
    tested: the crossings between suspects are found as by the whole search, and a crossing
    with a face left out is not."""
    points, triangles = icosphere(2)
    both = pair(points, triangles, points + np.array([1.0, 0.05, 0.02]))
    whole = set(self_intersecting_faces(*both).tolist())
    assert whole
    suspects = np.array(sorted(meshlab_faces(*both)))
    assert set(self_intersecting_faces(*both, among=suspects).tolist()) == whole
    first_sphere = suspects[suspects < len(triangles)]
    assert len(self_intersecting_faces(*both, among=first_sphere)) == 0


def test_two_sheets_touching_along_an_edge_are_found_where_meshlab_counts_nothing():
    """A collapse can put two points of separate sheets on one spot (an implicit LOD 1 of a
    five-headed creature: two vertices 1e-9 m apart, their triangles sharing a third corner,
    so the two lie along one edge, at right angles). The faces share a position, not a
    vertex: MeshLab counts no crossing, the exact test does, so the proofs ask it about the
    faces touching_vertex_faces names."""
    from bestiary.geometry.mesh_checks import touching_vertex_faces

    points = np.array([[0, 0, 0], [1, 0, 0], [0.5, 1, 0],        # A: 0 1 2 in the xy plane
                       [1, 0, 1e-9], [0.5, 0, -1]], dtype=float)  # B: 0 3 4, 3 on top of 1
    triangles = np.array([[0, 1, 2], [0, 4, 3]])
    assert len(meshlab_faces(points, triangles)) == 0
    named = touching_vertex_faces(points, triangles)
    assert set(named.tolist()) == {0, 1}
    assert set(self_intersecting_faces(points, triangles, among=named).tolist()) == {0, 1}
    apart = points + np.array([[0, 0, 0]] * 3 + [[0, 0, 0.2]] * 2)
    assert len(touching_vertex_faces(apart, triangles)) == 0


def _box_pairs_crossing(points: np.ndarray, triangles: np.ndarray) -> set[int]:
    """The reference: the narrow phase over every pair of triangles whose boxes overlap."""
    from bestiary.geometry.mesh_checks import _crossing_pairs

    c = points[triangles]
    lo, hi = c.min(axis=1), c.max(axis=1)
    a, b = np.triu_indices(len(triangles), 1)
    meets = np.all((lo[a] <= hi[b]) & (lo[b] <= hi[a]), axis=1)
    return set(_crossing_pairs(a[meets], b[meets], triangles, c).tolist())


def crossing_faces_and_peak(points: np.ndarray, triangles: np.ndarray) -> tuple[set, int]:
    """self_intersecting_faces' faces, and the most memory (bytes) numpy held meanwhile."""
    import tracemalloc

    tracemalloc.start()
    try:
        found = set(self_intersecting_faces(points, triangles).tolist())
        return found, tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()


def test_a_point_flung_far_off_keeps_the_search_small_and_exact():
    """A corrupt file with one point flung 100 m off a 2 m skin made MESH.002 take 8.5 GB:
    the grid's cells were a quarter of the widest triangle, so every triangle shared one cell
    and every pair was a candidate (a 100,000-triangle skin asked for 41 GB and failed). The
    few wide triangles are paired by their boxes now, and candidates go in chunks."""
    points, triangles = icosphere(3)
    points = np.array(points, dtype=np.float64)
    flung = points.copy()
    flung[7] = -60.0 * flung[7]              # through the sphere and far out the other side
    found, peak = crossing_faces_and_peak(flung, triangles)
    assert found and found == _box_pairs_crossing(flung, triangles)
    assert peak < 20e6, f"{peak / 1e6:.0f} MB"           # 98 MB before, 2.6 MB now
    assert len(self_intersecting_faces(points, triangles)) == 0


def test_triangles_crowded_on_one_spot_are_searched_in_bounded_memory():
    """Every triangle in one cell (a file whose points all sit on one spot) is the worst
    case of the grid: its pairs are tested a chunk at a time."""
    from bestiary.geometry import mesh_checks

    rng = np.random.default_rng(3)
    points = rng.normal(scale=1e-3, size=(300, 3))          # a millimetre's cloud
    triangles = np.array([rng.choice(300, 3, replace=False) for _ in range(400)])
    with pytest.MonkeyPatch.context() as patch:
        patch.setattr(mesh_checks, "PAIR_CHUNK", 1 << 12)
        found, peak = crossing_faces_and_peak(points, triangles)
    assert found == _box_pairs_crossing(points, triangles)
    assert peak < 15e6, f"{peak / 1e6:.0f} MB"           # 36 MB before, 4.4 MB now


@pytest.mark.parametrize("value", [np.nan, np.inf, -np.inf])
def test_a_point_that_is_not_finite_is_named_and_nothing_geometric_is_judged(value):
    """A NaN point laid NaN over the crossing grid: a creature's validation ran 15-20 s,
    printed RuntimeWarnings and failed MESH.002 with no reason ("the skin is not sound: ")."""
    import warnings

    points, triangles = icosphere(3)
    points = np.array(points, dtype=np.float64)
    points[5, 1] = value
    with warnings.catch_warnings():
        warnings.simplefilter("error")           # no RuntimeWarning escapes
        report = check_mesh(points, np.full(len(triangles), 3), triangles.ravel())
    assert not report.sound
    assert report.problems() == ["1 points not finite (NaN or infinite)"]
