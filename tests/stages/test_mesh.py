"""The skin: soundness, volume, symmetry and separation on tricky skeletons."""

from pathlib import Path

import numpy as np
import pytest
from conftest import DATA, EXAMPLES, TEST_SIZE
from scipy.spatial import cKDTree

from bestiary.errors import Refusal, StageError
from bestiary.genome.formats import check_genome, load_genome
from bestiary.geometry.mesh import Mesh
from bestiary.geometry.mesh_checks import check_mesh
from bestiary.geometry.skin import union_volume
from bestiary.geometry.subdivision import catmull_clark
from bestiary.runner import run_artifacts
from bestiary.stages.mesh import ensure_sound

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


def assert_fingertips_apart(skel, points):
    """The surface between two neighbouring fingertips passes outside both: the midpoint is
    outside the skin (farther from it than a fifth of the gap), not inside a web."""
    tree = cKDTree(points)
    tips = [i for i, n in enumerate(skel.names) if n.endswith("_3")]
    for a, b in zip(tips[:-1], tips[1:], strict=True):
        middle = 0.5 * (skel.positions[a] + skel.positions[b])
        gap = np.linalg.norm(skel.positions[a] - skel.positions[b]) - skel.radii[a] - skel.radii[b]
        assert gap > 0
        assert tree.query(middle)[0] > 0.2 * gap


def test_when_hand_is_meshed_then_every_finger_keeps_its_own_tip(skins):
    art = skins(TRICKY / "hand5.toml")
    assert_fingertips_apart(art["skeleton"], art["mesh"].points)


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


QUADRUPED = Path(__file__).resolve().parents[2] / "bench" / "quadruped30.toml"


def test_a_graded_lattice_gives_each_part_cells_of_its_own_radius():
    """choose_lattice: at every part's surface the cells are at most its radius over
    cells_per_radius on all three axes (the thinnest joint, a toe, as the uniform lattice
    would have them everywhere), and the body's bulk gets wider ones."""
    from bestiary.geometry.skin import _cone_samples, choose_lattice, primitives_of

    skeleton = run_artifacts(load_genome(QUADRUPED), ("genome", "skeleton"))["skeleton"]
    lattice, widest, floor = choose_lattice(skeleton, 1.5, 48_000_000, 0.0016,
                                            triangles=15_000)
    centres, radii, gaps, _ = _cone_samples(primitives_of(skeleton))
    need = np.minimum(np.minimum(radii / 1.5, 0.5 * gaps), widest)
    assert floor == need.min()                          # no cell had to be widened
    assert np.all(lattice.cell_widths(centres) <= need[:, None] * (1 + 1e-9))
    assert lattice.finest == pytest.approx(skeleton.radii.min() / 1.5, rel=0.01)
    assert lattice.coarsest > 1.6 * lattice.finest


def test_the_graded_lattice_skins_the_quadruped_from_far_fewer_triangles_as_truly():
    """The default (graded) lattice against the uniform one on the benchmark quadruped:
    marching cubes makes under half the triangles (18,368 against 45,960), and the skin at
    the budget is as sound and holds the same volume within 1 %."""
    genome = load_genome(QUADRUPED)
    graded, uniform = (run_artifacts(genome, ("genome", "skeleton", "mesh"), over)
                       for over in ([], ['mesh.lattice="uniform"']))

    def raw(art):
        return int(art["results"][2].summary.split("marching cubes ")[1].split()[0])

    assert raw(graded) < 0.5 * raw(uniform)
    reports = [report_of(art["mesh"]) for art in (graded, uniform)]
    assert all(r.sound and r.genus == 0 for r in reports), [r.problems() for r in reports]
    assert len(graded["mesh"].face_counts) == len(uniform["mesh"].face_counts) == 12_000
    assert reports[0].volume == pytest.approx(reports[1].volume, rel=0.01)
    ratio = reports[0].volume / union_volume(graded["skeleton"])
    assert 0.97 <= ratio <= 1.03, ratio


