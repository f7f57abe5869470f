"""The runner: plan checks, caching, determinism and atomic output."""

import dataclasses

import pytest
from conftest import DATA, EXAMPLES, tree_files

from bestiary.cache import StageCache
from bestiary.errors import PlanError, StageError
from bestiary.genome.formats import load_genome
from bestiary.registry import plan
from bestiary.runner import load_pipeline_config, run_iter

LIGHT = DATA / "configs" / "valid" / "skeleton_only.toml"
LIGHT_STAGES = ("genome", "skeleton", "asset", "validate")


def build(out, cache=None, overrides=()):
    pipeline = load_pipeline_config(LIGHT, list(overrides))
    return list(run_iter(load_genome(EXAMPLES / "lizard.toml"), pipeline, out, cache))


def test_when_a_requirement_is_missing_then_the_plan_fails_before_any_work():
    with pytest.raises(PlanError) as info:
        plan(["genome", "asset"])
    assert info.value.problems == [
        "stage 'asset' needs ['skeleton'] but no earlier stage provides it"]


def test_when_a_stage_runs_before_an_input_it_uses_then_the_plan_fails():
    # asset would be written without a skin, mesh coming after it (issue 19)
    with pytest.raises(PlanError) as info:
        plan(["genome", "skeleton", "asset", "mesh"])
    assert info.value.problems == [
        "stage 'asset' uses ['mesh'], which stage 'mesh' provides only after it runs"]


def test_when_a_stage_reads_an_artifact_it_does_not_declare_then_it_is_a_bug(tmp_path):
    from bestiary.registry import _STAGES, register_stage

    @register_stage(name="sneaky", config=SneakyConfig, requires=("skeleton",),
                    provides=("sneaked",))
    def sneaky(ctx, cfg):
        ctx.artifacts["sneaked"] = ctx.artifacts.get("genome_doc")

    try:
        pipeline = load_pipeline_config(None, ['stages=["genome", "skeleton", "sneaky"]'])
        with pytest.raises(StageError) as info:
            list(run_iter(load_genome(EXAMPLES / "lizard.toml"), pipeline, tmp_path))
    finally:
        _STAGES.pop("sneaky")
    assert info.value.problems == [
        "stage 'sneaky' reads artifact 'genome_doc' without declaring it (requires= or "
        "uses= of its register_stage)"]


@dataclasses.dataclass(frozen=True)
class SneakyConfig:
    pass


def test_when_rerun_unchanged_then_only_validation_runs_again(tmp_path):
    cache = StageCache(tmp_path / "cache")
    first = build(tmp_path / "a", cache)
    second = build(tmp_path / "b", cache)
    assert not any(r.cached for r in first)
    assert [(r.name, r.cached) for r in second] == [
        (name, name != "validate") for name in LIGHT_STAGES]
    assert tree_files(tmp_path / "a") == tree_files(tmp_path / "b")


def test_when_one_stage_config_changes_then_only_it_and_later_stages_rerun(tmp_path):
    cache = StageCache(tmp_path / "cache")
    build(tmp_path / "a", cache)
    results = build(tmp_path / "b", cache, ["skeleton.fill_spacing=0.4"])
    assert [(r.name, r.cached) for r in results] == [
        (name, name == "genome") for name in LIGHT_STAGES]


def test_when_built_twice_without_cache_then_files_are_byte_identical(tmp_path):
    build(tmp_path / "a")
    build(tmp_path / "b")
    files = tree_files(tmp_path / "a")
    assert set(files) == {"creatures/lizard/lizard.usda", "creatures/lizard/lizard_payload.usdc"}
    assert files == tree_files(tmp_path / "b")


def test_when_a_cache_entry_is_corrupt_then_it_is_recomputed(tmp_path):
    cache = StageCache(tmp_path / "cache")
    build(tmp_path / "a", cache)
    for entry in (tmp_path / "cache").rglob("skeleton/*/*.entry"):
        entry.write_bytes(b"not an entry")
    results = build(tmp_path / "b", cache)
    assert [r.cached for r in results] == [True, False, True, False]
    assert tree_files(tmp_path / "a") == tree_files(tmp_path / "b")


