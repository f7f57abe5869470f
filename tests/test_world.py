"""The first world: species built, instances on the terrain, a clean validation."""

import numpy as np
import pytest
from conftest import DATA
from pxr import Kind, Sdf, Usd, UsdGeom, UsdShade, UsdSkel

from bestiary.errors import ConfigError
from bestiary.validators import check_file
from bestiary.world import build_world, load_world_config

TINY = DATA / "configs" / "valid" / "world_tiny.toml"
LIGHT = ["mesh.triangle_budget=2000", "smooth.lod_budgets=[800]", "uv.resolution=256",
         "texture.resolution=256"]
# instanced, as crowds above compose.instance_above are (the default writes these 12 as plain
# references: tests/test_interop.py)
INSTANCED = [*LIGHT, "compose.instance_above=0"]


@pytest.fixture(scope="module")
def cache(tmp_path_factory):
    """One stage cache for this module's worlds: the species build once (their validation
    still runs on every build)."""
    return tmp_path_factory.mktemp("cache")


@pytest.fixture(scope="module")
def world(tmp_path_factory, cache):
    out = tmp_path_factory.mktemp("world")
    return build_world(TINY, out, cache_dir=cache, overrides=INSTANCED)


def test_world_validates_clean_and_references_resolve(world):
    assert check_file(world) == []
    # the heavy population (every root on every frame) is a crate layer of its own, which
    # validates on its own too; world.usda stays a small text layer
    population = world.parent / "population.usdc"
    assert check_file(population) == []
    assert world.stat().st_size < 20_000
    stage = Usd.Stage.Open(str(world))
    assert Usd.ModelAPI(stage.GetDefaultPrim()).GetKind() == Kind.Tokens.assembly
    creatures = stage.GetPrimAtPath("/World/Creatures")
    assert Usd.ModelAPI(creatures).GetKind() == Kind.Tokens.group
    instances = list(creatures.GetChildren())
    assert len(instances) == 12 and all(p.IsInstance() for p in instances)
    # instancing holds: one prototype per species, look and clip (run, walk, or the idle or
    # graze of one that found no way through) at most
    looks = {p.GetVariantSets().GetVariantSelection("look") for p in instances}
    kinds = {(p.GetName().rsplit("_", 1)[0], *sorted(
        p.GetVariantSets().GetAllVariantSelections().items())) for p in instances}
    assert looks <= {"tiger", "hippo"} and len(stage.GetPrototypes()) == len(kinds) <= 2 * 2 * 4
    # some walk and some run (population.walk_share), each at its clip's own speed
    clips = [p.GetVariantSets().GetVariantSelection("animation") for p in instances]
    assert {"walk", "run"} <= set(clips), clips
    assert stage.GetEndTimeCode() > stage.GetStartTimeCode()
    # each instance root is the creature's SkelRoot (so its skins deform) running its own
    # phase of the cycle, bound from outside the instances (prototypes stay shared)
    for prim in instances:
        assert prim.IsA(UsdSkel.Root)
        speed = stage.GetPrimAtPath(UsdSkel.BindingAPI(prim).GetAnimationSourceRel()
                                    .GetTargets()[0]).GetCustomDataByKey("bestiary")["speed"]
        clip = prim.GetVariantSets().GetVariantSelection("animation")
        assert clip in (("run", "walk") if speed > 0 else ("idle", "graze"))
        [source] = UsdSkel.BindingAPI(prim).GetAnimationSourceRel().GetTargets()
        assert source.GetParentPath() == "/World/Anims"
        bound = stage.GetPrimAtPath(source)
        assert bound.IsA(UsdSkel.Animation)
        # the bound animation is the selected clip's, at that clip's speed
        assert bound.GetCustomDataByKey("bestiary")["clip"] == clip


