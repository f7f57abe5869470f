"""Author the world: terrain.usdc and world.usda (usd-conventions section 6)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from pxr import Gf, Kind, Sdf, Usd, UsdGeom, UsdLux, UsdSkel, UsdUtils

from pipeline.fileio import atomic_path
from pipeline.geometry.mesh import Mesh
from pipeline.geometry.terrain import Heightfield
from pipeline.usd.layers import export_stage, new_stage, relative_asset, set_stage_metadata
from pipeline.usd.mesh import author_mesh


def terrain_mesh(field: Heightfield) -> Mesh:
    """The heightfield as a triangle mesh, wound to face up (+Y)."""
    n = field.resolution
    coords = (np.arange(n) / (n - 1) - 0.5) * field.size
    x, z = np.meshgrid(coords, coords)
    points = np.stack([x.ravel(), field.heights.ravel(), z.ravel()], axis=1)
    i, j = np.meshgrid(np.arange(n - 1), np.arange(n - 1), indexing="ij")
    a = (i * n + j).ravel()
    quads = np.stack([a, a + n, a + n + 1, a + 1], axis=1)
    tris = np.concatenate([quads[:, [0, 1, 2]], quads[:, [0, 2, 3]]])
    return Mesh.from_triangles(points, tris)


def write_terrain(path: Path, field: Heightfield, provenance: dict) -> None:
    """terrain.usdc: /Terrain (kind component) holding the ground mesh."""
    stage = new_stage()
    root = UsdGeom.Xform.Define(stage, "/Terrain")
    Usd.ModelAPI(root.GetPrim()).SetKind(Kind.Tokens.component)
    author_mesh(stage, Sdf.Path("/Terrain/Ground"), terrain_mesh(field), (0.32, 0.4, 0.22))
    set_stage_metadata(stage, default_prim=root.GetPrim(), provenance=provenance)
    export_stage(stage, path)


def _phase_animation(stage: Usd.Stage, species: str, payload: str, offset: float) -> Sdf.Path:
    """/World/Anims/<species>_p<frames>: the species' run, shifted by `offset` frames."""
    path = Sdf.Path(f"/World/Anims/{species}_p{int(-offset)}")
    if not stage.GetPrimAtPath(path):
        if not stage.GetPrimAtPath("/World/Anims"):
            UsdGeom.Scope.Define(stage, "/World/Anims")
        prim = stage.DefinePrim(path)
        prim.GetReferences().AddReference(payload, Sdf.Path(f"/{species}/Anim"),
                                          Sdf.LayerOffset(offset))
    return path


def write_world(path: Path, instances: list[dict], provenance: dict, *, seconds: float,
                fps: float = 24.0, size: float) -> None:
    """world.usda: /World (assembly) with the terrain, a camera, a distant light and the time
    range of the shot, sublayering population.usdc: /World/Creatures (group) of instanceable
    references with their time-sampled paths, and /World/Anims. The population is heavy
    (every creature's root on every frame), so it goes in a crate file (conventions 1.6)."""
    # The references are relative to the world folder; an in-memory stage cannot resolve
    # them, so the composition warnings while authoring are expected and swallowed here.
    delegate = UsdUtils.CoalescingDiagnosticDelegate()
    time_range = (1.0, max(2.0, seconds * fps))
    population = new_stage()
    world = UsdGeom.Xform.Define(population, "/World")
    Usd.ModelAPI(world.GetPrim()).SetKind(Kind.Tokens.assembly)
    _author_population(population, instances)
    set_stage_metadata(population, default_prim=world.GetPrim(), provenance=provenance,
                       time_range=time_range, fps=fps)
    export_stage(population, path.parent / POPULATION)

    stage = new_stage()
    world = UsdGeom.Xform.Define(stage, "/World")
    Usd.ModelAPI(world.GetPrim()).SetKind(Kind.Tokens.assembly)
    terrain = UsdGeom.Xform.Define(stage, "/World/Terrain")
    terrain.GetPrim().GetReferences().AddReference(relative_asset("terrain.usdc").path)
    camera = UsdGeom.Camera.Define(stage, "/World/Camera")
    camera.AddTranslateOp().Set(Gf.Vec3d(0.0, 0.35 * size, 0.75 * size))
    camera.AddRotateXOp().Set(-25.0)
    camera.CreateClippingRangeAttr(Gf.Vec2f(0.1, 10.0 * size))
    sun = UsdLux.DistantLight.Define(stage, "/World/Sun")
    sun.AddRotateXYZOp().Set(Gf.Vec3f(-50.0, 30.0, 0.0))
    sun.CreateIntensityAttr(3.0)
    set_stage_metadata(stage, default_prim=world.GetPrim(), provenance=provenance,
                       time_range=time_range, fps=fps)
    # the sublayer goes on a detached copy: added on the live stage it would recompose
    # against a file the in-memory stage cannot find
    layer = Sdf.Layer.CreateAnonymous(".usda")
    layer.TransferContent(stage.GetRootLayer())
    layer.subLayerPaths.append(relative_asset(POPULATION).path)
    with atomic_path(path) as tmp:
        if not layer.Export(str(tmp)):
            raise OSError(f"USD could not write {path}")
    delegate.TakeUncoalescedDiagnostics()


