"""bestiary as a studio installs it: a wheel, installed non-editable into a fresh virtual
environment, run from a folder outside the repository; and the import name `bestiary`,
which a `pipeline` package of someone else's can neither break nor be broken by.

The fresh environment gets the wheel alone (`--no-deps`); the dependencies come from this
test run's own environment through a .pth line, so the test needs no network and checks
exactly what the wheel holds. (That .pth adds a folder to sys.path; pip's editable-install
hook in that folder is not run, so `bestiary` can only come from the wheel.)
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import sysconfig
import textwrap
import zipfile
from pathlib import Path

import pytest
from conftest import REPO

LIGHT = ["mesh.triangle_budget=2000", "smooth.lod_budgets=[800]", "uv.resolution=128",
         "texture.resolution=128", 'texture.looks=["hippo"]',
         "animate.graze=false"]   # not what these check: a clip fewer to make and validate
SETS = [arg for o in LIGHT for arg in ("--set", o)]


def _run(cmd, cwd, env, timeout=300):
    return subprocess.run([str(c) for c in cmd], cwd=cwd, env=env, capture_output=True,
                          text=True, timeout=timeout)


def _clean_env(home: Path) -> dict[str, str]:
    """No PYTHONPATH, no USD plugin path, no bestiary settings from the caller; a home of
    its own so the user cache and part library are the test's."""
    env = {k: v for k, v in os.environ.items()
           if not k.startswith(("BESTIARY_", "PXR_", "PYTHON", "DASK_"))}
    env.update(HOME=str(home), XDG_CACHE_HOME=str(home / ".cache"),
               XDG_DATA_HOME=str(home / ".local" / "share"))
    return env


@pytest.fixture(scope="module")
def wheel_env(tmp_path_factory):
    """(python, bestiary script, env, an outside folder) of a fresh venv holding the wheel."""
    root = tmp_path_factory.mktemp("install")
    source = root / "source"
    shutil.copytree(REPO, source, ignore=shutil.ignore_patterns(
        ".git", ".venv*", ".hypothesis", "out", "build", "dist", "*.egg-info", "__pycache__",
        ".*cache*"))     # .venv-blender alone is 1.8 GB
    built = _run([sys.executable, "-m", "pip", "wheel", "--no-deps", "--no-build-isolation",
                  "-q", "-w", root / "dist", source], root, dict(os.environ))
    assert built.returncode == 0, built.stderr
    [wheel] = (root / "dist").glob("bestiary-*.whl")
    venv = root / "venv"
    made = _run([sys.executable, "-m", "venv", "--without-pip", venv], root, dict(os.environ))
    assert made.returncode == 0, made.stderr
    python = venv / "bin" / "python"
    installed = _run([sys.executable, "-m", "pip", "--python", python, "install", "-q",
                      "--no-deps", wheel], root, dict(os.environ))
    assert installed.returncode == 0, installed.stderr
    site = Path(_run([python, "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])"],
                     root, dict(os.environ)).stdout.strip())
    (site / "bestiary_test_deps.pth").write_text(sysconfig.get_paths()["purelib"] + "\n")
    outside = root / "elsewhere"
    outside.mkdir()
    return python, venv / "bin" / "bestiary", _clean_env(root / "home"), outside, wheel


def test_the_wheel_holds_the_schemas_plugin_configs_and_parts(wheel_env):
    names = set(zipfile.ZipFile(wheel_env[4]).namelist())
    for needed in ("bestiary/__init__.py", "bestiary/cli/__init__.py", "bestiary/api.py",
                   "bestiary/geometry/sweep/union.py",
                   "bestiary/schemas/genome/skeleton.schema.json",
                   "bestiary/schemas/config/stage/mesh.schema.json",
                   "bestiary/schemas/usd/creature/plugInfo.json",
                   "bestiary/schemas/usd/creature/generatedSchema.usda",
                   "bestiary/configs/pipeline.toml", "bestiary/configs/world.toml",
                   "bestiary/configs/validation/realtime.toml",
                   "bestiary/configs/examples/lizard.toml", "bestiary/configs/parts/index.toml"):
        assert needed in names, needed
    assert not any(name.startswith("pipeline/") for name in names)
    # every module of the source tree is in the wheel (pyproject lists the packages by name)
    for module in (REPO / "pipeline").rglob("*.py"):
        assert f"bestiary/{module.relative_to(REPO / 'pipeline')}" in names, module
    # the licence pyproject declares travels with the wheel (PEP 639: dist-info/licenses/)
    [licence] = [n for n in names if n.endswith(".dist-info/licenses/LICENSE")]
    text = zipfile.ZipFile(wheel_env[4]).read(licence).decode()
    assert "Apache License" in text and "Version 2.0, January 2004" in text
    assert text == (REPO / "LICENSE").read_text()
    entry = [n for n in names if n.endswith("entry_points.txt")]
    assert "bestiary = bestiary.cli:main" in zipfile.ZipFile(wheel_env[4]).read(
        entry[0]).decode()


def test_the_installed_package_is_the_wheels_not_the_checkout(wheel_env):
    python, _, env, outside, _ = wheel_env
    where = _run([python, "-c", "import bestiary, bestiary.paths as p; "
                  "print(bestiary.__file__); print(p.SCHEMA_DIR); print(p.CONFIG_DIR)"],
                 outside, env)
    assert where.returncode == 0, where.stderr
    for line in where.stdout.split():
        assert str(REPO) not in line and "site-packages/bestiary" in line, line
    version = _run([python, "-m", "bestiary", "--version"], outside, env)
    assert version.returncode == 0 and version.stdout.startswith("bestiary ")


