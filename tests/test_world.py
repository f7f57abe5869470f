"""The first world: species built, instances on the terrain, a clean validation."""

import numpy as np
import pytest
from conftest import DATA
from pxr import Kind, Usd, UsdGeom, UsdSkel

from pipeline.errors import ConfigError
from pipeline.validators import check_file
from pipeline.world import build_world, load_world_config

TINY = DATA / "configs" / "valid" / "world_tiny.toml"
LIGHT = ["mesh.triangle_budget=2000", "smooth.lod_budgets=[800]", "uv.resolution=256",
         "texture.resolution=256"]


@pytest.fixture(scope="module")
def world(tmp_path_factory):
    out = tmp_path_factory.mktemp("world")
    return build_world(TINY, out, cache_dir=None, overrides=LIGHT)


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
    # instancing holds: one prototype per species and look at most
    looks = {p.GetVariantSets().GetVariantSelection("look") for p in instances}
    assert looks <= {"tiger", "hippo"} and len(stage.GetPrototypes()) <= 2 * 2
    assert stage.GetEndTimeCode() > stage.GetStartTimeCode()
    # each instance root is the creature's SkelRoot (so its skins deform) running its own
    # phase of the cycle, bound from outside the instances (prototypes stay shared)
    for prim in instances:
        assert prim.IsA(UsdSkel.Root)
        assert prim.GetVariantSets().GetVariantSelection("animation") == "run"
        [source] = UsdSkel.BindingAPI(prim).GetAnimationSourceRel().GetTargets()
        assert source.GetParentPath() == "/World/Anims"
        assert stage.GetPrimAtPath(source).IsA(UsdSkel.Animation)


def test_creatures_stand_on_the_terrain(world):
    stage = Usd.Stage.Open(str(world))
    ground = UsdGeom.Mesh(stage.GetPrimAtPath("/World/Terrain/Ground"))
    terrain = np.array(ground.GetPointsAttr().Get())
    cache = UsdGeom.BBoxCache(Usd.TimeCode.Default(), [UsdGeom.Tokens.default_])
    for prim in stage.GetPrimAtPath("/World/Creatures").GetChildren():
        box = cache.ComputeWorldBound(prim).ComputeAlignedRange()
        centre = np.array(box.GetMidpoint())
        nearest = terrain[np.argmin(np.linalg.norm(terrain[:, [0, 2]] - centre[[0, 2]], axis=1))]
        assert abs(box.GetMin()[1] - nearest[1]) < 0.6   # on the ground, within the relief


def test_when_world_config_is_bad_then_every_problem_is_located(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text('name = "x y"\nseed = -1\n[terrain]\nresolution = 1\n')
    with pytest.raises(ConfigError) as info:
        load_world_config(bad)
    assert [line.split(": ")[1] for line in info.value.problems] == [
        "$.name", "$.seed", "$.terrain.resolution"]


def terrain_height(stage):
    ground = UsdGeom.Mesh(stage.GetPrimAtPath("/World/Terrain/Ground"))
    points = np.array(ground.GetPointsAttr().Get())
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


def test_creatures_run_at_their_cycle_speed_with_feet_on_the_ground(world):
    stage = Usd.Stage.Open(str(world))
    height = terrain_height(stage)
    frames = range(int(stage.GetStartTimeCode()), int(stage.GetEndTimeCode()) + 1)
    worst = 0.0
    for prim in stage.GetPrimAtPath("/World/Creatures").GetChildren():
        xform = UsdGeom.Xformable(prim)
        [source] = UsdSkel.BindingAPI(prim).GetAnimationSourceRel().GetTargets()
        data = stage.GetPrimAtPath(source).GetCustomDataByKey("bestiary")
        scale = xform.GetOrderedXformOps()[-1].Get()[0]
        places = np.array([np.array(xform.ComputeLocalToWorldTransform(t))[3, [0, 2]]
                           for t in frames])
        steps = np.linalg.norm(np.diff(places, axis=0), axis=1)
        # no skating: the ground speed is the cycle's stride x frequency, scaled
        assert np.allclose(steps, data["speed"] * scale / 24.0, rtol=0.02), prim.GetPath()
        cache = UsdSkel.Cache()
        cache.Populate(UsdSkel.Root(prim), Usd.TraverseInstanceProxies())
        [binding] = cache.ComputeSkelBindings(UsdSkel.Root(prim), Usd.TraverseInstanceProxies())
        query = cache.GetSkelQuery(binding.GetSkeleton())
        names = [j.split("/")[-1] for j in query.GetJointOrder()]
        feet = [i for i, n in enumerate(names) if "foot" in n and "toe" not in n]
        # at rest a foot joint sits this far above the skin's lowest point (the ground)
        bind = np.array(binding.GetSkeleton().GetBindTransformsAttr().Get())
        body = UsdGeom.Mesh(stage.GetPrimAtPath(prim.GetPath().AppendChild("Body")))
        rest_gap = (min(bind[i][3][1] for i in feet)
                    - np.array(body.GetPointsAttr().Get())[:, 1].min()) * scale
        for t in frames:
            world_xf = np.array(xform.ComputeLocalToWorldTransform(t))
            skel = np.array(query.ComputeJointSkelTransforms(Usd.TimeCode(t)))
            lowest = min(((skel[i][3] @ world_xf)[:3] for i in feet), key=lambda p: p[1])
            gap = lowest[1] - height(lowest[0], lowest[2])
            worst = max(worst, abs(gap - rest_gap))
    # The cycle's IK plants the feet on a plane; the body is tilted to the plane under its
    # feet, so on this deliberately bumpy test terrain (1 m of relief over 12 m) the lowest
    # foot stays within a few centimetres to two decimetres of the ground. (The 2 cm
    # needs per-instance foot IK against the terrain: not built yet.)
    assert worst < 0.25, worst
