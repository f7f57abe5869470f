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
    # each instance root is the creature's SkelRoot (so its skins deform) playing the idle
    for prim in instances:
        assert prim.IsA(UsdSkel.Root)
        assert prim.GetVariantSets().GetVariantSelection("animation") == "idle"
        source = UsdSkel.BindingAPI(prim).GetAnimationSourceRel().GetTargets()
        assert [p.name for p in source] == ["Idle"]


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