@pytest.mark.parametrize("index", [0, 7])
def test_on_the_graded_lattice_thin_parts_keep_their_volume(index):
    """A thin part has about 1.5 cells per radius on the graded lattice, and marching cubes'
    flat triangles cut inside it: `bestiary random --seed 1` plans 0 and 7 (legs and tails
    of thin sections) held 97.8 % of the skeleton's volume. The cones grow by the chords'
    mean sagitta (skin._chord_loss), and the skin holds it within 1 %."""
    from bestiary.genome.bodyplan import random_bodyplan
    from bestiary.geometry.mesh_checks import signed_volume

    rng = np.random.default_rng(1)
    doc = [random_bodyplan(rng, f"random_1_{k:04d}") for k in range(index + 1)][index]
    art = run_artifacts(check_genome(doc, "<test>"), ("genome", "skeleton", "mesh"))
    mesh = art["mesh"]
    ratio = signed_volume(mesh.points, mesh.triangles()) / union_volume(art["skeleton"])
    assert 0.99 <= ratio <= 1.01, ratio


def test_when_metaball_field_is_chosen_then_skin_is_closed_and_swells(skins):
    sdf = skins(EXAMPLES / "lizard.toml")
    blob = skins(EXAMPLES / "lizard.toml", ["mesh.field=\"metaball\""])
    assert report_of(blob["mesh"]).sound
    assert report_of(blob["mesh"]).volume > report_of(sdf["mesh"]).volume


def test_when_budget_changes_then_triangle_count_follows(skins):
    small = skins(EXAMPLES / "hydra.toml", ["mesh.triangle_budget=4000"])
    assert len(small["mesh"].face_counts) <= 1.25 * 4000
    assert report_of(small["mesh"]).sound


def test_when_a_thin_creature_is_decimated_far_then_it_lands_on_its_budget():
    # 127k marching-cubes triangles to 12k: without MeshLab's normal check such a deep pass
    # folds, and the proof backs it off to twice the budget
    genome = load_genome(TRICKY / "many_heads_thin.json")
    art = run_artifacts(genome, ("genome", "skeleton", "mesh"), [])
    assert len(art["mesh"].face_counts) <= 1.25 * 12_000
    assert report_of(art["mesh"]).sound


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


# ---------------------------------------------------------------- the sweep mesher

SWEEP_MESHER = ['mesh.mesher="sweep"']
SWEEP_SOUND = ["child_inside.toml", "single.toml", "snake500.json"]   # hulls part these


def limit_surface(mesh):
    """Two Catmull-Clark steps of a cage by OpenSubdiv's rules (close to the surface a
    renderer draws from it); a mesh with subdivisionScheme none is drawn as it is."""
    if mesh.subdivision != "catmullClark":
        return mesh
    return Mesh(*catmull_clark(mesh.points, mesh.face_counts, mesh.face_indices, 2))


@pytest.mark.parametrize("name", SWEEP_SOUND)
def test_when_sweep_meshes_a_tricky_skeleton_then_cage_and_limit_are_sound(skins, name):
    art = skins(TRICKY / name, SWEEP_MESHER)
    cage = art["mesh"]
    assert cage.subdivision == "catmullClark"
    # quad-dominant, except where one big hull joint is most of the creature
    assert np.mean(cage.face_counts == 4) >= (0.3 if name == "child_inside.toml" else 0.5)
    assert art["lods"][0] is cage                        # smooth keeps the cage as it is
    for lod in art["lods"][1:]:                          # and decimates its limit for LODs
        assert lod.is_triangles and lod.subdivision == "none" and report_of(lod).sound
    for mesh in (cage, limit_surface(cage)):
        report = report_of(mesh)
        assert report.sound, report.problems()
        assert report.genus == 0
    ratio = report_of(limit_surface(cage)).volume / union_volume(art["skeleton"])
    assert 0.95 <= ratio <= 1.05, ratio


def test_when_sibling_spheres_overlap_then_sweep_takes_them_into_one_hull(skins):
    art = skins(TRICKY / "siblings_overlap.toml", SWEEP_MESHER + ['mesh.sweep_join="hull"'])
    limit = limit_surface(art["mesh"])
    assert report_of(art["mesh"]).sound and report_of(limit).sound
    # the hull fills the crotch between the two overlapping heads; the hull spheres'
    # inflation is calibrated so that the limit still holds the union's volume
    ratio = report_of(limit).volume / union_volume(art["skeleton"])
    assert 0.98 <= ratio <= 1.02, ratio


def test_when_sweep_meshes_a_hand_then_fingers_stay_apart(skins):
    art = skins(TRICKY / "hand5.toml", SWEEP_MESHER)      # the hull cage's fingers cross: a union
    assert_fingertips_apart(art["skeleton"], limit_surface(art["mesh"]).points)


