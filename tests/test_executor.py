"""Executors: in-process, a process pool and a real Dask LocalCluster give byte-identical
worlds; crashed workers are retried, and a build that keeps crashing is reported by name
while the others finish and stay cached."""

import hashlib
import re
import time
from functools import partial

import pytest
from conftest import DATA, EXAMPLES, tree_files
from faults import (
    after_pinned,
    after_terrain,
    crash_always,
    crash_once,
    damage_skin_after_build,
    hang,
)

from bestiary.errors import InputError, StageError, ValidationFailed
from bestiary.executor import ExecutorSpec, choose, run_builds
from bestiary.genome.formats import load_genome
from bestiary.progress import Progress, StderrSink, reporting
from bestiary.runner import load_pipeline_config
from bestiary.world import build_world

# writing world.usda in memory cannot resolve its relative references yet (expected)
pytestmark = pytest.mark.usd_diagnostics("*Could not open asset*")

TINY = DATA / "configs" / "valid" / "world_tiny.toml"
LIGHT = ["mesh.triangle_budget=2000", "smooth.lod_budgets=[800]", "uv.resolution=128",
         "texture.resolution=128", 'texture.looks=["hippo"]',
         "animate.graze=false"]   # not what these check: a clip fewer to make and validate


def digest(root):
    """What is published under root (through the published links)."""
    return {name: hashlib.sha256(data).hexdigest() for name, data in tree_files(root).items()}


@pytest.fixture(scope="module")
def inline_world(tmp_path_factory):
    out = tmp_path_factory.mktemp("inline")
    build_world(TINY, out, cache_dir=None, overrides=LIGHT)
    return digest(out)


@pytest.mark.parametrize("spec", [ExecutorSpec("processes", jobs=2),
                                  ExecutorSpec("dask", jobs=2)], ids=["processes", "dask"])
def test_every_executor_builds_the_same_world(inline_world, tmp_path, spec):
    build_world(TINY, tmp_path, cache_dir=None, overrides=LIGHT, executor=spec)
    assert digest(tmp_path) == inline_world


def test_while_the_species_build_in_workers_the_terrain_is_made_and_told_after_them(
        inline_world, tmp_path):
    """The world's species-free stages (terrain, props) run in this process while the
    species build in worker processes: each build here waits for the terrain to be staged
    (it would fail after 60 s). Their progress lines still come after the species', and
    the world is the inline one to the byte."""
    from bestiary.progress import CallbackSink

    lines = []
    with reporting(CallbackSink(lines.append)):
        build_world(TINY, tmp_path, cache_dir=None, overrides=LIGHT,
                    executor=ExecutorSpec("processes", jobs=2),
                    build=partial(after_terrain, str(tmp_path)))
    assert digest(tmp_path) == inline_world
    built = [k for k, line in enumerate(lines) if " built in " in line]
    terrain = [k for k, line in enumerate(lines) if line.startswith("world: terrain")]
    assert built and terrain and max(built) < min(terrain), lines


def test_a_species_is_pinned_into_the_world_as_its_build_arrives(inline_world, tmp_path):
    """With one worker the lizard builds first; the other species' build waits until the
    lizard is pinned into the world's staging folder (and fails after 60 s): the world pins
    and reads each species while the rest build. The world is the inline one to the byte."""
    build_world(TINY, tmp_path, cache_dir=None, overrides=LIGHT,
                executor=ExecutorSpec("processes", jobs=1),
                build=partial(after_pinned, str(tmp_path), "lizard"))
    assert digest(tmp_path) == inline_world


