"""Assets and worlds are published as one unit: old or new, never a mix (issue 16)."""

import os
import subprocess
import sys
import textwrap

import pytest
from conftest import DATA, EXAMPLES, REPO, TEST_SIZE, tree_files

from bestiary.cache import StageCache
from bestiary.errors import ConfigError
from bestiary.genome.formats import load_genome
from bestiary.publish import (
    Publication,
    intact,
    list_versions,
    live_version,
    up_to_date,
    user_files,
    versions_dir,
    walk_files,
)
from bestiary.runner import load_pipeline_config, run_iter

LIGHT = DATA / "configs" / "valid" / "skeleton_only.toml"
OLD, NEW = ['asset.asset_version="1"'], ['asset.asset_version="2"']

# Runs a command in a child process that kills itself with SIGKILL at its Nth file-system
# change made while writing or publishing (bestiary.fileio and bestiary.publish): a
# deterministic kill at every moment, the final moves included (KILL_ONLY: only changes to
# paths that hold this text count). Prints how many changes a run that was not killed made.
KILLER = textwrap.dedent("""
    import os, shutil, signal, sys
    import bestiary.fileio, bestiary.publish
    from bestiary.cli import main

    kill_at, count = int(sys.argv[1]), [0]
    only = os.environ.get("KILL_ONLY", "")   # count only changes to paths holding this

    class Counting:
        def __init__(self, real, names):
            self.real, self.names = real, names
        def __getattr__(self, name):
            value = getattr(self.real, name)
            if name not in self.names:
                return value
            def changed(*args, **kwargs):
                if only and not any(only in str(a) for a in args):
                    return value(*args, **kwargs)
                count[0] += 1
                if count[0] == kill_at:
                    os.kill(os.getpid(), signal.SIGKILL)
                return value(*args, **kwargs)
            return changed

    CHANGES = {"rename", "replace", "symlink", "link", "unlink", "rmdir", "chmod"}
    for module in (bestiary.fileio, bestiary.publish):
        module.os = Counting(os, CHANGES)
    bestiary.publish.shutil = Counting(shutil, {"rmtree", "copy2"})
    code = main(sys.argv[2:])
    print(f"changes={count[0]}")
    sys.exit(code)
""")


def killed_run(kill_at: int, *args, only: str = "") -> subprocess.CompletedProcess:
    env = {**os.environ, "PYTHONPATH": str(REPO), "KILL_ONLY": only}
    return subprocess.run([sys.executable, "-c", KILLER, str(kill_at), *map(str, args)],
                          capture_output=True, text=True, env=env, timeout=300)


def build_lizard(out, overrides):
    pipeline = load_pipeline_config(LIGHT, list(overrides))
    list(run_iter(load_genome(EXAMPLES / "lizard.toml"), pipeline, out))
    return tree_files(out / "creatures" / "lizard")


def hidden_leftovers(out):
    """What killed runs left of the lizard: staging folders and half-made links."""
    target = out / "creatures" / "lizard"
    folder = versions_dir(target)
    staging = [p.name for p in folder.iterdir() if p.name.startswith("staging-")] \
        if folder.is_dir() else []
    return sorted(staging + [p.name for p in target.parent.iterdir()
                             if p.name.startswith(".lizard.link-")])


def kept_versions(target):
    """The version folders kept of `target` (live and older), by name."""
    return sorted(p.name for p in versions_dir(target).iterdir()
                  if p.is_dir() and not p.name.startswith("staging-"))