def test_when_a_stage_crashes_then_nothing_is_written_and_no_staging_is_left(tmp_path,
                                                                             monkeypatch):
    import bestiary.registry as registry
    from bestiary.registry import stages

    spec = stages()["validate"]

    def boom(ctx, cfg):
        raise RuntimeError("disk on fire")

    monkeypatch.setitem(registry._STAGES, "validate",
                        registry.StageSpec("validate", spec.config, spec.requires, spec.provides,
                                           boom, "test"))
    with pytest.raises(StageError, match="stage 'validate' crashed on lizard: RuntimeError"):
        build(tmp_path / "out")
    leftovers = [p for p in (tmp_path / "out").rglob("*") if p.is_file() and p.name != "lock"]
    assert leftovers == []
    assert not any("staging" in p.name for p in (tmp_path / "out").rglob("*"))


def test_full_default_pipeline_is_deterministic(tmp_path):
    pipeline = load_pipeline_config(None)
    for out in ("a", "b"):
        list(run_iter(load_genome(EXAMPLES / "lizard.toml"), pipeline, tmp_path / out))
    files = tree_files(tmp_path / "a")
    assert "creatures/lizard/lizard_payload.usdc" in files
    assert files == tree_files(tmp_path / "b")


def test_stage_plugins_load_once_and_a_broken_one_fails_every_time(monkeypatch):
    import importlib.metadata

    from bestiary import registry
    from bestiary.errors import PipelineError

    calls = []
    broken = [importlib.metadata.EntryPoint(name="broken", value="no_such_module:stage",
                                            group="bestiary.stages")]

    def entry_points(group):
        calls.append(group)
        return broken

    monkeypatch.setattr(registry, "_loaded", False)
    monkeypatch.setattr(registry.importlib.metadata, "entry_points", entry_points)
    for _ in range(2):
        with pytest.raises(PipelineError) as info:
            registry.stages()
        assert info.value.problems == [
            "stage plugin broken (no_such_module:stage) failed to import: "
            "ModuleNotFoundError: No module named 'no_such_module'"]
    assert len(calls) == 2
    broken.clear()
    registry.stages()
    registry.stages()
    assert len(calls) == 3           # loaded once it succeeded


def test_the_validate_stage_finds_the_smooth_stages_judgement_of_lod_0(tmp_path, monkeypatch):
    """The smooth stage proves LOD 0 as it will be published (float32 points, int32
    topology), so MESH.002 finds that judgement by the skin's content and does not judge
    the 12,000-odd triangles again; every other skin it judges itself, and the asset
    validates clean."""
    from collections import OrderedDict

    from bestiary.geometry import mesh_checks

    monkeypatch.setattr(mesh_checks, "_REPORTS", OrderedDict())
    calls: list[int] = []
    check_mesh = mesh_checks.check_mesh
    monkeypatch.setattr(mesh_checks, "check_mesh", lambda points, counts, indices, **kw:
                        calls.append(len(counts)) or check_mesh(points, counts, indices, **kw))
    judged = {}
    config = load_pipeline_config(None, ["mesh.triangle_budget=2000", "smooth.lod_budgets=[800]",
                                         "uv.resolution=128", "texture.resolution=128",
                                         'texture.looks=["hippo"]'])
    for result in run_iter(load_genome(EXAMPLES / "lizard.toml"), config, tmp_path):
        judged[result.name] = list(calls)
        calls.clear()
    lod0 = max(judged["smooth"])              # the one the smooth stage proves whole
    assert lod0 >= 1900 and lod0 not in judged["validate"], judged
    assert judged["validate"] and all(n < lod0 for n in judged["validate"])
    assert result.name == "validate" and not result.findings
