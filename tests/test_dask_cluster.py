"""A real Dask cluster, as a farm runs one: `dask scheduler` and `dask worker` started as
processes of their own in another working folder. A world built there with a relative `-o`
is byte-identical to one built in-process; a worker that dies mid-run is reported and its
build rerun; a cluster with no worker ends in exit 2 within --worker-wait."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from functools import partial
from pathlib import Path

import pytest
from conftest import DATA, tree_files
from faults import crash_once

from bestiary.executor import ExecutorSpec, _probe_folders
from bestiary.progress import CallbackSink, reporting
from bestiary.world import build_world

pytest.importorskip("distributed")
# writing world.usda in memory cannot resolve its relative references yet (expected)
pytestmark = pytest.mark.usd_diagnostics("*Could not open asset*")

TINY = DATA / "configs" / "valid" / "world_tiny.toml"
LIGHT = ["mesh.triangle_budget=2000", "smooth.lod_budgets=[800]", "uv.resolution=128",
         "texture.resolution=128", 'texture.looks=["hippo"]',
         "animate.graze=false"]   # not what these check: a clip fewer to make and validate
SETS = [arg for o in LIGHT for arg in ("--set", o)]
DASK = Path(sys.executable).parent / "dask"


class Cluster:
    """A scheduler and workers as separate processes, all in `home` (not the test's cwd)."""

    def __init__(self, home: Path):
        self.home, self.procs = home, []
        self.file = home / "scheduler.json"
        self.procs.append(self._start([DASK, "scheduler", "--port", "0", "--no-dashboard",
                                       "--scheduler-file", self.file], "scheduler"))
        deadline = time.monotonic() + 60
        while not self.file.exists() or not self.file.read_text().strip():
            assert time.monotonic() < deadline, "the scheduler did not start"
            time.sleep(0.2)
        time.sleep(0.2)
        self.address = json.loads(self.file.read_text())["address"]

    def _start(self, cmd, name, env=None):
        # tests/ on the path of every process, as of a farm image that installs a studio's
        # own helpers: the faulty builds of tests/faults.py unpickle there
        env = (env or os.environ.copy()) | {"PYTHONPATH": str(Path(__file__).parent)}
        log = open(self.home / f"{name}.log", "w")
        return subprocess.Popen([str(c) for c in cmd], cwd=self.home, stdout=log,
                                stderr=subprocess.STDOUT, env=env, start_new_session=True)

    def add_worker(self, **env) -> None:
        self.procs.append(self._start(
            [DASK, "worker", "--scheduler-file", self.file, "--nthreads", "1",
             "--no-dashboard", "--name", f"w{len(self.procs)}"], f"worker{len(self.procs)}",
            os.environ.copy() | env))

    def close(self) -> None:
        for proc in reversed(self.procs):
            if proc.poll() is None:
                os.killpg(proc.pid, signal.SIGTERM)
        for proc in self.procs:
            try:
                proc.wait(timeout=20)
            except subprocess.TimeoutExpired:
                os.killpg(proc.pid, signal.SIGKILL)


@pytest.fixture
def cluster(tmp_path):
    home = tmp_path / "farm"
    home.mkdir()
    running = Cluster(home)
    yield running
    running.close()


@pytest.fixture(scope="module")
def inline_world(tmp_path_factory):
    out = tmp_path_factory.mktemp("inline")
    build_world(TINY, out, cache_dir=None, overrides=LIGHT)
    return {name: data for name, data in tree_files(out).items()}


def test_a_world_with_relative_out_on_a_remote_cluster_matches_the_inline_one(
        cluster, inline_world, cli, tmp_path, monkeypatch):
    cluster.add_worker()
    client_dir = tmp_path / "client"
    client_dir.mkdir()
    monkeypatch.chdir(client_dir)
    monkeypatch.setenv("DASK_SCHEDULER_ADDRESS", cluster.address)   # no --scheduler
    result = cli("world", TINY, "-o", "out", "--no-cache", *SETS)
    assert result.code == 0, result.err
    assert result.out.strip() == "out/world/world.usda"
    assert tree_files(client_dir / "out") == inline_world
    assert not (cluster.home / "out").exists()      # nothing landed in the worker's folder


def test_a_worker_killed_mid_build_is_reported_and_its_build_rerun(
        cluster, inline_world, tmp_path, monkeypatch):
    # the worker that starts building tiny_species00 dies at once, the first time only;
    # its nanny starts a new worker process and the scheduler reruns the build there (the
    # worker imports the faulty build from tests/faults.py)
    cluster.add_worker()
    monkeypatch.chdir(tmp_path)
    lines = []
    with reporting(CallbackSink(lines.append)):
        build_world(TINY, Path("out"), cache_dir=None, overrides=LIGHT,
                    executor=ExecutorSpec("dask", scheduler=cluster.address),
                    build=partial(crash_once, "tiny_species00", str(tmp_path / "died")))
    assert (tmp_path / "died").exists()
    report = "\n".join(lines)
    assert "] tiny_species00: its worker died during attempt 1; the scheduler reruns it" \
        in report, report
    assert "tiny_species00 built in" in report and "after 2 attempts" in report
    assert tree_files(tmp_path / "out") == inline_world


def test_a_cluster_without_workers_is_exit_2_within_the_wait(cluster, cli, tmp_path):
    started = time.monotonic()
    result = cli("world", TINY, "-o", tmp_path / "out", "--scheduler", cluster.address,
                 "--worker-wait", "2", *SETS)
    assert result.code == 2
    assert result.err_lines == [f"{cluster.address}: the cluster has no workers; waited 2 s "
                                f"(--worker-wait, $BESTIARY_WORKER_WAIT)"]
    assert time.monotonic() - started < 30
    assert not (tmp_path / "out" / "world").exists()


def test_no_scheduler_at_the_address_is_exit_2(cli, tmp_path):
    result = cli("build", DATA / "genomes" / "legless.toml", "-o", tmp_path,
                 "--scheduler", "tcp://127.0.0.1:1", "--worker-wait", "2")
    assert result.code == 2
    [line] = result.err_lines
    assert line.startswith("--scheduler: tcp://127.0.0.1:1: no Dask scheduler answered")


def test_a_worker_that_cannot_see_a_folder_names_it(tmp_path):
    seen = tmp_path / "shared"
    seen.mkdir()
    (seen / ".bestiary-probe-abc").write_text("abc")
    assert _probe_folders([str(seen)], "abc") == []
    [problem] = _probe_folders([str(tmp_path / "elsewhere")], "abc")
    assert problem.startswith(f"{tmp_path / 'elsewhere'}: worker on ")
    assert "must be on a file system the workers share, at the same path" in problem
