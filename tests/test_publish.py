"""Assets and worlds are published as one unit: old or new, never a mix (issue 16)."""

import os
import subprocess
import sys
import textwrap

import pytest
from conftest import DATA, EXAMPLES, REPO, tree_files

from bestiary.cache import StageCache
from bestiary.genome.formats import load_genome
from bestiary.publish import Publication, live_version, up_to_date, versions_dir, walk_files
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
    folder = versions_dir(out / "creatures" / "lizard")
    return sorted(p.name for p in folder.iterdir()
                  if p.name != "lock" and p.suffix != ".keys") if folder.is_dir() else []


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
    for kill_at in range(1, changes + 1):
        build_lizard(out, OLD)                         # start from the old asset each time
        assert len(hidden_leftovers(out)) == 1         # the next run cleaned up after the kill
        run = killed_run(kill_at, *args)
        assert run.returncode == -9, (kill_at, run.stderr)
        state = tree_files(out / "creatures" / "lizard")
        assert state in (old, new), f"killed at change {kill_at}: a mix of old and new"
        seen.add("new" if state == new else "old")
    assert seen == {"old", "new"}       # the kills fell on both sides of the swap
    build_lizard(out, NEW)
    assert hidden_leftovers(out) == [live_version(out / "creatures" / "lizard").name]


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
    for text in ("one", "two", "two"):
        with Publication(target) as pub:
            (pub.staging / "a.txt").write_text(text)
            version = pub.commit()
        assert target.is_symlink() and not os.path.isabs(os.readlink(target))
        assert live_version(target) == version
    assert sorted(p.name for p in versions_dir(target).iterdir()) == [version.name, "lock"]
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
    assert sorted(p.name for p in versions_dir(target).iterdir()) == [
        live_version(target).name, "lock"]


def test_a_version_records_the_keys_that_published_it(tmp_path):
    target = tmp_path / "creatures" / "lizard"
    for text, key in (("one", "k1"), ("two", "k2"), ("two", "k3")):
        with Publication(target) as pub:
            (pub.staging / "a.txt").write_text(text)
            version = pub.commit(key)
    assert up_to_date(target, "k2") == up_to_date(target, "k3") == version
    assert up_to_date(target, "k1") is None and up_to_date(target, "") is None
    # the retired version's record went with it
    assert sorted(p.name for p in versions_dir(target).iterdir()) == \
        [version.name, f"{version.name}.keys", "lock"]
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