def test_when_hull_cages_are_calibrated_then_their_limits_hold_the_skeletons_volume():
    """One inflation of the hull spheres does not suit every creature (a blob, a hand, a
    quadruped): each cage is calibrated so its OpenSubdiv limit holds the union's volume."""
    from bestiary.geometry.sweep import calibrated_cage

    genomes = [load_genome(TRICKY / "child_inside.toml"), load_genome(TRICKY / "hand5.toml"),
               check_genome({"format": "bodyplan", "name": "quad", "leg_pairs": 2, "tails": 1,
                             "heads": 1, "neck_length": 3, "torso_length": 4,
                             "tail_length": 4}, "<test>")]
    inflations = []
    for genome in genomes:
        skeleton = run_artifacts(genome, ("genome", "skeleton"), [])["skeleton"]
        volume = union_volume(skeleton)
        cage, _, inflation, ratio = calibrated_cage(skeleton, volume)
        limit = Mesh(*catmull_clark(*cage, 2))
        assert abs(report_of(limit).volume / volume - 1.0) < 0.02
        assert ratio == pytest.approx(report_of(limit).volume / volume, abs=0.01)
        inflations.append(inflation)
    assert max(inflations) - min(inflations) > 0.04       # they did need different ones


def test_when_skeleton_is_mirror_symmetric_then_the_sweep_cage_is_too():
    # (the stage joins this body plan by a union, since its muzzle and jaw part late, and
    # decimates that: the collapse is not symmetric; the cage and the union are)
    from bestiary.geometry.sweep import sweep_cage

    doc = {"format": "bodyplan", "name": "quad", "leg_pairs": 2, "tails": 1, "heads": 1}
    skeleton = run_artifacts(check_genome(doc, "<test>"), ("genome", "skeleton"))["skeleton"]
    points, _, _ = sweep_cage(skeleton)
    distance, _ = cKDTree(points).query(points * [-1.0, 1.0, 1.0])
    assert distance.max() < 1e-9 * np.linalg.norm(np.ptp(points, axis=0))


def test_when_sweep_subdivides_then_it_delivers_a_sound_quad_mesh(skins):
    art = skins(EXAMPLES / "lizard.toml", SWEEP_MESHER + ["mesh.sweep_subdivisions=1"])
    mesh = art["mesh"]
    assert mesh.subdivision == "none" and np.all(mesh.face_counts == 4)
    assert report_of(mesh).sound


def quad_area_share(mesh):
    """Share of the surface in quads; triangulate() fans face f once for each k <= count."""
    counts = mesh.face_counts
    face_of_triangle = np.concatenate([np.flatnonzero(counts >= k)
                                       for k in range(3, int(counts.max()) + 1)])
    c = mesh.points[mesh.triangles()]
    area = np.linalg.norm(np.cross(c[:, 1] - c[:, 0], c[:, 2] - c[:, 0]), axis=1)
    return float(area[counts[face_of_triangle] == 4].sum() / area.sum())


HULLS_ONLY = SWEEP_MESHER + ['mesh.sweep_join="hull"']
UNION = SWEEP_MESHER + ['mesh.sweep_join="union"']
QUAD_UNION = UNION + ["mesh.sweep_union_quads=true"]
BUG = {"format": "bodyplan", "name": "bug", "leg_pairs": 3, "leg_type": "insect",
       "arm_pairs": 1, "heads": 2, "tails": 2, "tail_type": "cat"}
# the third genome of `python -m bench.mesh` (seed 1): four pairs of clawed arms
CLAWS = {"format": "bodyplan", "name": "r3", "seed": 410865002, "heads": 2, "tails": 6,
         "leg_pairs": 3, "arm_pairs": 4, "neck_length": 17, "torso_length": 18, "tail_length": 6,
         "leg_type": "mammal", "tail_type": "monkey", "scale": 0.607}


def test_when_siblings_run_side_by_side_then_hulls_alone_fail_naming_them(skins):
    # Parsley's fanned tails overlap along their length: no hull can part them (a refusal
    # the README documents: exit 2, not a bug)
    with pytest.raises(Refusal) as info:
        skins(TRICKY / "parsley_extremes.toml", HULLS_ONLY)
    message = str(info.value)
    assert "stage 'mesh (sweep)'" in message and "nothing was written" in message
    assert "near joints" in message and "mesh.sweep_fallback" in message


