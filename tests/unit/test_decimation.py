"""Decimating a huge mesh slab by slab gives one sound mesh, welded where the slabs met."""

import numpy as np
import pytest

from bestiary.adapters import meshlab
from bestiary.geometry import decimation
from bestiary.geometry.mesh import icosphere
from bestiary.geometry.mesh_checks import check_mesh


def test_slabs_weld_back_into_one_sound_mesh(monkeypatch):
    points, tris = icosphere(5)                          # 20480 triangles
    points = points * [2.0, 1.0, 1.0]                    # longest along x: slabs across it
    monkeypatch.setattr(decimation, "SLAB_TRIANGLES", 5000)
    p, t = decimation.decimate_in_slabs(points, tris, 2000, ops=meshlab)
    report = check_mesh(p, np.full(len(t), 3), t.ravel())
    assert report.sound, report.problems()
    assert report.genus == 0 and report.components == 1
    assert 1800 <= len(t) <= 2600                        # the cut edges are kept, so a little over
    before = check_mesh(points, np.full(len(tris), 3), tris.ravel(), intersections=False).volume
    assert abs(report.volume / before - 1.0) < 0.02


def test_locked_triangles_come_through_a_collapse_untouched():
    """decimate_with_meshset(locked=): MeshLab collapses only the unlocked triangles, so the
    locked ones (around folds, in decimate_soundly) keep every corner where it was."""
    points, tris = icosphere(4)                          # 5120 triangles
    locked = points[tris].mean(axis=1)[:, 0] > 0.5
    p, t, _ = meshlab.decimate_with_meshset(points, tris, 1000, locked=locked)
    out = {tuple(row) for row in np.round(p[t].reshape(-1, 3), 12)}
    kept = np.round(points[tris[locked]].reshape(-1, 3), 12)
    assert all(tuple(row) in out for row in kept)
    assert len(t) < 0.5 * len(tris)                      # and the rest collapsed
    assert check_mesh(p, np.full(len(t), 3), t.ravel()).sound


def _raw_skin(seed: int, index: int, lattice: str = "uniform"):
    """The marching-cubes skin the mesh stage hands to its collapse, for `bestiary random
    --seed SEED`'s body plan `index` (points (n, 3), triangles (t, 3)), on a uniform lattice
    unless told (the densest skins, which these tests were written against)."""
    from bestiary.genome.bodyplan import random_bodyplan
    from bestiary.genome.formats import check_genome
    from bestiary.runner import run_artifacts

    rng = np.random.default_rng(seed)
    docs = [random_bodyplan(rng, f"random_{seed}_{k:04d}") for k in range(index + 1)]
    caught = {}

    def catch(points, triangles, target, **_):
        caught["skin"] = (points, triangles)
        return points, triangles, False

    with pytest.MonkeyPatch.context() as patch:
        patch.setattr(decimation, "decimate_soundly", catch)
        patch.setattr("bestiary.stages.mesh.ensure_sound", lambda *a, **k: None)
        run_artifacts(check_genome(docs[index], "<test>"), ("genome", "skeleton", "mesh"),
                      [f'mesh.lattice="{lattice}"'])
    return caught["skin"]


def test_when_the_fast_collapse_pinches_a_thin_part_then_that_part_is_kept_out_of_it():
    """fast-simplification checks no link condition: on random plan 1 of seed 1 (123,000
    marching-cubes triangles; plan 5 until the hands turned down) its collapse to 72,000
    pinches thin parts into non-manifold edges. _fast_collapse keeps the source triangles
    there out of a second collapse, and the two parts weld back into one sound skin."""
    from bestiary.adapters import fqmr

    points, tris = _raw_skin(1, 1)
    first = fqmr.decimate(points, tris, 72_000)
    assert not check_mesh(first[0], np.full(len(first[1]), 3), first[1].ravel(),
                          intersections=False).sound          # what the second round mends
    calls = []

    def fast(*args, **kwargs):
        calls.append(kwargs.get("preserve_border", False))
        return fqmr.decimate(*args, **kwargs)

    def sound(p, t, meshset=None, fans=True):
        return check_mesh(p, np.full(len(t), 3), t.ravel()).sound

    p, t = decimation._fast_collapse(points, tris, 72_000, fast=fast, ops=meshlab,
                                     stage="mesh", sound=sound)
    assert calls[:2] == [False, True]                        # the pinch was kept out
    report = check_mesh(p, np.full(len(t), 3), t.ravel())
    assert report.sound and report.components == 1, report.problems()
    assert len(t) < 0.8 * len(tris)


