"""CLI: exit codes, output lines, random genomes, build + validate end to end."""

import json
import os

import pytest
from conftest import EXAMPLES, REPO, TEST_SIZE, tree_files

from bestiary.cli import main
from bestiary.stages import BUILTIN_ORDER, OPTIONAL, WORLD_ORDER


def test_help_and_version_exit_0(cli):
    assert cli("--help").code == 0
    assert cli("--version").code == 0
    assert cli("build", "--help").code == 0


def test_usage_errors_exit_2(cli):
    assert cli().code == 2
    assert cli("build").code == 2
    assert cli("frobnicate").code == 2


def test_when_built_then_validate_strict_is_clean(cli, tmp_path):
    # the default configuration (1024^2 looks, three LODs), so one creature: the other
    # examples are validated strictly at smaller sizes (test_interop, test_asset)
    result = cli("build", EXAMPLES / "lizard.toml", "-o", tmp_path)
    assert result.code == 0, result.err
    assert result.out.splitlines() == [str(tmp_path / "creatures/lizard/lizard.usda")]
    assert f"[1/{len(BUILTIN_ORDER)}] lizard genome" in result.err
    checked = cli("validate", "--strict", tmp_path / "creatures")
    assert checked.code == 0, checked.out
    assert checked.out.splitlines()[-1] == \
        "2 files, 0 findings (0 error, 0 failure, 0 warning, 0 info)"


LIGHT = REPO / "tests" / "data" / "configs" / "valid" / "skeleton_only.toml"


def test_cached_rerun_recomputes_nothing_but_validation(cli, tmp_path):
    args = (EXAMPLES / "lizard.toml", "--cache-dir", tmp_path / "cache", "--config", LIGHT)
    cli("build", *args, "-o", tmp_path / "out")
    elsewhere = cli("build", *args, "-o", tmp_path / "elsewhere")
    assert elsewhere.code == 0
    assert elsewhere.err.count("cached") == 3
    assert "validate    " in elsewhere.err and "0 findings" in elsewhere.err
    # the same build into the same folder has nothing to do; --no-cache does it all again
    again = cli("build", *args, "-o", tmp_path / "out")
    assert (again.code, again.out) == (0, f"{tmp_path / 'out/creatures/lizard/lizard.usda'}\n")
    assert again.err.startswith("lizard: up to date") and "validate " not in again.err
    fresh = cli("build", *args, "--no-cache", "-o", tmp_path / "out")
    assert fresh.code == 0 and "cached" not in fresh.err and "0 findings" in fresh.err


def test_validate_reports_findings_with_exit_1_and_json(cli, usd_data):
    bad = usd_data / "bad" / "no_units.usda"
    text = cli("validate", bad)
    assert text.code == 1
    assert f"{bad} @no_units.usda@ FAILURE STAGE.002 3 of 3 unit keys" in text.out
    js = cli("validate", "--format", "json", bad)
    assert js.code == 1
    assert sorted((f["code"], f["at"]) for e in json.loads(js.out)["files"]
                  for f in e["findings"]) == [
        ("STAGE.002", "@no_units.usda@"),
        ("usdGeomValidators:StageMetadataChecker.MissingMetersPerUnitMetadata", "</>"),
        ("usdGeomValidators:StageMetadataChecker.MissingUpAxisMetadata", "</>")]


@pytest.mark.usd_diagnostics("")
def test_validate_unreadable_input_exits_2(cli, tmp_path):
    broken = tmp_path / "broken.usda"
    broken.write_text("#usda 1.0\ndef Xform \"A\" {\n")
    result = cli("validate", broken)
    assert result.code == 2
    assert result.err.startswith(f"{broken}: @broken.usda@: USD cannot open it")
    # the parser's own words, without USD's C++ wrapper ("Error in 'pxrInternal_v0_26_11_
    # _pxrReserved__::Sdf_TextFileFormatParser::_RaiseErrorPEGTL' at line 48 in file ...")
    assert f"{broken}:3:1: Expected }}" in result.err
    assert "Error in" not in result.err and "pxrInternal" not in result.err
    missing = cli("validate", tmp_path / "missing.usda")
    assert missing.code == 2 and "missing.usda@: no such file" in missing.err
    fifo = tmp_path / "fifo.usda"
    os.mkfifo(fifo)          # opening it would block until a writer came
    piped = cli("validate", fifo)
    assert piped.code == 2 and "fifo.usda@: not a regular file (a FIFO" in piped.err
    text = tmp_path / "notes.txt"
    text.write_text("hi")
    assert cli("validate", text).code == 2


def test_stages_and_config_resolved(cli):
    listed = cli("stages")
    assert listed.code == 0
    lines = listed.out.splitlines()
    # a heading per scope, then each stage in its default order (a line of what it reads and
    # makes, a line of what it does)
    assert lines[0] == "creature stages (bestiary build), in default order, then optional:"
    world = lines.index("world stages (bestiary world), in default order, then optional:")
    assert [line.split()[0] for line in lines[1:world:2]] == list(BUILTIN_ORDER + OPTIONAL)
    assert lines[world - 2].split()[-1] == "optional;"
    assert [line.split()[0] for line in lines[world + 1::2]] == list(WORLD_ORDER)
    assert lines[world + 1].split() == ["terrain", "requires", "shot;", "provides", "terrain,",
                                        "horizon;"]
    resolved = cli("config", "--resolved", "--set", "skeleton.fill_spacing=0.3")
    assert resolved.code == 0
    assert "fill_spacing = 0.3" in resolved.out
    assert cli("config", "--config", REPO / "configs" / "pipeline.toml").code == 0


