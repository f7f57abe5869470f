"""The creature asset: layer metadata, model hierarchy, UsdSkel layout and provenance."""

import numpy as np
import pytest
from conftest import EXAMPLES
from pxr import Kind, Sdf, Usd, UsdGeom, UsdPhysics, UsdShade, UsdSkel, Vt

from bestiary.genome.formats import load_genome
from bestiary.runner import load_pipeline_config, run_iter
from bestiary.stages import BUILTIN_ORDER
from bestiary.validators import check_file


@pytest.fixture(scope="module", params=["lizard", "hydra"])
def built(request, tmp_path_factory):
    out = tmp_path_factory.mktemp(request.param)
    genome = load_genome(EXAMPLES / f"{request.param}.toml")
    list(run_iter(genome, load_pipeline_config(None), out))
    return out / "creatures" / genome.name, genome


def test_every_layer_has_units_up_axis_default_prim_and_provenance(built):
    folder, genome = built
    for layer_path in folder.glob("*.usd?"):
        stage = Usd.Stage.Open(str(layer_path), Usd.Stage.LoadNone)
        layer = stage.GetRootLayer()
        assert UsdGeom.GetStageUpAxis(stage) == UsdGeom.Tokens.y
        assert layer.pseudoRoot.GetInfo("metersPerUnit") == 1.0
        assert UsdPhysics.GetStageKilogramsPerUnit(stage) == 1.0
        assert layer.defaultPrim == genome.name
        assert [p.name for p in layer.rootPrims] == [genome.name]
        data = layer.customLayerData["bestiary"]
        assert data["genome_hash"] == genome.key and data["seed"] == genome.seed
        assert list(data["stages"]) == list(BUILTIN_ORDER)


def test_interface_is_a_component_with_asset_info_and_a_relative_payload(built):
    folder, genome = built
    stage = Usd.Stage.Open(str(folder / f"{genome.name}.usda"))
    root = stage.GetDefaultPrim()
    assert root.IsA(UsdSkel.Root)
    assert Usd.ModelAPI(root).GetKind() == Kind.Tokens.component
    assert Usd.ModelAPI(root).GetAssetName() == genome.name
    assert Usd.ModelAPI(root).GetAssetIdentifier().path == f"./{genome.name}.usda"
    payloads = root.GetPrimStack()[0].payloadList.prependedItems
    assert [p.assetPath for p in payloads] == [f"./{genome.name}_payload.usdc"]
    assert UsdGeom.ModelAPI(root).GetExtentsHint()


def test_skeleton_has_parent_first_joints_and_rest_equal_to_bind(built):
    folder, genome = built
    stage = Usd.Stage.Open(str(folder / f"{genome.name}.usda"))
    skel = UsdSkel.Skeleton(stage.GetPrimAtPath(f"/{genome.name}/Skel"))
    joints = skel.GetJointsAttr().Get()
    assert UsdSkel.Topology(joints).Validate()[0]
    assert len(skel.GetJointNamesAttr().Get()) == len(joints)
    query = UsdSkel.Cache().GetSkelQuery(skel)
    assert query
    bind = skel.GetBindTransformsAttr().Get()
    world_rest = query.ComputeJointSkelTransforms(Usd.TimeCode.Default())
    assert all(Sdf_close(a, b) for a, b in zip(bind, world_rest, strict=True))
    assert not skel.GetExtentAttr().HasAuthoredValue()   # conventions 3.10


def Sdf_close(a, b, tol=1e-6):
    return all(abs(a[i][j] - b[i][j]) < tol for i in range(4) for j in range(4))


def test_creature_api_values_are_authored_so_they_read_without_the_plugin(built):
    folder, genome = built
    layer = Sdf.Layer.FindOrOpen(str(folder / f"{genome.name}.usda"))
    spec = layer.GetPrimAtPath(f"/{genome.name}")
    assert "CreatureAPI" in spec.GetInfo("apiSchemas").GetAddedOrExplicitItems()
    values = {name: spec.attributes[name].default for name in (
        "creature:species", "creature:genomeSeed", "creature:genomeHash", "creature:lineage")}
    assert values["creature:species"] == genome.name
    assert values["creature:genomeSeed"] == genome.seed
    assert values["creature:genomeHash"] == genome.key
    assert list(values["creature:lineage"]) == []
    assert all(spec.attributes[n].variability == Sdf.VariabilityUniform for n in values)


