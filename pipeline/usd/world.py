"""Author the world: world.usda and population.usdc (usd-conventions section 6), and read
what the world needs of each species asset."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from pxr import Gf, Kind, Sdf, Usd, UsdGeom, UsdLux, UsdSkel, UsdUtils, Vt

from bestiary.fileio import atomic_path
from bestiary.geometry.motion.clips import STANDING
from bestiary.usd.creature import ANIM_PRIM
from bestiary.usd.layers import new_stage, relative_asset, set_layer_metadata, set_stage_metadata


def write_world(path: Path, instances: list[dict], provenance: dict, *, seconds: float,
                fps: float = 24.0, size: float, terrain_layer: str = "terrain.usdc",
                props_layer: str = "", instanceable: bool = True, sublayers: tuple = (),
                lit: bool = False,
                runs: dict | None = None,
                extents_hint: tuple[tuple[float, float, float],
                                   tuple[float, float, float]] | None = None) -> None:
    """world.usda: /World (assembly, with its extentsHint) referring to `terrain_layer`
    at /World/Terrain and, when named, `props_layer` at /World/Props; a camera, a distant light
    and the time range of the shot; and a sublayer, population.usdc: /World/Creatures
    (group) of instanceable references with their time-sampled paths, and /World/Anims. The
    population is heavy (every creature's root on every frame), so it is a crate file
    (conventions 1.6), authored through Sdf alone. runs: {(species, "run" | "idle"):
    leg_ik.Rig} each species' clips, which an instance whose legs were bent onto its ground
    (motion["legs"]) plays with its own legs' joints. `sublayers`: more layers world.usda
    sublayers before the population (the sky's and the horizon's); `lit`: one of them
    brings the lights and cameras, so world.usda authors none."""
    time_range = (1.0, max(2.0, seconds * fps))
    population = Sdf.Layer.CreateAnonymous(".usdc")
    _define(population, "/World", "Xform", kind=Kind.Tokens.assembly)
    _author_population(population, instances, instanceable, runs or {})
    set_layer_metadata(population, default_prim="World", provenance=provenance,
                       time_range=time_range, fps=fps)
    with atomic_path(path.parent / POPULATION) as tmp:
        if not population.Export(str(tmp)):
            raise OSError(f"USD could not write {path.parent / POPULATION}")

    # The references are relative to the world folder; an in-memory stage cannot resolve
    # them, so the composition warnings while authoring are expected and swallowed here.
    delegate = UsdUtils.CoalescingDiagnosticDelegate()
    stage = new_stage()
    world = UsdGeom.Xform.Define(stage, "/World")
    Usd.ModelAPI(world.GetPrim()).SetKind(Kind.Tokens.assembly)
    if extents_hint is not None:
        UsdGeom.ModelAPI(world.GetPrim()).SetExtentsHint(
            Vt.Vec3fArray([Gf.Vec3f(*extents_hint[0]), Gf.Vec3f(*extents_hint[1])]))
    terrain = UsdGeom.Xform.Define(stage, "/World/Terrain")
    terrain.GetPrim().GetReferences().AddReference(relative_asset(terrain_layer).path)
    if props_layer:
        scatter = UsdGeom.Xform.Define(stage, "/World/Props")
        scatter.GetPrim().GetReferences().AddReference(relative_asset(props_layer).path)
    if not lit:
        _default_camera_and_sun(stage, size)
    set_stage_metadata(stage, default_prim=world.GetPrim(), provenance=provenance,
                       time_range=time_range, fps=fps)
    # the sublayer goes on a detached copy: added on the live stage it would recompose
    # against a file the in-memory stage cannot find
    layer = Sdf.Layer.CreateAnonymous(".usda")
    layer.TransferContent(stage.GetRootLayer())
    for sublayer in (*sublayers, POPULATION):
        layer.subLayerPaths.append(relative_asset(sublayer).path)
    with atomic_path(path) as tmp:
        if not layer.Export(str(tmp)):
            raise OSError(f"USD could not write {path}")
    delegate.TakeUncoalescedDiagnostics()
    exact_extents(path, per_lod=not instanceable)


def exact_extents(world: Path, *, per_lod: bool) -> None:
    """Re-author every moving creature's extent in population.usdc as UsdSkel computes it
    on the composed world (usd/skel.skel_root_extents, to the bit), on every time sample of
    the animation it plays, those before and after the shot included: what NVIDIA's
    ExtentsChecker recomputes. With `per_lod` (plain references) the samples go into a
    `lod` variant set of the creature's own, one variant per LOD of its asset, so every
    LOD a client selects has its own exact extent; an instanced creature cannot carry
    variants of its own without a prototype of its own, so it gets the authored LOD's."""
    from bestiary.usd.skel import animation_times, skel_root_extents

    stage = Usd.Stage.Open(str(world))
    population = world.parent / POPULATION
    layer = Sdf.Layer.FindOrOpen(str(population))
    session = stage.GetSessionLayer()
    found = []     # (prim spec path, {lod variant or None: (times, values)})
    for prim in stage.GetPrimAtPath("/World/Creatures").GetChildren():
        spec = layer.GetPrimAtPath(prim.GetPath())
        if spec is None or "extent" not in spec.attributes:
            continue     # a fixed place: the asset's own clip and its own extents
        times = animation_times(prim)
        lods = prim.GetVariantSets().GetVariantSet("lod").GetVariantNames() \
            if per_lod and prim.GetVariantSets().HasVariantSet("lod") else []
        values, posed = {}, {}
        for lod in lods or [None]:
            if lod is not None:
                with Usd.EditContext(stage, session):
                    prim.GetVariantSets().GetVariantSet("lod").SetVariantSelection(lod)
            values[lod] = (times, skel_root_extents(prim, times, posed))
        session.Clear()
        found.append((spec.path, values))
    del stage    # the edits below would recompose it
    with Sdf.ChangeBlock():
        for path, values in found:
            spec = layer.GetPrimAtPath(path)
            spec.RemoveProperty(spec.attributes["extent"])
            if None not in values:
                vset = Sdf.VariantSetSpec(spec, "lod")
                spec.variantSetNameList.Prepend("lod")
            for lod, (times, extents) in values.items():
                owner = spec if lod is None else Sdf.VariantSpec(vset, lod).primSpec
                attr = _attribute(owner, "extent", Sdf.ValueTypeNames.Float3Array)
                for time, value in zip(times, extents, strict=True):
                    layer.SetTimeSample(attr.path, time, value)
    with atomic_path(population) as tmp:
        if not layer.Export(str(tmp)):
            raise OSError(f"USD could not write {population}")


POPULATION = "population.usdc"


def _default_camera_and_sun(stage: Usd.Stage, size: float) -> None:
    """A camera over the terrain and a sun, for a world built without the sky stage."""
    camera = UsdGeom.Camera.Define(stage, "/World/Camera")
    camera.AddTranslateOp().Set(Gf.Vec3d(0.0, 0.35 * size, 0.75 * size))
    camera.AddRotateXOp().Set(-25.0)
    camera.CreateClippingRangeAttr(Gf.Vec2f(0.1, 10.0 * size))
    sun = UsdLux.DistantLight.Define(stage, "/World/Sun")
    sun.AddRotateXYZOp().Set(Gf.Vec3f(-50.0, 30.0, 0.0))
    sun.CreateIntensityAttr(3.0)


def _define(layer: Sdf.Layer, path: str, type_name: str = "", *, kind: str | None = None
            ) -> Sdf.PrimSpec:
    spec = Sdf.CreatePrimInLayer(layer, path)
    spec.specifier = Sdf.SpecifierDef
    spec.typeName = type_name
    if kind:
        spec.SetInfo("kind", kind)
    return spec


def _attribute(prim: Sdf.PrimSpec, name: str, type_name, default=None, *,
               uniform: bool = False) -> Sdf.AttributeSpec:
    spec = Sdf.AttributeSpec(prim, name, type_name,
                             Sdf.VariabilityUniform if uniform else Sdf.VariabilityVarying)
    if default is not None:
        spec.default = default
    return spec


def _author_population(layer: Sdf.Layer, instances: list[dict], instanceable: bool,
                       runs: dict) -> None:
    """/World/Creatures: one instanceable reference per creature, its look, and either its
    running path (time-sampled root, its own phase of the run, its extent to match) or a
    fixed place (idle). Written as specs: through the Usd API every edit would recompose
    10,000 instances."""
    creatures = _define(layer, "/World/Creatures", "Xform", kind=Kind.Tokens.group)
    anims: dict[tuple[str, str, int], Sdf.Path] = {}
    extent_values: dict[tuple[str, str], list] = {}   # one set of Vt values a species' clip
    samples = []   # (attribute path, times, values): written in one change block below
    for row in instances:
        # typeless, so the creature's SkelRoot type comes through the reference (a local
        # Xform type would win and leave the skins outside any SkelRoot)
        spec = Sdf.PrimSpec(creatures, row["name"], Sdf.SpecifierDef)
        spec.referenceList.Prepend(Sdf.Reference(row["asset"]))
        spec.instanceable = instanceable
        motion = row.get("motion")
        clip = motion.get("clip", "run") if motion else "idle"
        spec.variantSelections["animation"] = clip
        if row.get("look"):   # its own coat: prototypes stay at most species x looks
            spec.variantSelections["look"] = row["look"]
        scale = float(row["scale"])
        if motion:
            # its own phase of the run: a time-shifted reference to the species' run under
            # /World/Anims, bound on the instance root with the extent to match (conventions
            # 6.1, 6.4); arcs inside the instance stay identical, so prototypes are shared
            phase = int(-motion["offset"])
            if "legs" in motion:
                # its legs bent onto its own ground: a clip of its own (conventions 6.4)
                source = _phase_animation(layer, row["species"], row["payload"], phase,
                                          name=row["name"], clip=clip)
                samples += _own_run(layer, source, runs[(row["species"], clip)], phase,
                                    motion["legs"])
            else:
                key = (row["species"], clip, phase)
                if key not in anims:
                    anims[key] = _phase_animation(layer, row["species"], row["payload"], phase,
                                                  clip=clip)
                source = anims[key]
            spec.SetInfo("apiSchemas", Sdf.TokenListOp.Create(prependedItems=["SkelBindingAPI"]))
            rel = Sdf.RelationshipSpec(spec, "skel:animationSource", False)
            rel.targetPathList.explicitItems = [source]
            if "legs" in motion:    # its own run's extents
                values = [Vt.Vec3fArray.FromNumpy(np.asarray(value, dtype=np.float32))
                          for _, value in motion["extents"]]
            else:
                if (row["species"], clip) not in extent_values:
                    extent_values[row["species"], clip] = [
                        Vt.Vec3fArray.FromNumpy(np.asarray(value, dtype=np.float32))
                        for _, value in motion["extents"]]
                values = extent_values[row["species"], clip]
            extent = _attribute(spec, "extent", Sdf.ValueTypeNames.Float3Array)
            samples.append((extent.path, [t for t, _ in motion["extents"]], values))
            translate = _attribute(spec, "xformOp:translate", Sdf.ValueTypeNames.Double3)
            orient = _attribute(spec, "xformOp:orient", Sdf.ValueTypeNames.Quatf)
            frames = range(1, 1 + len(motion["translations"]))
            samples.append((translate.path, frames, Vt.Vec3dArray.FromNumpy(
                np.ascontiguousarray(motion["translations"], dtype=np.float64))))
            samples.append((orient.path, frames, Vt.QuatfArray.FromNumpy(np.ascontiguousarray(
                motion["orientations"][:, [1, 2, 3, 0]], dtype=np.float32))))   # i j k w
            ops = ["xformOp:translate", "xformOp:orient", "xformOp:scale"]
        else:
            _attribute(spec, "xformOp:translate", Sdf.ValueTypeNames.Double3,
                       Gf.Vec3d(*row["position"]))
            _attribute(spec, "xformOp:rotateY", Sdf.ValueTypeNames.Float, float(row["heading"]))
            ops = ["xformOp:translate", "xformOp:rotateY", "xformOp:scale"]
        _attribute(spec, "xformOp:scale", Sdf.ValueTypeNames.Float3, Gf.Vec3f(scale, scale, scale))
        _attribute(spec, "xformOpOrder", Sdf.ValueTypeNames.TokenArray, Vt.TokenArray(ops),
                   uniform=True)
    with Sdf.ChangeBlock():
        for path, times, values in samples:
            for time, value in zip(times, values, strict=True):
                layer.SetTimeSample(path, time, value)


CLIP_PRIM = ANIM_PRIM     # a creature's clips' prims, as usd/creature.py names them


def _phase_animation(layer: Sdf.Layer, species: str, payload: str, phase: int,
                     name: str = "", clip: str = "run") -> Sdf.Path:
    """/World/Anims/<species>_p<phase> (<species>_walk_p<phase> for the walk; or
    /World/Anims/<name>, an instance's own): the
    species' run (or its `clip`), `phase` frames ahead, its clip data (customData
    "bestiary") with the phase added as "phaseFrames"."""
    anims = layer.GetPrimAtPath("/World/Anims") or _define(layer, "/World/Anims", "Scope")
    shared = f"{species}_p{phase}" if clip == "run" else f"{species}_{clip}_p{phase}"
    spec = Sdf.PrimSpec(anims, name or shared, Sdf.SpecifierDef)
    spec.referenceList.Prepend(Sdf.Reference(payload, Sdf.Path(f"/{species}/{CLIP_PRIM[clip]}"),
                                             Sdf.LayerOffset(-float(phase))))
    # an instance's own run is baked for its shot, not a cycle: it does not loop
    spec.customData = {"bestiary": {"phaseFrames": phase, **({"cycleFrames": 0} if name else {})}}
    return spec.path


def _own_run(layer: Sdf.Layer, anim: Sdf.Path, rig, phase: int, legs: dict) -> list:
    """[(attribute path, frames, values)]: an instance's own rotations on every shot frame:
    the species' run `phase` frames ahead with its legs' joints (legs: joints (m,),
    rotations (f, m, 4)) re-solved. Its translations and scales stay the species' run's,
    through the reference (before and after the shot they go on under the held first and
    last poses, which its extents account for)."""
    from bestiary.geometry.leg_ik import own_rotations

    spec = layer.GetPrimAtPath(anim)
    own = legs["rotations"]
    frames = (np.arange(len(own)) + phase) % len(rig.rotations)
    full = own_rotations(rig, frames, legs).astype(np.float32)
    quats = np.ascontiguousarray(full[..., [1, 2, 3, 0]])                     # i j k w
    return [(_attribute(spec, "rotations", Sdf.ValueTypeNames.QuatfArray).path,
             range(1, 1 + len(own)), [Vt.QuatfArray.FromNumpy(v) for v in quats])]


def species_info(asset: Path) -> dict:
    """What the world needs of a species asset, read in one open: the lowest point of its
    skin in bind pose (metres, so feet meet the ground), its coats (`look` variants), and
    its run: speed (m/s), frames per cycle, per-frame extents, footprint (forward reach,
    backward reach (negative), half width, metres) and `feet`: (frames, feet, 3) the stance
    joints' skeleton-space positions on every frame of the run (empty without legs), and
    the run's posed body spheres (`bones`, `bone_radii`; see _body_spheres); `rig` its
    leg_ik.Rig; `walk`: the same figures of its walk (speed, cycle, extents, feet, rig, body
    spheres), or None (no walk, or no legs); and `idle`: {"rig", "extents"} the idle's, or
    None (no idle, or no legs)."""
    stage = Usd.Stage.Open(str(asset))
    root = stage.GetDefaultPrim()
    low = np.inf
    for prim in stage.Traverse():
        if prim.IsA(UsdGeom.Mesh) and prim.IsActive():
            points = np.array(UsdGeom.Mesh(prim).GetPointsAttr().Get())
            low = min(low, float(points[:, 1].min()))
    looks = root.GetVariantSets().GetVariantSet("look")
    lo, hi = (np.array(v) for v in UsdGeom.ModelAPI(root).GetExtentsHint()[:2])
    animation = root.GetVariantSets().GetVariantSet("animation")
    info = {"low": 0.0 if not np.isfinite(low) else low,
            "looks": sorted(looks.GetVariantNames()) if looks else [],
            "footprint": (float(hi[2]), float(lo[2]), float(max(-lo[0], hi[0]))),
            **_clip_info(stage, root, "run")}
    # the walk, for creatures that walk: the run's figures of it, or None
    info["walk"] = _clip_info(stage, root, "walk") \
        if "walk" in animation.GetVariantNames() and root.GetChild(CLIP_PRIM["walk"]) else None
    if info["walk"] is not None and info["walk"]["rig"] is None:
        info["walk"] = None
    # the idle and the graze, for creatures that stand: each one's rig and its extents
    # (that clip selected), or None
    for clip in STANDING:
        anim = root.GetChild(CLIP_PRIM[clip])
        info[clip] = None
        if anim and clip in animation.GetVariantNames():
            times = sorted(UsdSkel.Animation(anim).GetTranslationsAttr().GetTimeSamples())
            rig = _run_rig(anim, anim.GetCustomDataByKey("bestiary") or {}, times)
            if rig is not None:
                _select(stage, root, clip)
                info[clip] = {"rig": rig, "extents": _extents(UsdGeom.Boundable(root)
                                                              .GetExtentAttr())}
    return info


def _select(stage: Usd.Stage, root: Usd.Prim, clip: str) -> None:
    """Select the `clip` animation variant in the session layer only: the asset's own layer
    stays untouched."""
    with Usd.EditContext(stage, stage.GetSessionLayer()):
        animation = root.GetVariantSets().GetVariantSet("animation")
        if clip in animation.GetVariantNames():
            animation.SetVariantSelection(clip)


def _clip_info(stage: Usd.Stage, root: Usd.Prim, clip: str) -> dict:
    """species_info's figures of one walking or running clip ("run" | "walk"), that variant
    selected: speed, cycle, extents, feet, rig and the body spheres."""
    anim = root.GetChild(CLIP_PRIM[clip])
    data = (anim.GetCustomDataByKey("bestiary") or {}) if anim else {}
    _select(stage, root, clip)
    times = sorted(UsdSkel.Animation(anim).GetTranslationsAttr().GetTimeSamples()) \
        if anim else []
    return {"speed": float(data.get("speed", 0.0)), "cycle": int(data.get("cycleFrames", 1)),
            "extents": _extents(UsdGeom.Boundable(root).GetExtentAttr()),
            "feet": _stance_joint_positions(root, list(data.get("stanceJoints", [])), times),
            "rig": _run_rig(anim, data, times),
            **_body_spheres(root, times)}


def clip_rigs(info: dict) -> dict:
    """{(species, "run" | "walk" | "idle" | "graze"): leg_ik.Rig} of species_info's per
    species, for write_world's `runs`."""
    rigs = {(name, "run"): i["rig"] for name, i in info.items() if i.get("rig") is not None}
    for clip in ("walk", *STANDING):
        rigs.update({(name, clip): i[clip]["rig"] for name, i in info.items() if i.get(clip)})
    return rigs


def _extents(extent: Usd.Attribute) -> dict:
    """{frame: (2, 3) float32 metres} an extent's samples."""
    return {int(t): np.array(extent.Get(t), dtype=np.float32) for t in extent.GetTimeSamples()}


def _run_rig(anim: Usd.Prim | None, data: dict, times: list[float]):
    """The run's leg_ik.Rig (parents, every frame's joint-local transforms, the stance feet
    and their hips and knees, the first joints of its tails and arms by their names), or
    None for an asset whose run names no legs."""
    from bestiary.geometry.leg_ik import Rig

    if not anim or "stanceHips" not in data or not len(data["stanceJoints"]) or not times:
        return None
    animation = UsdSkel.Animation(anim)
    joints = [str(j) for j in animation.GetJointsAttr().Get()]
    index = {j: n for n, j in enumerate(joints)}
    parents = np.array([index.get(j.rpartition("/")[0], -1) for j in joints])
    translations = np.array([np.array(animation.GetTranslationsAttr().Get(t)) for t in times])
    rotations = np.array([np.array(animation.GetRotationsAttr().Get(t)) for t in times])
    names = [j.rpartition("/")[2] for j in joints]
    chains = [j for j, p in enumerate(parents) if p >= 0 and any(
        w in names[j] and w not in names[p] for w in CHAIN_WORDS)]
    # what turns the heads: each neck's first joint, else each head's (by their names)
    necks, heads = ([j for j, p in enumerate(parents)
                     if p >= 0 and word in names[j] and word not in names[p]]
                    for word in ("neck", "head"))
    return Rig(parents=parents, translations=translations.astype(np.float64),
               rotations=rotations[..., [3, 0, 1, 2]].astype(np.float64),   # i j k w -> w i j k
               feet=np.array([index[j] for j in data["stanceJoints"]]),
               hips=np.array(list(data["stanceHips"])), knees=np.array(list(data["stanceKnees"])),
               chains=np.array(chains, dtype=np.int64),
               heads=np.array(necks or heads, dtype=np.int64))


CHAIN_WORDS = ("tail", "arm")   # the chains off the body the world lifts clear of the ground


def _body_spheres(root: Usd.Prim, times: list[float]) -> dict:
    """{"bones": (len(times), s, 3) skeleton-space centres of spheres along every bone as
    the run poses them, "bone_radii": (s,) their radii (metres): how far the skin points
    weighted mostly to the bone lie from it (the median), so two creatures'
    spheres meet where their skins do, "bone_on_leg": (s,) which are on a leg (by the
    joint's name), "bone_joint": (s,) the joint whose bone (from its parent) carries
    each, "bone_parent" (s,) and "bone_share" (s,): each centre lies that share of the way
    from bone_parent's joint to bone_joint's}. Empty for an asset without a bound skin."""
    empty = {"bones": np.zeros((len(times), 0, 3)), "bone_radii": np.zeros(0),
             "bone_on_leg": np.zeros(0, dtype=bool), "bone_joint": np.zeros(0, dtype=np.int64),
             "bone_parent": np.zeros(0, dtype=np.int64), "bone_share": np.zeros(0)}
    body = root.GetChild("Body")
    if not times or not root.IsA(UsdSkel.Root) or not body:
        return empty
    cache = UsdSkel.Cache()
    skel_root = UsdSkel.Root(root)
    cache.Populate(skel_root, Usd.PrimDefaultPredicate)
    bindings = cache.ComputeSkelBindings(skel_root, Usd.PrimDefaultPredicate)
    if not bindings:
        return empty
    query = cache.GetSkelQuery(bindings[0].GetSkeleton())
    topology = query.GetTopology()
    parents = np.array([topology.GetParent(j) for j in range(topology.GetNumJoints())])
    binding = UsdSkel.BindingAPI(body)
    points = np.array(UsdGeom.Mesh(body).GetPointsAttr().Get(), dtype=np.float64)
    size = binding.GetJointIndicesPrimvar().GetElementSize()
    indices = np.array(binding.GetJointIndicesPrimvar().Get()).reshape(-1, size)
    weights = np.array(binding.GetJointWeightsPrimvar().Get()).reshape(-1, size)
    owner = indices[np.arange(len(indices)), weights.argmax(axis=1)]
    rest = np.array(query.ComputeJointSkelTransforms(Usd.TimeCode.Default()))[:, 3, :3]
    posed = np.array([np.array(query.ComputeJointSkelTransforms(Usd.TimeCode(t)))[:, 3, :3]
                      for t in times])                                     # (F, j, 3)
    names = [str(j).split("/")[-1] for j in query.GetJointOrder()]
    ends, starts, shares, radii = [], [], [], []
    for j in range(len(parents)):
        mine = points[owner == j]
        if not len(mine):
            continue
        a = rest[parents[j]] if parents[j] >= 0 else rest[j]
        b = rest[j]
        for share in ((0.0,) if parents[j] < 0 else (0.25, 0.625, 1.0)):
            centre = a + share * (b - a)
            radii.append(float(np.median(np.linalg.norm(mine - centre, axis=1))
                               if parents[j] < 0 else
                               np.median(_segment_distance(mine, a, b))))
            starts.append(parents[j] if parents[j] >= 0 else j)
            ends.append(j)
            shares.append(share)
    t = np.array(shares)[None, :, None]
    centres = (1 - t) * posed[:, starts] + t * posed[:, ends]
    # the legs' spheres, which stand on the ground (the body plan's and the parts' names)
    legs = np.array([any(w in names[j] for w in LEG_WORDS) for j in ends], dtype=bool)
    return {"bones": centres, "bone_radii": np.array(radii), "bone_on_leg": legs,
            "bone_joint": np.array(ends, dtype=np.int64),
            "bone_parent": np.array(starts, dtype=np.int64), "bone_share": np.array(shares)}


LEG_WORDS = ("leg", "hip", "knee", "ankle", "foot", "toe", "paw", "hoof")


def _segment_distance(points: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """(p,) distances of points (p, 3) from the segment a-b."""
    d = b - a
    t = np.clip((points - a) @ d / max(float(d @ d), 1e-12), 0.0, 1.0)
    return np.linalg.norm(points - (a + t[:, None] * d), axis=1)


def _stance_joint_positions(root: Usd.Prim, joints: list[str], times: list[float]
                            ) -> np.ndarray:
    """(len(times), len(joints), 3) skeleton-space positions of `joints` as the root's bound
    animation poses them."""
    if not joints or not times or not root.IsA(UsdSkel.Root):
        return np.zeros((len(times), 0, 3))
    cache = UsdSkel.Cache()
    skel_root = UsdSkel.Root(root)
    cache.Populate(skel_root, Usd.PrimDefaultPredicate)
    [binding, *_] = cache.ComputeSkelBindings(skel_root, Usd.PrimDefaultPredicate)
    query = cache.GetSkelQuery(binding.GetSkeleton())
    order = [str(j) for j in query.GetJointOrder()]
    index = [order.index(j) for j in joints]
    return np.array([np.array(query.ComputeJointSkelTransforms(Usd.TimeCode(t)))[index, 3, :3]
                     for t in times])


def read_crowd(path) -> tuple[list[dict], dict, object]:
    """(runs, info, height) of a published world, as crowd.crowd_figures takes them: each
    creature's path (standing ones too, when stood on their own legs) and, where it plays
    its own clip, its feet and body spheres posed from its own rotations; each species'
    species_info (a walking one's under "<species>:walk", crowd.with_walks; a standing
    one's under "<species>:idle", with the idle's feet and body spheres and speed 0); the
    terrain's height(x, z); and for a creature with its own clip, its knees' flex
    (run["knees"], leg_ik.knee_flex)."""
    from bestiary.geometry import leg_ik
    from bestiary.geometry.world import crowd

    world = Path(path)
    layer = Sdf.Layer.FindOrOpen(str(world.parent / "population.usdc"))
    info, runs = {}, []
    for spec in layer.GetPrimAtPath("/World/Creatures").nameChildren:
        relationship = spec.relationships.get("skel:animationSource")
        if relationship is None:       # a fixed place, playing the asset's own clip
            continue
        anim = layer.GetPrimAtPath(relationship.targetPathList.explicitItems[0])
        species = Path(spec.referenceList.prependedItems[0].assetPath).stem
        if species not in info:
            info[species] = species_info(world.parent / "creatures" / species /
                                         f"{species}.usda")
        key, rig = species, info[species]["rig"]
        played = anim.referenceList.prependedItems[0].primPath.name
        if played == CLIP_PRIM["walk"]:
            key, rig = f"{species}:walk", info[species]["walk"]["rig"]
            info.setdefault(key, crowd.with_walks({species: info[species]})[key])
        elif played in (CLIP_PRIM[clip] for clip in STANDING):
            clip = next(c for c in STANDING if CLIP_PRIM[c] == played)
            key, rig = f"{species}:{clip}", info[species][clip]["rig"]
            info.setdefault(key, {**info[species], "rig": rig, "feet": rig.pose[1][:, rig.feet],
                                  "speed": 0.0, "cycle": 1,
                                  "bones": crowd.posed_bones(info[species], rig.pose[1])})
        attr = spec.attributes
        times = sorted(layer.ListTimeSamplesForPath(attr["xformOp:translate"].path))
        phase = int(anim.customData["bestiary"]["phaseFrames"])
        run = {
            "species": key, "phase": phase,
            "scale": float(attr["xformOp:scale"].default[0]),
            "translations": np.array([layer.QueryTimeSample(attr["xformOp:translate"].path, t)
                                      for t in times]),
            "orientations": np.array([_wxyz(layer.QueryTimeSample(
                attr["xformOp:orient"].path, t)) for t in times])}
        if "rotations" in anim.attributes:     # its own clip: its legs bent onto its ground
            own = anim.attributes["rotations"].path
            rotations = np.array([np.array(layer.QueryTimeSample(own, t)) for t in times])
            frames = (np.arange(len(times)) + phase) % len(rig.rotations)
            joints = leg_ik.posed_joints(rig, rotations[..., [3, 0, 1, 2]], frames)
            run["feet"] = joints[:, rig.feet]
            run["knees"] = leg_ik.knee_flex(rig, joints)
            run["bones"] = crowd.posed_bones(info[species], joints)
        runs.append(run)
    return runs, info, _terrain_height(world)


def _wxyz(q) -> np.ndarray:
    return np.array([q.GetReal(), *q.GetImaginary()])


def _terrain_height(world):
    """height(x, z): bilinear on the published terrain's grid of points."""
    stage = Usd.Stage.Open(str(world))
    points = np.concatenate([np.array(UsdGeom.Mesh(prim).GetPointsAttr().Get())
                             for prim in stage.GetPrimAtPath("/World/Terrain/Ground")
                             .GetChildren()])
    points = np.unique(points, axis=0)
    xs, zs = np.unique(points[:, 0]), np.unique(points[:, 2])
    grid = points[np.lexsort((points[:, 0], points[:, 2]))][:, 1].reshape(len(zs), len(xs))

    def at(x, z):
        u = np.clip(np.interp(x, xs, np.arange(len(xs))), 0, len(xs) - 1.000001)
        v = np.clip(np.interp(z, zs, np.arange(len(zs))), 0, len(zs) - 1.000001)
        i, j = v.astype(int), u.astype(int)
        fu, fv = u - j, v - i
        return ((grid[i, j] * (1 - fu) + grid[i, j + 1] * fu) * (1 - fv)
                + (grid[i + 1, j] * (1 - fu) + grid[i + 1, j + 1] * fu) * fv)

    return at