def test_a_dense_skin_collapses_fast_to_the_budget_with_the_volume_of_meshlabs_alone():
    """decimate_soundly(fast=): the fast collapse to 6x the budget, then MeshLab's; the same
    triangle count and, within half a per cent, the same volume as MeshLab's collapse alone,
    and triangles nearly as well shaped (under 10 degrees: 0.15 % alone, under 0.5 % here)."""
    from bestiary.adapters import fqmr

    points, tris = _raw_skin(1, 5)
    fast = decimation.decimate_soundly(points, tris, 12_000, ops=meshlab, fast=fqmr.decimate)
    alone = decimation.decimate_soundly(points, tris, 12_000, ops=meshlab)
    volumes = []
    for p, t, proven in (fast, alone):
        assert proven and len(t) == 12_000
        report = check_mesh(p, np.full(len(t), 3), t.ravel())
        assert report.sound, report.problems()
        volumes.append(report.volume)
    assert abs(volumes[0] / volumes[1] - 1.0) < 0.005
    p, t, _ = fast
    c = p[t]
    smallest = np.full(len(t), 180.0)
    for i in range(3):
        u, v = c[:, (i + 1) % 3] - c[:, i], c[:, (i + 2) % 3] - c[:, i]
        cos = np.einsum("ij,ij->i", u, v) / np.linalg.norm(u, axis=1) / np.linalg.norm(v, axis=1)
        smallest = np.minimum(smallest, np.degrees(np.arccos(np.clip(cos, -1.0, 1.0))))
    assert np.mean(smallest < 10.0) < 0.005


def test_meshlab_runs_only_in_the_thread_that_decimates():
    """decimate_soundly's proof overlaps numpy's topology check with MeshLab's crossing
    test. MeshLab must stay in the calling thread: run in the helper thread (where the fast
    collapse made it the process's first MeshLab call), it corrupted the heap of 2-5 in 14
    processes building random plan 1 of seed 1, which then aborted at exit
    (malloc_consolidate() in a destructor of MeshLab's bundled libraries)."""
    import threading
    from types import SimpleNamespace

    from bestiary.adapters import fqmr

    threads = set()

    def recorded(function):
        def call(*args, **kwargs):
            threads.add(threading.get_ident())
            return function(*args, **kwargs)
        return call

    ops = SimpleNamespace(**{name: recorded(getattr(meshlab, name)) for name in (
        "decimate", "decimate_with_meshset", "relax_crossings", "relax_faces",
        "self_intersecting_face_count",
        "self_intersecting_face_ids")})
    points, tris = icosphere(6)                          # 81920 triangles
    p, t, proven = decimation.decimate_soundly(points, tris, 8000, ops=ops, fast=fqmr.decimate)
    assert proven and threads == {threading.get_ident()}


