"""Eyes (issue 21, readable anatomy): two a head, set into the skin, with a readable iris."""

import numpy as np
import pytest
from conftest import EXAMPLES

from bestiary.genome.formats import check_genome, load_genome
from bestiary.geometry.eyes import SHOWS, head_frame, place_eyes, ray_exit
from bestiary.geometry.mesh_checks import check_mesh
from bestiary.geometry.skeleton import first_of_role
from bestiary.geometry.surface.irises import PUPILS, eye_texture
from bestiary.runner import run_artifacts

SKIN = ("genome", "skeleton", "mesh", "smooth")


@pytest.fixture(scope="module")
def lizard():
    art = run_artifacts(load_genome(EXAMPLES / "lizard.toml"), SKIN)
    return art["skeleton"], art["lods"][0]


@pytest.fixture(scope="module")
def hydra():
    doc = {"format": "bodyplan", "name": "three_heads", "heads": 3, "leg_pairs": 2}
    art = run_artifacts(check_genome(doc, "<test>"), SKIN)
    return art["skeleton"], art["lods"][0]


def test_when_a_creature_has_heads_then_each_gets_a_left_and_a_right_eye(lizard, hydra):
    for skeleton, skin in (lizard, hydra):
        heads = first_of_role(skeleton, "head")
        eyes = place_eyes(skeleton, skin, size=0.3)
        assert len(eyes) == 2 * len(heads)
        assert sorted(e.joint for e in eyes) == sorted(heads * 2)
        assert len({e.name for e in eyes}) == len(eyes)
    assert len(first_of_role(hydra[0], "head")) == 3


def test_when_eyes_are_placed_then_each_is_a_sound_sphere_standing_out_of_the_skin(lizard):
    skeleton, skin = lizard
    triangles = skin.triangles()
    for eye in place_eyes(skeleton, skin, size=0.3):
        report = check_mesh(eye.mesh.points, eye.mesh.face_counts, eye.mesh.face_indices)
        assert report.sound, report.problems()
        centre = eye.mesh.points.mean(axis=0)
        radius = np.linalg.norm(eye.mesh.points - centre, axis=1)
        assert np.allclose(radius, 0.3 * skeleton.radii[eye.joint], rtol=1e-6)
        # along its gaze the eyeball reaches SHOWS of a radius beyond the skin
        head = skeleton.positions[eye.joint]
        gaze = (centre - head) / np.linalg.norm(centre - head)
        skin_at = ray_exit(head, gaze, skin.points, triangles)
        outside = np.linalg.norm(centre - head) + radius[0] - skin_at
        assert outside == pytest.approx(SHOWS * radius[0], rel=1e-6)
        assert np.all((eye.st >= 0) & (eye.st <= 1))


def test_when_a_head_is_symmetric_then_its_eyes_mirror_each_other_and_sit_above_its_middle(
        lizard):
    skeleton, skin = lizard
    left, right = place_eyes(skeleton, skin, size=0.3)
    assert left.name.endswith("_L") and right.name.endswith("_R")
    mirrored = right.mesh.points.mean(axis=0) * [-1.0, 1.0, 1.0]
    assert np.allclose(left.mesh.points.mean(axis=0), mirrored, atol=2e-3)
    forward, up, side = head_frame(skeleton, left.joint)
    offset = left.mesh.points.mean(axis=0) - skeleton.positions[left.joint]
    assert offset @ up > 0 and offset @ forward > 0 and offset @ side > 0   # +X is left


def test_when_the_gaze_points_at_the_viewer_then_the_st_middle_is_the_front(lizard):
    skeleton, skin = lizard
    eye = place_eyes(skeleton, skin, size=0.3)[0]
    centre = eye.mesh.points.mean(axis=0)
    gaze = centre - skeleton.positions[eye.joint]
    front = np.argmax((eye.mesh.points - centre) @ gaze)
    assert np.allclose(eye.st[front], 0.5, atol=0.05)


@pytest.mark.parametrize("pupil", PUPILS)
def test_when_the_iris_is_painted_then_the_pupil_is_dark_the_iris_coloured_and_the_rim_dark(
        pupil):
    amber = (0.8, 0.5, 0.12)
    image = eye_texture(128, amber, pupil, np.random.default_rng(3))
    assert image.shape == (128, 128, 3) and image.dtype == np.float32
    assert image[64, 64].max() < 0.05                          # the pupil's middle
    iris = image[64, 64 + 38]                                   # rho 0.6, to the side
    if pupil == "bar":
        iris = image[64 - 38, 64]                               # above a horizontal bar
    assert iris[0] > 0.4 and iris[0] > iris[1] > iris[2]      # amber
    assert image[64, 64 + 53].max() < 0.25                     # rho 0.83, the limbus
    if pupil == "slit":
        assert image[64, 64 + 10].max() > 0.3                  # narrow across
        assert image[64 - 25, 64].max() < 0.05                 # tall
    again = eye_texture(128, amber, pupil, np.random.default_rng(3))
    assert np.array_equal(image, again)


def test_when_the_pupil_shape_is_unknown_then_it_is_a_value_error():
    with pytest.raises(ValueError, match="pupil 'star'"):
        eye_texture(64, (0.5, 0.5, 0.5), "star", np.random.default_rng(0))