def test_the_world_validates_its_species_skins_without_judging_them_again(
        inline_world, tmp_path, monkeypatch):
    """The species builds (in worker processes) validated their skins; the world's MESH.002
    reuses those judgements by the skins' content, so this process judges none of them
    again, and the world is the inline one to the byte."""
    from collections import OrderedDict

    from bestiary.geometry import mesh_checks

    monkeypatch.setattr(mesh_checks, "_REPORTS", OrderedDict())   # (the inline world's)
    judged = []
    check_mesh = mesh_checks.check_mesh
    monkeypatch.setattr(mesh_checks, "check_mesh",
                        lambda *a, **k: judged.append(len(a[0])) or check_mesh(*a, **k))
    build_world(TINY, tmp_path, cache_dir=None, overrides=LIGHT,
                executor=ExecutorSpec("processes", jobs=2))
    assert digest(tmp_path) == inline_world
    assert judged == []


def test_a_skin_changed_after_its_species_validated_it_still_fails_the_world(tmp_path):
    """The judgements a world adopts are keyed by content, not by prim or file: a payload
    damaged after its build validated it is judged afresh, and nothing is published."""
    with pytest.raises(ValidationFailed) as failed:
        build_world(TINY, tmp_path, cache_dir=None, overrides=LIGHT,
                    executor=ExecutorSpec("processes", jobs=2),
                    build=partial(damage_skin_after_build, "lizard"))
    lines = [p for p in failed.value.problems if "MESH.002" in p]
    assert len(lines) >= 1 and all("/lizard" in p for p in lines), failed.value.problems
    assert "inconsistent winding" in lines[0]
    assert not (tmp_path / "world" / "world.usda").exists()


def test_skin_judgements_of_other_code_are_not_adopted():
    """A remote worker running another release judged with other code: its reports are
    dropped, and the world judges the skins itself."""
    from bestiary.executor import BuildOutcome
    from bestiary.geometry import mesh_checks
    from bestiary.geometry.mesh_checks import MeshReport
    from bestiary.world import adopt_judged_skins

    sound = MeshReport(vertices=4, faces=4, boundary_edges=0, nonmanifold_edges=0,
                       nonmanifold_vertices=0, misoriented_edges=0, components=1, genus=0,
                       volume=1.0, self_intersections=0, degenerate_faces=0)
    key = ("f" * 64, True)
    adopt_judged_skins(BuildOutcome("x", None, 0.0, skin_reports=("0" * 16, {key: sound})))
    assert key not in mesh_checks._REPORTS
    from bestiary.cache import code_identity
    adopt_judged_skins(BuildOutcome("x", None, 0.0, skin_reports=(code_identity(),
                                                                  {key: sound})))
    assert mesh_checks._REPORTS.pop(key) is sound


def genomes():
    return [load_genome(EXAMPLES / "lizard.toml"), load_genome(DATA / "genomes" / "legless.toml")]


def test_a_crashed_worker_is_retried(tmp_path):
    outcomes = list(run_builds(genomes(), load_pipeline_config(None, LIGHT), tmp_path / "out",
                               tmp_path / "cache", ExecutorSpec("processes", jobs=2),
                               build=partial(crash_once, "snake", str(tmp_path / "crashed"))))
    by_name = {o.name: o for o in outcomes}
    assert not by_name["snake"].error and by_name["snake"].attempts == 2
    assert by_name["snake"].asset.is_file() and (tmp_path / "crashed").exists()


def test_a_build_that_keeps_crashing_is_reported_and_the_rest_stay_cached(tmp_path, cli):
    outcomes = list(run_builds(genomes(), load_pipeline_config(None, LIGHT), tmp_path / "out",
                               tmp_path / "cache", ExecutorSpec("processes", jobs=2,
                                                                retries=1),
                               build=partial(crash_always, "snake")))
    by_name = {o.name: o for o in outcomes}
    assert by_name["snake"].error.startswith("failed 3 times:")   # shared pool + 2 isolated
    assert not by_name["lizard"].error and by_name["lizard"].asset.is_file()
    # a rerun finds lizard in the cache
    again = cli("build", EXAMPLES / "lizard.toml", "-o", tmp_path / "out", "--cache-dir",
                tmp_path / "cache", *sum((["--set", o] for o in LIGHT), []))
    assert again.code == 0 and all("cached" in line for line in again.err_lines
                                   if line.startswith("[") and "validate" not in line)