def test_a_fold_in_a_fan_that_meshlab_misses_does_not_pass_the_proof():
    """Random plan 0 of seed 1 at a 2,000-triangle budget (its fast-collapsed LOD 0 taken to
    an 800-triangle LOD 1) folded a claw tip: five pairs of triangles sharing one corner lap
    over each other. MeshLab's crossing test counts none of them, so the proof passed a LOD
    that MESH.002 then failed (12 self-intersecting faces) and the build exited 1. The
    proof asks the exact test about fans (mesh_checks.fan_folds) and delivers a sound LOD."""
    from bestiary.genome.bodyplan import random_bodyplan
    from bestiary.genome.formats import check_genome
    from bestiary.geometry.mesh_checks import fan_folds, self_intersecting_faces
    from bestiary.runner import run_artifacts

    doc = random_bodyplan(np.random.default_rng(1), "random_1_0000")
    art = run_artifacts(check_genome(doc, "<test>"), ("genome", "skeleton", "mesh", "smooth"),
                        ["mesh.triangle_budget=2000", "smooth.lod_budgets=[800]",
                         "mesh.max_raw_triangles=40000"])
    for lod in art["lods"]:
        p, t = lod.points, lod.triangles()
        assert len(self_intersecting_faces(p, t)) == 0 and len(fan_folds(p, t)) == 0
    assert len(art["lods"]) == 2 and len(art["lods"][1].triangles()) <= 1600


def test_folds_that_meshlab_misses_are_relaxed_before_the_collapse_backs_off():
    """The sweep mesher refused random plan 507 of the mesh benchmark (bench.mesh, seed 1):
    its union of tubes leaves slivers where the legs' knees meet, and every collapse of it
    kept 4 faces folded in fans there. relax_crossings relaxed only what MeshLab's crossing
    test selects, which misses those, so every back-off failed the proof. The faces the
    proof finds are relaxed too now, and the skin is sound at the budget."""
    from conftest import body_plan

    from bestiary.genome.formats import check_genome
    from bestiary.geometry.mesh_checks import fan_folds, self_intersecting_faces
    from bestiary.runner import run_artifacts

    doc = {**body_plan(3, 4, 1, 0, 5, 8, 8, "insect", "dog", 1.063), "seed": 1542001314}
    art = run_artifacts(check_genome(doc, "<test>"), ("genome", "skeleton", "mesh"),
                        ['mesh.mesher="sweep"'])
    p, t = art["mesh"].points, art["mesh"].triangles()
    assert len(t) == 12000
    assert len(self_intersecting_faces(p, t)) == 0 and len(fan_folds(p, t)) == 0


def test_where_the_unchecked_collapse_folds_the_checked_one_is_made(monkeypatch):
    """The implicit mesher's MeshLab collapse first runs without its normal check (a
    quarter of its time). On 6 of the mesh benchmark's 1000 random skins that folds; plan 233
    (bench.mesh, seed 1) on a uniform lattice is one, and three rounds of relaxing its folds
    do not clear them. The checked collapse is then made from the same skin, and the skin
    keeps its budget: without it, the folds were locked out of a second collapse and the
    skin came to 13,612 triangles."""
    from conftest import body_plan

    from bestiary.genome.formats import check_genome
    from bestiary.geometry.mesh_checks import self_intersecting_faces
    from bestiary.runner import run_artifacts

    checks = []
    collapse = meshlab.decimate_with_meshset

    def recorded(points, triangles, target_faces, **kwargs):
        checks.append((target_faces, kwargs["preserve_normals"], kwargs.get("locked") is None))
        return collapse(points, triangles, target_faces, **kwargs)

    monkeypatch.setattr(meshlab, "decimate_with_meshset", recorded)
    doc = {**body_plan(5, 2, 1, 1, 8, 12, 16, "insect", "dog", 0.632), "seed": 817923459}
    art = run_artifacts(check_genome(doc, "<test>"), ("genome", "skeleton", "mesh"),
                        ['mesh.lattice="uniform"'])
    p, t = art["mesh"].points, art["mesh"].triangles()
    assert checks == [(12000, False, True), (12000, True, True)]
    assert len(t) == 12000 and len(self_intersecting_faces(p, t)) == 0


