"""Readable anatomy of body plans (issue 21): a muzzle and a lower jaw with a mouth between
them, and curled tails that bend smoothly."""

import math

import numpy as np
import pytest
from conftest import body_plan

from bestiary.evolution import GateConfig, gate
from bestiary.genome.bodyplan import expand_bodyplan, random_bodyplan, tail_points
from bestiary.genome.formats import check_genome
from bestiary.geometry.surface.coats import mouth_bones, mouth_line
from bestiary.runner import run_artifacts


def _skeleton(doc: dict):
    return run_artifacts(check_genome(doc, "<test>"), ("genome", "skeleton"))["skeleton"]


def _turns(points: np.ndarray) -> np.ndarray:
    """Degrees each segment of a polyline (k, 3) turns from the one before it."""
    segments = np.diff(np.vstack([np.zeros(3), points]), axis=0)
    unit = segments / np.linalg.norm(segments, axis=1, keepdims=True)
    return np.degrees(np.arccos(np.clip(np.einsum("ij,ij->i", unit[1:], unit[:-1]), -1, 1)))


@pytest.mark.parametrize("tail_type", ["monkey", "cat"])
@pytest.mark.parametrize("sections", [2, 3, 5, 9, 20])
def test_when_a_tail_curls_then_no_joint_turns_more_than_30_degrees(tail_type, sections):
    # before, the spiral was cut into its plan's sections: 3 curl joints turned 96 degrees
    # each, a square paperclip in the renders
    points = tail_points(0, 1, sections, tail_type)
    straight = max(1, math.ceil(sections / 2))
    assert len(points) >= sections
    curl = _turns(points)[straight:]
    assert curl.max() <= 30.0, curl.round(1)


@pytest.mark.parametrize("tail_type", ["horse", "dog"])
def test_when_a_tail_hangs_or_rises_then_it_keeps_one_joint_a_section(tail_type):
    assert len(tail_points(0, 1, 7, tail_type)) == 7


def test_when_a_curled_tail_has_many_joints_then_it_still_tapers_to_half_its_root():
    rows = expand_bodyplan({"format": "bodyplan", "name": "cat", "tails": 1,
                            "tail_type": "cat", "tail_length": 4})
    radii = [r["radius"] for r in rows if r["name"].startswith("tail1_")]
    assert len(radii) > 4 and np.all(np.diff(radii) < 0)
    assert radii[-1] == pytest.approx(0.5 * radii[0])


def test_when_a_body_plan_has_heads_then_each_has_a_muzzle_ahead_and_a_jaw_below():
    skeleton = _skeleton({"format": "bodyplan", "name": "three", "heads": 3})
    names = list(skeleton.names)
    mouths = mouth_bones(skeleton)
    assert len(mouths) == 3
    for n in (1, 2, 3):
        head = skeleton.positions[names.index(f"head{n}")]
        muzzle = skeleton.positions[names.index(f"snout{n}")]
        jaw = skeleton.positions[names.index(f"jaw{n}")]
        assert skeleton.roles[names.index(f"jaw{n}")] == ("head", "jaw")
        assert "jaw" not in skeleton.roles[names.index(f"snout{n}")]
        forward = (muzzle - head) / np.linalg.norm(muzzle - head)
        assert (jaw - head) @ forward > 0                     # the jaw reaches forward too
        assert jaw[1] < muzzle[1] - skeleton.radii[names.index(f"jaw{n}")]   # and hangs below


def test_when_a_head_has_a_jaw_then_the_mouth_line_runs_where_muzzle_and_jaw_meet():
    skeleton = _skeleton({"format": "bodyplan", "name": "one", "heads": 1})
    (head, muzzle, jaw, r_head, r_muzzle, r_jaw), = mouth_bones(skeleton)
    # the front, between the two tips, where the lips meet: on the line
    between = 0.5 * (muzzle + jaw) + np.array([0.0, 0.0, 0.5 * (r_muzzle + r_jaw)])
    lips = muzzle + (jaw - muzzle) * r_muzzle / (r_muzzle + r_jaw)
    on = mouth_line(np.array([lips]), mouth_bones(skeleton))
    assert on[0] > 0.5
    # the crown, the chin's underside, behind the eyes: off it
    crown = head + np.array([0.0, r_head, 0.0])
    chin = jaw - np.array([0.0, r_jaw, 0.0])
    nape = head - np.array([0.0, 0.0, r_head])
    assert np.all(mouth_line(np.array([crown, chin, nape]), mouth_bones(skeleton)) == 0.0)
    assert between[2] > head[2]