def test_explain_prints_the_rule_docstring(cli):
    result = cli("explain", "STAGE.002")
    assert result.code == 0 and "metersPerUnit" in result.out
    assert cli("explain", "NOPE.999").code == 2


def test_random_is_deterministic_and_refuses_to_overwrite_different_files(cli, tmp_path):
    assert cli("random", "--count", "5", "--seed", "3", "-o", tmp_path / "a").code == 0
    assert cli("random", "--count", "5", "--seed", "3", "-o", tmp_path / "b").code == 0
    assert tree_files(tmp_path / "a") == tree_files(tmp_path / "b")
    assert cli("random", "--count", "5", "--seed", "3", "-o", tmp_path / "a").code == 0
    victim = tmp_path / "a" / "random_3_0000.toml"
    victim.write_text("# my edits\n")
    clash = cli("random", "--count", "5", "--seed", "3", "-o", tmp_path / "a")
    assert clash.code == 2 and victim.read_text() == "# my edits\n"
    assert cli("random", "--count", "0", "--seed", "3", "-o", tmp_path / "c").code == 2


@pytest.mark.slow
@pytest.mark.slow
def test_random_genomes_all_build_and_validate(tmp_path):
    count = max(TEST_SIZE // 2, 6)     # 6 in CI; BESTIARY_TEST_SIZE=200 for a wide run
    assert main(["random", "--count", str(count), "--seed", "1", "-o", str(tmp_path / "g")]) == 0
    genomes = sorted((tmp_path / "g").glob("*.toml"))
    assert len(genomes) == count
    # the body plans are what this checks, not 1024^2 coats or the finest lattice: small
    # textures, a coarser marching-cubes lattice (it may warn that claws lose detail), both
    # cores
    assert main(["build", *map(str, genomes), "-o", str(tmp_path / "out"), "--no-cache",
                 "--jobs", "2", "--set", "mesh.triangle_budget=2000", "--set",
                 "smooth.lod_budgets=[800]", "--set", "texture.resolution=128", "--set",
                 "uv.resolution=128", "--set", "mesh.max_raw_triangles=40000"]) == 0
    assert main(["validate", "--strict", str(tmp_path / "out")]) == 0


def test_python_dash_m_pipeline_works():
    import subprocess
    import sys

    result = subprocess.run([sys.executable, "-m", "bestiary", "--version"], capture_output=True,
                            text=True, check=False)
    assert result.returncode == 0 and result.stdout.startswith("bestiary ")


def test_a_missing_mesh_extra_is_exit_2_with_the_install_line(cli, tmp_path, monkeypatch):
    import sys

    monkeypatch.setitem(sys.modules, "skimage.measure", None)    # import raises ImportError
    result = cli("build", EXAMPLES / "lizard.toml", "-o", tmp_path, "--no-cache")
    assert result.code == 2
    [line] = result.err_lines[-1:]
    assert line.startswith("stage 'mesh' needs skimage.measure, which is not installed: "
                           "pip install 'bestiary[mesh]'")
    assert not (tmp_path / "creatures" / "lizard").exists()


def _subcommand_parsers():
    import argparse

    from bestiary.cli import _every_parser, _parser

    top, _ = _parser()
    return top, [(p, [a for a in p._actions if not a.option_strings
                      and not isinstance(a, argparse._SubParsersAction)])
                 for p in list(_every_parser(top))[1:]]


def test_every_positional_has_help_and_every_help_ends_with_one_example_that_parses():
    """Issue 40: positional arguments had no help text and no help page had an example."""
    import shlex

    top, parsers = _subcommand_parsers()
    assert len(parsers) >= 25
    for parser, positionals in parsers:
        for action in positionals:
            assert action.help, f"{parser.prog}: {action.dest} has no help"
            assert " ".join(action.help.split()) in " ".join(parser.format_help().split())
        lines = parser.format_help().rstrip("\n").splitlines()
        examples = [line for line in lines if line.startswith("example: ")]
        assert examples == [lines[-1]], f"{parser.prog}: {examples}"
        words = shlex.split(lines[-1].removeprefix("example: "))
        argv = words[words.index("bestiary") + 1:]
        argv = argv[:next((i for i, w in enumerate(argv) if w in (">", ">>", "|")),
                          len(argv))]
        assert " ".join(argv).startswith(parser.prog.removeprefix("bestiary ")), parser.prog
        try:
            top.parse_args(argv)
        except SystemExit as exc:
            pytest.fail(f"{parser.prog}: its example {argv} does not parse ({exc.code})")


def _with_closed_stdout(*args):
    import subprocess
    import sys

    read, write = os.pipe()
    os.close(read)       # the reader has gone before the first line is written
    try:
        return subprocess.run([sys.executable, "-m", "bestiary", *args], stdout=write,
                              stderr=subprocess.PIPE, text=True, timeout=120)
    finally:
        os.close(write)


@pytest.mark.parametrize("args", [["stages"], ["explain", "SKEL.004"],
                                  ["config", "--resolved"]])
def test_a_closed_stdout_ends_quietly_with_exit_0(args):
    """Issue 40: `bestiary stages | head -1` exited 3 with a BrokenPipeError."""
    result = _with_closed_stdout(*args)
    assert (result.returncode, result.stderr) == (0, "")


def test_stages_piped_to_head_exits_0():
    import subprocess

    result = subprocess.run(["bash", "-c", f"set -o pipefail; '{REPO}/.venv/bin/bestiary' "
                             f"stages | head -1"], capture_output=True, text=True,
                            timeout=120) if (REPO / ".venv/bin/bestiary").exists() else None
    if result is None:
        pytest.skip("no .venv/bin/bestiary")
    assert result.returncode == 0 and result.stderr == ""
    assert result.stdout == "creature stages (bestiary build), in default order, then optional:\n"
