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


@dataclass(frozen=True)
class CreatureFiles:
    """Relative names of the files one creature is written to."""

    interface: str
    payload: str


def creature_files(name: str) -> CreatureFiles:
    return CreatureFiles(interface=f"{name}.usda", payload=f"{name}_payload.usdc")


def write_creature(folder: Path, name: str, skeleton: Skeleton, provenance: dict, *,
                   up_axis: str = "Y", asset_version: str = "1") -> CreatureFiles:
    """Write the interface and payload layers of creature `name` into `folder`."""
    files = creature_files(name)
    root_path = Sdf.Path.absoluteRootPath.AppendChild(name)
    bounds = _sphere_bounds(skeleton)

    payload = new_stage()
    root = UsdSkel.Root.Define(payload, root_path)
    _author_skeleton(payload, root_path.AppendChild("Skel"), skeleton)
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


def _sphere_bounds(skeleton: Skeleton) -> Vt.Vec3fArray:
    """Bounds of the joint spheres: the creature's volume before it has a skin."""
    centres, radii = skeleton.spheres[:, :3], skeleton.spheres[:, 3:]
    return extent_of(np.concatenate([centres - radii, centres + radii]))
