"""The bad-input corpus: every broken genome and config exits 2, one line per problem,
naming the file and the JSON path, and writes nothing."""

import json

import pytest
from conftest import DATA, EXAMPLES

EXPECTED = json.loads((DATA / "bad_input_expected.json").read_text(encoding="utf-8"))


@pytest.mark.parametrize("case", sorted(EXPECTED))
def test_when_input_is_bad_then_exit_2_with_located_lines_and_nothing_written(cli, tmp_path,
                                                                              case):
    path = DATA / case
    out = tmp_path / "out"
    if case.startswith("genomes/"):
        result = cli("build", path, "-o", out, "--cache-dir", tmp_path / "cache")
    else:
        result = cli("build", EXAMPLES / "lizard.toml", "--config", path, "-o", out,
                     "--cache-dir", tmp_path / "cache")
    assert result.code == 2
    lines = [line.replace(str(path), "{file}").split(" (known: ")[0]
             for line in result.err_lines]
    assert lines == EXPECTED[case]
    assert "Traceback" not in result.err
    assert not out.exists() and not (tmp_path / "cache").exists()


def test_corpus_covers_every_case_the_issue_names():
    names = {case.rsplit("/", 1)[-1].split(".")[0] for case in EXPECTED}
    for required in ("cycle", "missing_parent", "duplicate_parent", "duplicate_names",
                     "zero_radius", "negative_radius", "nan_radius", "inf_radius", "zero_offset",
                     "nan_offset", "inf_offset", "unknown_key", "wrong_type", "too_many_joints",
                     "empty", "non_utf8", "bodyplan_out_of_range"):
        assert required in names


def test_when_several_genomes_are_bad_then_every_problem_is_reported_at_once(cli, tmp_path):
    result = cli("build", DATA / "genomes/bad/cycle.toml", DATA / "genomes/bad/empty.toml",
                 EXAMPLES / "lizard.toml", "-o", tmp_path / "out")
    assert result.code == 2
    assert len(result.err_lines) == 2
    assert not (tmp_path / "out").exists()


def test_when_override_is_bad_then_same_message_as_in_a_file(cli, tmp_path):
    result = cli("build", EXAMPLES / "lizard.toml", "--set", "skeleton.fill_spacing=-1.0",
                 "--set", "skeleton.max_fill_per_bone=\"many\"", "-o", tmp_path / "out")
    assert result.code == 2
    expected = [line.replace("{file}", "--set") for line in
                EXPECTED["configs/invalid/bad_values.toml"]]
    assert result.err_lines == expected


def test_when_two_genomes_share_a_name_then_exit_2(cli, tmp_path):
    copy = tmp_path / "lizard_copy.toml"
    copy.write_text((EXAMPLES / "lizard.toml").read_text())
    result = cli("build", EXAMPLES / "lizard.toml", copy, "-o", tmp_path / "out")
    assert result.code == 2
    assert "both would write the same asset" in result.err
    assert not (tmp_path / "out").exists()


def test_when_genome_file_is_missing_then_exit_2(cli, tmp_path):
    result = cli("build", tmp_path / "nope.toml", "-o", tmp_path / "out")
    assert result.code == 2
    assert result.err_lines == [f"{tmp_path / 'nope.toml'}: $: no such file"]
