"""Rig and run cycle: weights, gaits, planted feet, looping, deformation and the USD layout,
on a biped, a quadruped, a hexapod, an octopod and a legless creature."""

import dataclasses

import numpy as np
import pytest
from conftest import DATA, TEST_SIZE, TRICKY_DIR, body_plan
from pxr import Gf, Sdf, Usd, UsdGeom, UsdSkel

from bestiary.genome.formats import check_genome, load_genome
from bestiary.geometry import motion
from bestiary.geometry.clearance import depth_between
from bestiary.geometry.mesh_checks import signed_volume
from bestiary.geometry.motion.idle import idle_cycle
from bestiary.geometry.motion.run import body_speed
from bestiary.runner import load_pipeline_config, run_artifacts, run_iter
from bestiary.validators import check_file

BODIES = {
    "biped": {"format": "bodyplan", "name": "biped", "leg_pairs": 1, "arm_pairs": 1,
              "heads": 1, "tails": 0},
    "quadruped": {"format": "bodyplan", "name": "quadruped", "leg_pairs": 2, "heads": 1,
                  "tails": 1},
    "hexapod": {"format": "bodyplan", "name": "hexapod", "leg_pairs": 3, "leg_type": "insect",
                "heads": 1, "tails": 1},
    "octopod": {"format": "bodyplan", "name": "octopod", "leg_pairs": 4, "leg_type": "insect",
                "heads": 1, "tails": 0},
    "legless": None,
}
GAIT = {"biped": "biped", "quadruped": "gallop", "hexapod": "tripod", "octopod": "metachronal",
        "legless": "undulate"}
# a smaller skin and small coats keep the five builds quick; the rig and animation do not
# depend on them
FAST = ["mesh.triangle_budget=5000", "smooth.lod_budgets=[2000]", "uv.resolution=128",
        "texture.resolution=128"]


def genome_of(kind):
    doc = BODIES[kind]
    return load_genome(DATA / "genomes" / "legless.toml") if doc is None else \
        check_genome(doc, f"<{kind}>")


@pytest.fixture(scope="module", params=list(BODIES))
def creature(request, tmp_path_factory):
    kind = request.param
    genome = genome_of(kind)
    out = tmp_path_factory.mktemp(kind)
    list(run_iter(genome, load_pipeline_config(None, FAST), out))
    art = run_artifacts(genome, ("genome", "skeleton", "animate"), FAST)
    stage = Usd.Stage.Open(str(out / "creatures" / genome.name / f"{genome.name}.usda"))
    return kind, genome, stage, art


def skel_query(stage):
    root = UsdSkel.Root(stage.GetDefaultPrim())
    cache = UsdSkel.Cache()
    cache.Populate(root, Usd.TraverseInstanceProxies())
    bindings = cache.ComputeSkelBindings(root, Usd.TraverseInstanceProxies())
    assert len(bindings) == 1
    return cache.GetSkelQuery(bindings[0].GetSkeleton()), bindings[0]


def test_gait_follows_the_leg_count(creature):
    kind, _, stage, art = creature
    run = art["animations"][0]
    assert run.gait == GAIT[kind]
    anim = UsdSkel.Animation(stage.GetPrimAtPath(f"/{stage.GetDefaultPrim().GetName()}/Anim"))
    data = anim.GetPrim().GetCustomDataByKey("bestiary")
    assert data["gait"] == GAIT[kind] and data["cycleFrames"] == run.cycle_frames
    assert data["rootMotionPerCycle"][2] == pytest.approx(run.root_motion[2]) and \
        run.root_motion[2] > 0


def test_planted_feet_slide_less_than_1_percent_of_the_stride(creature):
    kind, _, stage, art = creature
    run = art["animations"][0]
    query, _ = skel_query(stage)
    order = [p.split("/")[-1] for p in query.GetJointOrder()]
    stride = run.root_motion[2]
    worst = 0.0
    for foot, planted in run.stance.items():
        joint = order.index(art["skeleton"].names[foot])
        world = []
        for f in range(run.n_frames):
            xf = query.ComputeJointSkelTransforms(Usd.TimeCode(1 + f))[joint]
            # the world stage moves the creature by the root motion; planted feet stay put
            world.append(np.array(xf.ExtractTranslation()) + run.root_motion * f / run.cycle_frames)
        world = np.array(world)
        frames = np.flatnonzero(planted)
        for run_of in np.split(frames, np.flatnonzero(np.diff(frames) > 1) + 1):
            if len(run_of) > 1:
                worst = max(worst, float(np.linalg.norm(world[run_of] - world[run_of[0]],
                                                        axis=1).max()))
        assert world[planted, 1].min() > 0.0          # feet stay above the ground ...
        assert world[planted, 1].max() == pytest.approx(art["skeleton"].positions[foot][1],
                                                         abs=1e-4)  # ... resting on it
    assert kind == "legless" or worst < 0.01 * stride, (worst, stride)


def test_the_cycle_loops_exactly(creature):
    _, _, stage, art = creature
    run = art["animations"][0]
    query, _ = skel_query(stage)
    anim = query.GetAnimQuery()
    first = np.array(anim.ComputeJointLocalTransforms(Usd.TimeCode(1)))
    # the authored range is whole cycles: the frame after one cycle is the first again
    again = np.array(anim.ComputeJointLocalTransforms(Usd.TimeCode(1 + run.cycle_frames)))
    assert run.n_frames % run.cycle_frames == 0 and run.n_frames >= 2 * run.cycle_frames
    assert np.abs(first - again).max() < 1e-5