def test_when_hulls_fail_and_fallback_is_implicit_then_the_skin_is_implicit(skins, caplog):
    art = skins(TRICKY / "parsley_extremes.toml", HULLS_ONLY + ['mesh.sweep_fallback="implicit"'])
    assert art["mesh"].subdivision == "none" and report_of(art["mesh"]).sound
    assert "implicit mesher instead" in caplog.text


@pytest.mark.parametrize("name", ["hand5.toml", "siblings_overlap.toml", "child_inside.toml",
                                  "single.toml"])
def test_when_sweep_joins_by_union_then_the_mesh_is_sound_quad_dominant_and_true(skins, name):
    art = skins(TRICKY / name, QUAD_UNION)
    mesh = art["mesh"]
    assert mesh.subdivision == "none"               # refined already: drawn as it is
    report = report_of(mesh)
    assert report.sound, report.problems()
    assert report.genus == 0
    # quads everywhere but along the seams (a band one refined quad wide: 0.66 for the
    # overlapping siblings at one step)
    assert quad_area_share(mesh) >= 0.6
    ratio = report.volume / union_volume(art["skeleton"])
    assert 0.95 <= ratio <= 1.05, ratio


def test_a_union_within_budget_is_still_a_triangle_skin_with_lods_by_default(skins):
    """issue 22: a quad-dominant union gets no UVs, looks or LODs; unless sweep_union_quads
    asks for the quads, a small union is cleaned up to triangles like an implicit skin."""
    art = skins(TRICKY / "hand5.toml", UNION)
    lods = art["lods"]
    assert lods[0].is_triangles and len(lods[0].face_counts) < 12_000
    # every LOD, even where LOD 0 is within the first LOD's budget (issue 22: "LODs 1-2";
    # a hand of 3,492 triangles had lost LOD 1)
    faces = [len(lod.face_counts) for lod in lods]
    assert len(lods) == 3 and faces == sorted(faces, reverse=True), faces
    assert faces[1] <= 4000 and faces[2] <= 1500 and faces[2] < faces[1] < faces[0]
    for lod in lods:
        assert report_of(lod).sound
    assert not skins(TRICKY / "hand5.toml", QUAD_UNION)["mesh"].is_triangles


def test_when_sweep_joins_by_union_then_fingers_stay_apart(skins):
    art = skins(TRICKY / "hand5.toml", UNION)
    assert_fingertips_apart(art["skeleton"], art["mesh"].points)


def test_when_skeleton_is_mirror_symmetric_then_the_union_is_too():
    from bestiary.adapters.manifold import union
    from bestiary.geometry.sweep import sweep_union

    skeleton = run_artifacts(check_genome(BUG, "<test>"), ("genome", "skeleton"))["skeleton"]
    points, _, _ = sweep_union(skeleton, levels=1, unite=union)
    distance, _ = cKDTree(points).query(points * [-1.0, 1.0, 1.0])
    assert distance.max() < 1e-6 * np.linalg.norm(np.ptp(points, axis=0))


@pytest.mark.slow
def test_when_a_union_crosses_itself_or_is_over_budget_then_it_is_decimated_and_sound():
    """issue 22: manifold3d's union of these fanned claws leaves slivers that cross (13
    faces by the numpy search), and it is 49k triangles against a budget of 12k; the stage
    refused it. The collapse to the budget clears the crossings and proves what it
    delivers, and the smooth stage then gives it LODs like any triangle skin."""
    from bestiary.adapters.manifold import union
    from bestiary.adapters.meshlab import self_intersecting_face_count
    from bestiary.geometry.mesh_checks import triangulate
    from bestiary.geometry.sweep import sweep_union

    genome = check_genome(CLAWS, "<test>")
    skeleton = run_artifacts(genome, ("genome", "skeleton"))["skeleton"]
    points, counts, indices = sweep_union(skeleton, levels=1, unite=union)
    assert not check_mesh(points, counts, indices).sound          # as the union leaves it
    assert len(triangulate(counts, indices)) > 1.25 * 12_000
    art = run_artifacts(genome, MESH_STAGES, SWEEP_MESHER)
    lods = art["lods"]
    assert [len(m.face_counts) for m in lods] == [12_000, 4_000, 1_500]
    for lod in lods:
        assert lod.is_triangles and lod.subdivision == "none"
        report = report_of(lod)
        assert report.sound, report.problems()
        assert self_intersecting_face_count(lod.points, lod.triangles()) == 0
    ratio = report_of(lods[0]).volume / union_volume(skeleton)
    assert 0.95 <= ratio <= 1.05, ratio


