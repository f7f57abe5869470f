"""The evolution commands end to end: offspring carry their lineage into the asset, an
evolved population builds and validates, the part library saves, lists and mutates, and an
assembly of starter parts builds a symmetric, validating creature."""

import json
from pathlib import Path

import numpy as np
import pytest
from conftest import EXAMPLES, tree_files
from pxr import Usd, UsdGeom, UsdSkel

from bestiary.genome.formats import load_genome
from bestiary.runner import load_pipeline_config, run_iter
from bestiary.validators import check_file

LIGHT = ["mesh.triangle_budget=2000", "smooth.lod_budgets=[800]", "uv.resolution=256",
         "texture.resolution=256", 'texture.looks=["hippo"]',
         "animate.graze=false"]   # not what these check: a clip fewer to make and validate


def build(genome_path, out):
    genome = load_genome(genome_path)
    list(run_iter(genome, load_pipeline_config(None, LIGHT), out))
    return out / "creatures" / genome.name / f"{genome.name}.usda", genome


def test_a_mutant_records_its_lineage_in_the_genome_and_the_asset(cli, tmp_path):
    result = cli("mutate", EXAMPLES / "lizard.toml", "--count", 2, "--seed", 4,
                 "-o", tmp_path / "m")
    assert result.code == 0, result.err
    paths = result.out.split()
    assert len(paths) == 2
    parent = load_genome(EXAMPLES / "lizard.toml")
    child = load_genome(paths[0])
    assert child.doc["lineage"] == [parent.key]
    assert child.doc["operator"].startswith("mutate seed=")
    cli("mutate", EXAMPLES / "lizard.toml", "--count", 2, "--seed", 4,
        "-o", tmp_path / "again")
    assert tree_files(tmp_path / "m") == tree_files(tmp_path / "again")   # deterministic
    asset, _ = build(paths[0], tmp_path / "out")
    stage = Usd.Stage.Open(str(asset))
    root = stage.GetDefaultPrim()
    assert list(root.GetAttribute("creature:lineage").Get()) == [parent.key]
    assert root.GetAttribute("creature:operator").Get() == child.doc["operator"]
    assert check_file(asset) == []


def test_evolve_gives_a_population_that_all_builds_and_validates(cli, tmp_path):
    result = cli("evolve", EXAMPLES / "lizard.toml", "--generations", 2, "--population", 3,
                 "--seed", 5, "-o", tmp_path / "pop")
    assert result.code == 0, result.err
    members = [p for p in result.out.split()]
    assert len(members) == 3
    record = json.loads((tmp_path / "pop" / "lineage.json").read_text())
    assert [r["name"] for r in record] == [load_genome(p).name for p in members]
    assert all(r["lineage"] for r in record if r["name"] != "lizard")
    for path in members:
        asset, _ = build(path, tmp_path / "out")
        assert check_file(asset) == [], path


def test_crossover_and_graft_commands_write_valid_genomes(cli, tmp_path):
    result = cli("crossover", EXAMPLES / "lizard.toml", EXAMPLES / "hydra.toml", "--seed", 1,
                 "-o", tmp_path)
    assert result.code == 0, result.err
    child = load_genome(result.out.strip())
    assert len(child.doc["lineage"]) == 2
    result = cli("graft", EXAMPLES / "hydra.toml", EXAMPLES / "hydra.toml", "--subtree",
                 "arm1_claw2_L", "-o", tmp_path)
    assert result.code == 0, result.err
    grafted = load_genome(result.out.strip())
    assert sum("finger" in r.get("roles", []) for r in grafted.doc["joints"]) == 4
    bad = cli("graft", EXAMPLES / "hydra.toml", EXAMPLES / "lizard.toml", "--subtree", "wing",
              "--at", "nowhere", "-o", tmp_path / "bad")
    assert bad.code == 2 and len(bad.err_lines) == 2
    assert "--subtree: no joint is named 'wing'" in bad.err_lines[0]
    assert not (tmp_path / "bad").exists()
    loop = cli("graft", EXAMPLES / "lizard.toml", EXAMPLES / "lizard.toml", "--subtree", "tail1",
               "--at", "tail2", "--move", "-o", tmp_path / "bad")
    assert loop.code == 2 and loop.err_lines == [
        "--at: 'tail2' is inside the subtree being moved ('tail1'); pick a joint outside it"]
    moved = cli("graft", EXAMPLES / "lizard.toml", EXAMPLES / "lizard.toml", "--subtree",
                "tail1", "--at", "chest", "--move", "--name", "moved", "-o", tmp_path)
    assert moved.code == 0, moved.err
    before = load_genome(EXAMPLES / "lizard.toml").doc["joints"]
    after = load_genome(tmp_path / "moved.toml").doc["joints"]
    rows = {r["name"]: r for r in after}
    assert len(after) == len(before) and rows["tail1"]["parent"] == "chest"   # moved, not copied