def test_animation_layout_follows_the_conventions(creature):
    _, genome, stage, art = creature
    root = stage.GetDefaultPrim()
    skel = UsdSkel.Skeleton(root.GetChild("Skel"))
    frames = art["animations"][0].n_frames
    assert (stage.GetStartTimeCode(), stage.GetEndTimeCode()) == (1, frames)
    assert stage.GetTimeCodesPerSecond() == stage.GetFramesPerSecond() == 24
    clips = root.GetVariantSets().GetVariantSet("animation")
    # a legless head already lies on the ground: it has nothing to graze down to
    grazes = creature[0] != "legless"
    assert sorted(clips.GetVariantNames()) == ["graze"] * grazes + ["idle", "run", "walk"]
    for clip in ("Anim", "Walk", "Idle", "Graze")[:3 + grazes]:
        anim = UsdSkel.Animation(root.GetChild(clip))
        assert list(anim.GetJointsAttr().Get()) == list(skel.GetJointsAttr().Get())
        for attr in (anim.GetTranslationsAttr(), anim.GetRotationsAttr(),
                     anim.GetScalesAttr()):
            assert attr.GetTimeSamples() == list(range(1, frames + 1))
            assert len(attr.Get(1)) == len(skel.GetJointsAttr().Get())
    binding = UsdSkel.BindingAPI(root)
    assert binding.GetAnimationSourceRel().GetTargets() == [root.GetPath().AppendChild("Anim")]
    assert not UsdSkel.BindingAPI(skel.GetPrim()).GetAnimationSourceRel().GetTargets()
    extent = UsdGeom.Boundable(root).GetExtentAttr()
    assert extent.GetTimeSamples() == list(range(1, frames + 1))
    # the extent is UsdSkel's own in each lod variant (issue 40: NVIDIA's ExtentsChecker)
    lods = root.GetVariantSets().GetVariantSet("lod")
    levels = lods.GetVariantNames() or [""]
    for level in levels:
        if level:
            lods.SetVariantSelection(level)
        for frame in (1, frames // 2):
            want = UsdGeom.Boundable.ComputeExtentFromPlugins(UsdGeom.Boundable(root),
                                                              Usd.TimeCode(frame))
            assert all(Gf.IsClose(w, h, 1e-5)
                       for w, h in zip(want, extent.Get(frame), strict=True)), (level, frame)
    if levels != [""]:
        lods.SetVariantSelection(levels[0])
    body = root.GetChild("Body")
    mesh_binding = UsdSkel.BindingAPI(body)
    assert mesh_binding.GetSkeletonRel().GetTargets() == [skel.GetPath()]
    assert mesh_binding.GetJointIndicesPrimvar().GetElementSize() == 4
    assert mesh_binding.GetJointIndicesPrimvar().GetInterpolation() == UsdGeom.Tokens.vertex
    assert mesh_binding.GetGeomBindTransformAttr().Get() == Gf.Matrix4d(1)


def test_the_idle_variant_plays_the_idle_with_its_own_extents(creature):
    _, _, stage, _ = creature
    root = stage.GetDefaultPrim()
    run_extent = UsdGeom.Boundable(root).GetExtentAttr().Get(10)
    root.GetVariantSets().GetVariantSet("animation").SetVariantSelection("idle")
    assert UsdSkel.BindingAPI(root).GetAnimationSourceRel().GetTargets() == \
        [root.GetPath().AppendChild("Idle")]
    idle_extent = UsdGeom.Boundable(root).GetExtentAttr().Get(10)
    assert idle_extent != run_extent
    root.GetVariantSets().GetVariantSet("animation").SetVariantSelection("run")


def test_the_graze_puts_the_head_down_by_the_ground_and_never_through_it(creature):
    """Issue 42: the idle had looking around, breathing and a weight shift, but no sniff or
    graze. The graze lowers each head as far as the neck (then a dip of the body) takes it,
    and crops there: posed skins from the published asset, the soles' height the floor."""
    from bestiary.usd.posed import posed_surfaces, select_variants

    kind, _, stage, art = creature
    skeleton = art["skeleton"]
    if kind == "legless":     # its head lies on the ground already: no graze
        assert [c.name for c in art["animations"]] == ["run", "walk", "idle"]
        return
    graze = next(c for c in art["animations"] if c.name == "graze")
    idle = next(c for c in art["animations"] if c.name == "idle")
    frames = list(range(1, graze.n_frames + 1, 6))

    def lowest(clip):     # (f,) the skins' lowest point on `frames`
        select_variants(stage, {"animation": clip})
        return np.array([min(float(s.points[:, 1].min()) for s in posed_surfaces(stage, t)
                             if s.points is not None and len(s.points)) for t in frames])

    # the skin's rest pose stands on the ground (its soles, or a legless belly): no clip
    # of standing sinks it (a legless idle used to seesaw its body 13 cm through the floor)
    floor = float(np.array(UsdGeom.Mesh(stage.GetDefaultPrim().GetChild("Body"))
                           .GetPointsAttr().Get())[:, 1].min())
    sink = 0.005 + 0.01 * motion.hip_height(skeleton, motion.find_legs(skeleton))
    for clip in ("idle", "graze"):
        assert lowest(clip).min() >= floor - sink, clip
    select_variants(stage, {"animation": "run"})
    heads = [j for j, r in enumerate(skeleton.roles) if "head" in r]
    ground = float((skeleton.positions[:, 1] - skeleton.radii).min())
    bottoms = skeleton.radii[heads]         # the heads' joints' spheres' lowest points
    rest = (skeleton.positions[heads, 1] - bottoms).min() - ground
    down = (graze.world_positions[:, heads, 1] - bottoms).min(axis=1) - ground   # (f,)
    # the head goes at least a third of the way down to the ground (a legless one's, which
    # rests there, stays within a few centimetres of it), and stays down (it crops; it does
    # not bob up and down the whole way every few seconds)
    assert down.max() <= max(0.67 * rest, 0.05), (kind, rest, down.max())
    assert np.ptp(down) <= max(0.25 * rest, 0.01)
    looked = (idle.world_positions[:, heads, 1] - bottoms).min(axis=1) - ground
    assert down.mean() <= looked.mean() + 1e-9
    # it crops and chews: the head and the jaw move
    moved = idle_motion(skeleton, graze)
    assert moved["head"] > IDLE_FLOOR, moved
    for leg in motion.find_legs(skeleton):          # on planted feet
        assert np.ptp(graze.world_positions[:, leg.foot], axis=0).max() < 1e-3
    wp = graze.world_positions                      # and it loops
    assert np.abs(wp[0] - wp[-1]).max() <= 1.5 * np.abs(np.diff(wp, axis=0)).max() + 1e-9


def test_the_graze_keeps_heads_and_necks_off_the_legs_and_chains_apart(random_clips):
    """No chain goes into another in the graze further than at rest or in the idle (a
    lowered neck swept into a wild plan's tail, 0.8 sections deep, before the reach was
    searched over the clip's own frames)."""
    from bestiary.geometry.clearance import chain_samples
    from bestiary.geometry.motion.idle import graze_cycle

    lowered = 0
    for doc, skel, legs, _run, idle in random_clips[:12]:
        graze = graze_cycle(skel, n_frames=idle.n_frames)
        if graze is None:           # no head it can lower
            continue
        samples = chain_samples(skel)
        every = np.ones(len(samples.t), dtype=bool)
        # the deepest chain into another (metres; -inf: apart) at rest, idle and grazing
        rest, idling, grazing = (depth_between(samples, frames, every, every, within=0.0)[0]
                                 for frames in (skel.positions[None], idle.world_positions,
                                                graze.world_positions))
        assert grazing <= max(rest, idling, 0.0) + 1e-6, doc["name"]
        heads = [j for j, r in enumerate(skel.roles) if "head" in r]
        lowered += graze.world_positions[:, heads, 1].min() < \
            idle.world_positions[:, heads, 1].min() - 0.05 * motion.hip_height(skel, legs)
    assert lowered >= 10


def test_weights_sum_to_one_with_at_most_four_influences(creature):
    _, _, stage, _ = creature
    _, binding = skel_query(stage)
    for target in binding.GetSkinningTargets():
        indices, weights = target.ComputeJointInfluences()
        k = target.GetNumInfluencesPerComponent()
        assert k <= 4
        w = np.array(weights).reshape(-1, k)
        assert np.abs(w.sum(axis=1) - 1.0).max() < 1e-5
        assert np.all(np.diff(w, axis=1) <= 1e-7)     # sorted, heaviest first


def test_skinning_keeps_volume_and_points_near_their_bones(creature):
    kind, _, shared, art = creature
    run = art["animations"][0]
    skel = art["skeleton"]
    stage = Usd.Stage.Open(shared.GetRootLayer().identifier)   # its own session layer
    root = stage.GetDefaultPrim()
    query, _ = skel_query(stage)
    joint_xf = {f: np.array(query.ComputeJointSkelTransforms(Usd.TimeCode(f)))
                for f in range(1, run.cycle_frames + 1)}
    body = UsdGeom.Mesh(root.GetChild("Body"))
    rest = np.array(body.GetPointsAttr().Get())
    tris = np.array(body.GetFaceVertexIndicesAttr().Get()).reshape(-1, 3)
    rest_volume = signed_volume(rest, tris)
    stage.SetEditTarget(stage.GetSessionLayer())   # bake into memory, never into the files
    assert UsdSkel.BakeSkinning(UsdSkel.Root(root), Gf.Interval(1, run.cycle_frames))
    indices = np.array(UsdSkel.BindingAPI(body).GetJointIndicesPrimvar().Get()).reshape(-1, 4)
    home = indices[:, 0]
    bone = np.linalg.norm(skel.positions - skel.positions[np.maximum(skel.parents, 0)], axis=1)
    bone = np.maximum(bone, skel.radii)   # the root: its own sphere
    bind = np.array(skel.bind_matrices())
    for frame in range(1, run.cycle_frames + 1):
        points = np.array(body.GetPointsAttr().Get(frame))
        change = signed_volume(points, tris) / rest_volume - 1.0
        assert abs(change) < 0.10, (kind, frame, change)
        # in its own joint's frame a point stays within that joint's bone length of rest
        skin = np.linalg.inv(bind) @ joint_xf[frame]                     # (j, 4, 4)
        inverse = np.linalg.inv(skin[home])
        local = np.einsum("ni,nij->nj", np.c_[points, np.ones(len(points))], inverse)[:, :3]
        drift = np.linalg.norm(local - rest, axis=1)
        assert np.all(drift <= bone[home] + 1e-6), (kind, frame, drift.max())


def test_built_animated_asset_validates_clean(creature):
    _, _, stage, _ = creature
    layer = Sdf.Layer.FindOrOpen(stage.GetRootLayer().identifier)
    assert check_file(layer.realPath) == []


# ---------------------------------------------------------------- kernels


def test_quadruped_gait_follows_the_froude_number():
    skel = run_artifacts(genome_of("quadruped"), ("genome", "skeleton"))["skeleton"]
    legs = motion.find_legs(skel)
    assert [motion.choose_gait(legs, "auto", fr) for fr in (0.3, 1.0, 3.0)] == \
        ["walk", "trot", "gallop"]
    phases = dict(zip([(leg.pair, leg.side) for leg in legs], motion.leg_phases(legs, "trot"),
                      strict=True))
    assert phases[(0, "L")] == phases[(1, "R")] != phases[(0, "R")] == phases[(1, "L")]


def test_tripod_moves_alternate_triangles():
    skel = run_artifacts(genome_of("hexapod"), ("genome", "skeleton"))["skeleton"]
    legs = motion.find_legs(skel)
    phase = dict(zip([(leg.pair, leg.side) for leg in legs], motion.leg_phases(legs, "tripod"),
                     strict=True))
    assert phase[(0, "L")] == phase[(1, "R")] == phase[(2, "L")]
    assert phase[(0, "R")] == phase[(1, "L")] == phase[(2, "R")] != phase[(0, "L")]


def test_stride_follows_hip_height_and_cycle_frames_can_be_set():
    skel = run_artifacts(genome_of("quadruped"), ("genome", "skeleton"))["skeleton"]
    auto = motion.run_cycle(skel)
    seed = motion.run_cycle(skel, motion.GaitParams(cycle_frames=15))
    h = motion.hip_height(skel, motion.find_legs(skel))
    assert auto.root_motion[2] <= 2.3 * h + 1e-9
    assert seed.cycle_frames == 15 and seed.n_frames % 15 == 0
    assert seed.speed == pytest.approx(seed.root_motion[2] * 24 / 15)


@pytest.fixture(scope="module")
def random_clips():
    """(doc, skeleton, legs, run, idle) of 30 random body plans with legs (Parsley's
    uniform ranges, the widest variety; BESTIARY_TEST_SIZE=200 draws 500)."""
    from bestiary.genome.bodyplan import random_bodyplan

    rng = np.random.default_rng(3)
    out = []
    for i in range(max(30, TEST_SIZE * 5 // 2)):
        doc = random_bodyplan(rng, f"r{i}")
        skel = run_artifacts(check_genome(doc, "<random>"), ("genome", "skeleton"))["skeleton"]
        legs = motion.find_legs(skel)
        if legs:
            out.append((doc, skel, legs, motion.run_cycle(skel), idle_cycle(skel)))
    return out


def test_neighbouring_legs_never_touch_at_rest_in_the_run_or_the_idle(random_clips):
    # before the stride limit and the spaced hips, 78 of 78 random multi-pair plans had
    # same-side legs passing through each other in the run
    checked, full = 0, 0
    for doc, skel, legs, run, idle in random_clips:
        if len(legs) <= 2:
            continue
        for pose in (skel.positions[None], run.world_positions, idle.world_positions):
            assert motion.leg_clearance(skel, legs, pose) >= 0.0, (doc, run.gait)
        h = motion.hip_height(skel, legs)
        # a run, not a shuffle; a tripod keeps its legs apart at the stride they allow
        # (it never paces, which would keep them apart at a longer one)
        assert run.root_motion[2] >= (0.25 if run.gait == "tripod" else 0.5) * h
        # a quadruped runs at a gallop's speed (or paces at it where its gallop would put a
        # tail in a leg); a sprawler trots or paces at a run's
        froude = body_speed(skel, legs, motion.GaitParams()).froude \
            if run.gait in ("gallop", "pace") else 1.0
        full += run.root_motion[2] >= 0.99 * motion.fit_stride(
            skel, legs, motion.duty_factor(run.gait, froude), 2.3 * h * froude ** 0.3,
            0.025 * h)[0]
        checked += 1
    # most keep their whole stride: 36 of 44 of the first 60, and 35 since a run shortens
    # its stride to keep its rear legs off its tails (plan 25: four insect pairs by five
    # monkey curls)
    assert checked >= 15 and full >= 0.75 * checked


def test_no_leg_goes_into_a_tail_in_the_run(random_clips):
    from bestiary.geometry.clearance import chain_samples, depth_between

    for doc, skel, _legs, run, _idle in random_clips:
        samples = chain_samples(skel)
        if samples is not None:
            depth, _, _ = depth_between(samples, run.world_positions, samples.role == "tail",
                                        samples.role == "leg")
            assert depth <= 0.0, (doc["name"], depth / (0.1 * doc["scale"]))


def test_tails_sway_above_the_ground_in_the_run_and_the_idle(random_clips):
    # before the lift at the tail's root, 22 of 166 clips of random plans swung a tail
    # through the floor (by up to 1.6 sections)
    seen = 0
    for doc, skel, _, run, idle in random_clips:
        tails = [j for j, r in enumerate(skel.roles) if "tail" in r]
        if not tails:
            continue
        ground = (skel.positions[:, 1] - skel.radii).min()
        rest = skel.positions[tails, 1] - skel.radii[tails]
        floor = np.minimum(rest, ground + 0.2 * 0.1 * doc["scale"])
        for clip in (run, idle):
            bottoms = clip.world_positions[:, tails, 1] - skel.radii[tails]
            assert (bottoms >= floor[None] - 1e-6).all(), (doc, clip.name)
        seen += 1
    assert seen >= 20


def test_leg_clearance_sees_legs_that_pass_through_each_other():
    skel = run_artifacts(genome_of("quadruped"), ("genome", "skeleton"))["skeleton"]
    legs = motion.find_legs(skel)
    front = next(leg for leg in legs if leg.side == "L" and leg.pair == 0)
    hind = next(leg for leg in legs if leg.side == "L" and leg.pair == 1)
    pose = skel.positions.copy()
    assert motion.leg_clearance(skel, legs, pose[None]) > 0.0
    # slide the hind leg's lower joints onto the front leg's
    pose[list(hind.chain[1:])] = pose[list(front.chain[1:])]
    assert motion.leg_clearance(skel, legs, pose[None]) < 0.0


def test_long_legs_on_a_short_body_pace_rather_than_shuffle():
    # a trot whose same-side legs would meet keeps under half its stride: it paces instead,
    # each side's legs together, and keeps its legs apart at the full stride
    skel = run_artifacts(genome_of("quadruped"), ("genome", "skeleton"))["skeleton"]
    legs = motion.find_legs(skel)
    hind = [leg for leg in legs if leg.pair == 1]
    short = skel.positions.copy()
    for leg in hind:   # pull the hind legs up under the front ones, two sections behind
        short[list(leg.chain)] += np.array([0, 0, skel.positions[legs[0].hip][2]
                                            - skel.positions[leg.hip][2] - 0.2])
    squat = dataclasses.replace(skel, positions=short)
    run = motion.run_cycle(squat)
    assert run.gait == "pace"
    phase = dict(zip([(leg.pair, leg.side) for leg in legs], motion.leg_phases(legs, "pace"),
                     strict=True))
    assert phase[(0, "L")] == phase[(1, "L")] != phase[(0, "R")] == phase[(1, "R")]
    assert motion.leg_clearance(squat, legs, run.world_positions) >= 0.0
    trot = motion.run_cycle(squat, motion.GaitParams(gait="trot"))   # asked for: trots, shorter
    h = motion.hip_height(squat, legs)
    froude = motion.GaitParams().froude
    whole = motion.fit_stride(squat, legs, motion.duty_factor("trot", froude),
                              2.3 * h * froude ** 0.3, 0.025 * h)[0]
    assert trot.gait == "trot" and trot.root_motion[2] < 0.5 * whole
    assert motion.leg_clearance(squat, legs, trot.world_positions) >= 0.0


def test_hand_weights_stay_on_their_own_finger():
    from bestiary.geometry.mesh_checks import polygon_edges
    from bestiary.geometry.weights import skin_weights

    art = run_artifacts(load_genome(TRICKY_DIR / "hand5.toml"), ("genome", "skeleton", "mesh"))
    skel, mesh = art["skeleton"], art["mesh"]
    indices, weights, home = skin_weights(
        mesh.points, polygon_edges(mesh.face_counts, mesh.face_indices), skel)
    parents = skel.parents
    for j, w, h in zip(indices, weights, home, strict=True):
        for joint in j[w > 0]:
            assert joint == h or parents[joint] == h or parents[h] == joint
    tip = skel.names.index("finger2_3")
    near = np.linalg.norm(mesh.points - skel.positions[tip], axis=1) < 1.5 * skel.radii[tip]
    used = {skel.names[x] for x in indices[near][weights[near] > 0]}
    assert used <= {"finger2_2", "finger2_3"}


def idle_motion(skeleton, clip) -> dict[str, float]:
    """How far each part moves over the idle, as fractions of the body's length (the
    pelvis's sideways sway as a fraction of hip height)."""
    wp = clip.world_positions                                        # (f, j, 3)
    length = float(np.ptp(skeleton.positions[:, 2])) or 1.0
    moved = np.linalg.norm(np.ptp(wp, axis=0), axis=1) / length      # (j,)
    out = {}
    for role in ("head", "tail", "arm"):
        joints = [j for j, r in enumerate(skeleton.roles) if role in r]
        if joints:
            out[role] = float(moved[joints].max())
    legs = motion.find_legs(skeleton)
    if legs:
        out["sway"] = float(np.ptp(wp[:, 0, 0])) / motion.hip_height(skeleton, legs)
    out["any"] = float(moved.max())
    return out


# Below about 2 % of its length a part's motion is a few pixels in a full-frame 512^2
# picture: not seen, so the creature reads as a statue.
IDLE_FLOOR = 0.02


def test_the_idle_lives_the_head_looks_the_tail_and_arms_sway_the_weight_shifts(creature):
    _, _, _, artifacts = creature
    skeleton = artifacts["skeleton"]
    idle = next(c for c in artifacts["animations"] if c.name == "idle")
    moved = idle_motion(skeleton, idle)
    assert moved["any"] > 5 * IDLE_FLOOR                     # every creature moves
    assert all(value > IDLE_FLOOR for value in moved.values()), moved
    # the feet stay planted while the weight shifts over them
    for leg in motion.find_legs(skeleton):
        foot = idle.world_positions[:, leg.foot]
        assert np.ptp(foot, axis=0).max() < 1e-3
    # and it loops: the last frame runs into the first as smoothly as any two frames
    wp = idle.world_positions
    steps = np.abs(np.diff(wp, axis=0)).max()
    assert np.abs(wp[0] - wp[-1]).max() <= 1.5 * steps + 1e-9


@pytest.mark.parametrize("torso, tail", [(10, 8), (16, 4), (16, 8)])
def test_a_curled_tail_sways_above_the_floor_in_the_idle(torso, tail):
    # a curl's joints bend about axes that turn with it, so spreading the sway over all of
    # them cancelled it out: with smooth curls (a joint every 19 degrees) these monkey
    # tails moved 1.5-1.9 % of the body's length
    doc = {"format": "bodyplan", "name": "curl", "leg_pairs": 2, "tails": 1,
           "tail_type": "monkey", "tail_length": tail, "torso_length": torso}
    skeleton = run_artifacts(check_genome(doc, "<test>"), ("genome", "skeleton"))["skeleton"]
    moved = idle_motion(skeleton, idle_cycle(skeleton))
    assert moved["tail"] > IDLE_FLOOR, moved


def test_a_curled_tails_spiral_tightens_and_eases_in_the_idle():
    """The last idle part below the floor (of 100 random plans) was a cat tail that is mostly
    curl: only its straight run swayed. Each joint of the spiral now bends a few degrees
    in and out, so the curl itself moves."""
    from bestiary.geometry.motion.idle import CURL_FLEX_DEGREES

    doc = {"format": "bodyplan", "name": "curl", "leg_pairs": 2, "tails": 1,
           "tail_type": "cat", "tail_length": 10, "torso_length": 10}
    skeleton = run_artifacts(check_genome(doc, "<test>"), ("genome", "skeleton"))["skeleton"]
    clip = idle_cycle(skeleton)
    wp = clip.world_positions                                        # (f, joints, 3)
    curl = [j for j, r in enumerate(skeleton.roles) if "tail" in r and motion.in_curl(skeleton, j)
            and len(np.flatnonzero(skeleton.parents == j)) == 1]
    assert len(curl) >= 4
    swings = []
    for j in curl:
        child = int(np.flatnonzero(skeleton.parents == j)[0])
        into = wp[:, j] - wp[:, skeleton.parents[j]]
        out = wp[:, child] - wp[:, j]
        cos = np.sum(into * out, axis=1) / (np.linalg.norm(into, axis=1)
                                             * np.linalg.norm(out, axis=1))
        swings.append(np.degrees(np.ptp(np.arccos(np.clip(cos, -1.0, 1.0)))))
    assert min(swings) > 1.5 * CURL_FLEX_DEGREES, swings


@pytest.mark.parametrize("plan", [
    # random plans 108 and 34 of seed 1: raked front legs reached their stride's whole front
    # half beyond the rake, the body crouched a quarter of its hip height, and the knee
    # behind came up under the front hip (0.53 and 0.23 sections deep; the stride search
    # sampled the thighs from their middle down and missed it)
    {"heads": 4, "tails": 6, "leg_pairs": 4, "neck_length": 20, "torso_length": 2,
     "tail_length": 7, "leg_type": "mammal", "tail_type": "dog", "scale": 0.711},
    {"heads": 5, "tails": 1, "leg_pairs": 3, "neck_length": 12, "torso_length": 5,
     "tail_length": 6, "leg_type": "mammal", "tail_type": "cat", "scale": 0.851},
])
def test_when_front_legs_rake_then_the_run_keeps_the_thighs_apart_without_a_squat(plan):
    from bestiary.geometry.clearance import chain_samples, depth_between

    doc = {"format": "bodyplan", "name": "raked", **plan}
    skel = run_artifacts(check_genome(doc, "<test>"), ("genome", "skeleton"))["skeleton"]
    legs = motion.find_legs(skel)
    run = motion.run_cycle(skel)
    samples = chain_samples(skel)
    is_leg = samples.role == "leg"
    depth, _, _ = depth_between(samples, run.world_positions, is_leg, is_leg)
    assert depth <= 0.0, depth / (0.1 * doc["scale"])
    h = motion.hip_height(skel, legs)
    drop = skel.positions[0, 1] - run.world_positions[:, 0, 1].min()
    assert drop <= (motion.MAX_CROUCH + 0.05) * h           # the crouch and the bob
    assert run.root_motion[2] >= (0.25 if run.gait == "tripod" else 0.5) * h  # a run


@pytest.mark.parametrize("plan", [
    # random plans 85 and 120 of seed 1: the outer monkey tails of a fan of six curl down
    # beside the hind legs, and the splayed insect shins swung through them in the run
    # (0.17 and 0.18 sections deep)
    {"heads": 2, "tails": 6, "leg_pairs": 2, "neck_length": 15, "torso_length": 10,
     "tail_length": 6, "leg_type": "insect", "tail_type": "monkey", "scale": 1.139},
    {"heads": 3, "tails": 6, "leg_pairs": 3, "arm_pairs": 3, "neck_length": 18,
     "torso_length": 5, "tail_length": 8, "leg_type": "insect", "tail_type": "monkey",
     "scale": 1.355},
])
def test_when_a_fan_of_tails_hangs_by_the_hind_legs_then_the_legs_pass_them_by(plan):
    from bestiary.geometry.clearance import chain_samples, depth_between

    doc = {"format": "bodyplan", "name": "fan", **plan}
    skel = run_artifacts(check_genome(doc, "<test>"), ("genome", "skeleton"))["skeleton"]
    samples = chain_samples(skel)
    ground = (skel.positions[:, 1] - skel.radii).min()
    for clip in (motion.run_cycle(skel), idle_cycle(skel)):
        depth, _, _ = depth_between(samples, clip.world_positions, samples.role == "tail",
                                    samples.role == "leg")
        assert depth <= 0.0, (clip.name, depth / (0.1 * doc["scale"]))
        assert (clip.world_positions[:, :, 1] - skel.radii >= ground - 1e-6).all()


@pytest.mark.parametrize("plan", [
    # random plans 147 and 203 of seed 1: the curls of a fan of four cat tails tightened
    # and eased into each other in the idle (0.027 sections deep); a fan of seven horse
    # tails swung into its neighbours' roots in the run (0.028) and the idle (0.019)
    body_plan(3, 4, 3, 4, 4, 12, 2, "insect", "cat", 1.421),
    body_plan(1, 7, 3, 1, 6, 20, 4, "insect", "horse", 1.072),
])
def test_when_a_fan_of_tails_sways_then_its_tails_keep_apart_and_still_move(plan):
    skel, samples, section = _chains_of(plan)
    is_tail = samples.role == "tail"
    length = np.ptp(skel.positions[:, 2])
    tails = [j for j, r in enumerate(skel.roles) if "tail" in r]
    for clip in (motion.run_cycle(skel), idle_cycle(skel)):
        depth, _, _ = depth_between(samples, clip.world_positions, is_tail, is_tail)
        assert depth <= 0.0, (clip.name, depth / section)
        # the tails that keep apart sway as before: the clip's tail moves over the floor
        moved = np.linalg.norm(np.ptp(clip.world_positions[:, tails], axis=0), axis=1)
        assert moved.max() >= 0.02 * length, clip.name


@pytest.mark.parametrize("plan", [
    # random plans 501 and 329 of seed 1: the rear insect shins swung back through the
    # roots of a fan of seven cat tails (0.39 sections deep), and a mammal's rear thigh
    # into the root of a horse tail on the same spine joint (0.08); no pitch of a tail at
    # its root moves the root
    body_plan(5, 7, 4, 0, 8, 18, 2, "insect", "cat", 1.438),
    body_plan(3, 2, 4, 4, 20, 20, 1, "mammal", "horse", 0.658),
])
def test_when_the_rear_legs_would_swing_through_the_tails_then_the_stride_shortens(plan):
    skel, samples, section = _chains_of(plan)
    legs = motion.find_legs(skel)
    run = motion.run_cycle(skel)
    is_tail, is_leg = samples.role == "tail", samples.role == "leg"
    depth, _, _ = depth_between(samples, run.world_positions, is_tail, is_leg)
    assert depth <= 0.0, depth / section
    assert motion.leg_clearance(skel, legs, run.world_positions) >= 0.0
    assert run.root_motion[2] >= 0.9 * motion.hip_height(skel, legs)       # still a run


def _chains_of(plan: dict) -> tuple:
    """(skeleton, its clearance.ChainSamples, metres per section) of a body plan."""
    from bestiary.geometry.clearance import chain_samples

    skel = run_artifacts(check_genome(plan, "<test>"), ("genome", "skeleton"))["skeleton"]
    return skel, chain_samples(skel), 0.1 * plan["scale"]


@pytest.mark.parametrize("plan", [
    # random plans 5 and 6 of seed 1: each hand lay 0.1 sections in the wrist of the arm
    # pair ahead at rest, and the run's swing pressed the claws 0.12 in; plan 6's hind toes
    # reached 0.58 sections into the heel ahead in the run (the stride search left the toes
    # out); plan 131 the same by 0.59
    body_plan(3, 2, 1, 2, 13, 9, 16, "mammal", "monkey", 1.517),
    body_plan(1, 5, 3, 4, 9, 7, 1, "mammal", "monkey", 1.453),
    body_plan(2, 6, 4, 2, 8, 9, 4, "mammal", "dog", 1.319),
])
def test_hands_and_toes_keep_off_their_neighbours_at_rest_in_the_run_and_the_idle(plan):
    from bestiary.geometry.clearance import chain_overlap

    skel, samples, section = _chains_of(plan)
    assert {"hand", "finger", "foot"} <= {r for roles in skel.roles for r in roles}
    # hands and fingers are sampled as the arm's, feet and toes as the leg's
    sampled = {int(j) for j in (*samples.start, *samples.end)}
    ends = {j for j, roles in enumerate(skel.roles) if {"hand", "finger", "foot"} & set(roles)}
    assert ends <= sampled
    for positions in (None, motion.run_cycle(skel).world_positions,
                      idle_cycle(skel).world_positions):
        depth, roles = chain_overlap(skel, section, positions)
        assert depth <= 0.0, (roles, depth)


# ---------------------------------------------------------------- gaits by speed, a spine


def _turn_range(rotations: np.ndarray) -> float:
    """Degrees: the largest angle between two of rotations (f, 3, 3)."""
    traces = np.einsum("fij,gij->fg", rotations, rotations)
    return float(np.degrees(np.arccos(np.clip((traces.min() - 1) / 2, -1.0, 1.0))))


def _world_rotations(clip, parents):
    from bestiary.geometry.leg_ik import forward_kinematics
    from bestiary.geometry.rotations import matrices

    return forward_kinematics(parents, matrices(clip.rotations), clip.translations)[0]


def _back_bend(skel, clip) -> float:
    """Degrees: the most a spine joint turns against the pelvis over the clip."""
    world_r = _world_rotations(clip, skel.parents)
    spine = [j for j, r in enumerate(skel.roles) if "spine" in r and skel.parents[j] >= 0]
    relative = np.swapaxes(world_r[:, 0], -1, -2)[:, None] @ world_r[:, spine]
    return max(_turn_range(relative[:, k]) for k in range(len(spine)))


def _knee_flex(clip, leg) -> float:
    wp = clip.world_positions
    thigh, shin = wp[:, leg.knee] - wp[:, leg.hip], wp[:, leg.foot] - wp[:, leg.knee]
    cos = np.einsum("fi,fi->f", thigh, shin) / np.linalg.norm(thigh, axis=1) \
        / np.linalg.norm(shin, axis=1)
    return float(np.degrees(np.ptp(np.arccos(np.clip(cos, -1.0, 1.0)))))


def test_the_quadruped_walks_and_gallops_with_a_flight_phase_and_a_flexing_back():
    # before: one trot at Fr 1, the back still (0.0 degrees), no frame with all feet up
    skel = run_artifacts(genome_of("quadruped"), ("genome", "skeleton"))["skeleton"]
    run, walk, idle, _graze = motion.bake_clips(skel, motion.GaitParams())
    assert (run.name, walk.name, idle.name) == ("run", "walk", "idle")
    assert run.gait == "gallop" and walk.gait == "walk" and walk.speed < 0.5 * run.speed
    assert run.n_frames == walk.n_frames == idle.n_frames
    for clip in (run, walk):
        assert clip.n_frames % clip.cycle_frames == 0
    legs = motion.find_legs(skel)
    feet = [leg.foot for leg in legs]
    heights = run.world_positions[:, feet, 1] - run.world_positions[:, feet, 1].min(axis=0)
    up = ~np.stack([run.stance[f] for f in feet], 1) & (heights > 1e-3)
    assert up.all(axis=1).sum() >= run.n_frames // run.cycle_frames      # >= 1 a cycle
    # the walk always has two feet down or more
    down = np.stack([walk.stance[f] for f in feet], 1).sum(axis=1)
    assert down.min() >= 2
    assert 20.0 <= _back_bend(skel, run) <= 32.0       # art direction: 20-30 over a stride
    assert _back_bend(skel, walk) >= 6.0
    assert min(_knee_flex(run, leg) for leg in legs if leg.knee >= 0) >= 20.0


def test_runs_bend_the_spine_and_hexapods_never_pace(random_clips):
    hexapods = 0
    for doc, skel, legs, run, _ in random_clips:
        if sum("spine" in r for r in skel.roles) >= 3:
            assert _back_bend(skel, run) >= 6.0, (doc, run.gait)
        if len(legs) == 6 and max(leg.pair for leg in legs) == 2:
            hexapods += 1
            assert run.gait == "tripod"
            for side in ("L", "R"):    # neighbours on a side in antiphase (L1 L3 together)
                mine = [run.stance[leg.foot] for leg in sorted(legs, key=lambda leg: leg.pair)
                        if leg.side == side]
                pairs = zip(mine, mine[1:], strict=False)
                assert not any(np.array_equal(a, b) for a, b in pairs), doc
    assert hexapods >= 5


def test_the_idle_opens_the_jaw_and_the_arms_carry_themselves():
    doc = {"format": "bodyplan", "name": "armed", "leg_pairs": 1, "arm_pairs": 1, "heads": 1,
           "tails": 0}
    skel = run_artifacts(check_genome(doc, "<test>"), ("genome", "skeleton"))["skeleton"]
    idle = idle_cycle(skel)
    from bestiary.geometry.rotations import matrices
    local = matrices(idle.rotations)
    jaws = [j for j, r in enumerate(skel.roles) if "jaw" in r]
    assert jaws and max(_turn_range(local[:, j]) for j in jaws) >= 6.0
    # the elbow holds the forearm bent, not hanging straight from the shoulder
    from bestiary.geometry.skeleton import first_of_role
    shoulder = first_of_role(skel, "arm")[0]
    elbow = next(int(c) for c in np.flatnonzero(skel.parents == shoulder)
                 if "arm" in skel.roles[c])
    rest = skel.frames[skel.parents[elbow]].T @ skel.frames[elbow]
    bent = np.einsum("ij,fij->f", rest, local[:, elbow])
    assert np.degrees(np.arccos(np.clip((bent.max() - 1) / 2, -1, 1))) >= 5.0


@pytest.mark.parametrize("plan", [
    # random plans 17 and 46 of seed 1 and 5 of seed 7: splayed insect legs, their feet far
    # out beside the hips, on a tripod's short stride (0.65 hip heights) and a biped's:
    # the stride runs across the leg's reach, not along it, and the knees flexed 12.0,
    # 13.2 and 18.3 degrees
    body_plan(5, 2, 3, 0, 17, 5, 7, "insect", "monkey", 0.796),
    body_plan(5, 0, 3, 4, 8, 3, 2, "insect", "dog", 0.692),
    body_plan(3, 3, 1, 4, 4, 3, 4, "insect", "monkey", 0.801),
])
def test_when_splayed_legs_run_a_short_stride_then_every_knee_still_flexes_20_degrees(plan):
    skel = run_artifacts(check_genome(plan, "<test>"), ("genome", "skeleton"))["skeleton"]
    legs = [leg for leg in motion.find_legs(skel) if leg.knee >= 0]
    run = motion.bake_clips(skel, motion.GaitParams())[0]
    assert legs and min(_knee_flex(run, leg) for leg in legs) >= 20.0
    # the swing folds; the stance is as it was: each planted foot stays where it landed
    travel = run.root_motion[2] * np.arange(run.n_frames) / run.cycle_frames
    for leg in legs:
        on = run.stance[leg.foot]
        ground = run.world_positions[:, leg.foot, 2] + travel
        for stance in np.split(np.arange(run.n_frames), np.flatnonzero(np.diff(on)) + 1):
            if on[stance[0]]:
                assert np.ptp(ground[stance]) <= 0.01 * run.root_motion[2]


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_a_serpent_sends_a_visible_s_along_its_body_and_keeps_off_itself(seed):
    """A blind review of seed 7777's serpent: its run frames were "dead straight, it would
    slide, not slither". The wave's sideways reach was 5.7 % of the body's length; a snake's
    lateral undulation swings its body about a tenth of its length to each side. The wave
    reaches at least 8 % now, and the body keeps off itself on every frame."""
    from bestiary.genome.prior import load_prior, random_plan
    from bestiary.runner import run_artifacts

    doc = random_plan(np.random.default_rng(seed), f"snake{seed}", load_prior(),
                      archetype="serpent")
    art = run_artifacts(check_genome(doc, "<test>"), ("genome", "skeleton", "animate"))
    skeleton = art["skeleton"]
    length = float(np.ptp(skeleton.positions[:, 2]))
    for clip in art["animations"][:2]:                       # the run and the walk
        assert clip.gait == "undulate"
        sideways = clip.world_positions[:, :, 0]
        reach = float(np.abs(sideways - sideways.mean(axis=1, keepdims=True)).max())
        assert reach >= 0.08 * length, (clip.name, reach / length)
        # joints three or more bones apart along the body stay a body's width apart (the
        # head's own joints, a skull of cheeks, lips and a jaw, sit together by design)
        positions, radii = clip.world_positions, skeleton.radii
        far = (bones_apart(skeleton.parents) >= 3) & ~np.logical_and.outer(*[np.array(
            ["head" in r for r in skeleton.roles])] * 2)
        for f in range(0, clip.n_frames, 3):
            p = positions[f]
            gaps = np.linalg.norm(p[:, None] - p[None], axis=-1)
            touching = gaps < (radii[:, None] + radii[None])
            assert not (touching & far).any(), (clip.name, f)


def bones_apart(parents: np.ndarray) -> np.ndarray:
    """(n, n) the number of bones between each two joints of a tree."""
    from scipy.sparse import csr_matrix
    from scipy.sparse.csgraph import shortest_path

    child = np.flatnonzero(parents >= 0)
    graph = csr_matrix((np.ones(len(child)), (child, parents[child])), shape=(len(parents),) * 2)
    return shortest_path(graph, directed=False, unweighted=True)


def test_a_sprawling_reptile_runs_at_a_trot_bending_its_spine_side_to_side():
    """The third blind review: the lizards' run "stays rigid and level; only the legs
    change" - they galloped, like dogs, their sprawled legs reaching under a stiff back. A
    sprawler runs at a trot (diagonal pairs together, as lizards do), its spine bending side
    to side with the fore feet: the rear half of the trunk turns against the front half by
    10 degrees or more over a stride. Quadruped mammals still gallop."""
    from bestiary.genome.prior import load_prior, random_plan
    from bestiary.runner import run_artifacts

    for archetype in ("reptile", "dog"):
        for k in range(2):
            doc = random_plan(np.random.default_rng(k), f"{archetype}{k}", load_prior(),
                              archetype=archetype)
            art = run_artifacts(check_genome(doc, "<test>"), ("genome", "skeleton", "animate"))
            skeleton, run = art["skeleton"], art["animations"][0]
            if archetype == "dog":
                assert run.gait == "gallop"
                continue
            assert run.gait == "trot"
            spine = sorted((j for j, r in enumerate(skeleton.roles) if "spine" in r),
                           key=lambda j: skeleton.positions[j, 2])
            p = run.world_positions
            rear = p[:, spine[len(spine) // 2]] - p[:, spine[0]]
            front = p[:, spine[-1]] - p[:, spine[len(spine) // 2]]
            bend = np.degrees(np.arctan2(rear[:, 0], rear[:, 2]) -
                              np.arctan2(front[:, 0], front[:, 2]))
            assert np.ptp(bend) >= 10.0, np.ptp(bend)


def test_every_quadruped_of_the_prior_runs_with_a_flight_phase():
    """Before, 203 of 609 quadrupeds of 1000 prior plans had no frame with every foot off
    the ground: trots stood 0.45 of a stride, covering an 8-frame cycle, and in the
    gallops' flight frames a foot that had just pushed off was a fraction of a millimetre
    up (its lift eased off the ground). Of seed 1's first 15 plans, plans 0 and 12 (trotting
    reptiles) and 14 (a galloping cat) were such."""
    from bestiary.genome.prior import load_prior, random_plan

    rng, prior = np.random.default_rng(1), load_prior()
    quadrupeds = 0
    for i in range(15):
        doc = random_plan(rng, f"r{i}", prior)
        skel = run_artifacts(check_genome(doc, "<prior>"), ("genome", "skeleton"))["skeleton"]
        legs = motion.find_legs(skel)
        if len(legs) != 4 or max(leg.pair for leg in legs) != 1:
            continue
        quadrupeds += 1
        run = motion.run_cycle(skel)
        feet = [leg.foot for leg in legs]
        lift = run.world_positions[:, feet, 1] - run.world_positions[:, feet, 1].min(axis=0)
        up = ~np.stack([run.stance[f] for f in feet], 1) & (lift > 1e-3)
        assert up.all(axis=1).sum() >= run.n_frames // run.cycle_frames, (i, run.gait)
    assert quadrupeds >= 5


def test_an_arachnids_neighbouring_legs_keep_apart_as_finely_as_the_keep_measures_them():
    """Plans 400 and 419 of seed 1's prior (arachnids, metachronal): their stride search
    sampled each leg's lower bones from a quarter of the way along, 4 points a bone, so it
    kept neighbouring legs apart where the chains' own samples (6 a bone, as every keep
    measures them) had them 0.02 - 0.09 sections in each other."""
    from bestiary.genome.prior import load_prior, random_plan
    from bestiary.geometry.clearance import chain_overlap

    rng, prior = np.random.default_rng(1), load_prior()
    docs = [random_plan(rng, f"r{i}", prior) for i in range(420)]
    for i in (400, 419):
        skel = run_artifacts(check_genome(docs[i], "<prior>"), ("genome", "skeleton"))["skeleton"]
        run = motion.run_cycle(skel)
        assert chain_overlap(skel, 0.1 * docs[i]["scale"])[0] <= 0.0
        assert chain_overlap(skel, 0.1 * docs[i]["scale"], run.world_positions)[0] <= 0.0, i