def test_the_mouth_line_stays_on_the_head_and_off_the_legs_under_it():
    """A cat's forelegs stand under its chin, where the distances to the muzzle's and the
    jaw's bones are as equal as on the lips: every foreleg was baked as a mouth, near-black
    (seed 2412's first plan: a foreleg texel's mean luminance 0.19 against 0.41 behind)."""
    from bestiary.genome.prior import load_prior, random_plan

    doc = random_plan(np.random.default_rng(7), "cat", load_prior(), "cat")
    art = run_artifacts(check_genome(doc, "<cat>"), ("genome", "skeleton", "mesh"))
    skeleton, points = art["skeleton"], art["mesh"].points
    mouths = mouth_bones(skeleton)
    lips = mouth_line(points, mouths)
    (head, _, jaw, r_head, _, _), = mouths
    nearest = np.linalg.norm(points[:, None] - skeleton.positions[None], axis=2).argmin(axis=1)
    legs = np.isin(nearest, [j for j, roles in enumerate(skeleton.roles)
                             if {"leg", "foot"} & set(roles)])
    assert legs.sum() > 100 and lips[legs].max() == 0.0
    # the lips are still there, all within reach of the head
    marked = lips > 0.5
    assert marked.sum() > 5
    assert np.linalg.norm(points[marked] - head, axis=1).max() < \
        np.linalg.norm(jaw - head) + 2 * r_head


def test_when_a_genome_has_no_lower_jaw_then_it_gets_no_mouth_line():
    from conftest import EXAMPLES

    from bestiary.genome.formats import load_genome

    skeleton = run_artifacts(load_genome(EXAMPLES / "lizard.toml"),
                             ("genome", "skeleton"))["skeleton"]
    assert mouth_bones(skeleton) == []


@pytest.mark.parametrize("leg_type", ["mammal", "insect"])
def test_when_a_body_plan_stands_then_every_foot_meets_the_ground_on_a_sole(leg_type):
    # two spheres of each foot rest on the ground a foot's radius apart: a sole, not a ball
    # (insect feet were one ball on a stick)
    from bestiary.genome.bodyplan import joint_heights

    rows = expand_bodyplan({"format": "bodyplan", "name": "walker", "leg_pairs": 3,
                            "leg_type": leg_type})
    heights = joint_heights(rows)
    by_name = {row["name"]: row for row in rows}
    for pair in (1, 2, 3):
        feet = [name for name in by_name
                if name.startswith(f"leg{pair}_") and "foot" in by_name[name]["roles"]]
        resting = [name for name in feet
                   if abs(heights[name] - by_name[name]["radius"]) < 1e-3 * by_name[name]["radius"]]
        assert len(resting) >= 2, (pair, feet)
        reach = np.linalg.norm(by_name[resting[-1]]["offset"])
        assert reach >= 0.5 * by_name[resting[0]]["radius"]


def _arm_gaps(skeleton, world_positions: np.ndarray) -> float:
    """The least gap (metres) between the arm bones (shoulder to wrist; not hands and claws)
    of neighbouring arm pairs on one side, as round cones of the joints' radii, over the
    frames world_positions (f, J, 3)."""
    names, parents, radii = skeleton.names, skeleton.parents, skeleton.radii
    limb = {"arm"}
    owner = {}
    for j, roles in enumerate(skeleton.roles):
        if limb & set(roles):
            p = parents[j]
            owner[j] = owner[p] if p in owner else names[j]     # the arm's shoulder
    t = np.linspace(0.0, 1.0, 5)
    worst = np.inf
    for pair in range(1, 4):
        for side in "LR":
            near = [[j for j, o in owner.items() if o == f"arm{k}_shoulder_{side}"]
                    for k in (pair, pair + 1)]
            bones = [[(j if parents[j] not in owner else parents[j], j) for j in arm]
                     for arm in near]
            if not all(bones):
                continue
            spheres = []
            for arm in bones:
                a, b = (np.array([bone[k] for bone in arm]) for k in (0, 1))
                centres = (world_positions[:, a, None] * (1 - t[:, None])
                           + world_positions[:, b, None] * t[:, None]).reshape(
                    len(world_positions), -1, 3)
                spheres.append((centres, (radii[a, None] * (1 - t) + radii[b, None] * t)
                                .ravel()))
            (pa, ra), (pb, rb) = spheres
            gap = np.linalg.norm(pa[:, :, None] - pb[:, None], axis=-1) - (ra[:, None] + rb)
            worst = min(worst, float(gap.min()))
    return worst