def test_built_asset_validates_with_zero_findings(built):
    folder, genome = built
    assert check_file(folder / f"{genome.name}.usda") == []
    assert check_file(folder / f"{genome.name}_payload.usdc") == []


def _sweep_lizard_body(tmp_path, join: str):
    """Build the lizard with the sweep joined by `join` (a union kept quad-dominant): its
    folder, name, Body mesh and the open stage (which must outlive the mesh schema)."""
    genome = load_genome(EXAMPLES / "lizard.toml")
    config = load_pipeline_config(None, ['mesh.mesher="sweep"', f'mesh.sweep_join="{join}"',
                                         "mesh.sweep_union_quads=true"])
    list(run_iter(genome, config, tmp_path))
    folder = tmp_path / "creatures" / genome.name
    stage = Usd.Stage.Open(str(folder / f"{genome.name}.usda"))
    return folder, genome.name, UsdGeom.Mesh(stage.GetPrimAtPath(f"/{genome.name}/Body")), stage


def test_a_sweep_cage_is_authored_for_subdivision_and_validates_clean(tmp_path):
    folder, name, body, _stage = _sweep_lizard_body(tmp_path, "hull")
    assert body.GetSubdivisionSchemeAttr().Get() == UsdGeom.Tokens.catmullClark
    assert not body.GetNormalsAttr().HasAuthoredValue()      # conventions: no normals on subdiv
    counts = body.GetFaceVertexCountsAttr().Get()
    assert sum(1 for c in counts if c == 4) > len(counts) / 2
    assert body.GetExtentAttr().Get() and body.GetDisplayColorAttr().Get()
    assert check_file(folder / f"{name}.usda") == []
    assert check_file(folder / f"{name}_payload.usdc") == []


def test_a_union_sweep_is_authored_with_normals_and_validates_clean(tmp_path):
    folder, name, body, _stage = _sweep_lizard_body(tmp_path, "union")
    assert body.GetSubdivisionSchemeAttr().Get() == UsdGeom.Tokens.none
    assert len(body.GetNormalsAttr().Get()) == len(body.GetPointsAttr().Get())
    counts = body.GetFaceVertexCountsAttr().Get()
    assert sum(1 for c in counts if c == 4) > len(counts) / 2
    # issue 22: kept quad-dominant, it is textured and has LODs all the same
    st = UsdGeom.PrimvarsAPI(body).GetPrimvar("st")
    assert len(st.GetIndices()) == len(body.GetFaceVertexIndicesAttr().Get())
    material, _ = UsdShade.MaterialBindingAPI(body.GetPrim()).ComputeBoundMaterial()
    assert material
    assert _stage.GetDefaultPrim().GetChild("Body_lod1")
    assert check_file(folder / f"{name}.usda", variants="all") == []