def test_when_a_quad_union_is_over_budget_then_it_is_decimated_and_paired_back_into_quads():
    """issue 22: "counting a quad as two triangles, it reduces quad-dominant where it can".
    With sweep_union_quads, the clawed creature's 49k-triangle union is collapsed to the
    budget and its triangles paired into quads that fan back into exactly those triangles,
    so the collapse's proof holds; before, it came out as triangles only."""
    genome = check_genome(CLAWS, "<test>")
    art = run_artifacts(genome, ("genome", "skeleton", "mesh"),
                        SWEEP_MESHER + ["mesh.sweep_union_quads=true"])
    mesh = art["mesh"]
    assert not mesh.is_triangles and mesh.subdivision == "none"
    assert len(mesh.triangles()) <= 1.25 * 12_000
    assert quad_area_share(mesh) >= 0.8
    report = report_of(mesh)
    assert report.sound, report.problems()


# the 778th genome of `python -m bench.mesh`: five heads on long necks over insect legs
FOLDING_LODS = {"format": "bodyplan", "name": "r777", "seed": 1971188861, "heads": 5,
                "tails": 4, "leg_pairs": 2, "arm_pairs": 1, "neck_length": 18,
                "torso_length": 8, "tail_length": 6, "leg_type": "insect", "tail_type": "cat",
                "scale": 0.607}


def test_when_a_collapse_folds_where_surfaces_all_but_touch_then_it_collapses_around_them():
    """issue 22: this creature's sound 12,000-triangle skin folded at every LOD budget from
    4,000 to 10,000 triangles (17 crossing faces at 4,000, 4 after relaxing), so the asset
    shipped without LODs 1 and 2. Locking the triangles around the folds and collapsing the
    rest gives both, sound."""
    genome = check_genome(FOLDING_LODS, "<test>")
    lods = run_artifacts(genome, MESH_STAGES, SWEEP_MESHER)["lods"]
    faces = [len(m.face_counts) for m in lods]
    assert len(lods) == 3 and faces[0] > faces[1] > faces[2], faces
    # over their budgets by the locked triangles only
    assert faces[1] <= 1.5 * 4_000 and faces[2] <= 2.5 * 1_500, faces
    for lod in lods:
        report = report_of(lod)
        assert report.sound, report.problems()


# the 780th genome of `python -m bench.mesh`: five heads on short necks, no torso
TOUCHING_LODS = {"format": "bodyplan", "name": "r779", "seed": 975428733, "heads": 5,
                 "tails": 3, "leg_pairs": 3, "arm_pairs": 3, "neck_length": 8, "torso_length": 0,
                 "tail_length": 0, "leg_type": "mammal", "tail_type": "dog", "scale": 0.879}


def test_when_a_collapse_puts_two_sheets_on_one_spot_then_the_lod_is_not_passed():
    """issue 22's differential check over 1000 implicit skins: this creature's LOD 1 had two
    vertices of separate sheets 1e-9 m apart, so two faces lay along one edge. MeshLab's
    crossing test counts nothing there and the decimation's proof passed it; MESH.002 found
    2 self-intersecting faces on LODs 1 and 2. Every LOD is now sound by MESH.002."""
    from bestiary.validators.mesh_rules import skin_report

    genome = check_genome(TOUCHING_LODS, "<test>")
    lods = run_artifacts(genome, MESH_STAGES)["lods"]
    assert len(lods) == 3
    for lod in lods:
        report, _ = skin_report(lod.points, lod.face_counts, lod.face_indices, lod.subdivision,
                                intersections=True)
        assert report.sound, report.problems()


@pytest.mark.slow
def test_when_siblings_run_side_by_side_then_the_sweep_joins_them_by_union(skins):
    # hulls cannot part parsley's fanned tails; by default the sweep then unites its pieces
    art = skins(TRICKY / "parsley_extremes.toml", SWEEP_MESHER)
    mesh = art["mesh"]
    assert mesh.subdivision == "none"
    report = report_of(mesh)
    assert report.sound, report.problems()
    ratio = report.volume / union_volume(art["skeleton"])
    assert 0.95 <= ratio <= 1.05, ratio