def test_when_a_body_plan_has_arm_pairs_then_neighbouring_arms_keep_apart_in_every_clip():
    # before, neighbouring shoulders touched (0.0001 sections apart) and each forearm
    # reached the elbow of the pair ahead: every swing of the run pressed one into the other
    # (20 of the first 40 random plans). Hands still lie on the wrist ahead (issue 21)
    doc = {"format": "bodyplan", "name": "ape", "leg_pairs": 1, "arm_pairs": 4,
           "leg_type": "mammal", "torso_length": 3}
    art = run_artifacts(check_genome(doc, "<test>"), ("genome", "skeleton", "animate"))
    skeleton, section = art["skeleton"], 0.1 * doc.get("scale", 1.0)
    assert _arm_gaps(skeleton, skeleton.positions[None]) >= 0.1 * section    # at rest
    for clip in art["animations"]:                                            # run, idle
        assert _arm_gaps(skeleton, clip.world_positions) > 0.0, clip.name


@pytest.mark.parametrize("total", [1, 2, 7])
@pytest.mark.parametrize("sections", [2, 3, 4, 5, 8, 9, 20])
def test_when_a_monkey_tail_curls_then_the_curl_stays_behind_its_root(sections, total):
    # before, every curl was the same 8.4-section loop: a 2-section tail came 2 sections
    # forward of its root, through the rump and the thighs
    from bestiary.genome.bodyplan import CURL_BEHIND

    for n in range(total):
        points = tail_points(n, total, sections, "monkey")
        assert points[:, 2].max() <= -CURL_BEHIND + 1e-9


def test_when_random_monkey_tails_curl_then_no_curl_comes_down_onto_its_own_tail():
    # before, the loop's end came down onto the tail's own straight run: the evolution
    # gate found joints of one tail in each other on 75 of 162 curled random plans
    rng = np.random.default_rng(1)
    curled = 0
    for i in range(200):
        doc = random_bodyplan(rng, f"r{i}")
        if doc["tail_type"] == "monkey" and doc["tails"] and doc["tail_length"] >= 2:
            curled += 1
            reasons = gate(expand_bodyplan(doc), GateConfig()).reasons
            assert not [r for r in reasons if "tail" in r and "interpenetrate" in r], reasons
    assert curled > 20


@pytest.mark.parametrize("plan", [
    {"arm_pairs": 2, "leg_pairs": 2, "leg_type": "mammal", "torso_length": 4},
    {"arm_pairs": 1, "leg_pairs": 1, "leg_type": "mammal", "torso_length": 0},
    {"heads": 4, "leg_pairs": 2, "leg_type": "insect", "torso_length": 2},
])
def test_when_arms_or_a_fan_of_necks_lead_then_the_front_legs_hang_front_gap_behind(plan):
    # before, the front legs hung one spine step (1.2 sections) behind the last shoulder
    # or under the necks' fan: thigh and upper arm (or neck) met at rest or in the run
    from bestiary.genome.bodyplan import FRONT_GAP, body_z

    rows = expand_bodyplan({"format": "bodyplan", "name": "front", **plan})
    z, _ = body_z(rows)
    parent = {row["name"]: row.get("parent") for row in rows}
    section = rows[0]["radius"] / 1.1
    ahead = [parent[name] for name in parent if name.endswith("_shoulder")] or \
        [parent[name] for name in parent if name.startswith("neck") and name.endswith("_1")]
    hip = parent["leg1_hip"]
    assert min(z[a] for a in ahead) - z[hip] >= FRONT_GAP * section - 1e-9


def test_when_random_body_plans_are_grown_then_their_chains_keep_apart_at_rest():
    # before: 20 of the first 100 had two chains in each other (rear shoulders on insect
    # thighs, necks' fans on the front legs, monkey curls on each other and on the rump)
    from bestiary.geometry.clearance import chain_overlap

    rng = np.random.default_rng(1)
    for i in range(60):
        doc = random_bodyplan(rng, f"r{i}")
        depth, roles = chain_overlap(_skeleton(doc), 0.1 * doc["scale"])
        assert depth <= 0.0, (i, roles, depth)


@pytest.mark.parametrize("plan", [
    # random plans 470 and 632 of seed 1: four arm pairs and a fan of four or five necks on
    # one or two insect leg pairs put the centre of mass among the shoulders; the legs
    # stood only right behind the last shoulder, its thigh in the upper arm (0.065 sections)
    body_plan(4, 2, 1, 4, 10, 3, 0, "insect", "horse", 1.273),
    body_plan(5, 4, 2, 4, 8, 5, 0, "insect", "dog", 0.705),
])
def test_when_a_heavy_front_needs_the_legs_under_the_arms_then_the_torso_grows(plan):
    from bestiary.genome.bodyplan import FRONT_GAP, body_z
    from bestiary.geometry.balance import bone_centre_of_mass, soles, support_depth
    from bestiary.geometry.clearance import chain_overlap

    doc = plan
    rows = expand_bodyplan(doc)
    z, _ = body_z(rows)
    parent = {row["name"]: row.get("parent") for row in rows}
    section = rows[0]["radius"] / 1.1
    last_shoulder = min(z[parent[name]] for name in parent if name.endswith("_shoulder"))
    assert last_shoulder - z[parent["leg1_hip"]] >= FRONT_GAP * section - 1e-9
    assert sum(1 for name in parent if name.startswith("spine")) > plan["torso_length"]
    skel = _skeleton(doc)
    assert chain_overlap(skel, section)[0] <= 0.0
    need = 0.02 * np.ptp(skel.positions[:, 2]) if plan["leg_pairs"] > 1 else \
        0.25 * min(skel.radii[j] for j, r in enumerate(skel.roles) if "foot" in r)
    assert support_depth(soles(skel), bone_centre_of_mass(skel)[[0, 2]]) >= need