def test_where_the_unchecked_collapse_folds_a_little_the_folds_are_relaxed(monkeypatch):
    """`bestiary random --seed 1` plan 4 on the uniform lattice (whose skins stay the same
    to the byte): the unchecked collapse leaves a few crossing faces. Relaxing them (0.01 s)
    makes the skin sound, so the checked collapse (0.9 s) is not made."""
    from bestiary.genome.bodyplan import random_bodyplan
    from bestiary.genome.formats import check_genome
    from bestiary.geometry.mesh_checks import fan_folds, self_intersecting_faces
    from bestiary.runner import run_artifacts

    calls = []

    def recording(name):
        function = getattr(meshlab, name)

        def recorded(*args, **kwargs):
            calls.append((name, kwargs.get("preserve_normals")))
            return function(*args, **kwargs)
        return recorded

    for name in ("decimate_with_meshset", "relax_faces"):
        monkeypatch.setattr(meshlab, name, recording(name))
    rng = np.random.default_rng(1)
    doc = [random_bodyplan(rng, f"random_1_{k:04d}") for k in range(5)][4]
    art = run_artifacts(check_genome(doc, "<test>"), ("genome", "skeleton", "mesh"),
                        ['mesh.lattice="uniform"'])
    p, t = art["mesh"].points, art["mesh"].triangles()
    assert calls[0] == ("decimate_with_meshset", False)
    assert ("relax_faces", None) in calls
    assert ("decimate_with_meshset", True) not in calls
    assert len(t) == 12000
    assert len(self_intersecting_faces(p, t)) == 0 and len(fan_folds(p, t)) == 0


def test_a_graded_skin_below_the_fast_collapse_is_collapsed_unchecked_first(monkeypatch):
    """`bestiary random --seed 1` plan 9: 30,000 triangles from the graded lattice, under the
    fast collapse's 7.5 times the budget, so MeshLab collapses all of it. It does so without
    its normal check first (0.44 s against 0.54 s alternated), and the skin is sound at the
    budget."""
    from bestiary.genome.bodyplan import random_bodyplan
    from bestiary.genome.formats import check_genome
    from bestiary.geometry.mesh_checks import fan_folds, self_intersecting_faces
    from bestiary.runner import run_artifacts

    normals = []
    collapse = meshlab.decimate_with_meshset

    def recorded(*args, **kwargs):
        normals.append(kwargs["preserve_normals"])
        return collapse(*args, **kwargs)

    monkeypatch.setattr(meshlab, "decimate_with_meshset", recorded)
    rng = np.random.default_rng(1)
    doc = [random_bodyplan(rng, f"random_1_{k:04d}") for k in range(10)][9]
    art = run_artifacts(check_genome(doc, "<test>"), ("genome", "skeleton", "mesh"))
    raw = int(art["results"][2].summary.split("marching cubes ")[1].split()[0])
    assert 1.5 * 12_000 < raw < decimation.FAST_FROM * 12_000
    assert normals[0] is False
    p, t = art["mesh"].points, art["mesh"].triangles()
    assert len(t) == 12000
    assert len(self_intersecting_faces(p, t)) == 0 and len(fan_folds(p, t)) == 0


def test_a_weighted_collapse_leaves_the_next_unweighted_one_as_it_was():
    """MeshLab keeps a filter's last `qualityweight` for the next call that leaves it out
    (in any MeshSet of the process), so after one head-weighted collapse (mesh.head_weight)
    every later collapse in that worker weighed its vertices too: a warm worker's skins
    differed from a fresh process's, and the sweep's union missed its budget (18,174 of
    12,000 triangles). Every collapse now says whether it is weighted."""
    points, tris = icosphere(4)                          # 5120 triangles
    points = points * (1.0 + 0.1 * np.random.default_rng(0).random((len(points), 1)))
    before = meshlab.decimate(points, tris, 1500)
    meshlab.decimate(points, tris, 1500, weights=np.where(points[:, 0] > 0, 3.0, 1.0))
    after = meshlab.decimate(points, tris, 1500)
    assert np.array_equal(before[0], after[0]) and np.array_equal(before[1], after[1])
