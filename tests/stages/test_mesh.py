"""The skin: soundness, volume, symmetry and separation on tricky skeletons."""

import numpy as np
import pytest
from conftest import DATA, EXAMPLES
from scipy.spatial import cKDTree

from pipeline.errors import StageError
from pipeline.genome.formats import check_genome, load_genome
from pipeline.geometry.mesh import Mesh
from pipeline.geometry.mesh_checks import check_mesh
from pipeline.geometry.skin import union_volume
from pipeline.runner import run_artifacts
from pipeline.stages.mesh import ensure_sound

TRICKY = DATA / "genomes" / "tricky"
FAST = ["hand5.toml", "siblings_overlap.toml", "child_inside.toml", "single.toml",
        "snake500.json"]
MESH_STAGES = ("genome", "skeleton", "mesh", "smooth")


@pytest.fixture(scope="module")
def skins():
    cache = {}

    def get(path, overrides=()):
        key = (str(path), tuple(overrides))
        if key not in cache:
            cache[key] = run_artifacts(load_genome(path), MESH_STAGES, list(overrides))
        return cache[key]

    return get


def report_of(mesh):
    return check_mesh(mesh.points, mesh.face_counts, mesh.face_indices)


@pytest.mark.parametrize("name", FAST)
def test_when_skeleton_is_tricky_then_skin_is_sound_genus_0_and_true_to_volume(skins, name):
    art = skins(TRICKY / name)
    for lod in art["lods"]:
        report = report_of(lod)
        assert report.sound, report.problems()
        assert report.genus == 0          # no fused handles: fingers stay separate
    ratio = report_of(art["mesh"]).volume / union_volume(art["skeleton"])
    assert 0.95 <= ratio <= 1.05, ratio
    assert len(art["lods"]) >= 2 or len(art["mesh"].face_counts) < 2000


def test_when_hand_is_meshed_then_every_finger_keeps_its_own_tip(skins):
    art = skins(TRICKY / "hand5.toml")
    skel, mesh = art["skeleton"], art["mesh"]
    tips = [i for i, n in enumerate(skel.names) if n.endswith("_3")]
    # the surface between two neighbouring fingertips passes outside both: no web between them
    tree = cKDTree(mesh.points)
    for a, b in zip(tips[:-1], tips[1:], strict=True):
        middle = 0.5 * (skel.positions[a] + skel.positions[b])
        gap = np.linalg.norm(skel.positions[a] - skel.positions[b]) - skel.radii[a] - skel.radii[b]
        assert gap > 0
        distance, _ = tree.query(middle)
        assert distance > 0.2 * gap   # the midpoint is outside the skin, not inside a web


@pytest.mark.parametrize("doc", [
    {"format": "bodyplan", "name": "quad", "leg_pairs": 2, "tails": 1, "heads": 1},
    {"format": "bodyplan", "name": "bug", "leg_pairs": 3, "leg_type": "insect", "arm_pairs": 1,
     "heads": 2, "tails": 2, "tail_type": "cat"},
])
def test_when_skeleton_is_mirror_symmetric_then_skin_is_too(doc):
    art = run_artifacts(check_genome(doc, "<test>"), MESH_STAGES)
    points = art["mesh"].points
    mirrored = points * [-1.0, 1.0, 1.0]
    distance, _ = cKDTree(points).query(mirrored)
    diagonal = np.linalg.norm(np.ptp(points, axis=0))
    assert distance.max() < 0.02 * diagonal
    assert report_of(art["mesh"]).sound


def test_when_metaball_field_is_chosen_then_skin_is_closed_and_swells(skins):
    sdf = skins(EXAMPLES / "lizard.toml")
    blob = skins(EXAMPLES / "lizard.toml", ["mesh.field=\"metaball\""])
    assert report_of(blob["mesh"]).sound
    assert report_of(blob["mesh"]).volume > report_of(sdf["mesh"]).volume


def test_when_budget_changes_then_triangle_count_follows(skins):
    small = skins(EXAMPLES / "hydra.toml", ["mesh.triangle_budget=4000"])
    assert len(small["mesh"].face_counts) <= 1.25 * 4000
    assert report_of(small["mesh"]).sound


def test_when_a_mesh_is_broken_then_the_stage_names_the_joints_at_fault(skins):
    art = skins(TRICKY / "hand5.toml")
    skel, mesh = art["skeleton"], art["mesh"]
    tris = mesh.triangles()
    centres = mesh.points[tris].mean(axis=1)
    tip = skel.positions[skel.names.index("finger2_3")]
    hole = np.argmin(np.linalg.norm(centres - tip, axis=1))
    broken = Mesh.from_triangles(mesh.points, np.delete(tris, hole, axis=0))
    with pytest.raises(StageError) as info:
        ensure_sound(broken, skel, "mesh (implicit)", "hand5", intersections=False)
    message = str(info.value)
    assert "3 boundary edges (holes)" in message and "finger2_3" in message


@pytest.mark.slow
def test_parsley_extremes_mesh_soundly(skins):
    art = skins(TRICKY / "parsley_extremes.toml")
    assert report_of(art["mesh"]).sound
    ratio = report_of(art["mesh"]).volume / union_volume(art["skeleton"])
    assert 0.9 <= ratio <= 1.05, ratio