def test_the_part_library_saves_lists_and_mutates(cli, tmp_path):
    library = tmp_path / "parts"
    saved = cli("part", "save", EXAMPLES / "lizard.toml", "--joint", "pelvis", "--kind", "body",
                "--name", "liz", "--library", library)
    assert saved.code == 0, saved.err
    leg = cli("part", "save", EXAMPLES / "lizard.toml", "--joint", "front_hip", "--kind", "leg",
              "--name", "leg", "--library", library)
    assert leg.code == 0
    again = cli("part", "save", EXAMPLES / "lizard.toml", "--joint", "front_hip", "--kind",
                "leg", "--name", "leg", "--library", library)
    assert again.code == 2 and "exists already" in again.err
    grown = cli("part", "mutate", "leg", "--seed", 2, "--as", "leg2", "--library", library)
    assert grown.code == 0, grown.err
    listing = cli("part", "list", "--library", library)
    lines = listing.out.splitlines()
    assert [line.split()[0] for line in lines] == ["liz", "leg", "leg2"]
    # the body's sockets are where its limbs, neck and tail were cut off
    assert lines[0].split("sockets: ")[1] == "neck, front_hip, back_hip, tail1"


def test_starter_library_has_several_parts_of_each_kind_some_evolved(cli):
    listing = cli("part", "list")
    assert listing.code == 0
    rows = [line.split() for line in listing.out.splitlines()]
    kinds = [row[1] for row in rows]
    assert all(kinds.count(k) >= 3 for k in ("body", "head", "arm", "leg", "tail"))
    grown = [row[0] for row in rows if "_m" in row[0] or "evolved" in row[0]]
    assert len(grown) >= 3


def test_an_assembly_of_starter_parts_builds_a_symmetric_validating_creature(tmp_path):
    asset, genome = build(EXAMPLES / "chimera.toml", tmp_path)
    attached = {a["part"].split("_")[0] for a in genome.doc["attach"]}
    assert {"arm", "leg"} <= attached
    assert check_file(asset) == []
    stage = Usd.Stage.Open(str(asset))
    skel = next(UsdSkel.Skeleton(p) for p in stage.Traverse() if p.IsA(UsdSkel.Skeleton))
    names = list(skel.GetJointNamesAttr().Get())
    bind = np.array(skel.GetBindTransformsAttr().Get())
    positions = {n: bind[i][3][:3] for i, n in enumerate(names)}
    arms = [n for n in names if n.startswith("arm1_shoulder") and n.endswith("_L")]
    feet = [n for n in names if "foot" in n and n.endswith("_L")]
    assert len(arms) >= 1 and len(feet) == 2             # two arms, four legs, both sides
    for name, p in positions.items():
        if name.endswith("_L"):
            assert np.allclose(positions[name[:-2] + "_R"], p * [-1, 1, 1], atol=1e-5)
        elif not name.endswith("_R"):
            assert abs(p[0]) < 1e-6, name                   # midline joints stay on it
    # the skin mirrors too: every mirrored vertex lands on the skin, within one edge of a
    # vertex (the decimated mesh need not pair its vertices), and the halves balance
    from scipy.spatial import cKDTree

    body = UsdGeom.Mesh(stage.GetPrimAtPath(f"/{genome.name}/Body"))
    points = np.array(body.GetPointsAttr().Get())
    faces = np.array(body.GetFaceVertexIndicesAttr().Get()).reshape(-1, 3)
    edge = np.median(np.linalg.norm(points[faces[:, 0]] - points[faces[:, 1]], axis=1))
    gap, _ = cKDTree(points).query(points * [-1, 1, 1])
    assert np.percentile(gap, 99) < edge
    width = np.ptp(points[:, 0])
    assert abs(points[:, 0].mean()) < 0.01 * width


@pytest.mark.parametrize("argv, message", [
    (["mutate", "GENOME", "--count", 0, "--seed", -1, "-o", "OUT"],
     ["--count: 0 is outside 1..10000", "--seed: -1 is negative"]),
    (["evolve", "GENOME", "--generations", 0, "--population", 1, "-o", "OUT"],
     ["--generations: 0 is outside 1..1000", "--population: 1 is outside 2..1000"]),
])
def test_bad_evolution_arguments_are_all_reported(cli, tmp_path, argv, message):
    args = [EXAMPLES / "lizard.toml" if a == "GENOME" else tmp_path / "o" if a == "OUT"
            else a for a in argv]
    result = cli(*args)
    assert result.code == 2 and result.err_lines == message
    assert not (tmp_path / "o").exists()