def test_skel_006_computes_the_extents_usdskel_does_on_every_frame(world, monkeypatch):
    """SKEL.006 finds each SkelRoot's skeleton bindings once and follows the extent
    plugin's own steps frame by frame: on every animated frame of every instance (its own
    bent legs among them) and of every species, the very floats the plugin returns. Where
    the two differ on the first frame, the plugin answers every frame."""
    from bestiary.validators import skel

    def plugin(prim, frames):
        return [np.asarray(UsdGeom.Boundable.ComputeExtentFromPlugins(
            UsdGeom.Boundable(prim), Usd.TimeCode(f)), dtype=np.float32) for f in frames]

    stages = [Usd.Stage.Open(str(world))] + [
        Usd.Stage.Open(str(p)) for p in sorted((world.parent / "creatures").glob("*/*.usda"))]
    roots = [prim for stage in stages
             for prim in stage.Traverse(Usd.TraverseInstanceProxies())
             if prim.IsA(UsdSkel.Root)]
    assert len(roots) >= 12 + 2
    frames_checked = 0
    for prim in roots:
        frames = skel._animated_frames(prim)
        assert len(frames) > 12
        ours = skel.skinned_extents(prim, frames)
        assert all(np.array_equal(a, b) for a, b in zip(ours, plugin(prim, frames),
                                                          strict=True)), prim.GetPath()
        frames_checked += len(frames)
    assert frames_checked > 300
    # a USD whose plugin computed otherwise would be followed, not second-guessed
    monkeypatch.setattr(skel, "_joint_extents", lambda prim, frames: [
        np.asarray(e) + np.float32(0.01) for e in plugin(prim, frames)])
    prim = roots[0]
    frames = skel._animated_frames(prim)
    assert all(np.array_equal(a, b) for a, b in zip(skel.skinned_extents(prim, frames),
                                                      plugin(prim, frames), strict=True))


def test_skel_006_finds_an_extent_that_no_longer_holds_the_creature(world, tmp_path):
    """A species whose SkelRoot extent was shrunk by 5 cm on every frame (over-authored in
    its interface layer) fails SKEL.006 on every checked frame, and only there."""
    import shutil

    species = sorted((world.parent / "creatures").iterdir())[0]
    copy = tmp_path / species.name
    shutil.copytree(species, copy)
    interface = copy / f"{species.name}.usda"
    stage = Usd.Stage.Open(str(interface))
    root = stage.GetDefaultPrim()
    extent = UsdGeom.Boundable(root).GetExtentAttr()
    samples = {t: np.asarray(extent.Get(t)) for t in extent.GetTimeSamples()}
    stage.SetEditTarget(stage.GetRootLayer())
    for t, value in samples.items():
        extent.Set([tuple(map(float, value[0] + 0.05)), tuple(map(float, value[1] - 0.05))], t)
    stage.GetRootLayer().Save()
    findings = [f for f in check_file(interface, variants="default") if f.code == "SKEL.006"]
    checked = min(len(samples), 25)
    assert [(f.at, f.message) for f in findings] == [
        (f"<{root.GetPath()}>", f"the extent does not hold the skinned creature on {checked} of "
                                f"{checked} checked frames")]


def test_an_unchanged_world_is_up_to_date_and_an_edited_one_built_again(world, cache):
    from bestiary.publish import live_version

    out, version, results = world.parent.parent, live_version(world.parent), []
    assert build_world(TINY, out, cache_dir=cache, overrides=INSTANCED,
                       results=results) == world
    assert results == [] and live_version(world.parent) == version     # nothing ran
    population = world.parent / "population.usdc"
    population.write_bytes(population.read_bytes()[:-1])     # a truncated copy on disk
    build_world(TINY, out, cache_dir=cache, overrides=INSTANCED, results=results)
    assert [r.name for r in results if not r.cached] == ["validate_world"]
    assert live_version(world.parent) != version and check_file(world) == []


def ground_points(stage) -> np.ndarray:
    """(n, 3) the points of every terrain tile (the tiles sit at the origin)."""
    tiles = [UsdGeom.Mesh(p) for p in stage.GetPrimAtPath("/World/Terrain/Ground").GetChildren()]
    assert tiles and all(t for t in tiles)
    return np.concatenate([np.array(t.GetPointsAttr().Get()) for t in tiles])