def test_when_the_skin_is_a_catmull_clark_cage_then_the_eyes_stand_out_of_its_limit():
    """A sweep cage stands out of the surface a renderer draws; eyes set into the cage
    floated off the limit."""
    from bestiary.geometry.subdivision import catmull_clark

    art = run_artifacts(load_genome(EXAMPLES / "lizard.toml"), SKIN + ("eyes",),
                        ['mesh.mesher="sweep"', 'mesh.sweep_join="hull"'])
    cage, skeleton = art["mesh"], art["skeleton"]
    assert cage.subdivision == "catmullClark"
    points, counts, indices = catmull_clark(cage.points, cage.face_counts, cage.face_indices, 2)
    triangles = np.concatenate([indices.reshape(-1, 4)[:, [0, 1, 2]],
                                indices.reshape(-1, 4)[:, [0, 2, 3]]])
    for eye in art["eyes"].eyes:
        centre = eye.mesh.points.mean(axis=0)
        radius = np.linalg.norm(eye.mesh.points[0] - centre)
        head = skeleton.positions[eye.joint]
        gaze = (centre - head) / np.linalg.norm(centre - head)
        outside = np.linalg.norm(centre - head) + radius - ray_exit(head, gaze, points, triangles)
        assert outside == pytest.approx(SHOWS * radius, rel=1e-6)


def test_when_a_head_has_mandibles_then_its_eyes_are_large_faceted_domes_on_its_sides(lizard):
    """An insect's head had a mammal's small eyes with an iris and a pupil, looking half
    forward (seed 2468's blind review: "vertebrate irises on bugs")."""
    from bestiary.genome.prior import load_prior, random_plan
    from bestiary.geometry.eyes import has_mandibles
    from bestiary.geometry.surface.irises import COMPOUND

    doc = random_plan(np.random.default_rng(5), "ant", load_prior(), archetype="insect")
    art = run_artifacts(check_genome(doc, "<test>"), SKIN)
    skeleton, skin = art["skeleton"], art["lods"][0]
    [head] = first_of_role(skeleton, "head")
    assert has_mandibles(skeleton, head)
    assert not any(has_mandibles(lizard[0], h) for h in first_of_role(lizard[0], "head"))
    bug = place_eyes(skeleton, skin, size=0.26)
    assert all(e.compound for e in bug) and not any(e.compound for e in
                                                    place_eyes(*lizard, size=0.26))
    forward, up, left = head_frame(skeleton, head)
    for eye in bug:
        middle = eye.mesh.points.mean(axis=0) - skeleton.positions[head]
        along = middle / np.linalg.norm(middle)
        # set on the side of the head: more out than forward
        assert abs(along @ left) > along @ forward > 0.0
        radius = np.linalg.norm(eye.mesh.points - eye.mesh.points.mean(axis=0), axis=1).max()
        assert radius == pytest.approx(0.26 * 1.45 * skeleton.radii[head], rel=1e-6)
    front = eye_texture(128, (0.4, 0.22, 0.09), COMPOUND, np.random.default_rng(0))
    grey = front.mean(axis=-1)
    # no pupil: the middle is no darker than the iris around it, and every bit as dark
    # as a compound eye is (under a third of the tint's brightness)
    assert grey[56:72, 56:72].mean() >= 0.9 * grey[40:88, 40:88].mean()
    assert grey.max() < 0.2
    # facets: the shade changes from texel to texel across the whole front, not in rings
    assert np.abs(np.diff(grey[64, 16:112])).mean() > 0.004


def test_when_a_face_is_short_then_its_eyes_look_forward_and_a_long_face_keeps_them_out():
    """A cat's eyes sat 46 degrees out to the side, as a deer's do (seed 2468's blind
    review: a cat with a prey animal's eyes)."""
    from bestiary.genome.prior import load_prior, random_plan
    from bestiary.geometry.eyes import EYE_DIRECTION, face_reach, gaze_weights

    out_angles = {}
    for kind in ("cat", "deer"):
        doc = random_plan(np.random.default_rng(7), kind, load_prior(), archetype=kind)
        art = run_artifacts(check_genome(doc, "<test>"), SKIN)
        skeleton, skin = art["skeleton"], art["lods"][0]
        [head] = first_of_role(skeleton, "head")
        forward, up, left = head_frame(skeleton, head)
        eye = place_eyes(skeleton, skin, size=0.26)[0]
        gaze = eye.mesh.points.mean(axis=0) - skeleton.positions[head]
        level = gaze - (gaze @ up) * up
        out_angles[kind] = np.degrees(np.arctan2(abs(level @ left), level @ forward))
        if kind == "deer":
            assert face_reach(skeleton, head, forward) > 2.5
            assert tuple(gaze_weights(skeleton, head, forward)) == EYE_DIRECTION
    assert out_angles["cat"] < 38.0 and out_angles["deer"] > 42.0, out_angles


def test_when_a_body_plan_names_its_pupil_then_the_eyes_show_it():
    """The seed drew every pupil: slits on birds, goats' bars on bears (seed 3141's blind
    review)."""
    from bestiary.genome.prior import load_prior, random_plan
    from bestiary.geometry.surface.irises import IRIS_COLOURS

    prior = load_prior()
    seen = {}
    light = ["eyes.resolution=16", "mesh.max_raw_triangles=20000", "mesh.triangle_budget=1500",
             "smooth.lod_budgets=[600]"]
    for kind in ("cat", "deer", "insect"):
        doc = random_plan(np.random.default_rng(2), kind, prior, archetype=kind)
        art = run_artifacts(check_genome(doc, "<test>"), (*SKIN, "eyes"), light)
        seen[kind] = art["eyes"].pupil
        if kind == "deer":      # and its iris: a deer's eye is dark (the seed drew blue)
            assert art["eyes"].iris == IRIS_COLOURS[doc["iris"]] == IRIS_COLOURS["dark"]
    assert seen == {"cat": "slit", "deer": "bar", "insect": "compound"}
    plain = run_artifacts(load_genome(EXAMPLES / "lizard.toml"), (*SKIN, "eyes"), light)
    assert plain["eyes"].pupil in PUPILS       # no plan key: the seed's draw, as before
