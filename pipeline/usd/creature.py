"""Author one creature: an interface layer and a payload (usd-conventions sections 2 and 3).

    <name>.usda          SkelRoot </Name>, kind component, assetInfo, CreatureAPI, extentsHint,
                         payload -> ./<name>_payload.usdc
    <name>_payload.usdc  SkelRoot </Name> holding the Skeleton </Name/Skel>
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
from pxr import Kind, Sdf, Usd, UsdGeom, UsdSkel, Vt

import pipeline.usd  # noqa: F401  (registers CreatureAPI)
from pipeline.geometry.skeleton import Skeleton
from pipeline.usd.convert import extent_of, matrix4d_array
from pipeline.usd.layers import export_stage, new_stage, relative_asset, set_stage_metadata
from pipeline.usd.mesh import author_mesh


@dataclass(frozen=True)
class CreatureData:
    """Everything the asset stage hands to USD. lods: skin meshes, finest first (may be empty
    for a skeleton-only asset). display_color: linear RGB fallback colour."""

    skeleton: Skeleton
    lods: tuple = ()
    display_color: tuple[float, float, float] = (0.6, 0.5, 0.4)


LOD_PRIM = ("Body", "Body_lod1", "Body_lod2", "Body_lod3", "Body_lod4")


@dataclass(frozen=True)
class CreatureFiles:
    """Relative names of the files one creature is written to."""

    interface: str
    payload: str


def creature_files(name: str) -> CreatureFiles:
    return CreatureFiles(interface=f"{name}.usda", payload=f"{name}_payload.usdc")


def write_creature(folder: Path, name: str, data: CreatureData, provenance: dict, *,
                   up_axis: str = "Y", asset_version: str = "1") -> CreatureFiles:
    """Write the interface and payload layers of creature `name` into `folder`."""
    files = creature_files(name)
    root_path = Sdf.Path.absoluteRootPath.AppendChild(name)
    skeleton = data.skeleton

    payload = new_stage()
    root = UsdSkel.Root.Define(payload, root_path)
    _author_skeleton(payload, root_path.AppendChild("Skel"), skeleton)
    for level, lod in enumerate(data.lods):
        prim = author_mesh(payload, root_path.AppendChild(LOD_PRIM[level]), lod,
                           data.display_color)
        if level:
            prim.GetPrim().SetActive(False)
    bounds = _bounds(payload, root, skeleton)
    root.CreateExtentAttr(bounds)
    set_stage_metadata(payload, default_prim=root.GetPrim(), provenance=provenance,
                       up_axis=up_axis)
    export_stage(payload, folder / files.payload)

    interface = new_stage()
    root = UsdSkel.Root.Define(interface, root_path)
    prim = root.GetPrim()
    model = Usd.ModelAPI(prim)
    model.SetKind(Kind.Tokens.component)
    model.SetAssetName(name)
    model.SetAssetIdentifier(relative_asset(files.interface))
    model.SetAssetVersion(asset_version)
    prim.SetAssetInfoByKey("seed", int(provenance["seed"]))
    prim.SetAssetInfoByKey("genomeHash", str(provenance["genome_hash"]))
    prim.SetAssetInfoByKey("configHash", str(provenance["config_hash"]))
    author_provenance(prim, name, provenance)
    prim.GetPayloads().AddPayload(relative_asset(files.payload).path)
    root.CreateExtentAttr(bounds)
    _author_lod_variants(prim, len(data.lods))
    UsdGeom.ModelAPI(prim).SetExtentsHint(bounds)
    set_stage_metadata(interface, default_prim=prim, provenance=provenance, up_axis=up_axis)
    export_stage(interface, folder / files.interface)
    return files


def author_provenance(prim: Usd.Prim, species: str, provenance: dict) -> None:
    """Apply CreatureAPI and author every attribute explicitly (usd-conventions 2.8), so the
    values read the same where the schema plugin is not registered."""
    prim.ApplyAPI("CreatureAPI")
    uniform = Sdf.VariabilityUniform
    prim.CreateAttribute("creature:species", Sdf.ValueTypeNames.Token, False, uniform).Set(species)
    prim.CreateAttribute("creature:genomeSeed", Sdf.ValueTypeNames.Int, False, uniform).Set(
        int(provenance["seed"]))
    prim.CreateAttribute("creature:genomeHash", Sdf.ValueTypeNames.String, False, uniform).Set(
        str(provenance["genome_hash"]))
    prim.CreateAttribute("creature:lineage", Sdf.ValueTypeNames.StringArray, False, uniform).Set(
        Vt.StringArray([str(h) for h in provenance.get("lineage", [])]))
    prim.CreateAttribute("creature:operator", Sdf.ValueTypeNames.String, False, uniform).Set(
        str(provenance.get("operator", "")))


def _author_skeleton(stage: Usd.Stage, path: Sdf.Path, skeleton: Skeleton) -> UsdSkel.Skeleton:
    """Skeleton prim: joints (parent-first paths), jointNames, bind (world) and rest (local)
    transforms with rest == bind (usd-conventions 3.2, 3.3)."""
    skel = UsdSkel.Skeleton.Define(stage, path)
    skel.CreateJointsAttr(Vt.TokenArray(list(skeleton.joint_paths)))
    skel.CreateJointNamesAttr(Vt.TokenArray(list(skeleton.names)))
    skel.CreateBindTransformsAttr(matrix4d_array(skeleton.bind_matrices()))
    skel.CreateRestTransformsAttr(matrix4d_array(skeleton.rest_matrices()))
    return skel


def _bounds(stage: Usd.Stage, root: UsdSkel.Root, skeleton: Skeleton) -> Vt.Vec3fArray:
    """The SkelRoot's extent as the boundable plugins compute it from the skin; the joint
    spheres' bounds for a skeleton-only asset."""
    meshes = [UsdGeom.Mesh(p) for p in root.GetPrim().GetChildren()
              if p.IsA(UsdGeom.Mesh) and p.IsActive()]
    if meshes:
        # The plugin bounds the skinned points once meshes are bound to the skeleton; before
        # that it sees only the joints, so fold in the active meshes' own extents.
        plugin = UsdGeom.Boundable.ComputeExtentFromPlugins(root, Usd.TimeCode.Default())
        corners = [np.array(m.GetExtentAttr().Get()) for m in meshes]
        if plugin:
            corners.append(np.array(plugin))
        return extent_of(np.concatenate(corners))
    centres, radii = skeleton.spheres[:, :3], skeleton.spheres[:, 3:]
    return extent_of(np.concatenate([centres - radii, centres + radii]))


def _author_lod_variants(prim: Usd.Prim, levels: int) -> None:
    """A `lod` variant set on the asset root (2.6): lodN deactivates the other skins."""
    if levels < 2:
        return
    vset = prim.GetVariantSets().AddVariantSet("lod")
    for level in range(levels):
        vset.AddVariant(f"lod{level}")
        vset.SetVariantSelection(f"lod{level}")
        with vset.GetVariantEditContext():
            for other in range(levels):
                child = prim.GetStage().OverridePrim(prim.GetPath().AppendChild(LOD_PRIM[other]))
                child.SetActive(other == level)
    vset.SetVariantSelection("lod0")
