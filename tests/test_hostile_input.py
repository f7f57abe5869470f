"""Hostile inputs and a hostile machine: exit 2 with one located line, no traceback, nothing
written; exit 3 is kept for bugs (issue 16). The file-shaped cases are in the bad-input
corpus (tests/data/bad_input_expected.json); these cannot be files in a repository."""

import errno
import os
import sys

import numpy as np
import pytest
from conftest import DATA, EXAMPLES, TEST_SIZE

from bestiary.config import MAX_DOCUMENT_BYTES
from bestiary.genome.tree import MAX_JOINTS

LIGHT = DATA / "configs" / "valid" / "skeleton_only.toml"


def problem_lines(result) -> list[str]:
    """stderr without the per-stage progress lines ("[3/10] lizard mesh ...")."""
    return [line for line in result.err_lines if not line.startswith("[")]


def assert_refused(result, out, *, fragment: str, code: int = 2):
    assert result.code == code, result.err
    assert len(problem_lines(result)) == 1, result.err
    assert fragment in result.err
    assert "Traceback" not in result.err and "internal error" not in result.err
    assert not out.exists() or not any(p.is_file() and p.name != "lock"
                                       for p in out.rglob("*"))


def test_a_fifo_as_the_genome_is_refused_at_once(cli, tmp_path):
    fifo = tmp_path / "genome.toml"
    os.mkfifo(fifo)          # opening it would block until a writer came
    result = cli("build", fifo, "-o", tmp_path / "out")
    assert_refused(result, tmp_path / "out", fragment=f"{fifo}: $: is a FIFO, not a regular file")


def test_a_link_to_the_zero_device_is_refused(cli, tmp_path):
    link = tmp_path / "genome.toml"
    link.symlink_to("/dev/zero")   # reading it never ends
    result = cli("build", link, "-o", tmp_path / "out")
    assert_refused(result, tmp_path / "out", fragment="is a device, not a regular file")


def test_a_folder_as_the_genome_is_refused(cli, tmp_path):
    result = cli("build", tmp_path, "-o", tmp_path / "out")
    assert_refused(result, tmp_path / "out", fragment="is a folder, not a file")


def test_a_genome_over_the_size_limit_is_refused_unread(cli, tmp_path):
    big = tmp_path / "big.toml"
    big.write_text('format = "skeleton"\n' + "# padding\n" * (MAX_DOCUMENT_BYTES // 10 + 1))
    result = cli("build", big, "-o", tmp_path / "out")
    assert_refused(result, tmp_path / "out", fragment="over the limit of 1048576 bytes")


def test_a_deeply_nested_config_is_exit_2(cli, tmp_path):
    config = tmp_path / "deep.toml"
    config.write_text("stages = " + "[" * 5000 + "]" * 5000 + "\n")
    result = cli("build", EXAMPLES / "lizard.toml", "--config", config, "-o", tmp_path / "out")
    assert_refused(result, tmp_path / "out", fragment=f"{config}: $: nested too deeply")


def test_a_documented_mesher_refusal_is_exit_2(cli, tmp_path):
    # hulls alone cannot part parsley's fanned tails; the README documents the refusal
    genome = DATA / "genomes" / "tricky" / "parsley_extremes.toml"
    result = cli("build", genome, "-o", tmp_path / "out", "--no-cache", "--set",
                 'mesh.mesher="sweep"', "--set", 'mesh.sweep_join="hull"')
    assert_refused(result, tmp_path / "out", fragment="cannot make a sound skin")
    assert "nothing was written" in result.err


def test_a_missing_optional_dependency_is_exit_2_with_the_install_line(cli, tmp_path,
                                                                       monkeypatch):
    monkeypatch.setitem(sys.modules, "xatlas", None)     # as if bestiary[uv] were missing
    result = cli("build", EXAMPLES / "lizard.toml", "-o", tmp_path / "out", "--no-cache",
                 "--set", "mesh.triangle_budget=1500", "--set", "smooth.lod_budgets=[600]")
    assert_refused(result, tmp_path / "out", fragment="pip install 'bestiary[uv]'")


def test_a_file_where_the_output_folder_should_be_is_exit_2(cli, tmp_path):
    blocker = tmp_path / "out"
    blocker.write_text("not a folder\n")
    result = cli("build", EXAMPLES / "lizard.toml", "-o", blocker, "--config", LIGHT,
                 "--no-cache")
    assert result.code == 2, result.err
    assert problem_lines(result) == [
        f"{blocker}: a file stands where a folder should be: remove it or write elsewhere"]
    assert blocker.read_text() == "not a folder\n"


@pytest.mark.parametrize("code, words", [(errno.ENOSPC, "the disk is full"),
                                          (errno.EROFS, "the file system is read-only"),
                                          (errno.EACCES, "no permission to write here")])
def test_a_full_disk_or_read_only_folder_is_exit_2_and_leaves_the_old_asset(
        cli, tmp_path, monkeypatch, code, words):
    """The machine refuses the write that publishes (tests run as root, so permission bits
    cannot make a folder read-only here: the refusal is injected at the OS call)."""
    out = tmp_path / "out"
    assert cli("build", EXAMPLES / "lizard.toml", "-o", out, "--config", LIGHT,
               "--no-cache").code == 0
    before = (out / "creatures" / "lizard" / "lizard.usda").read_bytes()
    import bestiary.publish as publish

    def refuse(src, dst):
        raise OSError(code, os.strerror(code), str(dst))

    monkeypatch.setattr(publish.os, "rename", refuse)
    result = cli("build", EXAMPLES / "lizard.toml", "-o", out, "--config", LIGHT,
                 "--no-cache", "--set", 'asset.asset_version="2"')
    assert result.code == 2, result.err
    assert problem_lines(result) == [f"{out / 'creatures' / 'lizard'}: {words}"
                                     + result.err.split(words, 1)[1].splitlines()[0]]
    monkeypatch.undo()
    assert (out / "creatures" / "lizard" / "lizard.usda").read_bytes() == before


def test_a_full_disk_inside_a_stage_is_exit_2(cli, tmp_path, monkeypatch):
    import bestiary.fileio as fileio

    real = fileio.os.replace

    def full(src, dst):
        if str(dst).endswith(".usdc"):
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC), str(dst))
        return real(src, dst)

    monkeypatch.setattr(fileio.os, "replace", full)
    out = tmp_path / "out"
    result = cli("build", EXAMPLES / "lizard.toml", "-o", out, "--config", LIGHT, "--no-cache")
    assert_refused(result, out, fragment="the disk is full")


