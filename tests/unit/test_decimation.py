"""Decimating a huge mesh slab by slab gives one sound mesh, welded where the slabs met."""

import numpy as np

from bestiary.adapters import meshlab
from bestiary.geometry import decimation
from bestiary.geometry.mesh_checks import check_mesh
from bestiary.geometry.props import icosphere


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
