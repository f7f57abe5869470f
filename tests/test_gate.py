"""`bestiary validate` as a CI gate that a report can be trusted from (issue 17): every input
gets one entry in every format, one bad file never takes the run down, unknown selectors are
refused, and messages read the same on every run."""

import json
import re
import shutil
from pathlib import Path
from xml.etree import ElementTree as ET

import pytest
from conftest import DATA, EXAMPLES, REPO
from pxr import Sdf, Usd, UsdSkel, Vt

from bestiary.genome.formats import load_genome
from bestiary.runner import load_pipeline_config, run_iter
from bestiary.validators import check_file

# USD's own complaints about the broken files are what these tests feed it. A stock validator
# parses an unresolved asset's file path as an SdfPath, which warns "Ill-formed SdfPath" where
# the checkout's folder holds a '-' (a git worktree or a CI clone may): the finding is the same.
pytestmark = pytest.mark.usd_diagnostics("Could not open asset", "Failed to open",
                                         "crate file corrupt", "Expected", "Failed to resolve",
                                         "Ill-formed SdfPath")

USD = DATA / "usd"
LIGHT = DATA / "configs" / "valid" / "skeleton_only.toml"
# ::command key=value,key=value::data (workflow-command grammar, after escaping)
GITHUB_LINE = re.compile(r"^::(error|warning|notice) file=[^,:\r\n]+(,line=\d+,col=\d+)?"
                         r"(,title=[^,:\r\n]+)?::[^\r\n]*$")