@pytest.mark.parametrize("plan", [
    # random plans 12 and 20 of seed 1 and a small centaur: in the run, the crouch lowered
    # the arms onto knees coming up and forward in the swing (0.52 and 0.58 sections deep)
    {"heads": 5, "tails": 6, "leg_pairs": 2, "arm_pairs": 2, "neck_length": 12,
     "torso_length": 18, "tail_length": 0, "leg_type": "mammal", "tail_type": "monkey",
     "scale": 1.519},
    {"heads": 3, "tails": 3, "leg_pairs": 4, "arm_pairs": 3, "neck_length": 15,
     "torso_length": 12, "tail_length": 7, "leg_type": "mammal", "tail_type": "dog",
     "scale": 0.968},
    {"heads": 1, "tails": 1, "leg_pairs": 2, "arm_pairs": 1, "neck_length": 3,
     "torso_length": 4, "tail_length": 5, "leg_type": "mammal", "tail_type": "dog"},
    # random plans 10, 14 and 31 of seed 1: the knee came up under the rear shoulder itself,
    # which no raise of the arms moves (0.07, 0.24 and 0.22 sections deep)
    {"heads": 2, "tails": 7, "leg_pairs": 1, "arm_pairs": 4, "neck_length": 13,
     "torso_length": 5, "tail_length": 15, "leg_type": "mammal", "tail_type": "cat",
     "scale": 0.882},
    {"heads": 5, "tails": 2, "leg_pairs": 1, "arm_pairs": 3, "neck_length": 17,
     "torso_length": 9, "tail_length": 3, "leg_type": "mammal", "tail_type": "dog",
     "scale": 0.917},
])
def test_when_a_creature_with_arms_runs_then_its_arms_keep_out_of_its_legs(plan):
    from bestiary.geometry.clearance import chain_samples, depth_between

    doc = {"format": "bodyplan", "name": "runner", **plan}
    art = run_artifacts(check_genome(doc, "<test>"), ("genome", "skeleton", "animate"))
    skeleton, section = art["skeleton"], 0.1 * doc.get("scale", 1.0)
    samples = chain_samples(skeleton)
    for clip in art["animations"]:                                            # run, idle
        depth, _, _ = depth_between(samples, clip.world_positions, samples.role == "arm",
                                    samples.role == "leg")
        assert depth <= 0.0, (clip.name, depth / section)


def test_when_a_tail_is_one_section_then_it_still_wags_in_the_idle():
    # before, a one-section tail was one joint: the idle's sway turns a joint's children,
    # so it had none to turn (4 stub tails of a random plan moved 13 % of their reach)
    doc = {"format": "bodyplan", "name": "stub", "tails": 4, "tail_length": 1,
           "tail_type": "monkey", "leg_pairs": 3, "torso_length": 13}
    art = run_artifacts(check_genome(doc, "<test>"), ("genome", "skeleton", "animate"))
    skeleton = art["skeleton"]
    idle = next(clip for clip in art["animations"] if clip.name == "idle")
    for n in range(1, 5):
        tail = [j for j, name in enumerate(skeleton.names) if name.startswith(f"tail{n}_")]
        assert len(tail) == 2
        base = skeleton.positions[skeleton.parents[tail[0]]]
        reach = np.linalg.norm(skeleton.positions[tail] - base, axis=1).max()
        moved = np.linalg.norm(np.ptp(idle.world_positions[:, tail], axis=0), axis=1).max()
        assert moved >= 0.15 * reach, (n, moved / reach)


# --- the body-plan prior (issue 41) ----------------------------------------------------------
def _prior_plans(count: int, seed: int = 3, archetype=None):
    from bestiary.genome.prior import load_prior, random_plan

    prior = load_prior()
    rng = np.random.default_rng(seed)
    return [random_plan(rng, f"p{i}", prior, archetype) for i in range(count)]