def test_meshlab_takes_coplanar_neighbours_for_crossings_and_the_numpy_search_decides(skins):
    """Two triangles of the lizard's sweep cage lie side by side in one plane and do not
    overlap; MeshLab's per-face test selects them, so the stage's proof rests on the numpy
    search, which finds the skin sound."""
    from bestiary.adapters.meshlab import self_intersecting_face_count
    from bestiary.geometry.mesh_checks import self_intersecting_faces

    art = skins(EXAMPLES / "lizard.toml", ['mesh.mesher="sweep"'])
    mesh = art["mesh"]
    assert self_intersecting_face_count(mesh.points, mesh.triangles()) > 0
    assert len(self_intersecting_faces(mesh.points, mesh.triangles())) == 0
    ensure_sound(mesh, art["skeleton"], "mesh (sweep)", "lizard", intersections=True)


@pytest.mark.slow
def test_random_sweep_skins_are_sound_as_published_by_the_stage_mesh_002_and_meshlab():
    """issue 22's differential check at CI size (`python -m bench.mesh` runs 1000): every
    LOD the sweep delivers is one the stage's proof passed; MESH.002's check (the limit too,
    for a cage) and MeshLab's crossing test must pass it as well, within 1.25x the budget
    (a quad counting as two triangles), and no body plan is refused."""
    from bestiary.adapters.meshlab import self_intersecting_face_count
    from bestiary.genome.bodyplan import random_bodyplan
    from bestiary.validators.mesh_rules import skin_report

    rng = np.random.default_rng(22)
    for i in range(max(TEST_SIZE // 3, 4)):
        genome = check_genome(random_bodyplan(rng, f"r{i}"), "<test>")
        art = run_artifacts(genome, MESH_STAGES, SWEEP_MESHER + [
            "mesh.triangle_budget=4000", "smooth.lod_budgets=[1500, 600]"])
        assert len(art["lods"][0].triangles()) <= 1.25 * 4000, genome.name
        for lod in art["lods"]:
            report, surface = skin_report(lod.points, lod.face_counts, lod.face_indices,
                                          lod.subdivision, intersections=True)
            assert report.sound, (genome.name, surface, report.problems())
            drawn = limit_surface(lod) if lod.subdivision == "catmullClark" else lod
            assert self_intersecting_face_count(drawn.points, drawn.triangles()) == 0, \
                genome.name


@pytest.mark.slow
def test_the_priors_quadrupeds_are_swept_true_to_their_volume():
    """Deeper chests and shorter legs on the prior's deer and cats (2026-12-25) made the
    sweep refuse 6 of bench.mesh --prior's 40 plans: its hulls from chest to thighs held
    5.1-6.3 % more than the skeleton's volume. (The prior's bears, short and deep, it
    refuses more often than not, and did 3 of 6 before: a known limit of its hulls.)"""
    from bestiary.genome.prior import load_prior, random_plan

    prior = load_prior()
    for kind in ("deer", "cat"):
        for seed in range(max(TEST_SIZE // 6, 2)):
            doc = random_plan(np.random.default_rng([3, seed]), kind, prior, archetype=kind)
            art = run_artifacts(check_genome(doc, "<test>"), MESH_STAGES[:3], SWEEP_MESHER)
            ratio = report_of(art["mesh"]).volume / union_volume(art["skeleton"], 400_000)
            assert abs(ratio - 1.0) <= 0.05, (kind, seed, ratio)


def test_when_a_sweep_chain_is_one_sphere_between_hulls_then_it_is_domed_whole(skins):
    """bench.mesh --prior's arachnid r9 (seed 3) crashed the sweep with a TypeError: its
    head's sphere, between the hulls of its neck and its mandibled face, was a chain of one
    station, with no neighbour for its ring to face. A lone ring faces along its bone and is
    domed on both sides."""
    art = skins(TRICKY / "lone_head.toml", SWEEP_MESHER)
    for mesh in (art["mesh"], limit_surface(art["mesh"])):
        report = report_of(mesh)
        assert report.sound and report.components == 1 and report.genus == 0, \
            report.problems()