# the timeouts need builds far shorter than them: skeleton-only ones take well under 1 s,
# and 5 s leaves room for a worker's start on a loaded machine (three test workers, 2 cores)
QUICK = DATA / "configs" / "valid" / "skeleton_only.toml"


@pytest.mark.parametrize("kind", ["processes", "dask"])
def test_a_build_that_runs_over_its_timeout_is_stopped_and_reported(tmp_path, kind):
    started = time.perf_counter()
    outcomes = list(run_builds(genomes(), load_pipeline_config(QUICK), tmp_path / "out",
                               tmp_path / "cache", ExecutorSpec(kind, jobs=2, retries=0,
                                                                timeout=5.0),
                               build=partial(hang, "snake")))     # snake takes an hour
    by_name = {o.name: o for o in outcomes}
    assert "timeout" in by_name["snake"].error and by_name["snake"].asset is None
    assert not by_name["lizard"].error and by_name["lizard"].asset.is_file()
    assert time.perf_counter() - started < 240      # nowhere near the hour


def test_an_inline_build_with_a_timeout_runs_in_a_worker_process(tmp_path):
    spec = choose(None, 1, None, retries=0, timeout=5.0)
    assert spec.kind == "processes" and spec.jobs == 1
    [outcome] = run_builds([genomes()[1]], load_pipeline_config(QUICK), tmp_path, None,
                           ExecutorSpec("inline", retries=0, timeout=5.0),
                           build=partial(hang, "snake"))
    assert "timeout" in outcome.error       # and this process is still here to see it


def test_pipeline_errors_are_not_retried(tmp_path):
    # hulls alone cannot part parsley's fanned tails: a StageError
    bad = ['mesh.mesher="sweep"', 'mesh.sweep_join="hull"']
    genome = load_genome(DATA / "genomes" / "tricky" / "parsley_extremes.toml")
    [outcome] = run_builds([genome], load_pipeline_config(None, bad), tmp_path, None,
                           ExecutorSpec("inline"))
    assert outcome.attempts == 1 and "cannot make a sound" in outcome.error


def test_choosing_an_executor_and_bad_options():
    assert choose(None, 1, None).kind == "inline"
    assert choose(None, 4, None).kind == "processes"
    assert choose(None, 1, "tcp://farm:8786").kind == "dask"
    with pytest.raises(InputError) as info:
        ExecutorSpec("cloud", jobs=0, scheduler="farm:8786")
    assert info.value.problems == [
        "--executor: 'cloud' is not one of inline, processes, dask",
        "--jobs: 0 is less than 1",
        "--scheduler: 'farm:8786' is not a Dask address like tcp://host:8786"]


def test_progress_lines_give_count_rate_and_eta(capsys):
    from bestiary.executor import BuildOutcome

    with reporting(StderrSink()):
        progress = Progress(4)
    progress.update(BuildOutcome("lizard", None, 1.5))
    progress.update(BuildOutcome("hydra", None, 0.0, up_to_date=True))
    progress.update(BuildOutcome("snake", None, 0.0, error="boom", attempts=3))
    progress.update(BuildOutcome("grub", None, 0.0, error="boom"))
    lines = capsys.readouterr().err.splitlines()
    assert lines[0].startswith("[1/4] lizard built in 1.5 s (") and "/min, ETA" in lines[0]
    # issue 40: up-to-date and failed lines say nothing of a rate
    assert re.fullmatch(r"\[2/4\] hydra up to date \(ETA \d+:\d\d\)", lines[1]), lines[1]
    assert re.fullmatch(r"\[3/4\] snake failed: boom after 3 attempts \(ETA \d+:\d\d\)",
                        lines[2]), lines[2]
    assert lines[3] == "[4/4] grub failed: boom"


def test_parallel_cli_build_lists_assets_in_order(cli, tmp_path):
    result = cli("build", EXAMPLES / "lizard.toml", DATA / "genomes" / "legless.toml",
                 "--jobs", "2", "-o", tmp_path, "--no-cache",
                 *sum((["--set", o] for o in LIGHT), []))
    assert result.code == 0, result.err
    assert result.out.splitlines() == [str(tmp_path / "creatures/lizard/lizard.usda"),
                                       str(tmp_path / "creatures/snake/snake.usda")]