def test_from_an_outside_folder_the_wheel_builds_validates_and_applies_creature_api(
        wheel_env):
    python, bestiary, env, outside, _ = wheel_env
    drawn = _run([bestiary, "random", "--count", "1", "--seed", "4", "-o", "genomes"],
                 outside, env)
    assert drawn.returncode == 0, drawn.stderr
    lizard = _run([python, "-c", "import bestiary.paths as p; "
                   "print(p.CONFIG_DIR / 'examples' / 'lizard.toml')"], outside, env)
    built = _run([bestiary, "build", lizard.stdout.strip(), *drawn.stdout.split(), *SETS,
                  "-o", "out", "--no-cache"], outside, env)
    assert built.returncode == 0, built.stderr
    assets = built.stdout.split()
    assert assets == ["out/creatures/lizard/lizard.usda",
                      "out/creatures/random_4_0000/random_4_0000.usda"]
    checked = _run([bestiary, "validate", "--strict", "--format", "json", *assets], outside, env)
    assert checked.returncode == 0, checked.stdout + checked.stderr
    assert json.loads(checked.stdout)["summary"]["files"] == 2
    applied = _run([python, "-c", textwrap.dedent("""
        import sys
        import bestiary.usd                      # registers the CreatureAPI plugin
        from pxr import Usd
        for path in sys.argv[1:]:
            stage = Usd.Stage.Open(path)
            prim = stage.GetDefaultPrim()
            print(prim.HasAPI("CreatureAPI"), prim.GetAttribute("creature:genomeHash").Get())
        """), *assets], outside, env)
    assert applied.returncode == 0, applied.stderr
    for line in applied.stdout.splitlines():
        flag, genome_hash = line.split()
        assert flag == "True" and len(genome_hash) >= 16


def test_from_an_outside_folder_the_wheel_builds_a_tiny_world(wheel_env):
    python, bestiary, env, outside, _ = wheel_env
    lizard = _run([python, "-c", "import bestiary.paths as p; "
                   "print(p.CONFIG_DIR / 'examples' / 'lizard.toml')"], outside, env)
    (outside / "tiny.toml").write_text(textwrap.dedent(f"""
        name = "tiny"
        seed = 3
        seconds = 1.0
        [terrain]
        resolution = 33
        size = 12.0
        height = 1.0
        tile = 16
        splat_resolution = 64
        [species]
        genomes = ["{lizard.stdout.strip()}"]
        [population]
        count = 4
        [props]
        rocks = 10
        """))
    world = _run([bestiary, "world", "tiny.toml", "-o", "out", *SETS], outside, env)
    assert world.returncode == 0, world.stderr
    assert world.stdout.strip() == "out/world/world.usda"
    assert "world: validating world.usda: done in" in world.stderr
    checked = _run([bestiary, "validate", "--strict", "out/world/world.usda"], outside, env)
    assert checked.returncode == 0, checked.stdout + checked.stderr
    # the default cache went to the user's cache folder, not into the package or the cwd
    assert (Path(env["XDG_CACHE_HOME"]) / "bestiary").is_dir()
    assert {p.name for p in outside.iterdir()} <= {"out", "genomes", "tiny.toml"}


def test_part_save_writes_the_users_library_never_the_package(wheel_env):
    python, bestiary, env, outside, _ = wheel_env
    lizard = _run([python, "-c", "import bestiary.paths as p; "
                   "print(p.CONFIG_DIR / 'examples' / 'lizard.toml')"], outside, env)
    saved = _run([bestiary, "part", "save", lizard.stdout.strip(), "--joint", "front_hip",
                  "--kind", "leg", "--name", "leg_mine"], outside, env)
    assert saved.returncode == 0, saved.stderr
    user = Path(env["XDG_DATA_HOME"]) / "bestiary" / "parts"
    assert Path(saved.stdout.strip()) == user / "leg" / "leg_mine.toml"
    listed = _run([bestiary, "part", "list"], outside, env)
    names = {line.split()[0]: line for line in listed.stdout.splitlines()}
    assert "(starter)" in names["leg_lizard"] and str(user) in names["leg_mine"]
    clash = _run([bestiary, "part", "save", lizard.stdout.strip(), "--joint", "front_hip",
                  "--kind", "leg", "--name", "leg_lizard"], outside, env)
    assert clash.returncode == 2
    assert clash.stderr.strip() == ("--name: 'leg_lizard' is a starter part (shipped with "
                                    "bestiary); choose another name")


FAKE = "raise ImportError('this is a studio package called pipeline, not bestiary')\n"


@pytest.mark.parametrize("where", ["checkout", "wheel"])
def test_a_foreign_pipeline_package_first_on_the_path_changes_nothing(wheel_env, tmp_path,
                                                                      where):
    python, bestiary, env, outside, _ = wheel_env
    if where == "checkout":   # this test run's own (editable) install
        python, bestiary = Path(sys.executable), Path(sys.executable).parent / "bestiary"
    (tmp_path / "pipeline").mkdir()
    (tmp_path / "pipeline" / "__init__.py").write_text(FAKE)
    env = dict(env, PYTHONPATH=str(tmp_path))
    version = _run([bestiary, "--version"], outside, env)
    assert version.returncode == 0, version.stderr
    both = _run([python, "-c", textwrap.dedent("""
        import bestiary.cli, bestiary.runner
        try:
            import pipeline
        except ImportError as exc:
            print("theirs:", exc)
        """)], outside, env)
    assert both.returncode == 0, both.stderr
    assert both.stdout.strip() == ("theirs: this is a studio package called pipeline, not "
                                   "bestiary")