def test_an_unwritable_cache_does_not_fail_the_build(cli, tmp_path):
    blocker = tmp_path / "cache"
    blocker.write_text("a file where the cache folder should be\n")
    result = cli("build", EXAMPLES / "lizard.toml", "-o", tmp_path / "out", "--config", LIGHT,
                 "--cache-dir", blocker)
    assert result.code == 0
    assert result.err.count("cannot write to") == 1
    assert (tmp_path / "out" / "creatures" / "lizard" / "lizard.usda").is_file()


def _limit_genome(path, shape: str, joints: int):
    """A skeleton at the schema's joint limit: a chain (each joint on the last) or a star
    (every joint on the root, pointing every way)."""
    import tomli_w

    rng = np.random.default_rng(4096)
    rows = [{"name": "j0", "offset": [0.0, 0.5, 0.0], "radius": 0.1 if shape == "star" else
             0.03, "roles": ["spine"]}]
    directions = rng.normal(size=(joints, 3))
    directions /= np.linalg.norm(directions, axis=1, keepdims=True)
    for i in range(1, joints):
        offset = [0.0, 0.0, 0.02] if shape == "chain" else [float(v) for v in 0.3 * directions[i]]
        rows.append({"name": f"j{i}", "parent": "j0" if shape == "star" else f"j{i - 1}",
                     "offset": offset, "radius": 0.03 if shape == "chain" else 0.01,
                     "roles": ["spine" if shape == "chain" else "tail"]})
    path.write_text(tomli_w.dumps({"format": "skeleton", "name": f"{shape}{joints}", "seed": 1,
                                 "joints": rows}))
    return path


@pytest.mark.slow
@pytest.mark.parametrize("shape, joints", [("star", MAX_JOINTS),
                                           ("chain", MAX_JOINTS if TEST_SIZE >= 1000 else 512)])
def test_every_joint_count_the_schema_admits_builds(cli, tmp_path, shape, joints):
    """A 4,096-joint star hung for over 600 s in the mesher's gap search; a 4,096-joint chain
    builds in about 3.5 minutes (bench figures in the README), so CI builds a 512-chain."""
    genome = _limit_genome(tmp_path / f"{shape}.toml", shape, joints)
    assert genome.stat().st_size < MAX_DOCUMENT_BYTES
    result = cli("build", genome, "-o", tmp_path / "out", "--no-cache", "--set",
                 "texture.resolution=64", "--set", "uv.resolution=64", "--set",
                 "mesh.triangle_budget=3000", "--set", "smooth.lod_budgets=[1000]")
    assert result.code == 0, result.err
    assert f"{joints} joints" in result.err and "0 findings" in result.err