def test_eyes_are_rigid_meshes_of_their_own_that_follow_their_head(built):
    folder, genome = built
    stage = Usd.Stage.Open(str(folder / f"{genome.name}.usda"))
    root = stage.GetDefaultPrim()
    eyes = [p for p in root.GetChildren() if p.GetName().startswith("Eye_")]
    heads = {"lizard": 1, "hydra": 3}[genome.name]
    assert len(eyes) == 2 * heads
    skel = UsdSkel.Skeleton(root.GetChild("Skel"))
    joints = list(skel.GetJointsAttr().Get())
    cache = UsdSkel.Cache()
    cache.Populate(UsdSkel.Root(root), Usd.PrimDefaultPredicate)
    query = cache.GetSkelQuery(skel)
    root.GetVariantSets().GetVariantSet("animation").SetVariantSelection("idle")
    frames = [1.0, 12.0, 30.0]
    for prim in eyes:
        binding = UsdSkel.BindingAPI(prim)
        indices, weights = binding.GetJointIndicesPrimvar(), binding.GetJointWeightsPrimvar()
        assert indices.GetInterpolation() == weights.GetInterpolation() == "constant"
        assert indices.GetElementSize() == 1 and list(weights.Get()) == [1.0]
        head = joints[indices.Get()[0]]
        assert head.split("/")[-1].startswith("head") and prim.GetName().endswith(("_L", "_R"))
        material, _ = UsdShade.MaterialBindingAPI(prim).ComputeBoundMaterial()
        assert material.GetPath() == root.GetPath().AppendPath("Looks/Eye")
        skinning = cache.GetSkinningQuery(prim)
        rest = UsdGeom.Mesh(prim).GetPointsAttr().Get()
        posed = []
        for frame in frames:
            xforms = query.ComputeSkinningTransforms(Usd.TimeCode(frame))
            points = Vt.Vec3fArray(rest)
            assert skinning.ComputeSkinnedPoints(xforms, points, Usd.TimeCode(frame))
            world = query.ComputeJointSkelTransforms(Usd.TimeCode(frame))
            head_at = np.array(world[indices.Get()[0]].ExtractTranslation())
            posed.append((np.array(points), head_at))
        # rigid: the same distances to the head on every frame, while the head looks around
        spans = [np.linalg.norm(p - h, axis=1) for p, h in posed]
        assert np.allclose(spans[0], spans[1], atol=1e-4)
        assert np.allclose(spans[0], spans[2], atol=1e-4)
        assert np.abs(posed[0][0] - posed[2][0]).max() > 1e-3


def test_a_decimated_union_sweep_is_textured_with_lods_and_every_variant_validates(tmp_path):
    """issue 22: a union sweep over budget used to ship as one LOD with a displayColor only
    ("no UVs for a Catmull-Clark cage"). Decimated to a sound triangle skin, it gets what an
    implicit skin gets: LODs, a UV atlas and both looks, and every variant is clean."""
    from pxr import UsdShade

    from bestiary.genome.formats import check_genome
    from bestiary.validators.engine import variant_combinations

    genome = check_genome({"format": "bodyplan", "name": "bug", "leg_pairs": 3,
                           "leg_type": "insect", "arm_pairs": 1, "heads": 2, "tails": 2,
                           "tail_type": "cat"}, "<test>")
    pipeline = load_pipeline_config(None, ['mesh.mesher="sweep"', "mesh.triangle_budget=3000",
                                           "smooth.lod_budgets=[1200, 500]",
                                           "uv.resolution=64", "texture.resolution=64"])
    list(run_iter(genome, pipeline, tmp_path))
    folder = tmp_path / "creatures" / "bug"
    asset = folder / "bug.usda"
    stage = Usd.Stage.Open(str(asset))
    root = stage.GetDefaultPrim()
    assert root.GetVariantSets().GetVariantSet("lod").GetVariantNames() == ["lod0", "lod1",
                                                                            "lod2"]
    for prim, faces in zip(("Body", "Body_lod1", "Body_lod2"), (3000, 1200, 500), strict=True):
        body = UsdGeom.Mesh(root.GetChild(prim))
        assert len(body.GetFaceVertexCountsAttr().Get()) == faces
        assert set(body.GetFaceVertexCountsAttr().Get()) == {3}
    body = UsdGeom.Mesh(root.GetChild("Body"))          # the atlas and looks are LOD 0's
    st = UsdGeom.PrimvarsAPI(body).GetPrimvar("st")
    assert st.GetInterpolation() == UsdGeom.Tokens.faceVarying
    assert len(st.GetIndices()) == 3 * 3000
    material, _ = UsdShade.MaterialBindingAPI(body.GetPrim()).ComputeBoundMaterial()
    assert material.GetPrim().GetName() == "Tiger"
    assert sorted(p.name for p in (folder / "textures").glob("bug_*_basecolor.png")) == [
        "bug_eye_basecolor.png", "bug_hippo_basecolor.png", "bug_tiger_basecolor.png"]
    # 3 LODs, 4 clips (run, walk, idle, graze), 2 looks, less the authored selection
    assert len(variant_combinations(Usd.Stage.Open(str(asset)))) == 3 * 4 * 2 - 1
    assert check_file(asset, variants="all") == []