def test_when_random_plans_come_from_the_prior_then_at_least_95_percent_read_as_animals():
    # Parsley's uniform ranges (what `random` drew before): 18 of 200 pass
    from bestiary.genome.prior import plausibility

    plans = _prior_plans(120)
    passed = [plausibility(expand_bodyplan(doc))["plausible"] for doc in plans]
    assert sum(passed) >= 0.95 * len(plans)
    rng = np.random.default_rng(3)
    wild = [plausibility(expand_bodyplan(random_bodyplan(rng, f"w{i}")))["plausible"]
            for i in range(120)]
    assert sum(wild) < 0.3 * len(wild)


def test_when_wild_then_the_plans_are_parsleys_draws_unchanged():
    from bestiary.genome.prior import load_prior, random_plan

    prior = load_prior()
    a, b = np.random.default_rng(9), np.random.default_rng(9)
    for i in range(20):
        assert random_plan(a, f"r{i}", prior, wild=True) == random_bodyplan(b, f"r{i}")


@pytest.mark.parametrize("archetype", ["cat", "dog", "deer", "bear", "reptile", "theropod",
                                       "bird", "insect", "arachnid", "arthropod", "serpent",
                                       "centaur", "hydra"])
def test_when_an_archetype_is_drawn_then_it_passes_the_gates_and_reads_as_its_kind(archetype):
    from bestiary.genome.prior import plausibility

    for doc in _prior_plans(3, seed=5, archetype=archetype):
        check_genome(doc, "<test>")
        rows = expand_bodyplan(doc)
        verdict = gate(rows, GateConfig())          # stands, no parts fused, symmetric
        assert verdict.accepted, verdict.reasons
        measures = plausibility(rows)
        assert measures["plausible"], measures
        legs = sum(1 for r in rows if r["name"].endswith("_hip"))
        assert legs == {"insect": 3, "arachnid": 4, "serpent": 0, "theropod": 1,
                        "bird": 1}.get(archetype, legs)
        if archetype == "arthropod":
            assert legs >= 5
        elif archetype not in ("insect", "arachnid", "serpent", "theropod", "bird"):
            assert legs == 2


def test_when_a_quadruped_is_drawn_then_its_torso_has_chest_waist_and_haunch():
    for doc in _prior_plans(4, seed=2, archetype="dog"):
        rows = {r["name"]: r for r in expand_bodyplan(doc)}
        spine = [rows["pelvis"]] + [rows[n] for n in sorted(rows) if n.startswith("spine")] \
            + [rows["chest"]]
        radii = np.array([r["radius"] for r in spine])
        waist = radii[1:-1].min()
        assert radii[-1] >= 1.15 * waist and radii[0] >= 1.05 * waist   # chest, haunch
        hip, knee, ankle = (rows[f"leg1_{j}"]["radius"] for j in ("hip", "knee", "ankle"))
        assert hip / ankle >= 1.8 and hip > knee > 0.9 * ankle
        assert radii.max() >= 1.8 * hip
        neck = [rows[n]["radius"] for n in sorted(rows) if n.startswith("neck1_")]
        assert neck == sorted(neck, reverse=True)               # tapering to the head
        tail = [rows[f"tail1_{k}"]["radius"] for k in range(1, 99) if f"tail1_{k}" in rows]
        assert tail[-1] <= 0.35 * tail[0]


def test_when_legs_are_long_then_necks_are_long_too():
    plans = _prior_plans(60, seed=4, archetype="deer")
    legs = [doc["leg_length"] / (doc["torso_length"] + 1) for doc in plans]
    necks = [doc["neck_length"] / (doc["torso_length"] + 1) for doc in plans]
    assert np.corrcoef(legs, necks)[0, 1] > 0.3


def test_when_the_prior_file_is_bad_then_every_problem_names_its_key(tmp_path):
    from bestiary.errors import ConfigError
    from bestiary.genome.prior import load_prior

    bad = tmp_path / "prior.toml"
    bad.write_text('[random]\nprior = "zoo"\n[archetypes.x]\nweight = 1.0\n')
    with pytest.raises(ConfigError) as caught:
        load_prior(bad)
    text = "\n".join(caught.value.problems)
    assert "$.random.prior" in text and "$.archetypes.x" in text and str(bad) in text


def test_when_a_mammal_has_ears_then_they_stand_on_the_cranium_and_the_eyes_still_look_ahead():
    from bestiary.geometry.eyes import head_frame

    doc = _prior_plans(1, seed=6, archetype="cat")[0]
    assert doc["ears"] == "pointed"
    skeleton = _skeleton(doc)
    names = list(skeleton.names)
    head, snout = names.index("head1"), names.index("snout1")
    for side, sign in (("_L", 1), ("_R", -1)):
        tip = skeleton.positions[names.index(f"ear1_tip{side}")] - skeleton.positions[head]
        assert tip[1] > skeleton.radii[head] and sign * tip[0] > 0      # up, out to its side
    forward = head_frame(skeleton, head)[0]
    along = skeleton.positions[snout] - skeleton.positions[head]
    assert forward @ (along / np.linalg.norm(along)) > 0.999      # the ears do not tilt it