def test_fitness_is_pluggable_and_a_bad_one_is_refused(cli, tmp_path):
    default = cli("evolve", EXAMPLES / "lizard.toml", "--generations", 1, "--population", 3,
                  "--seed", 2, "-o", tmp_path / "a")
    named = cli("evolve", EXAMPLES / "lizard.toml", "--generations", 1, "--population", 3,
                "--seed", 2, "--fitness", "bestiary.evolution:variety", "-o", tmp_path / "b")
    assert default.code == named.code == 0
    assert tree_files(tmp_path / "a") == tree_files(tmp_path / "b")
    bad = cli("evolve", EXAMPLES / "lizard.toml", "--fitness", "nowhere:nothing",
              "-o", tmp_path / "c")
    assert bad.code == 2 and bad.err_lines[0].startswith("--fitness: cannot load")
    assert not (tmp_path / "c").exists()


def test_a_mutant_whose_default_name_is_a_starter_parts_is_refused(cli, tmp_path,
                                                                   monkeypatch):
    # leg_mammal_m3 ships in the starter library: saved into the user's, it would be hidden
    monkeypatch.setenv("BESTIARY_PARTS_DIR", str(tmp_path / "mine"))
    result = cli("part", "mutate", "leg_mammal", "--seed", 3)
    assert (result.code, result.err_lines) == (2, [
        "--as: 'leg_mammal_m3' is a starter part (shipped with bestiary); choose another "
        "name"])
    assert not (tmp_path / "mine").exists()
    renamed = cli("part", "mutate", "leg_mammal", "--seed", 3, "--as", "leg_mine")
    assert renamed.code == 0, renamed.err
    assert Path(renamed.out.strip()) == tmp_path / "mine" / "leg" / "leg_mine.toml"


def test_offspring_of_an_animal_stay_inside_the_prior_unless_wild():
    # a neck grown eight times: a plausible dog's child that is not one
    from bestiary.evolution import GateConfig, gate
    from bestiary.genome.bodyplan import expand_bodyplan
    from bestiary.genome.prior import load_prior, random_plan

    doc = random_plan(np.random.default_rng(1), "dog", load_prior(), "dog")
    rows = expand_bodyplan(doc)
    longer = [dict(r) for r in rows]
    for row in longer:
        if row["name"].startswith("neck1_"):
            row["offset"] = [8.0 * v for v in row["offset"]]
    inside = gate(longer, GateConfig(standing=False), parent=rows)
    assert any("outside the body-plan prior" in r and "neck_over_torso" in r
               for r in inside.reasons), inside.reasons
    assert gate(longer, GateConfig(standing=False, prior=False), parent=rows).accepted
    # a parent outside the prior (Parsley's hydra) may have children outside it
    hydra = load_genome(EXAMPLES / "hydra.toml")
    assert gate(expand_bodyplan(hydra.doc), GateConfig(), parent=expand_bodyplan(hydra.doc)
                ).accepted


def test_random_draws_archetypes_by_default_and_parsley_when_wild(cli, tmp_path):
    import tomllib

    assert cli("random", "--count", 6, "--seed", 2, "-o", tmp_path / "a").code == 0
    plans = [tomllib.loads(p.read_text()) for p in sorted((tmp_path / "a").glob("*.toml"))]
    assert all("archetype" in p for p in plans)
    assert cli("random", "--count", 3, "--seed", 2, "--archetype", "serpent",
               "-o", tmp_path / "s").code == 0
    assert all(tomllib.loads(p.read_text())["leg_pairs"] == 0
               for p in (tmp_path / "s").glob("*.toml"))
    assert cli("random", "--count", 3, "--seed", 2, "--wild", "-o", tmp_path / "w").code == 0
    assert not any("archetype" in tomllib.loads(p.read_text())
                   for p in (tmp_path / "w").glob("*.toml"))
    wild = tmp_path / "wild.toml"
    wild.write_text((Path(__file__).parents[1] / "configs/prior.toml").read_text()
                    .replace('prior = "archetypes"', 'prior = "parsley"'))
    assert cli("random", "--count", 3, "--seed", 2, "--config", wild,
               "-o", tmp_path / "c").code == 0
    assert sorted(p.read_text() for p in (tmp_path / "c").glob("*.toml")) == \
        sorted(p.read_text() for p in (tmp_path / "w").glob("*.toml"))
    bad = cli("random", "--count", 3, "--seed", 2, "--archetype", "unicorn", "-o",
              tmp_path / "u")
    assert bad.code == 2 and "--archetype: no archetype 'unicorn'" in bad.err