@pytest.fixture
def batch(tmp_path):
    """A clean file, a real creature, one with a truncated payload, a text layer USD cannot
    parse, one nested so deep that USD's parser crashes the process, and a missing path."""
    pipeline = load_pipeline_config(LIGHT)
    list(run_iter(load_genome(EXAMPLES / "lizard.toml"), pipeline, tmp_path / "good"))
    list(run_iter(load_genome(EXAMPLES / "lizard.toml"), pipeline, tmp_path / "cut"))
    payload = tmp_path / "cut" / "creatures" / "lizard" / "lizard_payload.usdc"
    data = payload.read_bytes()
    payload.unlink()                               # the published version is immutable:
    payload.write_bytes(data[:len(data) // 3])     # a new, truncated file in its place
    junk = tmp_path / "junk.usda"
    junk.write_text("#usda 1.0\ndef Xform \"A\" (\n")
    deep = tmp_path / "deep.usda"
    depth = 200_000
    deep.write_text("#usda 1.0\n(\n    customLayerData = " + "{ dictionary a = " * depth + "{}"
                    + "}" * depth + "\n)\n")
    return {"clean": USD / "clean" / "creature.usda",
            "good": tmp_path / "good" / "creatures" / "lizard" / "lizard.usda",
            "truncated": tmp_path / "cut" / "creatures" / "lizard" / "lizard.usda",
            "junk": junk, "deep": deep, "missing": tmp_path / "missing.usda"}


BROKEN = ("truncated", "junk", "deep", "missing")


def test_every_input_gets_one_entry_in_every_format(cli, batch):
    paths = list(batch.values())
    junit = cli("validate", "--format", "junit", *paths)
    assert junit.code == 2
    suite = ET.fromstring(junit.out).find("testsuite")
    cases = {case.get("name"): case for case in suite.iter("testcase")}
    assert set(cases) == {str(p) for p in paths}
    assert suite.get("tests") == "6" and suite.get("errors") == "4"
    for name in BROKEN:
        error = cases[str(batch[name])].find("error")
        assert error is not None and str(batch[name]) in error.text, name
    for name in ("clean", "good"):
        assert list(cases[str(batch[name])]) == [], name        # passed: no child element

    report = json.loads(cli("validate", "--format", "json", *paths).out)
    status = {entry["file"]: entry["status"] for entry in report["files"]}
    assert status == {**{str(batch[n]): "error" for n in BROKEN},
                      str(batch["clean"]): "passed", str(batch["good"]): "passed"}
    assert report["summary"] == {"files": 6, "findings": 0, "passed": 2, "failed": 0,
                                 "error": 4}

    github = cli("validate", "--format", "github", *paths)
    lines = github.out.splitlines()
    annotations, closing = lines[:-1], lines[-1]
    assert all(GITHUB_LINE.match(line) for line in annotations), annotations
    files = [re.search(r"file=([^,]+)", line).group(1) for line in annotations]
    assert sorted(files) == sorted(str(batch[n]).replace(":", "%3A") for n in BROKEN)
    assert closing.endswith("4 not readable")
    [junk] = [line for line in annotations if "junk.usda" in line]
    assert ",line=3,col=1," in junk                  # where the parser stopped
    assert github.code == 2
    assert len(github.err_lines) == 4          # and one located line each on stderr


def test_a_parser_crash_is_one_error_entry_and_the_rest_are_checked(cli, batch):
    result = cli("validate", "--strict", batch["deep"], batch["good"])
    assert result.code == 2
    assert result.err_lines == [f"{batch['deep']}: @deep.usda@: nested 200002 levels deep; "
                                f"bestiary opens at most 1000 (USD's text parser crashes on "
                                f"deep nesting), so it was not opened"]
    assert result.out.startswith("2 files, 0 findings")


def test_a_truncated_payload_is_exit_2_not_a_crash(cli, batch):
    result = cli("validate", batch["truncated"])
    assert result.code == 2
    [line] = result.err_lines
    assert "USD cannot read it: Sdf crate file corrupt, possibly truncated" in line
    assert "pxrInternal" not in line and "0x" not in line


def test_a_layer_that_references_a_deep_layer_is_screened_too(cli, tmp_path):
    deep = tmp_path / "inner.usda"
    deep.write_text("#usda 1.0\n(\n    customLayerData = " + "{ dictionary a = " * 5000 + "{}"
                    + "}" * 5000 + "\n)\n")
    outer = tmp_path / "outer.usda"
    outer.write_text('#usda 1.0\n(\n    subLayers = [@./inner.usda@]\n)\n')
    result = cli("validate", outer)
    assert result.code == 2 and "@inner.usda@: nested 5002 levels deep" in result.err


@pytest.mark.parametrize("option, pattern", [("--select", "STAGEE.*"),
                                             ("--ignore", "MESH.9*"),
                                             ("--select", "usdGeomValidatorz:*")])
def test_a_selector_that_matches_no_code_is_exit_2(cli, option, pattern):
    result = cli("validate", option, pattern, USD / "clean" / "creature.usda")
    assert result.code == 2
    assert result.err_lines == [f"{option}: {pattern!r} matches no rule code, ours or stock "
                                f"(`bestiary explain` lists bestiary's; stock ones look like "
                                f"\"usdGeomValidators:*\")"]
    assert result.out == ""


def test_selectors_naming_real_codes_and_stock_identifiers_are_accepted(cli):
    for pattern in ("SKEL.*", "usdGeomValidators:*",
                    "usdGeomValidators:StageMetadataChecker.MissingUpAxisMetadata"):
        assert cli("validate", "--ignore", pattern, USD / "clean" / "creature.usda").code == 0


def test_a_profile_glob_that_matches_no_code_is_exit_2(cli, tmp_path):
    profile = tmp_path / "typo.toml"
    profile.write_text('select = ["SKEL.*", "SKLE.*"]\nignore = ["WORLD.9*"]\n')
    result = cli("validate", "--profile", profile, USD / "clean" / "creature.usda")
    assert result.code == 2
    assert result.err_lines == [
        f"{profile}: $.select[1]: 'SKLE.*' matches no rule code, ours or stock",
        f"{profile}: $.ignore[0]: 'WORLD.9*' matches no rule code, ours or stock"]
    for shipped in sorted((REPO / "configs" / "validation").glob("*.toml")):
        assert cli("validate", "--profile", shipped, USD / "clean").code == 0


def test_messages_are_the_same_on_every_run(cli):
    bad = USD / "bad" / "missing_reference.usda"
    first, second = cli("validate", bad), cli("validate", bad)
    assert first.out == second.out
    assert not re.search(r"0x[0-9a-fA-F]{6,}|pxrInternal", first.out)


def test_one_missing_asset_is_one_finding(cli):
    bad = USD / "bad" / "missing_reference.usda"
    result = cli("validate", "--format", "json", bad)
    [entry] = json.loads(result.out)["files"]
    assert [(f["code"], f["message"]) for f in entry["findings"]] == [
        ("STAGE.005", "asset path './nope.usda' does not resolve")]
    # ignoring bestiary's rule shows what USD itself says
    assert cli("validate", "--ignore", "STAGE.005", bad).out.count("nope.usda") >= 2


def test_explain_covers_the_stock_codes_validate_prints(cli):
    report = json.loads(cli("validate", "--format", "json", USD / "bad" / "no_units.usda").out)
    codes = {f["code"] for entry in report["files"] for f in entry["findings"]}
    stock = sorted(code for code in codes if ":" in code)
    assert stock
    for code in stock:
        result = cli("explain", code)
        assert result.code == 0, code
        assert result.out.startswith(code.split(".")[0] + " (a stock UsdValidation validator")
    assert cli("explain", "usdGeomValidators:NoSuchChecker").code == 2


def test_a_bad_lod_extent_is_caught_only_with_variants_on(cli):
    bad = USD / "bad" / "lod_outside_extent.usda"
    every = cli("validate", "--strict", bad)
    assert every.code == 1
    assert f"{bad} </Creature> {{lod=lod1}} FAILURE SKEL.006" in every.out
    assert cli("validate", "--strict", "--variants", "default", bad).code == 0


def test_every_variant_combination_of_a_built_asset_is_clean(tmp_path):
    """lod x animation x look of a full lizard: the SkelRoot extents now hold every LOD
    (before, lod1 and lod2 stuck out by up to a millimetre: 8 SKEL.006 findings)."""
    from pxr import Usd

    from bestiary.validators import check_file
    from bestiary.validators.engine import variant_combinations

    pipeline = load_pipeline_config(None, ["mesh.triangle_budget=1500",
                                           "smooth.lod_budgets=[800, 300]",
                                           "uv.resolution=64", "texture.resolution=64"])
    list(run_iter(load_genome(EXAMPLES / "lizard.toml"), pipeline, tmp_path))
    asset = tmp_path / "creatures" / "lizard" / "lizard.usda"
    # 3 LODs, 4 clips (run, walk, idle, graze), 2 looks, less the authored selection
    assert len(variant_combinations(Usd.Stage.Open(str(asset)))) == 3 * 4 * 2 - 1
    assert check_file(asset, variants="all") == []


FIXABLE = {"SKEL.004": "weights_not_normalised", "MESH.004": "stale_extent",
           "STAGE.002": "no_units", "SKEL.006": "skel_root_without_extent",
           "STAGE.004": "no_time_codes", "SKEL.007": "bind_transform_missing",
           "STAGE.009": "asset_without_kind"}


def _corpus_copy(tmp_path, fixture):
    for name in (f"{fixture}.usda", "albedo.png", "normal.png", "creature.usda"):
        if (USD / "bad" / name).exists():
            shutil.copy(USD / "bad" / name, tmp_path / name)
    return tmp_path / f"{fixture}.usda"


@pytest.mark.parametrize("code", sorted(FIXABLE))
def test_a_fix_with_nothing_to_fix_changes_nothing_and_says_so(cli, tmp_path, code):
    clean = tmp_path / "creature.usda"
    shutil.copy(USD / "clean" / "creature.usda", clean)
    before = sorted(p.name for p in tmp_path.iterdir())
    result = cli("fix", code, clean)
    assert result.code == 0 and result.out == ""
    assert result.err_lines == [f"{code}: nothing to fix: {code} finds nothing in {clean}; "
                                f"nothing was written"]
    assert sorted(p.name for p in tmp_path.iterdir()) == before
    assert clean.read_bytes() == (USD / "clean" / "creature.usda").read_bytes()


@pytest.mark.parametrize("code", sorted(FIXABLE))
def test_a_fix_leaves_its_code_clean_under_the_strict_gate(cli, tmp_path, code):
    source = _corpus_copy(tmp_path, FIXABLE[code])
    before = source.read_bytes()
    suffix = ".usdc" if code == "SKEL.004" else ".usda"
    elsewhere = tmp_path / "review" / "deeper" / f"fixed{suffix}"
    for args in ((), ("-o", elsewhere)):
        result = cli("fix", code, source, *args)
        assert result.code == 0, result.err
        fixed = Path(result.out.strip())
        assert source.read_bytes() == before                  # the original is untouched
        report = json.loads(cli("validate", "--strict", "--format", "json", "--select", code,
                                "--select", "STAGE.005", "--select", "STAGE.008",
                                fixed).out)
        assert report["summary"]["findings"] == 0, report
        layer = Sdf.Layer.FindOrOpen(str(fixed))
        assert all(p.startswith(("./", "../")) for p in layer.subLayerPaths), \
            list(layer.subLayerPaths)


def test_a_fix_that_cannot_repair_everything_writes_nothing(cli, tmp_path):
    """Joint indices out of range are no weight problem a renormalisation can repair."""
    source = tmp_path / "creature.usda"
    stage = Usd.Stage.Open(str(USD / "clean" / "creature.usda"))
    body = UsdSkel.BindingAPI(stage.GetPrimAtPath("/Creature/Body"))
    indices = list(body.GetJointIndicesPrimvar().Get())
    weights = [0.5 * w for w in body.GetJointWeightsPrimvar().Get()]   # sums of 0.5
    body.GetJointIndicesPrimvar().Set(Vt.IntArray([7] + indices[1:]))  # the skeleton has 2
    body.GetJointWeightsPrimvar().Set(Vt.FloatArray(weights))
    stage.GetRootLayer().Export(str(source))
    before = sorted(p.name for p in tmp_path.iterdir())
    result = cli("fix", "SKEL.004", source)
    assert result.code == 1, result.err
    assert "nothing was written" in result.err and "joint indices outside" in result.err
    assert sorted(p.name for p in tmp_path.iterdir()) == before      # no layer, no scratch


def test_a_fix_caps_influences_at_four(cli, tmp_path):
    source = tmp_path / "six.usda"
    stage = Usd.Stage.Open(str(USD / "clean" / "creature.usda"))
    body = UsdSkel.BindingAPI(stage.GetPrimAtPath("/Creature/Body"))
    weights = body.GetJointWeightsPrimvar()
    points = len(weights.Get()) // weights.GetElementSize()
    body.CreateJointIndicesPrimvar(False, 6).Set(Vt.IntArray([0, 1] * 3 * points))
    body.CreateJointWeightsPrimvar(False, 6).Set(Vt.FloatArray([0.5, 0.2, 0.1, 0.1, 0.05, 0.05]
                                                               * points))
    stage.GetRootLayer().Export(str(source))
    assert any(f.code == "SKEL.004" for f in check_file(source))
    result = cli("fix", "SKEL.004", source)
    assert result.code == 0, result.err
    assert "resized to 4 influences" in result.err
    assert [f for f in check_file(Path(result.out.strip())) if f.code == "SKEL.004"] == []


def _fixtures_of(code: str) -> list[str]:
    expected = json.loads((USD / "bad" / "expected.json").read_text())
    return sorted(name for name, case in expected.items()
                  if any(found == code for found, _ in case["findings"]))


@pytest.mark.parametrize("code, fixture", [(code, name) for code in sorted(FIXABLE)
                                           for name in _fixtures_of(code)])
def test_every_fixer_on_every_corpus_file_of_its_code(cli, tmp_path, code, fixture):
    """After `fix`, strict validation of that code passes on what it wrote (every variant),
    or the fix exits non-zero and writes nothing; the original is never touched."""
    source = _corpus_copy(tmp_path, fixture)
    before = source.read_bytes()
    result = cli("fix", code, source)
    assert source.read_bytes() == before
    if result.code != 0:
        assert result.code == 1 and "nothing was written" in result.err
        return
    fixed = Path(result.out.strip())
    remaining = [f for f in check_file(fixed) if f.code == code]
    assert remaining == [], remaining