@pytest.mark.parametrize("archetype", ["cat", "dog", "deer", "bear"])
def test_a_head_with_ears_has_a_brow_that_hoods_its_eyes_and_leaves_their_sight_clear(
        archetype):
    """Issue 41: eyes sat on the skin as balls, with no brow and no socket. A mammal's head
    gets a brow ridge over each eye: its sphere overlaps the top of the eyeball (the skin
    hoods it) and keeps off the eye's line of sight, along which eyes.place_eyes sets the
    eye on the skin (a brow on that ray would push the eye out onto the ridge)."""
    from bestiary.genome.prior import load_prior, random_plan
    from bestiary.geometry.eyes import EYE_DIRECTION, SHOWS, head_frame
    from bestiary.stages.eyes import EyesConfig

    eared = 0
    for k in range(3):
        doc = random_plan(np.random.default_rng(k), f"{archetype}{k}", load_prior(),
                          archetype=archetype)
        if doc.get("ears", "none") == "none":
            continue
        eared += 1
        skeleton = _skeleton(doc)
        names = list(skeleton.names)
        head = names.index("head1")
        centre, radius = skeleton.positions[head], float(skeleton.radii[head])
        forward, up, left = head_frame(skeleton, head)
        eye_radius = EyesConfig().size * radius
        for side, sign in (("L", 1.0), ("R", -1.0)):
            brow = names.index(f"brow1_{side}")
            assert "head" in skeleton.roles[brow]
            a, b, c = EYE_DIRECTION
            gaze = a * forward + b * up + sign * c * left
            gaze /= np.linalg.norm(gaze)
            eye = centre + gaze * (radius - (1.0 - SHOWS) * eye_radius)
            to_brow = skeleton.positions[brow] - centre
            # the line of sight (out to the eye's front) passes outside the brow's sphere
            along = np.clip(to_brow @ gaze, 0.0, radius + SHOWS * eye_radius)
            miss = np.linalg.norm(to_brow - along * gaze)
            assert miss > skeleton.radii[brow], (doc["name"], side)
            # and the brow reaches over the eyeball
            gap = np.linalg.norm(skeleton.positions[brow] - eye)
            assert gap < skeleton.radii[brow] + eye_radius, (doc["name"], side)
            assert skeleton.positions[brow][1] > eye[1]             # above it
    assert eared


@pytest.mark.parametrize("archetype", ["insect", "arthropod"])
def test_an_insects_head_has_antennae_forward_and_up_and_no_brow_and_its_skin_is_sound(
        archetype):
    """A blind review read seed 7777's insects as "a shiny plastic toy caterpillar": a
    capsule head with no antennae. Insects and arthropods get a pair of antennae (ears =
    "antennae"): thin rods from the top of the head, reaching forward and up, with no
    mammal's brow; the implicit skin stays one sound closed surface with them."""
    from bestiary.genome.prior import load_prior, random_plan
    from bestiary.geometry.mesh_checks import check_mesh

    doc = random_plan(np.random.default_rng(3), archetype, load_prior(), archetype=archetype)
    assert doc["ears"] == "antennae"
    art = run_artifacts(check_genome(doc, "<test>"), ("genome", "skeleton", "mesh"))
    skeleton, mesh = art["skeleton"], art["mesh"]
    names = list(skeleton.names)
    head = skeleton.positions[names.index("head1")]
    head_radius = float(skeleton.radii[names.index("head1")])
    assert not any(name.startswith("brow") for name in names)
    for side in ("L", "R"):
        tip = skeleton.positions[names.index(f"ear1_tip_{side}")]
        reach = tip - head
        assert reach[1] > 1.2 * head_radius and reach[2] > 1.2 * head_radius   # up, ahead
        assert skeleton.radii[names.index(f"ear1_tip_{side}")] < 0.15 * head_radius
    report = check_mesh(mesh.points, mesh.face_counts, mesh.face_indices)
    assert report.sound and report.components == 1 and report.genus == 0, report.problems()