def test_when_world_config_is_bad_then_every_problem_is_located(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text('name = "x y"\nseed = -1\n[terrain]\nresolution = 1\n')
    with pytest.raises(ConfigError) as info:
        load_world_config(bad)
    assert [line.split(": ")[1] for line in info.value.problems] == [
        "$.name", "$.seed", "$.terrain.resolution"]


def terrain_height(stage):
    points = np.unique(ground_points(stage), axis=0)    # tiles share their borders
    xs, zs = np.unique(points[:, 0]), np.unique(points[:, 2])
    grid = points[np.lexsort((points[:, 0], points[:, 2]))][:, 1].reshape(len(zs), len(xs))

    def at(x, z):   # bilinear on the terrain grid
        u = np.clip(np.interp(x, xs, np.arange(len(xs))), 0, len(xs) - 1.000001)
        v = np.clip(np.interp(z, zs, np.arange(len(zs))), 0, len(zs) - 1.000001)
        i, j = int(v), int(u)
        fu, fv = u - j, v - i
        return ((grid[i, j] * (1 - fu) + grid[i, j + 1] * fu) * (1 - fv)
                + (grid[i + 1, j] * (1 - fu) + grid[i + 1, j + 1] * fu) * fv)

    return at


def feet_through_usdskel(prim, joints, frames) -> np.ndarray:
    """(f, n, 3) world positions of a creature's `joints` on `frames`, as UsdSkel poses
    them (through the instance proxies) and its transform places them."""
    xform = UsdGeom.Xformable(prim)
    matrices = np.array([np.array(xform.ComputeLocalToWorldTransform(t)) for t in frames])
    cache = UsdSkel.Cache()
    cache.Populate(UsdSkel.Root(prim), Usd.TraverseInstanceProxies())
    [binding] = cache.ComputeSkelBindings(UsdSkel.Root(prim), Usd.TraverseInstanceProxies())
    query = cache.GetSkelQuery(binding.GetSkeleton())
    order = [str(j) for j in query.GetJointOrder()]
    feet = [order.index(j) for j in joints]
    skel = np.array([np.array(query.ComputeJointSkelTransforms(Usd.TimeCode(t)))[feet]
                     for t in frames])                                     # (f, n, 4, 4)
    return np.einsum("fni,fij->fnj", skel[:, :, 3, :], matrices)[..., :3]


def test_creatures_run_without_skating_with_feet_on_the_ground(world):
    """Read back from the published world through UsdSkel: every planted foot of every
    creature meets the terrain right under it on every frame and stays put for its stance
    (each creature's legs bent onto its own ground), they run at the cycle's speed where
    they run straight, and the bodies do not pop."""
    from bestiary.geometry.world.crowd import stance_mask, stance_slides
    from bestiary.usd.world import species_info

    stage = Usd.Stage.Open(str(world))
    height = terrain_height(stage)
    frames = range(int(stage.GetStartTimeCode()), int(stage.GetEndTimeCode()) + 1)
    gaps, slides, species = [], [], {}
    for prim in stage.GetPrimAtPath("/World/Creatures").GetChildren():
        xform = UsdGeom.Xformable(prim)
        [source] = UsdSkel.BindingAPI(prim).GetAnimationSourceRel().GetTargets()
        # its own run: the species' run a phase ahead, its legs its own
        assert source.name == prim.GetName()
        data = stage.GetPrimAtPath(source).GetCustomDataByKey("bestiary")
        name = prim.GetName().rsplit("_", 1)[0]
        if name not in species:
            species[name] = species_info(world.parent / "creatures" / name / f"{name}.usda")
        # a walker's feet are planted as its species' walk plants them
        clip = {**species[name], **species[name]["walk"]} if data["clip"] == "walk" \
            else species[name]
        scale = xform.GetOrderedXformOps()[-1].Get()[0]
        matrices = np.array([np.array(xform.ComputeLocalToWorldTransform(t)) for t in frames])
        facing = matrices[:, 2, [0, 2]]
        heading = np.unwrap(np.arctan2(facing[:, 0], facing[:, 1]))
        steps = np.linalg.norm(np.diff(matrices[:, 3, [0, 2]], axis=0), axis=1)
        # running straight, the ground speed is the cycle's stride x frequency, scaled
        # (turning, the root swings round the middle of the planted feet)
        straight = np.abs(np.diff(heading)) < 1e-6
        assert np.allclose(steps[straight], data["speed"] * scale / 24.0, rtol=0.02), \
            prim.GetPath()
        # the body does not pop: its height changes smoothly from frame to frame (it
        # changed by up to 2.7 cm a frame, squared, before the legs reached the ground)
        assert np.abs(np.diff(matrices[:, 3, 1], 2)).max() < 0.02, prim.GetPath()
        placed = feet_through_usdskel(prim, data["stanceJoints"], frames)
        ground = np.array([[height(x, z) for x, _, z in row] for row in placed])
        # planted: as the species' run plants them, at the creature's phase of it
        planted = stance_mask(clip["feet"])[(np.arange(len(frames)) + data["phaseFrames"])
                                            % len(clip["feet"])]
        rest_gap = (clip["feet"][..., 1].min(axis=0) - clip["low"]) * scale
        gaps.append((placed[..., 1] - ground - rest_gap)[planted])
        stride = data["rootMotionPerCycle"][2] * scale
        if stride > 0:
            slides.append(stance_slides(placed, planted) / stride)
        else:       # one that found no way through stands and plays its idle: feet still
            assert stance_slides(placed, planted).max() <= 0.002, prim.GetPath()
    gaps, slides = np.abs(np.concatenate(gaps)), np.concatenate(slides)
    # a rigid body on the plane under its feet: 75-80 % within 2 cm, up to 8 cm off, and
    # 1 % of the stances sliding more than 5 % of a stride (this world)
    assert gaps.max() <= 0.02, (np.mean(gaps <= 0.02), gaps.max())
    assert slides.max() <= 0.05, np.sort(slides)[-10:]


def test_terrain_is_tiled_textured_by_its_splat_and_carries_rocks(world):
    from bestiary.adapters.images import read_image

    stage = Usd.Stage.Open(str(world))
    tiles = list(stage.GetPrimAtPath("/World/Terrain/Ground").GetChildren())
    assert len(tiles) == 4    # 33 samples, 16 quads a tile
    for prim in tiles:
        mesh = UsdGeom.Mesh(prim)
        assert mesh.GetSubdivisionSchemeAttr().Get() == UsdGeom.Tokens.none
        assert len(mesh.GetNormalsAttr().Get()) == len(mesh.GetPointsAttr().Get())
        st = UsdGeom.PrimvarsAPI(prim).GetPrimvar("st")
        assert st.GetInterpolation() == UsdGeom.Tokens.vertex
        material = UsdShade.MaterialBindingAPI(prim).ComputeBoundMaterial()[0]
        assert material.GetPath() == "/World/Terrain/Looks/Ground"
    colour = UsdShade.Shader(stage.GetPrimAtPath("/World/Terrain/Looks/Ground/BaseColor"))
    assert colour.GetInput("sourceColorSpace").Get() == "sRGB"
    assert colour.GetInput("file").Get().resolvedPath
    splat = read_image(world.parent / "terrain_splat.png")
    assert splat.shape == (64, 64, 4)
    assert np.allclose(splat.sum(axis=-1), 1.0, atol=4 / 255)   # 8-bit rounding of 4 weights
    # rocks: a point instancer whose prototypes sit under an `over` (conventions 6.5)
    rocks = UsdGeom.PointInstancer(stage.GetPrimAtPath("/World/Props/Rocks"))
    positions = np.array(rocks.GetPositionsAttr().Get())
    assert len(positions) == 40 and len(rocks.GetIdsAttr().Get()) == 40
    assert stage.GetPrimAtPath("/World/Props/Rocks/Prototypes").GetSpecifier() == \
        Sdf.SpecifierOver
    assert max(rocks.GetProtoIndicesAttr().Get()) < len(rocks.GetPrototypesRel().GetTargets())
    # every rock shape is bound to a rock material (renderers that ignore displayColor, such
    # as Blender, drew them white)
    from bestiary.usd.terrain import ROCK_COLOUR

    for target in rocks.GetPrototypesRel().GetTargets():
        material, _ = UsdShade.MaterialBindingAPI(stage.GetPrimAtPath(target)) \
            .ComputeBoundMaterial()
        assert material.GetPath() == "/World/Props/Looks/Rock"
        surface = material.ComputeSurfaceSource()[0]
        assert surface.GetIdAttr().Get() == "UsdPreviewSurface"
        assert np.allclose(surface.GetInput("diffuseColor").Get(), ROCK_COLOUR)
        assert surface.GetInput("roughness").Get() == pytest.approx(0.85)
    height = terrain_height(stage)
    below = [p[1] - height(p[0], p[2]) for p in positions]
    assert max(below) <= 1e-4 and min(below) > -0.2     # bases sunk a little into the ground


def test_knees_bend_in_the_world_about_as_their_clips_bend_them(world):
    """The legs bent onto uneven ground keep the clip's knee motion: before, 14 of this
    world's 36 legs had a one-frame knee change over 10 degrees more than their clip's
    (worst 30: swinging feet sent to the ground under them snapped straight), and 32 folded
    deeper than the clip ever does (median 7 degrees)."""
    from bestiary.geometry.world.crowd import knee_excess
    from bestiary.usd.world import read_crowd

    runs, info, _ = read_crowd(world)
    excess = [knee_excess(run["knees"], info[run["species"]]["rig"])
              for run in runs if "knees" in run]
    steps = np.concatenate([step for step, _ in excess])
    folds = np.concatenate([fold for _, fold in excess])
    assert len(steps) >= 30
    assert (steps > 10.0).sum() <= 1 and steps.max() < 20.0, np.sort(steps)[-4:]
    assert (folds > 1.0).sum() <= len(folds) // 2 and np.median(folds) <= 1.0, np.sort(folds)


def test_no_two_creatures_start_closer_than_their_spacing(world):
    """Placement keeps each creature's room. (One that finds no way through and stands
    idle may move to the nearest spot no path crosses: bodies, not rooms, keep it clear
    there, which the standing tests check.)"""
    from bestiary.usd.world import species_info

    cfg = load_world_config(TINY).configs["population"]
    stage = Usd.Stage.Open(str(world))
    start = stage.GetStartTimeCode()
    spots, rooms = [], []
    for prim in stage.GetPrimAtPath("/World/Creatures").GetChildren():
        if prim.GetVariantSets().GetVariantSelection("animation") in ("idle", "graze"):
            continue
        [arc] = prim.GetPrimStack()[0].referenceList.prependedItems
        info = species_info(world.parent / arc.assetPath)
        length = info["footprint"][0] - info["footprint"][1]
        rooms.append(0.5 * max(cfg.spacing, cfg.body_spacing * length * (1 + cfg.scale_jitter)))
        spots.append(np.array(UsdGeom.Xformable(prim).ComputeLocalToWorldTransform(
            start))[3, [0, 2]])
    spots, rooms = np.array(spots), np.array(rooms)
    d = np.linalg.norm(spots[:, None] - spots[None], axis=-1)
    np.fill_diagonal(d, np.inf)
    assert (d >= rooms[:, None] + rooms[None] - 1e-6).all()


def test_the_ground_check_sees_the_tiles_as_one_grid(world):
    # tiles repeat their shared borders; WORLD.001 must still slice the terrain as a grid
    # (masking every point for every frame of every creature is a hundred times slower)
    from bestiary.validators.world_rules import _GroundLookup, _terrain_points

    stage = Usd.Stage.Open(str(world))
    lookup = _GroundLookup(_terrain_points(stage.GetDefaultPrim()))
    assert lookup.grid is not None and lookup.grid.shape == (33, 33)


@pytest.mark.usd_diagnostics("*Could not open asset*")
def test_set_reaches_world_keys_and_creature_keys_alike(cli, tmp_path):
    world = cli("world", TINY, "-o", tmp_path, "--set", "terrain.resolution=17",
                "--set", "population.count=3", "--set", "seconds=1.0",
                "--set", "texture.resolution=64", "--set", "uv.resolution=64",
                "--set", "mesh.triangle_budget=2000", "--set", "smooth.lod_budgets=[800]")
    assert world.code == 0, world.err
    assert "world: terrain 17^2 (noise and erosion): done in" in world.err
    assert "world: 3 creatures of 2 species" in world.err
    bad = cli("world", TINY, "-o", tmp_path / "b", "--set", "terrain.resolution=2")
    assert bad.code == 2
    assert bad.err_lines == ["--set: $.terrain.resolution: 2 is less than the minimum of 3"]


@pytest.mark.usd_diagnostics("*Could not open asset*")
def test_when_the_crowd_has_no_room_then_creatures_that_would_touch_are_left_out(tmp_path,
                                                                                caplog, cache):
    """12 creatures on 12 m of ground at half a body length apart: before, three pairs ran
    through each other; now the ones that found no clear path and would touch are left
    out, with a warning, and no two bodies of those published touch on any frame."""
    from bestiary.geometry.world.crowd import touching
    from bestiary.usd.world import read_crowd

    world = build_world(TINY, tmp_path, cache_dir=cache,
                        overrides=[*LIGHT, "terrain.size=12.0"])
    runs, info, _ = read_crowd(world)
    assert 6 <= len(runs) < 12
    assert any("left out" in r.getMessage() for r in caplog.records), caplog.text
    assert touching(runs, info) == set()
    assert check_file(world) == []


@pytest.mark.usd_diagnostics("*Could not open asset*")
def test_when_a_runner_finds_no_way_through_then_it_stands_and_watches(tmp_path, caplog,
                                                                       cache):
    """12 creatures on 20 m: one finds no path clear of the others. Before, it ran on the
    path with the most room (and would have been left out had its body touched another's);
    now it stands on its own legs and plays its idle where no one passes, and the others
    keep clear of it. No two bodies touch, every foot is on the ground, nobody is left out."""
    from bestiary.geometry.world.crowd import touching
    from bestiary.usd.world import read_crowd

    caplog.set_level("INFO", logger="bestiary")
    world = build_world(TINY, tmp_path, cache_dir=cache,
                        overrides=[*LIGHT, "terrain.size=20.0"])
    runs, info, _ = read_crowd(world)
    assert len(runs) == 12
    assert any("stand where they are" in r.getMessage() for r in caplog.records)
    assert touching(runs, info) == set()
    assert check_file(world) == []
    stage = Usd.Stage.Open(str(world))
    still = [prim for prim in stage.GetPrimAtPath("/World/Creatures").GetChildren()
             if prim.GetVariantSets().GetVariantSelection("animation") in ("idle", "graze")]
    assert len(still) >= 1
    assert standing_feet_gaps(world, stage, still).max() <= 0.02


@pytest.mark.usd_diagnostics("*Could not open asset*")
def test_when_creatures_stand_idle_then_they_stand_on_their_own_legs(tmp_path, cache):
    """population.motion = "idle": each creature plays its own phase of its species' idle,
    tilted to the ground under it and its legs bent onto it; every foot of every creature
    within 2 cm of the terrain on every frame, read back through UsdSkel (before: placed
    level at the height under its middle, feet up to centimetres off on a slope)."""
    world = build_world(TINY, tmp_path, cache_dir=cache,
                        overrides=[*LIGHT, 'population.motion="idle"'])
    assert check_file(world) == []
    stage = Usd.Stage.Open(str(world))
    prims = stage.GetPrimAtPath("/World/Creatures").GetChildren()
    played = [prim.GetVariantSets().GetVariantSelection("animation") for prim in prims]
    # about half graze (population.graze_share), where their heads reach the ground
    assert set(played) == {"idle", "graze"}, played
    gaps = standing_feet_gaps(world, stage, prims)
    assert gaps.max() <= 0.02, (np.mean(gaps <= 0.02), gaps.max())
    # and no head goes into the ground: a grazer whose head would, uphill of its feet,
    # idles there instead (population.GRAZE_SINK)
    from bestiary.geometry.world.crowd import crowd_figures
    from bestiary.stages.world.population import GRAZE_SINK
    from bestiary.usd.world import read_crowd

    runs, info, height = read_crowd(world)
    assert len(runs) == len(prims)
    assert crowd_figures(runs, info, height, 24.0)["sinks"].max() <= GRAZE_SINK + 1e-6


def standing_feet_gaps(world, stage, prims) -> np.ndarray:
    """How far (metres) the stance feet of the standing creatures `prims` are off the
    terrain under them, on every frame, read back through UsdSkel; each also asserted not
    to wander."""
    from bestiary.usd.world import species_info

    height = terrain_height(stage)
    frames = range(int(stage.GetStartTimeCode()), int(stage.GetEndTimeCode()) + 1)
    gaps, species = [], {}
    for prim in prims:
        [source] = UsdSkel.BindingAPI(prim).GetAnimationSourceRel().GetTargets()
        assert source.name == prim.GetName()
        anim = stage.GetPrimAtPath(source)
        data = anim.GetCustomDataByKey("bestiary")
        name = prim.GetName().rsplit("_", 1)[0]
        if name not in species:
            species[name] = species_info(world.parent / "creatures" / name / f"{name}.usda")
        clip = species[name]
        rig = clip[prim.GetVariantSets().GetVariantSelection("animation")]["rig"]
        scale = UsdGeom.Xformable(prim).GetOrderedXformOps()[-1].Get()[0]
        placed = feet_through_usdskel(prim, data["stanceJoints"], frames)
        ground = np.array([[height(x, z) for x, _, z in row] for row in placed])
        rest = (rig.pose[1][:, rig.feet, 1].min(axis=0) - clip["low"]) * scale
        gaps.append(np.abs(placed[..., 1] - ground - rest).ravel())
        # standing: the feet do not wander
        assert np.ptp(placed[..., [0, 2]], axis=0).max() < 0.01, prim.GetPath()
    return np.concatenate(gaps)