def test_world_reports_failed_species_and_writes_no_world(tmp_path):
    with pytest.raises(StageError) as info:
        build_world(TINY, tmp_path, cache_dir=tmp_path / "cache", overrides=LIGHT,
                    executor=ExecutorSpec("processes", jobs=2, retries=0),
                    build=partial(crash_always, "lizard"))
    assert any(p.startswith("species lizard: failed 2 times") for p in info.value.problems)
    assert not (tmp_path / "world" / "world.usda").exists()


def test_a_pool_workers_warnings_reach_stderr(tmp_path):
    """A fork inherited the CLI's logging; a worker started from the forkserver is given it,
    so a stage's warning in a pool still reaches the user (it was lost when the pools first
    moved to the forkserver)."""
    import subprocess
    import sys

    light = ["mesh.cells_per_radius=1.2", "mesh.triangle_budget=1500", "smooth.lod_budgets=[600]",
             "uv.resolution=64", "texture.resolution=64", 'texture.looks=["hippo"]']
    run = subprocess.run([sys.executable, "-m", "bestiary", "build", str(EXAMPLES / "lizard.toml"),
                          "-o", str(tmp_path), "--no-cache", "--timeout", "300", "-q",
                          *[a for o in light for a in ("--set", o)]],
                         capture_output=True, text=True, check=False)
    assert run.returncode == 0, run.stderr
    assert "WARNING bestiary.stages.mesh: grid spacing" in run.stderr


def _environment_of_worker(name: str) -> str | None:
    import os

    return os.environ.get(name)


def test_a_pool_worker_sees_the_environment_as_it_is_when_the_pool_starts(monkeypatch):
    """The forkserver keeps the environment of its own start; a setting made after it (a
    cache secret, a parts folder) still reaches the builds of a later pool."""
    from bestiary.executor import process_pool

    with process_pool(1) as pool:                      # the server starts here, if not before
        pool.submit(_environment_of_worker, "HOME").result()
    monkeypatch.setenv("BESTIARY_TEST_SETTING", "made later")
    with process_pool(1) as pool:
        assert pool.submit(_environment_of_worker, "BESTIARY_TEST_SETTING").result() == \
            "made later"


def test_a_world_with_worker_processes_finishes_in_a_fresh_process(tmp_path):
    """`bestiary world --jobs 2` hung for ever when pxr was not loaded as the command
    started: the terrain thread's first import of pxr and this thread's first import of
    multiprocessing's C extension each waited for the other (pxr's library initialisers want
    the GIL while holding the loader's lock). Tests in this process never see that, pxr
    being loaded long before, so a fresh process runs the command."""
    import subprocess
    import sys

    settings = [arg for key in LIGHT for arg in ("--set", key)]
    run = subprocess.run([sys.executable, "-m", "bestiary", "world", str(TINY), "-o",
                          str(tmp_path / "out"), "--jobs", "2", "--no-cache", "-q", *settings],
                         capture_output=True, text=True, timeout=120)
    assert run.returncode == 0, run.stderr[-2000:]
    assert (tmp_path / "out" / "world" / "world.usda").is_file()


def test_a_dask_run_prints_its_dashboard_address_once(cli, tmp_path):
    """Issue 40: a Dask run never said where its dashboard was."""
    result = cli("build", EXAMPLES / "lizard.toml", "--executor", "dask", "--jobs", "1",
                 "-o", tmp_path, "--no-cache", *sum((["--set", o] for o in LIGHT), []))
    assert result.code == 0, result.err
    lines = [line for line in result.err.splitlines() if "dashboard" in line]
    assert len(lines) == 1, result.err
    assert re.fullmatch(r"\[0/1\] Dask dashboard: http://[\w.\-]+:\d+/status", lines[0])
