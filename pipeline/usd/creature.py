"""Author one creature: an interface layer and a payload (usd-conventions sections 2 and 3).

    <name>.usda          SkelRoot </Name>, kind component, assetInfo, CreatureAPI, extentsHint,
                         a `lod` variant set with an `animation` set inside each variant
                         (each carrying the extent of its LOD and clip), a `look` set,
                         payload -> ./<name>_payload.usdc
    <name>_payload.usdc  SkelRoot </Name> (skel:animationSource </Name/Anim>, extent per
                         frame) holding the Skeleton </Name/Skel>, the bound skins </Name/Body>
                         (and LODs), the eyes </Name/Eye_head_L> (rigid, in every LOD, with
                         </Name/Looks/Eye>), the run </Name/Anim> and the idle </Name/Idle>
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
from pxr import Gf, Kind, Sdf, Usd, UsdGeom, UsdSkel, Vt

import bestiary.usd  # noqa: F401  (registers CreatureAPI)
from bestiary.geometry.motion.legs import find_legs
from bestiary.geometry.skeleton import Skeleton
from bestiary.usd.convert import extent_of, matrix4d_array
from bestiary.usd.layers import export_stage, new_stage, relative_asset, set_stage_metadata
from bestiary.usd.mesh import author_mesh
from bestiary.usd.shading import author_look, author_st, author_vertex_st, bind
from bestiary.usd.skel import author_animation, bind_mesh, bind_rigid, extents_per_frame


@dataclass(frozen=True)
class CreatureData:
    """Everything the asset stage hands to USD. lods: skin meshes, finest first (may be empty
    for a skeleton-only asset). display_color: linear RGB fallback colour."""

    skeleton: Skeleton
    lods: tuple = ()
    display_color: tuple[float, float, float] = (0.6, 0.5, 0.4)
    weights: tuple = ()     # per LOD: (joint_indices (n, k), joint_weights (n, k))
    clips: tuple = ()       # motion.Clip values: the first is the default animation
    fps: float = 24.0
    atlas: tuple | None = None   # LOD 0 st: (values (m, 2), face-vertex indices)
    lod_atlases: tuple = ()      # the same for LODs 1.. (their own face-vertex order)
    looks: tuple = ()            # (name, {map kind: path}), the default first
    eyes: tuple = ()             # geometry.eyes.Eye values, rigidly bound to their heads
    eye_texture: str = ""        # the iris map, relative to the creature folder


EYE_LOOK = "Eye"
EYE_ROUGHNESS = 0.08             # wet: a sharp highlight


LOD_PRIM = ("Body", "Body_lod1", "Body_lod2", "Body_lod3", "Body_lod4")
# the default clip is </Name/Anim> (3.0 layout)
ANIM_PRIM = {"run": "Anim", "walk": "Walk", "idle": "Idle", "graze": "Graze"}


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
    # the payload opens on its own too (a farm validates every layer): it is the same model
    Usd.ModelAPI(root.GetPrim()).SetKind(Kind.Tokens.component)
    skel_path = root_path.AppendChild("Skel")
    _author_skeleton(payload, skel_path, skeleton)
    for level, lod in enumerate(data.lods):
        prim = author_mesh(payload, root_path.AppendChild(LOD_PRIM[level]), lod,
                           data.display_color)
        if level < len(data.weights):
            bind_mesh(prim, skel_path, *data.weights[level])
        if 0 < level <= len(data.lod_atlases):
            author_st(prim, *data.lod_atlases[level - 1])
        if level == 0 and data.atlas is not None:
            author_st(prim, *data.atlas)
            if lod.subdivision == "catmullClark":
                # st is linear within each face, as the coat was baked (polygon_uv): the
                # default (cornersPlus1) would smooth it across faces and pull the seams apart
                prim.CreateFaceVaryingLinearInterpolationAttr(UsdGeom.Tokens.all)
        if level:
            prim.GetPrim().SetActive(False)
    look_paths = {}
    if (data.looks and data.atlas is not None) or data.eyes:
        UsdGeom.Scope.Define(payload, root_path.AppendChild("Looks"))
    if data.eyes:
        _author_eyes(payload, root_path, skel_path, data)
    if data.looks and data.atlas is not None:
        for look, maps in data.looks:
            path = root_path.AppendChild("Looks").AppendChild(look.capitalize())
            author_look(payload, path, maps)
            look_paths[look] = path
        for prim_name in _textured_lods(data):
            bind(payload.GetPrimAtPath(root_path.AppendChild(prim_name)),
                 look_paths[data.looks[0][0]])
    time_range, clip_paths = None, {}
    if data.clips:
        frames = range(1, 1 + data.clips[0].n_frames)
        time_range = (float(frames[0]), float(frames[-1]))
        legs = {leg.foot: (leg.hip, leg.knee) for leg in find_legs(skeleton)}
        for clip in data.clips:
            path = root_path.AppendChild(ANIM_PRIM[clip.name])
            author_animation(payload, path, list(skeleton.joint_paths), clip, legs=legs)
            clip_paths[clip.name] = path
    # The SkelRoot's extent is UsdSkel's own for each LOD and clip (its joints padded by
    # how far the active skins reach past them), so every variant combination carries the
    # exact value NVIDIA's ExtentsChecker recomputes, not a union of the LODs
    extents = _lod_extents(root, len(data.lods), clip_paths,
                           frames if data.clips else range(0))
    first = data.clips[0].name if data.clips else None
    if data.clips:
        UsdSkel.BindingAPI.Apply(root.GetPrim()).CreateAnimationSourceRel().SetTargets(
            [clip_paths[first]])
    if extents[0, first] is None:   # UsdSkel bounds nothing: the joint spheres' bounds
        extents = {key: _sphere_bounds(skeleton) for key in extents}
    _set_extent(root, extents[0, first])     # what the payload shows opened alone
    corners = [np.array(v) for values in extents.values()
               for v in (values if isinstance(values, list) else [values])]
    bounds = extent_of(np.concatenate(corners))
    set_stage_metadata(payload, default_prim=root.GetPrim(), provenance=provenance,
                       up_axis=up_axis, time_range=time_range, fps=data.fps)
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
    # extents live in the variants: a local opinion here would override them all
    _author_lod_variants(prim, len(data.lods), clip_paths, extents, first)
    _author_look_variants(prim, look_paths, _textured_lods(data))
    UsdGeom.ModelAPI(prim).SetExtentsHint(bounds)
    set_stage_metadata(interface, default_prim=prim, provenance=provenance, up_axis=up_axis,
                       time_range=time_range, fps=data.fps)
    export_stage(interface, folder / files.interface)
    return files


def _author_eyes(stage: Usd.Stage, root_path: Sdf.Path, skel_path: Sdf.Path,
                 data: CreatureData) -> None:
    """Each eye a closed mesh of its own beside the skins, bound rigidly to its head joint
    and to the wet iris material, which every look and LOD shares."""
    material = root_path.AppendChild("Looks").AppendChild(EYE_LOOK)
    files = {"basecolor": data.eye_texture} if data.eye_texture else {}
    author_look(stage, material, files, roughness=EYE_ROUGHNESS, colour=(0.05, 0.03, 0.02))
    for eye in data.eyes:
        prim = author_mesh(stage, root_path.AppendChild(eye.name), eye.mesh, (0.05, 0.03, 0.02))
        bind_rigid(prim, skel_path, eye.joint)
        if files:
            author_vertex_st(prim, eye.st)
        bind(prim.GetPrim(), material)


def _textured_lods(data: CreatureData) -> list[str]:
    """Names of the skin prims that carry st, LOD 0 first."""
    return [LOD_PRIM[level] for level in range(len(data.lods))
            if (level == 0 and data.atlas is not None) or 0 < level <= len(data.lod_atlases)]


def _author_look_variants(prim: Usd.Prim, look_paths: dict, skins: list[str]) -> None:
    """A `look` variant set: each variant binds every textured skin (LOD) to its own coat."""
    if not look_paths:
        return
    vset = prim.GetVariantSets().AddVariantSet("look")
    for name, path in look_paths.items():
        vset.AddVariant(name)
        vset.SetVariantSelection(name)
        with vset.GetVariantEditContext():
            for skin in skins:
                bind(prim.GetStage().OverridePrim(prim.GetPath().AppendChild(skin)), path)
    vset.SetVariantSelection(next(iter(look_paths)))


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


def _lod_extents(root: UsdSkel.Root, levels: int, clips: dict, frames: range) -> dict:
    """{(LOD level, clip name or None): the SkelRoot's extent} as the boundable plugin
    computes it with only that LOD's skin active (the eyes are in every LOD): a list of one
    Vt.Vec3fArray a frame while `clip` plays, or the rest extent of an asset without clips
    (None where UsdSkel bounds nothing). Leaves LOD 0 active and the others not."""
    skins = [root.GetPrim().GetChild(LOD_PRIM[level]) for level in range(levels)]
    binding = UsdSkel.BindingAPI.Apply(root.GetPrim()) if clips else None
    out = {}
    for level in range(max(levels, 1)):
        for n, skin in enumerate(skins):
            skin.SetActive(n == level)
        if not clips:   # a skeleton alone: UsdSkel bounds its joints
            bound = UsdGeom.Boundable.ComputeExtentFromPlugins(root, Usd.TimeCode.Default())
            out[level, None] = bound if bound and not Gf.Range3d(
                Gf.Vec3d(bound[0]), Gf.Vec3d(bound[1])).IsEmpty() else None
        for name, path in clips.items():
            binding.CreateAnimationSourceRel().SetTargets([path])
            out[level, name] = extents_per_frame(root, frames)
    for n, skin in enumerate(skins):
        skin.SetActive(n == 0)
    return out


def _set_extent(root: UsdSkel.Root, value) -> None:
    """Author `value` as the extent in the current edit target: a list is one sample a
    frame from frame 1, anything else the default."""
    extent = root.CreateExtentAttr()
    if isinstance(value, list):
        for frame, sample in enumerate(value, start=1):
            extent.Set(sample, Usd.TimeCode(frame))
    else:
        extent.Set(value)


def _sphere_bounds(skeleton: Skeleton) -> Vt.Vec3fArray:
    """The joint spheres' bounds, for a skeleton-only asset."""
    centres, radii = skeleton.spheres[:, :3], skeleton.spheres[:, 3:]
    return extent_of(np.concatenate([centres - radii, centres + radii]))


def _author_lod_variants(prim: Usd.Prim, levels: int, clips: dict, extents: dict,
                         default_clip: str | None) -> None:
    """A `lod` variant set on the asset root (2.6): lodN deactivates the other skins and
    carries LOD N's SkelRoot extent; inside it an `animation` variant set, whose variants
    point skel:animationSource at their clip with the extent of that LOD and clip on every
    frame (3.5, 3.10). With one LOD, the `animation` set sits on the root itself."""
    stage = prim.GetStage()
    if levels < 2:
        _author_animation_variants(prim, clips, extents, 0, prim.GetPath())
    else:
        vset = prim.GetVariantSets().AddVariantSet("lod")
        for level in range(levels):
            vset.AddVariant(f"lod{level}")
            vset.SetVariantSelection(f"lod{level}")
            with vset.GetVariantEditContext():
                for other in range(levels):
                    child = stage.OverridePrim(prim.GetPath().AppendChild(LOD_PRIM[other]))
                    child.SetActive(other == level)
            _author_animation_variants(
                prim, clips, extents, level,
                prim.GetPath().AppendVariantSelection("lod", f"lod{level}"))
        vset.SetVariantSelection("lod0")
    if clips:
        prim.GetVariantSets().GetVariantSet("animation").SetVariantSelection(default_clip)


def _author_animation_variants(prim: Usd.Prim, clips: dict, extents: dict, level: int,
                               site: Sdf.Path) -> None:
    """At `site` of the root layer (the root prim, or one of its lod variants): an
    `animation` variant set whose variants bind their clip and carry LOD `level`'s extent
    while it plays; without clips, that LOD's rest extent."""
    stage = prim.GetStage()
    layer = stage.GetRootLayer()
    if not clips:
        with Usd.EditContext(stage, _variant_target(layer, prim.GetPath(), site)):
            _set_extent(UsdSkel.Root(prim), extents[level, None])
        return
    spec = layer.GetPrimAtPath(site) or Sdf.CreatePrimInLayer(layer, site)
    vset = Sdf.VariantSetSpec(spec, "animation")
    spec.variantSetNameList.Prepend("animation")
    for name, path in clips.items():
        Sdf.VariantSpec(vset, name)
        target = _variant_target(layer, prim.GetPath(),
                                 site.AppendVariantSelection("animation", name))
        with Usd.EditContext(stage, target):
            UsdSkel.BindingAPI.Apply(prim).CreateAnimationSourceRel().SetTargets([path])
            _set_extent(UsdSkel.Root(prim), extents[level, name])


def _variant_target(layer: Sdf.Layer, prim_path: Sdf.Path, site: Sdf.Path) -> Usd.EditTarget:
    """An edit target that maps `prim_path` onto `site`: the prim itself, or a variant of
    it (nested ones too)."""
    if site == prim_path:
        return Usd.EditTarget(layer)
    return Usd.EditTarget.ForLocalDirectVariant(layer, site)