POPULATION = "population.usdc"


def _author_population(stage: Usd.Stage, instances: list[dict]) -> None:
    """/World/Creatures: one instanceable reference per creature, its look, and either its
    running path (time-sampled root, its own phase of the run) or a fixed place (idle)."""
    creatures = UsdGeom.Xform.Define(stage, "/World/Creatures")
    Usd.ModelAPI(creatures.GetPrim()).SetKind(Kind.Tokens.group)
    samples = []   # (attribute path, [(time, value)]): written in one Sdf change block below
    for row in instances:
        # typeless, so the creature's SkelRoot type comes through the reference (a local
        # Xform type would win and leave the skins outside any SkelRoot)
        instance = stage.DefinePrim(creatures.GetPath().AppendChild(row["name"]))
        motion = row.get("motion")
        instance.GetReferences().AddReference(row["asset"])
        instance.SetInstanceable(True)
        instance.GetVariantSets().SetSelection("animation", "run" if motion else "idle")
        if row.get("look"):   # its own coat: prototypes stay at most species x looks
            instance.GetVariantSets().SetSelection("look", row["look"])
        prim = UsdGeom.Xformable(instance)
        if motion:
            # its own phase of the run: a time-shifted reference to the species' run under
            # /World/Anims, bound on the instance root with the extent to match (conventions
            # 6.1, 6.4); arcs inside the instance stay identical, so prototypes are shared
            anim = _phase_animation(stage, row["species"], row["payload"], motion["offset"])
            UsdSkel.BindingAPI.Apply(instance).CreateAnimationSourceRel().SetTargets([anim])
            extent = UsdGeom.Boundable(instance).CreateExtentAttr()
            samples.append((extent.GetPath(), motion["extents"]))
            translate, orient = prim.AddTranslateOp(), prim.AddOrientOp()
            frames = range(1, 1 + len(motion["translations"]))
            samples.append((translate.GetAttr().GetPath(),
                            [(f, Gf.Vec3d(*map(float, t)))
                             for f, t in zip(frames, motion["translations"], strict=True)]))
            samples.append((orient.GetAttr().GetPath(),
                            [(f, Gf.Quatf(float(q[0]), float(q[1]), float(q[2]), float(q[3])))
                             for f, q in zip(frames, motion["orientations"], strict=True)]))
        else:
            prim.AddTranslateOp().Set(Gf.Vec3d(*row["position"]))
            prim.AddRotateYOp().Set(float(row["heading"]))
        prim.AddScaleOp().Set(Gf.Vec3f(row["scale"], row["scale"], row["scale"]))
    # time samples straight into the layer, one change notification for them all: the Usd
    # API would recompose after every one (10,000 creatures x ~800 samples)
    layer = stage.GetEditTarget().GetLayer()
    with Sdf.ChangeBlock():
        for path, values in samples:
            for time, value in values:
                layer.SetTimeSample(path, time, value)


def species_info(asset: Path) -> dict:
    """What the world needs of a species asset, read in one open: the lowest point of its
    skin in bind pose (metres, so feet meet the ground), its coats (`look` variants), and
    its run: speed (m/s), frames per cycle, per-frame extents and footprint (forward reach,
    backward reach (negative), half width, metres)."""
    stage = Usd.Stage.Open(str(asset))
    root = stage.GetDefaultPrim()
    low = np.inf
    for prim in stage.Traverse():
        if prim.IsA(UsdGeom.Mesh) and prim.IsActive():
            points = np.array(UsdGeom.Mesh(prim).GetPointsAttr().Get())
            low = min(low, float(points[:, 1].min()))
    looks = root.GetVariantSets().GetVariantSet("look")
    anim = root.GetChild("Anim")
    data = (anim.GetCustomDataByKey("bestiary") or {}) if anim else {}
    lo, hi = (np.array(v) for v in UsdGeom.ModelAPI(root).GetExtentsHint()[:2])
    animation = root.GetVariantSets().GetVariantSet("animation")
    if "run" in animation.GetVariantNames():
        animation.SetVariantSelection("run")
    extent = UsdGeom.Boundable(root).GetExtentAttr()
    return {"low": 0.0 if not np.isfinite(low) else low,
            "looks": sorted(looks.GetVariantNames()) if looks else [],
            "speed": float(data.get("speed", 0.0)), "cycle": int(data.get("cycleFrames", 1)),
            "extents": {int(t): extent.Get(t) for t in extent.GetTimeSamples()},
            "footprint": (float(hi[2]), float(lo[2]), float(max(-lo[0], hi[0])))}