@pytest.mark.slow
def test_a_rebuild_killed_at_any_moment_leaves_a_whole_old_or_new_asset(tmp_path):
    out = tmp_path / "out"
    new = build_lizard(tmp_path / "reference", NEW)
    old = build_lizard(out, OLD)
    assert old != new
    args = ["build", EXAMPLES / "lizard.toml", "-o", out, "--config", LIGHT, "--no-cache",
            "--set", NEW[0]]
    probe = killed_run(10**9, *args)
    assert probe.returncode == 0, probe.stderr
    changes = int(probe.stdout.rsplit("changes=", 1)[1])
    assert changes >= 6        # the staged files' renames, the version rename, the swap, ...
    seen = set()
    # every change at BESTIARY_TEST_SIZE >= 50; at CI's size every moment of the publication
    # (the last four: the version's rename, the swap, the clean-up) and the first and middle
    # of the staged writes (all alike: files renamed into the staging folder)
    moments = range(1, changes + 1) if TEST_SIZE >= 50 else \
        sorted({1, changes // 2, *range(max(1, changes - 3), changes + 1)})
    for kill_at in moments:
        build_lizard(out, OLD)                         # start from the old asset each time
        assert hidden_leftovers(out) == []             # the next run cleaned up after the kill
        assert len(kept_versions(out / "creatures" / "lizard")) <= 3     # publish.keep
        run = killed_run(kill_at, *args)
        assert run.returncode == -9, (kill_at, run.stderr)
        state = tree_files(out / "creatures" / "lizard")
        assert state in (old, new), f"killed at change {kill_at}: a mix of old and new"
        seen.add("new" if state == new else "old")
    assert seen == {"old", "new"}       # the kills fell on both sides of the swap
    build_lizard(out, NEW)
    assert hidden_leftovers(out) == []
    assert live_version(out / "creatures" / "lizard").name in kept_versions(
        out / "creatures" / "lizard")


def test_leftover_staging_of_dead_runs_is_removed_and_never_validated(tmp_path, cli):
    out = tmp_path / "out"
    build_lizard(out, OLD)
    folder = versions_dir(out / "creatures" / "lizard")
    dead = folder / "staging-otherhost-123-0"
    dead.mkdir()
    (dead / "lizard.usda").write_text("#usda 1.0\nnot usd at all\n")
    legacy = out / "creatures" / ".lizard.staging-4194999"      # bestiary <= 0.3, pid gone
    legacy.mkdir()
    (legacy / "lizard.usda").write_text("#usda 1.0\nbroken\n")
    result = cli("validate", "--strict", out)
    assert result.code == 0, result.err
    assert "staging" not in result.out + result.err
    os.utime(dead, (0, 0))                 # another host's staging, untouched for a day
    build_lizard(out, NEW)
    assert not dead.exists() and not legacy.exists()


def test_a_live_staging_folder_of_a_running_build_is_kept(tmp_path):
    target = tmp_path / "creatures" / "lizard"
    with Publication(target) as running:
        with Publication(target) as other:
            (other.staging / "x.txt").write_text("x")
            other.commit()
        assert running.staging.is_dir()
    assert (target / "x.txt").read_text() == "x"


def test_a_published_folder_is_a_link_to_a_version_named_by_its_content(tmp_path):
    target = tmp_path / "creatures" / "lizard"
    made = []
    for text in ("one", "two", "two"):
        with Publication(target) as pub:
            (pub.staging / "a.txt").write_text(text)
            made.append(pub.commit())
        assert target.is_symlink() and not os.path.isabs(os.readlink(target))
        assert live_version(target) == made[-1]
    version = made[-1]
    assert made[1] == version and made[0] != version    # the same bytes, the same version
    assert sorted(p.name for p in versions_dir(target).iterdir()) == sorted(
        [made[0].name, f"{made[0].name}.json", version.name, f"{version.name}.json", "lock"])
    assert [p.name for p in walk_files(tmp_path)] == ["a.txt"]


def test_a_folder_from_before_versioning_is_replaced(tmp_path):
    target = tmp_path / "creatures" / "lizard"
    target.mkdir(parents=True)
    (target / "old.txt").write_text("old")
    with Publication(target) as pub:
        (pub.staging / "new.txt").write_text("new")
        pub.commit()
    assert sorted(p.name for p in target.iterdir()) == ["new.txt"]


@pytest.mark.parametrize("failure", ["error", "interrupt"])
def test_a_failed_publication_leaves_the_old_version(tmp_path, failure):
    target = tmp_path / "lizard"
    with Publication(target) as pub:
        (pub.staging / "a.txt").write_text("old")
        pub.commit()
    with pytest.raises((RuntimeError, KeyboardInterrupt)):
        with Publication(target) as pub:
            (pub.staging / "a.txt").write_text("new")
            raise RuntimeError("stage failed") if failure == "error" else KeyboardInterrupt
    assert (target / "a.txt").read_text() == "old"
    live = live_version(target).name
    assert sorted(p.name for p in versions_dir(target).iterdir()) == [live, f"{live}.json",
                                                                     "lock"]


def test_a_version_records_the_keys_that_published_it(tmp_path):
    target = tmp_path / "creatures" / "lizard"
    for text, key in (("one", "k1"), ("two", "k2"), ("two", "k3")):
        with Publication(target, keep=1) as pub:
            (pub.staging / "a.txt").write_text(text)
            version = pub.commit(key)
    assert up_to_date(target, "k2") == up_to_date(target, "k3") == version
    assert up_to_date(target, "k1") is None and up_to_date(target, "") is None
    # the retired version's record went with it
    assert sorted(p.name for p in versions_dir(target).iterdir()) == \
        [version.name, f"{version.name}.json", f"{version.name}.keys", "lock"]
    (version / "a.txt").write_text("edited by hand")      # its bytes are no longer its name
    assert up_to_date(target, "k2") is None


def test_an_unchanged_rebuild_runs_nothing_and_an_edited_one_publishes_again(tmp_path):
    genome, pipeline = load_genome(EXAMPLES / "lizard.toml"), load_pipeline_config(LIGHT)
    out, cache = tmp_path / "out", StageCache(tmp_path / "cache")
    first, again = [], []
    assert len(list(run_iter(genome, pipeline, out, cache, first))) == len(pipeline.stages)
    assert list(run_iter(genome, pipeline, out, cache, again)) == [] and again == first
    # another config, an edited file or no cache: every stage runs again (from the cache)
    other = load_pipeline_config(LIGHT, NEW)
    assert len(list(run_iter(genome, other, out, cache))) == len(pipeline.stages)
    assert len(list(run_iter(genome, other, out, cache))) == 0
    asset = out / "creatures" / "lizard" / "lizard.usda"
    asset.write_text(asset.read_text() + "\n")
    assert len(list(run_iter(genome, other, out, cache))) == len(pipeline.stages)
    assert len(list(run_iter(genome, other, out, None))) == len(pipeline.stages)


def publish_text(target, text, keep=3, name="a.txt"):
    with Publication(target, keep=keep) as pub:
        (pub.staging / name).write_text(text)
        return pub.commit()


def test_the_last_keep_versions_are_kept_the_most_recently_live_first(tmp_path):
    target = tmp_path / "creatures" / "lizard"
    made = [publish_text(target, text) for text in ("one", "two", "three", "four")]
    assert kept_versions(target) == sorted(v.name for v in made[1:])
    assert [v.name for v in list_versions(target)] == [v.name for v in reversed(made[1:])]
    assert [v.live for v in list_versions(target)] == [True, False, False]
    assert (made[1] / "a.txt").read_text() == "two"          # an older version, whole
    publish_text(target, "five", keep=1)
    assert kept_versions(target) == [live_version(target).name]
    assert sorted(p.name for p in versions_dir(target).iterdir()) == sorted(
        [live_version(target).name, f"{live_version(target).name}.json", "lock"])


def test_files_added_beside_a_published_asset_are_carried_into_the_next_version(tmp_path):
    target = tmp_path / "creatures" / "lizard"
    first = publish_text(target, "one")
    (target / "notes.txt").write_text("approved")
    (target / "sub").mkdir()
    (target / "sub" / "a.txt").write_text("the user's, under another folder")
    (target / "b.txt").write_text("the user's b")
    with Publication(target) as pub:
        (pub.staging / "a.txt").write_text("two")
        (pub.staging / "b.txt").write_text("the build's b")    # the build's own file wins
        second = pub.commit()
    assert (target / "notes.txt").read_text() == "approved"
    assert (target / "sub" / "a.txt").read_text() == "the user's, under another folder"
    assert (target / "b.txt").read_text() == "the build's b"
    assert (first / "b.txt").read_text() == "the user's b"   # still in the kept version
    assert user_files(second) == ["notes.txt", "sub/a.txt"]
    assert intact(second) and intact(first)    # added files are not edits
    # and a rebuild that would publish the same bytes is still up to date
    with Publication(target) as pub:
        (pub.staging / "a.txt").write_text("two")
        (pub.staging / "b.txt").write_text("the build's b")
        assert pub.commit("k") == second


def test_a_package_beside_an_asset_survives_the_next_build_and_leaves_it_up_to_date(
        tmp_path, cli):
    genome, pipeline = load_genome(EXAMPLES / "lizard.toml"), load_pipeline_config(LIGHT)
    out, cache = tmp_path / "out", StageCache(tmp_path / "cache")
    list(run_iter(genome, pipeline, out, cache))
    asset = out / "creatures" / "lizard" / "lizard.usda"
    assert cli("package", asset).code == 0
    package = asset.with_suffix(".usdz").read_bytes()
    assert list(run_iter(genome, pipeline, out, cache)) == []          # still up to date
    other = load_pipeline_config(LIGHT, NEW)
    assert len(list(run_iter(genome, other, out, cache))) == len(other.stages)
    assert asset.with_suffix(".usdz").read_bytes() == package           # carried along


def test_a_hand_edited_published_file_is_kept_in_the_previous_version(tmp_path):
    """docs/pipeline.md: "the build publishes a new version beside the edited one, which is
    kept like any older version"."""
    text = (REPO / "docs" / "pipeline.md").read_text()
    assert "publishes a new version beside the edited one, which is\nkept" in text
    target = tmp_path / "creatures" / "lizard"
    first = publish_text(target, "one")
    (target / "a.txt").write_text("edited by hand")
    assert not intact(first)
    again = publish_text(target, "one")                    # the same build again
    assert again != first and again.name.startswith(first.name)
    assert (target / "a.txt").read_text() == "one"
    assert (first / "a.txt").read_text() == "edited by hand"
    assert [(v.name, v.live, v.edited) for v in list_versions(target)] == [
        (again.name, True, False), (first.name, False, True)]


def test_versions_and_rollback_on_the_command_line(tmp_path, cli):
    out = tmp_path / "out"
    target = out / "creatures" / "lizard"
    old = publish_text(target, "old")
    new = publish_text(target, "new")
    listed = cli("versions", "lizard", "-o", out)
    assert listed.code == 0, listed.err
    rows = listed.out.splitlines()
    assert [row.split()[:2] for row in rows] == [["*", new.name], [old.name, rows[1].split()[1]]]
    assert "live" in rows[0] and "live" not in rows[1]
    rolled = cli("rollback", "lizard", old.name[:6], "-o", out)
    assert rolled.code == 0, rolled.err
    assert rolled.out == f"{target}\n"
    assert live_version(target) == old and (target / "a.txt").read_text() == "old"
    assert not os.path.isabs(os.readlink(target))
    assert cli("versions", "lizard", "-o", out).out.splitlines()[0].split()[:2] == ["*",
                                                                                   old.name]
    # a rollback is the most recently live: the next publication keeps it
    publish_text(target, "newer", keep=2)
    assert kept_versions(target) == sorted([old.name, live_version(target).name])


@pytest.mark.parametrize(("args", "message"), [
    (["versions", "nobody"], "creatures/nobody: nothing is published here"),
    (["rollback", "lizard", "0000"], "version '0000' is not one of the kept versions"),
    (["rollback", "lizard", "ab"], "version 'ab' is not one of the kept versions"),
    (["rollback", "../lizard", "0000"], "NAME is a creature's name"),
])
def test_bad_names_and_versions_are_one_line_and_exit_2(tmp_path, cli, args, message):
    out = tmp_path / "out"
    publish_text(out / "creatures" / "lizard", "one")
    result = cli(*args, "-o", out)
    assert result.code == 2 and result.out == ""
    assert len(result.err.splitlines()) == 1 and message in result.err, result.err


def test_publish_keep_is_a_config_key_that_leaves_the_assets_bytes_alone(tmp_path):
    genome = load_genome(EXAMPLES / "lizard.toml")
    one = load_pipeline_config(LIGHT, ["publish.keep=1"])
    assert one.publish.keep == 1 and load_pipeline_config(LIGHT).publish.keep == 3
    assert one.hash() == load_pipeline_config(LIGHT).hash()
    assert one.resolved()["publish"] == {"keep": 1}
    out = tmp_path / "out"
    list(run_iter(genome, load_pipeline_config(LIGHT), out))
    list(run_iter(genome, load_pipeline_config(LIGHT, [*NEW, "publish.keep=1"]), out))
    assert kept_versions(out / "creatures" / "lizard") == [
        live_version(out / "creatures" / "lizard").name]
    with pytest.raises(ConfigError) as raised:
        load_pipeline_config(LIGHT, ["publish.keep=0"])
    assert "$.publish.keep" in raised.value.problems[0]


def test_an_edited_older_version_is_not_replaced_by_a_build_of_its_bytes(tmp_path):
    target = tmp_path / "creatures" / "lizard"
    first = publish_text(target, "one")
    (target / "a.txt").write_text("edited by hand")
    publish_text(target, "two")                          # the edited one is kept, older
    again = publish_text(target, "one")                  # the first build's bytes again
    assert again != first and (first / "a.txt").read_text() == "edited by hand"
    assert (target / "a.txt").read_text() == "one"