@pytest.mark.parametrize("archetype", ["dog", "deer", "bear", "theropod", "cat"])
def test_a_long_face_tapers_to_a_nose_ahead_of_its_snout(archetype):
    """Two blind reviews: "the same round frog head on every kind", a dome with a bulb in
    front. A muzzle reaching LONG_MUZZLE or more (dogs, deer, theropods, most bears) tapers
    to a smaller nose ahead of and a little below the snout; a cat's short face gets a nose
    pad and two whisker pads instead (the third review: "a flat toad face, no nose")."""
    from bestiary.genome.bodyplan import LONG_MUZZLE
    from bestiary.genome.prior import load_prior, random_plan

    for k in range(3):
        doc = random_plan(np.random.default_rng(k), f"{archetype}{k}", load_prior(),
                          archetype=archetype)
        skeleton = _skeleton(doc)
        names = list(skeleton.names)
        if doc["muzzle"] < LONG_MUZZLE:
            # a short face: a nose pad on the snout's front and whisker pads either side
            snout, nose = names.index("snout1"), names.index("nose1")
            assert skeleton.parents[nose] == snout
            assert skeleton.radii[nose] < 0.5 * skeleton.radii[snout]
            left, right = names.index("whisker1_L"), names.index("whisker1_R")
            assert skeleton.positions[left][0] > 0 > skeleton.positions[right][0]
            continue
        snout, nose = names.index("snout1"), names.index("nose1")
        head = names.index("head1")
        forward = skeleton.positions[snout] - skeleton.positions[head]
        ahead = (skeleton.positions[nose] - skeleton.positions[snout]) @ forward
        assert ahead > 0 and skeleton.radii[nose] < skeleton.radii[snout]
        assert skeleton.positions[nose][1] <= skeleton.positions[snout][1]
        assert skeleton.parents[nose] == snout


def _head_box(skeleton, head: str = "head1") -> np.ndarray:
    """(3,) width, height and length (x, y, z) of the spheres of a head and its parts."""
    from bestiary.geometry.leg_ik import subtrees

    inside = subtrees(skeleton.parents, [list(skeleton.names).index(head)])
    points, radii = skeleton.positions[inside], skeleton.radii[inside][:, None]
    return (points + radii).max(axis=0) - (points - radii).min(axis=0)


@pytest.mark.parametrize("archetype, skull", [("reptile", "wedge"), ("serpent", "wedge"),
                                              ("theropod", "wedge"), ("bird", "beak"),
                                              ("insect", "mandibles"),
                                              ("arachnid", "mandibles")])
def test_each_kind_of_animal_has_its_own_skull(archetype, skull):
    """A blind review of seed 7777: "the same round frog head on every kind", a snake with a
    dog's dome, insects with a mammal's face. The archetypes name their skull (anatomy.SKULLS):
    a reptile's or a serpent's head is a low wedge, wider than tall and long; a bird's ends
    in a beak tapering to a point; an arthropod's has a pair of mandibles reaching down and
    in ahead of its face. Mammals keep a dome no wider than it is tall."""
    from bestiary.genome.prior import load_prior, random_plan

    for k in range(3):
        doc = random_plan(np.random.default_rng(k), f"{archetype}{k}", load_prior(),
                          archetype=archetype)
        assert doc["skull"] == skull
        skeleton = _skeleton(doc)
        names = list(skeleton.names)
        at = {name: skeleton.positions[names.index(name)] for name in names}
        radius = {name: float(skeleton.radii[names.index(name)]) for name in names}
        width, height, length = _head_box(skeleton)
        if skull == "wedge":
            assert width > 1.15 * height and length > 1.5 * height, (width, height, length)
        elif skull == "beak":
            tip = at["nose1"] - at["head1"]
            assert radius["nose1"] < 0.15 * radius["head1"]                 # a point
            assert tip[2] > 1.8 * radius["head1"]      # well ahead of the cranium
        else:
            bases = at["mandible1_L"] - at["mandible1_R"]
            tips = at["mandible1_tip_L"] - at["mandible1_tip_R"]
            assert abs(tips[0]) < abs(bases[0])                            # closing in
            assert at["mandible1_tip_L"][2] > at["mandible1_L"][2] > at["head1"][2]
            assert at["mandible1_tip_L"][1] < at["mandible1_L"][1] < at["head1"][1]   # down
    for mammal in ("cat", "dog", "bear"):
        doc = random_plan(np.random.default_rng(0), mammal, load_prior(), archetype=mammal)
        width, height, _ = _head_box(_skeleton(doc))
        assert doc["skull"] == "mammal" and width <= height


