"""A world is staged, validated and published whole, and pins the creatures it composes
(issue 16)."""

import shutil

import pytest
from conftest import DATA, EXAMPLES, tree_files
from pxr import Sdf
from test_publish import killed_run

from bestiary.genome.formats import load_genome
from bestiary.publish import live_version, versions_dir
from bestiary.runner import load_pipeline_config, run_iter
from bestiary.validators import check_file
from bestiary.world import build_world

TINY = DATA / "configs" / "valid" / "world_tiny.toml"
LIGHT = ["mesh.triangle_budget=1500", "smooth.lod_budgets=[600]", "uv.resolution=64",
         "texture.resolution=64", 'texture.looks=["hippo"]',
         "animate.graze=false"]   # not what these check: a clip fewer to make and validate
SHORT_CLIP = [*LIGHT, "animate.min_frames=12"]


def build_lizard(out, overrides):
    pipeline = load_pipeline_config(None, list(overrides))
    list(run_iter(load_genome(EXAMPLES / "lizard.toml"), pipeline, out))


@pytest.fixture(scope="module")
def world_out(tmp_path_factory):
    out = tmp_path_factory.mktemp("world")
    build_world(TINY, out, cache_dir=None, overrides=LIGHT)
    return out


def test_the_world_holds_its_own_copy_of_each_species(world_out):
    world = world_out / "world"
    assert world.is_symlink()
    assert sorted(p.name for p in (world / "creatures").iterdir()) == ["lizard",
                                                                      "tiny_species00"]
    layer = Sdf.Layer.FindOrOpen(str(world / "population.usdc"))
    references = {str(ref.assetPath) for prim in layer.GetPrimAtPath("/World/Creatures")
                  .nameChildren for ref in prim.referenceList.prependedItems}
    assert references == {"./creatures/lizard/lizard.usda",
                          "./creatures/tiny_species00/tiny_species00.usda"}


def test_rebuilding_a_creature_in_the_output_folder_leaves_the_world_unchanged(world_out,
                                                                             tmp_path):
    before = tree_files(world_out / "world")
    # the README's next command after `make world`, with a clip shorter than the shot
    build_lizard(world_out, SHORT_CLIP)
    assert tree_files(world_out / "world") == before
    assert check_file(world_out / "world" / "world.usda") == []
    (world_out / "creatures" / "lizard").unlink()       # deleting it changes nothing either
    shutil.rmtree(versions_dir(world_out / "creatures" / "lizard"))
    assert tree_files(world_out / "world") == before
    assert check_file(world_out / "world" / "world.usda") == []


@pytest.mark.usd_diagnostics("*Could not open asset*")
def test_a_world_whose_clip_is_shorter_than_the_shot_is_a_finding(tmp_path):
    """The world as bestiary <= 0.3 left it after that rebuild, made by hand. Its creatures
    share their species' runs (no leg IK: a creature with its own run carries it for the
    whole shot, whatever the asset's clip)."""
    build_world(TINY, tmp_path / "shared", cache_dir=None,
                overrides=[*LIGHT, "population.leg_ik_limit=0"])
    broken = tmp_path / "world"
    shutil.copytree(tmp_path / "shared" / "world", broken)
    build_lizard(tmp_path / "short", SHORT_CLIP)
    shutil.rmtree(broken / "creatures" / "lizard")
    shutil.copytree(tmp_path / "short" / "creatures" / "lizard", broken / "creatures" / "lizard")
    findings = [f for f in check_file(broken / "world.usda") if f.code == "WORLD.004"]
    lizards = [f for f in findings if "/World/Creatures/lizard_" in f.at]
    assert lizards and len(lizards) == len(findings)
    assert "holds one pose while it moves" in lizards[0].message


@pytest.mark.usd_diagnostics("*Could not open asset*")
def test_a_world_rebuild_killed_at_any_moment_leaves_a_whole_old_or_new_world(tmp_path):
    out, cache = tmp_path / "out", tmp_path / "cache"     # the species come from the cache
    build_world(TINY, out, cache_dir=cache, overrides=LIGHT)
    old = tree_files(out / "world")
    new_overrides = [*LIGHT, "animate.min_frames=120"]
    reference = tmp_path / "reference"
    build_world(TINY, reference, cache_dir=cache, overrides=new_overrides)
    new = tree_files(reference / "world")
    assert old != new
    args = ["world", TINY, "-o", out, "--cache-dir", cache, *[a for o in new_overrides
                                                              for a in ("--set", o)]]
    probe = killed_run(10**9, *args, only="world")     # the world's own writes and moves
    assert probe.returncode == 0, probe.stderr
    # counted again as the killed runs start: the new world kept as an older version
    # (publish.keep), which that publication replaces
    build_world(TINY, out, cache_dir=cache, overrides=LIGHT)
    # each killed run starts from this state, restored file for file and link for link (a
    # rebuild of the old world would make it again, at two seconds a time)
    start = tmp_path / "start"
    shutil.copytree(out, start, symlinks=True)
    probe = killed_run(10**9, *args, only="world")
    assert probe.returncode == 0, probe.stderr
    changes = int(probe.stdout.rsplit("changes=", 1)[1])
    assert changes >= 8     # terrain, splat, colour, props, population, world, rename, swap
    # every moment of the publication (the version rename, the swap, the clean-up) and a
    # few while the staged files are written (all alike: only staging has changed)
    moments = sorted({*range(max(1, changes - 3), changes + 1), changes // 2})
    seen = set()
    for kill_at in moments:
        shutil.rmtree(out)
        shutil.copytree(start, out, symlinks=True)
        run = killed_run(kill_at, *args, only="world")
        assert run.returncode == -9, (kill_at, run.stderr[-500:])
        state = tree_files(out / "world")
        assert state in (old, new), f"killed at change {kill_at} of {changes}: a mix"
        seen.add("new" if state == new else "old")
    assert seen == {"old", "new"}
    build_world(TINY, out, cache_dir=cache, overrides=LIGHT)
    leftovers = [p.name for p in versions_dir(out / "world").iterdir()
                 if p.name.startswith("staging-")]
    assert leftovers == []
    kept = [p.name for p in versions_dir(out / "world").iterdir() if p.is_dir()]
    assert live_version(out / "world").name in kept and len(kept) <= 3    # publish.keep


@pytest.mark.usd_diagnostics("*Could not open asset*")
def test_a_world_leaves_the_users_own_build_of_a_species_and_its_package_alone(tmp_path, cli):
    """Issue 40: `bestiary world` into the folder where the user built and packaged the
    lizard with other settings replaced out/creatures/lizard with the world's build of it
    (a longer clip) and the .usdz `bestiary package` wrote beside it was gone."""
    out = tmp_path / "out"
    build_lizard(out, LIGHT)
    asset = out / "creatures" / "lizard" / "lizard.usda"
    packaged = cli("package", asset)
    assert packaged.code == 0, packaged.err
    (out / "creatures" / "lizard" / "notes.txt").write_text("approved by the lead\n")
    before = tree_files(out / "creatures" / "lizard")
    assert {"lizard.usdz", "notes.txt"} <= set(before)
    build_world(TINY, out, cache_dir=None, overrides=LIGHT)
    assert tree_files(out / "creatures" / "lizard") == before
    assert sorted(p.name for p in (out / "creatures").iterdir()) == [".lizard.versions",
                                                                    "lizard"]
    # the world's species are its own: built into its hidden space, pinned in the world
    world_lizard = out / "world" / "creatures" / "lizard" / "lizard.usda"
    assert tree_files(world_lizard.parent) != before
    assert cli("validate", "--strict", out).code == 0
