"""Shared fixtures: data folders, a CLI runner, and a guard that fails a test on any USD
diagnostic it did not declare with @pytest.mark.usd_diagnostics("pattern")."""

from __future__ import annotations

import fnmatch
import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest
from pxr import UsdUtils

from bestiary.cli import main

REPO = Path(__file__).resolve().parent.parent
DATA = REPO / "tests" / "data"
EXAMPLES = REPO / "configs" / "examples"
TRICKY_DIR = DATA / "genomes" / "tricky"
# Wide checks (many genomes, huge skeletons) run at this size in CI; set BESTIARY_TEST_SIZE
# higher for a full run.
TEST_SIZE = int(os.environ.get("BESTIARY_TEST_SIZE", "12"))
PLAN_KEYS = ("heads", "tails", "leg_pairs", "arm_pairs", "neck_length", "torso_length",
             "tail_length", "leg_type", "tail_type", "scale")


def body_plan(*values) -> dict:
    """A body plan document from `values` in PLAN_KEYS order: how tests name the random
    plans they were written for, one to a line."""
    return {"format": "bodyplan", "name": "plan", **dict(zip(PLAN_KEYS, values, strict=True))}


@pytest.fixture(autouse=True, scope="session")
def private_cache(tmp_path_factory):
    """Builds that name no cache folder use one of this test run's own, never the user's;
    the same for the user's part library. The farm variables are cleared: a test says
    what it runs on."""
    folder = tmp_path_factory.mktemp("user-cache")
    settings = {"BESTIARY_CACHE_DIR": str(folder),
                "BESTIARY_PARTS_DIR": str(tmp_path_factory.mktemp("user-parts")),
                "BESTIARY_JOBS": None, "DASK_SCHEDULER_ADDRESS": None,
                "BESTIARY_WORKER_WAIT": None}
    previous = {name: os.environ.get(name) for name in settings}
    for name, value in settings.items():
        os.environ.pop(name, None) if value is None else os.environ.__setitem__(name, value)
    yield folder
    for name, value in previous.items():
        os.environ.pop(name, None) if value is None else os.environ.__setitem__(name, value)


@pytest.fixture
def data_dir() -> Path:
    return DATA


@pytest.fixture
def usd_data() -> Path:
    return DATA / "usd"


@pytest.fixture
def rng() -> np.random.Generator:
    return np.random.default_rng(1234)


@dataclass
class CliResult:
    code: int
    out: str
    err: str

    @property
    def err_lines(self) -> list[str]:
        return self.err.splitlines()


@pytest.fixture
def cli(capsys):
    """Run `bestiary ARGS...` in-process; returns (exit code, stdout, stderr)."""

    def run(*args) -> CliResult:
        capsys.readouterr()
        code = main([str(a) for a in args])
        captured = capsys.readouterr()
        return CliResult(code, captured.out, captured.err)

    return run


@pytest.fixture(autouse=True)
def usd_diagnostics_guard(request):
    """Unexpected USD warnings and errors fail the test."""
    marker = request.node.get_closest_marker("usd_diagnostics")
    allowed = list(marker.args) if marker else []
    delegate = UsdUtils.CoalescingDiagnosticDelegate()
    yield
    messages = [d.commentary for d in delegate.TakeUncoalescedDiagnostics()]
    unexpected = [m for m in messages
                  if not any(fnmatch.fnmatch(m, f"*{pattern}*") for pattern in allowed)]
    assert not unexpected, f"unexpected USD diagnostics: {unexpected}"


def tree_files(root: Path) -> dict[str, bytes]:
    """Every published file under `root` (relative path -> bytes), through the published
    links; staging and version folders are hidden and left out."""
    from bestiary.publish import walk_files

    return {str(p.relative_to(root)): p.read_bytes() for p in walk_files(root)}


# Property tests draw the same examples on every run, so CI never fails by chance; run with
# HYPOTHESIS_PROFILE=explore to search afresh.
from hypothesis import settings  # noqa: E402

settings.register_profile("ci", derandomize=True, deadline=None, print_blob=True)
settings.register_profile("explore", deadline=None, max_examples=2000)
settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "ci"))


# The files that take longest (ten seconds or more each, `pytest --durations=0`) go to
# the workers first: with --dist loadfile a long file handed out last leaves one core idle
# while it runs alone.
LONGEST_FIRST = ("test_mesh.py", "test_executor.py", "test_animate.py", "test_interop.py",
                 "test_world_publish.py", "test_install.py", "test_validation.py",
                 "test_conventions.py", "test_cli.py", "test_hostile_input.py",
                 "test_decimation.py", "test_surface.py", "test_dask_cluster.py",
                 "test_anatomy.py", "test_publish.py", "test_asset.py", "test_world.py",
                 "test_render.py", "test_skeleton_kernels.py", "test_world_small.py",
                 "test_world_stages.py", "test_runner.py", "test_evolution.py")


def pytest_collection_modifyitems(config, items):
    """Order the files longest first (LONGEST_FIRST), keeping the order within each file."""
    rank = {name: k for k, name in enumerate(LONGEST_FIRST)}
    items.sort(key=lambda item: rank.get(item.path.name, len(rank)))