@pytest.mark.parametrize("archetype", ["insect", "arachnid"])
def test_an_insects_tail_is_an_abdomen_behind_a_narrow_waist(archetype):
    """A blind review of seed 5150's insects: "a smooth capsule with painted stripes, no split
    into head, thorax and abdomen", a caterpillar. An insect's or a spider's tail is its
    abdomen: it leaves the thorax by a petiole under half its widest radius, swells to well
    over the thorax's width and tapers to its tip."""
    for k in range(4):
        doc = _prior_plans(4, seed=11, archetype=archetype)[k]
        skeleton = _skeleton(doc)
        names = list(skeleton.names)
        tail = [skeleton.radii[names.index(f"tail1_{j + 1}")]
                for j in range(sum(n.startswith("tail1_") for n in names))]
        thorax = max(r for r, roles in zip(skeleton.radii, skeleton.roles, strict=True)
                     if "spine" in roles)
        assert len(tail) >= 3, doc["tail_length"]
        widest = int(np.argmax(tail))
        assert 0 < widest < len(tail) - 1
        assert tail[0] < 0.5 * tail[widest] and tail[-1] < 0.5 * tail[widest]
        assert tail[widest] > 1.15 * thorax, (tail, thorax)


def test_a_reptile_sprawls_with_its_feet_planted_wide_and_its_belly_low():
    """The third blind review: the lizards "stand on straight mammal-style legs under the
    body, belly high; they should sprawl, elbows out". A reptile's upper limb runs level out
    to the side (the knee at the hip's height), its foot lands wider of the hip than the
    hip is high, and its belly hangs at most one and a half body radii over the ground
    (about two before)."""
    for doc in _prior_plans(4, seed=13, archetype="reptile"):
        skeleton = _skeleton(doc)
        names = list(skeleton.names)
        at = {name: skeleton.positions[names.index(name)] for name in names}
        for pair in range(doc["leg_pairs"]):
            hip, knee = at[f"leg{pair + 1}_hip_L"], at[f"leg{pair + 1}_knee_L"]
            foot = at[f"leg{pair + 1}_foot_L"]
            assert abs(knee[1] - hip[1]) < 0.1 * hip[1]
            assert foot[0] - hip[0] > hip[1], (foot, hip)
        spine = [j for j, roles in enumerate(skeleton.roles) if "spine" in roles]
        belly = skeleton.positions[spine, 1] - skeleton.radii[spine]
        assert belly.min() <= 1.5 * skeleton.radii[spine].max(), belly.min()


def test_a_many_headed_beasts_necks_splay_into_a_v():
    """Two blind reviews read the hydra's two heads, side by side on necks 29 degrees out, as
    "a second head growing out of the shoulder". An anatomical fan of necks splays wider
    and rises more steeply (bodyplan.FAN_SPREAD, FAN_RISE): the outer heads lie 45 degrees or
    more to the side of the chest (38 for two heads, 48 for three, before), so they read as
    several from the front and the 3/4 view. Parsley's plans keep their fan."""
    for doc in [_prior_plans(1, seed=seed, archetype="hydra")[0] for seed in (17, 18)]:
        skeleton = _skeleton(doc)
        names = list(skeleton.names)
        heads = [n for n in names if n.startswith("head")]
        assert len(heads) == doc["heads"] >= 2
        chest = skeleton.positions[skeleton.parents[names.index("neck1_1")]]
        for head in (heads[0], heads[-1]):
            reach = skeleton.positions[names.index(head)] - chest
            assert math.degrees(math.atan2(abs(reach[0]), reach[2])) >= 45.0, (head, reach)
            # and rising, a crown over the chest (26-35 degrees up at first; 39-48 with the
            # fan splayed 2.0 wide, whose near neck of three still read as "a head on the
            # shoulder" in two blind reviews' 3/4 views)
            rise = math.degrees(math.atan2(reach[1], math.hypot(reach[0], reach[2])))
            assert rise >= 48.0, (head, rise)


@pytest.mark.parametrize("archetype, rise", [("deer", 52), ("dog", 40), ("cat", 36),
                                             ("reptile", 16)])
def test_a_lone_neck_rises_at_its_archetypes_angle(archetype, rise):
    """Every lone neck rose 24 degrees: a deer's head hung level with its back, where a
    deer's, a dog's or a cat's is carried over its shoulders (the art direction's first
    read of a quadruped); a lizard's is carried lower."""

    def head_angle(doc):
        """Degrees over level from the chest to the head (over the neck, if any)."""
        skel = run_artifacts(check_genome(doc, "<test>"), ("genome", "skeleton"))["skeleton"]
        names = list(skel.names)
        d = skel.positions[names.index("head1")] - skel.positions[names.index("chest")]
        return math.degrees(math.atan2(d[1], math.hypot(d[0], d[2])))

    for doc in _prior_plans(3, seed=11, archetype=archetype):
        assert doc["neck_rise"] == rise
        before = head_angle({k: v for k, v in doc.items() if k != "neck_rise"})
        change = head_angle(doc) - before
        # the chest-to-head line turns with the neck, less the first step's rise from the
        # chest, which stays
        assert change * np.sign(rise - 24) >= 0.5 * abs(rise - 24), (doc["name"], change)
