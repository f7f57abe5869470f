"""mesh stage: a sound skin over the skeleton, in bind pose.

`implicit` (the default): the union of round cones blended at the joints, polygonised
block-sparse with marching cubes, then cleaned up and decimated to a triangle budget with
pymeshlab. `sweep`: a quad cage of rings along the bones, joined at branch joints by convex
hulls (pipeline/geometry/sweep/), delivered as a Catmull-Clark cage or subdivided; where
hulls cannot join the branches soundly (siblings side by side), the tubes and joint spheres
are refined and joined by a boolean union (manifold3d) instead; a union over the triangle
budget, or with slivers crossing where its pieces graze, is decimated to a proven-sound
triangle skin of the budget, which then gets LODs, UVs and looks like an implicit skin.

The result is checked; a skin that is not closed, 2-manifold, one piece, outward and free of
self-intersections is never passed on: the stage fails naming the joints at fault (or, with
`sweep_fallback = "implicit"`, says so and meshes those creatures implicitly).
"""

from __future__ import annotations

import logging
from dataclasses import dataclass

import numpy as np

from bestiary.errors import Refusal, StageError
from bestiary.geometry.faults import fault_points, nearest_joints
from bestiary.geometry.mesh import Mesh
from bestiary.geometry.mesh_checks import check_mesh, signed_volume, small_component_points
from bestiary.registry import register_stage

log = logging.getLogger(__name__)


@dataclass(frozen=True, kw_only=True)
class MeshConfig:
    mesher: str = "implicit"         # implicit | sweep
    field: str = "sdf"               # implicit: sdf (round cones) | metaball (Parsley's kernel)
    blend_radius: float = 0.0        # metres; 0 = a tenth of the smallest joint radius
    lattice: str = "graded"          # implicit sdf: graded (cells follow each part) | uniform
    grid_spacing: float = 0.0        # metres; 0 = automatic (see lattice); > 0 = uniform
    cells_per_radius: float = 1.5    # lattice cells per joint radius when spacing is auto
    head_weight: float = 3.0         # implicit: > 1 weights the collapse to keep the head
    max_grid_points: int = 48_000_000  # cap on evaluated lattice points (memory bound)
    metaball_spread: float = 0.0     # metres; 0 = the median joint radius
    triangle_budget: int = 12_000    # implicit: decimate above 1.25 x this
    max_raw_triangles: int = 120_000  # the lattice coarsens so marching cubes stays below this
    cleanup: str = "quadric"         # implicit: none | quadric | isotropic
    fast_collapse: bool = True       # implicit: fast-simplification first above 7.5 x the budget
    check_self_intersections: bool = True
    ring_vertices: int = 8           # sweep: points per ring
    ring_spacing: float = 1.2        # sweep: rings every this many mean radii
    sweep_subdivisions: int = 0      # sweep: 0 = the Catmull-Clark cage; n = subdivided n times
    sweep_join: str = "auto"         # sweep: auto (hulls, else a union) | hull | union
    sweep_union_levels: int = 1      # sweep: Catmull-Clark steps on each piece before a union
    sweep_union_quads: bool = False  # sweep: keep a union within budget quad-dominant
    sweep_fallback: str = "none"     # sweep: none | implicit


@register_stage(name="mesh", config=MeshConfig, requires=("skeleton",), provides=("mesh",))
def mesh(ctx, cfg: MeshConfig) -> None:
    """Skin the skeleton with the configured mesher and prove the skin sound."""
    skeleton = ctx.artifacts["skeleton"]
    mesher = cfg.mesher
    if mesher == "sweep":
        try:
            result, detail = _sweep(skeleton, cfg, ctx.name)
        except Refusal as exc:
            if cfg.sweep_fallback != "implicit":
                raise
            log.warning("%s; meshing %s with the implicit mesher instead", exc, ctx.name)
            mesher = "implicit (sweep fallback)"
    if mesher != "sweep":
        result, detail, proven = _implicit(skeleton, cfg)
        if not proven:  # decimation already proved its own output sound; check anything else
            ensure_sound(result, skeleton, "mesh (implicit)", ctx.name,
                         intersections=cfg.check_self_intersections)
    ctx.artifacts["mesh"] = result
    ctx.summary = f"{mesher}: {len(result.points)} points, {detail}"


def _sweep(skeleton, cfg: MeshConfig, name: str) -> tuple[Mesh, str]:
    """The hull-joined cage where it is sound with its limit surface (`auto`, `hull`), else
    (`auto`, `union`) the pieces refined and joined by a boolean union."""
    from bestiary.adapters.manifold import union
    from bestiary.geometry.sweep import SweepError, SweepParams, sweep_union

    params = SweepParams(ring_vertices=cfg.ring_vertices, ring_spacing=cfg.ring_spacing)
    volume = _SkeletonVolume(skeleton)
    if cfg.sweep_join != "union":
        try:
            result, detail, limit = _sweep_hulls(skeleton, cfg, params, volume)
            ensure_sound(result, skeleton, "mesh (sweep)", name,
                         intersections=cfg.check_self_intersections)
            trouble = _limit_trouble(result, limit, volume, cfg.check_self_intersections)
            if trouble is None:
                return result, detail
            if cfg.sweep_join == "hull":
                raise Refusal(f"stage 'mesh (sweep)' cannot make a sound skin for {name}: "
                                 f"the hull cage's {trouble}; nothing was written. Use "
                                 f"mesh.sweep_join = \"auto\" to join by a union where hulls "
                                 f"fail, or mesh.mesher = \"implicit\"")
            log.info("%s: the hull cage's %s; joining by a union instead", name, trouble)
        except Refusal as exc:
            if cfg.sweep_join == "hull":
                raise
            log.info("%s: %s; joining by a union instead", name, exc)
    try:
        points, counts, indices = sweep_union(skeleton, params, cfg.sweep_union_levels,
                                              unite=union, quads=cfg.sweep_union_quads)
    except (SweepError, ValueError) as exc:
        joints = getattr(exc, "joints", [])
        where = f" near joints {', '.join(joints)}" if joints else ""
        raise Refusal(f"stage 'mesh (sweep)' cannot make a sound skin for {name}: "
                         f"{exc}{where}; nothing was written. Use mesh.mesher = \"implicit\""
                         f" for this creature, or mesh.sweep_fallback = \"implicit\"") from None
    result, reduced, proven = _union_within_budget(Mesh(points, counts, indices), cfg)
    if not proven:
        ensure_sound(result, skeleton, "mesh (sweep)", name,
                     intersections=cfg.check_self_intersections)
    off = volume.trouble(signed_volume(result.points, result.triangles()))
    if off:
        raise Refusal(f"stage 'mesh (sweep)' cannot make a skin true to the skeleton for "
                         f"{name}: it {off}; nothing was written. Use mesh.mesher = "
                         f"\"implicit\" for this creature, or mesh.sweep_fallback = "
                         f"\"implicit\"")
    made = (f"{cfg.sweep_union_levels} Catmull-Clark steps on each tube and joint, joined "
            f"by a union")
    if reduced:
        return result, f"{len(result.face_counts)} triangles ({made}: {reduced})"
    quads = int(np.sum(result.face_counts == 4))
    return result, f"{len(result.face_counts)} faces ({quads} quads): {made}"


def _union_within_budget(union: Mesh, cfg: MeshConfig) -> tuple[Mesh, str, bool]:
    """With `mesh.sweep_union_quads`, the union as it is (quads, triangles along its seams)
    when it is within 1.25 x `mesh.triangle_budget` (a quad counts as two triangles) and
    sound, and else decimated to the budget and paired back into quads (quad-dominant, the
    same triangles). Without it, a sound triangle mesh decimated to the budget (or by a
    fifth, as the implicit mesher cleans up), which the smooth stage treats as an implicit
    skin. Also how it was reduced. Manifold's union can leave a few slivers crossing where
    pieces graze (the claws of a fan); the collapse clears them and proves its output, as
    it does for marching cubes. Also whether the mesh returned was proven sound here; the unchanged
    union comes back unproven when no sound reduction exists, for ensure_sound to judge."""
    from bestiary.adapters import meshlab
    from bestiary.geometry.decimation import decimate_soundly
    from bestiary.geometry.quads import pair_into_quads

    triangles = union.triangles()
    if (cfg.sweep_union_quads and len(triangles) <= 1.25 * cfg.triangle_budget
            and proof(union, intersections=cfg.check_self_intersections).sound):
        return union, "", True
    target = min(cfg.triangle_budget, int(0.8 * len(triangles)))
    points, tris, proven = decimate_soundly(union.points, triangles, target, ops=meshlab,
                                            intersections=cfg.check_self_intersections)
    if not proven:
        return union, "", False
    if cfg.sweep_union_quads:
        # quad-dominant again: the collapse's triangles paired, each quad fanning back into
        # its own two (pair_into_quads' guarantee), so the proof above holds for what is drawn
        counts, indices = pair_into_quads(points, tris)
        return (Mesh(points, counts, indices), f"{len(triangles)} triangles as a union, "
                f"decimated and paired into {int(np.sum(counts == 4))} quads", True)
    return (Mesh.from_triangles(points, tris),
            f"{len(triangles)} triangles as a union, decimated", True)


class _SkeletonVolume:
    """The volume of the skeleton's union of cones and spheres (m^3), for the 5 % gate:
    `precise` at the benchmark's 400k samples, estimated once when first asked; `trouble`
    judges a mesh's volume on a quarter of the samples first, and asks for the precise
    volume only where that estimate lies within a point of the gate's edges (the two
    differ by 0.3 % at most on random body plans)."""

    def __init__(self, skeleton):
        self.skeleton = skeleton
        self._precise: float | None = None

    @property
    def precise(self) -> float:
        from bestiary.geometry.skin import union_volume

        if self._precise is None:
            self._precise = union_volume(self.skeleton, samples=VOLUME_SAMPLES)
        return self._precise

    def trouble(self, mesh_volume: float) -> str | None:
        """How `mesh_volume` (m^3) misses the union's volume by more than 5 %, or None."""
        from bestiary.geometry.skin import union_volume

        if self._precise is None:
            rough = mesh_volume / union_volume(self.skeleton, samples=VOLUME_SAMPLES // 4)
            if VOLUME_GATE[0] + 0.01 <= rough <= VOLUME_GATE[1] - 0.01:
                return None
        return _volume_trouble(mesh_volume, self.precise)


def _limit_trouble(mesh: Mesh, limit: tuple | None, volume: _SkeletonVolume,
                   intersections: bool) -> str | None:
    """What is wrong with the surface a renderer draws from a sound hull-joined mesh: for a
    cage, its Catmull-Clark `limit` (two steps by OpenSubdiv's rules, as Hydra draws it) may
    not be sound or may fold; and any mesh may hold more than 5 % more or less than the
    union of cones and spheres, `volume` m^3 (a hull fills the crotch between branches that
    part late). None when nothing is."""
    from bestiary.adapters.meshlab import self_intersecting_face_count
    from bestiary.geometry.mesh_checks import triangulate

    if mesh.subdivision != "catmullClark":     # drawn as it is, and already proven sound
        off = volume.trouble(signed_volume(mesh.points, mesh.triangles()))
        return f"mesh {off}" if off else None
    report = check_mesh(*limit, intersections=False)
    if not report.sound:
        return f"limit surface is not sound ({'; '.join(report.problems())})"
    # the crossing test in MeshLab's C++: the limit has sixteen times the cage's faces
    if intersections and self_intersecting_face_count(limit[0], triangulate(*limit[1:])):
        return "limit surface folds into itself"
    off = volume.trouble(report.volume)
    return f"limit surface {off}" if off else None


def _volume_trouble(mesh_volume: float, volume: float) -> str | None:
    """How a mesh's volume misses the union's `volume` (both m^3), or None if within 5 %."""
    ratio = mesh_volume / volume
    if VOLUME_GATE[0] <= ratio <= VOLUME_GATE[1]:
        return None
    return f"holds {ratio:.3f} of the cones' and spheres' volume (want within 5 %)"


# The guarantee: within 5 % of the exact union of cones and spheres, estimated with the same
# 400k Sobol samples (and seed) as the benchmark, so both judge a skin alike.
VOLUME_GATE = (0.95, 1.05)
VOLUME_SAMPLES = 400_000


def _sweep_hulls(skeleton, cfg: MeshConfig, params, volume: _SkeletonVolume
                 ) -> tuple[Mesh, str, tuple | None]:
    """The hull-joined cage, its hull spheres inflated so its limit holds the skeleton's
    `volume` (measured only once the first cage passes the screen); also that
    limit (points, face_counts, face_indices), or None when the cage is delivered
    subdivided."""
    from bestiary.geometry.sweep import SweepError, calibrated_cage

    def screen(cage: tuple) -> str | None:
        # `auto` gives up on hulls at the first unsound cage (most random body plans); `hull`
        # calibrates on and names the joints at fault
        report = proof(Mesh(*cage, subdivision="catmullClark"),
                       intersections=cfg.check_self_intersections)
        return None if report.sound else f"the hull cage is not sound " \
                                         f"({'; '.join(report.problems())})"

    try:
        (points, counts, indices), limit, inflation, _ = calibrated_cage(
            skeleton, lambda: volume.precise, params, screen if cfg.sweep_join == "auto" else None)
    except SweepError as exc:
        where = f" near joints {', '.join(exc.joints)}" if exc.joints else ""
        raise Refusal(f"stage 'mesh (sweep)' cannot make a sound cage: {exc}{where}; "
                         f"nothing was written. Use mesh.mesher = \"implicit\" for this "
                         f"creature, or mesh.sweep_fallback = \"implicit\"") from None
    quads = int(np.sum(counts == 4))
    made = f"{len(counts)} faces ({quads} quads), hull spheres at {inflation:.3f} x the joints"
    if cfg.sweep_subdivisions == 0:
        return (Mesh(points, counts, indices, subdivision="catmullClark"),
                f"a Catmull-Clark cage of {made}", limit)
    from bestiary.adapters.meshlab import catmull_clark

    points, counts, indices = catmull_clark(points, counts, indices, cfg.sweep_subdivisions)
    return (Mesh(points, counts, indices),
            f"{len(counts)} quads (the cage of {made}, subdivided "
            f"{cfg.sweep_subdivisions} times)", None)


def _implicit(skeleton, cfg: MeshConfig) -> tuple[Mesh, str, bool]:
    from bestiary.adapters import marching, meshlab, require
    from bestiary.geometry.decimation import decimate_soundly
    from bestiary.geometry.skin import (
        SkinParams,
        choose_lattice,
        choose_spacing,
        head_weight,
        implicit_skin,
    )

    # a missing extra is said here, before any work, as exit 2 with the install line
    require("skimage.measure", "mesh", "mesh")

    r_min = float(skeleton.radii.min())
    blend = cfg.blend_radius or 0.1 * r_min
    sizes = dict(triangles=int(1.25 * cfg.triangle_budget), max_triangles=cfg.max_raw_triangles)
    lattice = None
    if cfg.lattice == "graded" and cfg.field == "sdf" and not cfg.grid_spacing:
        lattice, spacing, floor = choose_lattice(skeleton, cfg.cells_per_radius,
                                                 cfg.max_grid_points, blend, **sizes)
        finest = min(max(r_min / cfg.cells_per_radius, floor), spacing)
        cells = f"h={lattice.finest:.4g}-{lattice.coarsest:.4g} m"
    else:
        spacing = cfg.grid_spacing or choose_spacing(skeleton, cfg.cells_per_radius,
                                                     cfg.max_grid_points, blend, **sizes)
        finest = spacing
        cells = f"h={spacing:.4g} m"
    if finest > 0.75 * r_min:
        log.warning("grid spacing %.4g m is coarse for the thinnest joint (radius %.4g m); "
                    "thin parts may lose detail", finest, r_min)
    spread = cfg.metaball_spread or float(np.median(skeleton.radii))
    points, tris, stats = implicit_skin(skeleton,
                                        SkinParams(cfg.field, blend, spacing, spread, lattice),
                                        marching_cubes=marching.marching_cubes)
    if len(tris) == 0:
        raise Refusal(f"stage 'mesh' found no surface for this skeleton at grid spacing "
                      f"{spacing:.4g} m; set mesh.grid_spacing below the smallest radius "
                      f"({r_min:.4g} m)")
    raw = len(tris)
    proven = False
    if len(tris) > 1.25 * cfg.triangle_budget:
        fast = None
        if cfg.fast_collapse:
            from bestiary.adapters import fqmr
            fast = fqmr.decimate
        points, tris, proven = decimate_soundly(points, tris, cfg.triangle_budget, ops=meshlab,
                                                intersections=cfg.check_self_intersections,
                                                fast=fast, unchecked_first=True,
                                                weight=head_weight(skeleton, cfg.head_weight))
    elif cfg.cleanup == "quadric":
        # Quadric collapses with a shape-quality threshold remove the marching-cubes slivers;
        # a fifth fewer triangles is enough to clear them.
        points, tris, proven = decimate_soundly(points, tris, int(0.8 * len(tris)), ops=meshlab,
                                                intersections=cfg.check_self_intersections)
    if cfg.cleanup == "isotropic":
        points, tris = meshlab.isotropic_remesh(points, tris, target_faces=min(cfg.triangle_budget,
                                                                        len(tris)))
        proven = False
    detail = (f"{len(tris)} triangles (marching cubes {raw} at {cells}, "
              f"{stats['evaluated_points']} points evaluated)")
    return Mesh.from_triangles(points, tris), detail, proven


def proof(mesh: Mesh, *, intersections: bool):
    """The mesh_checks report on `mesh`: topology, orientation and slivers in numpy, and
    (with `intersections`) crossings, searched in numpy only where MeshLab's C++ test finds
    some."""
    report = check_mesh(mesh.points, mesh.face_counts, mesh.face_indices, intersections=False)
    if report.sound and intersections:
        # MeshLab's C++ crossing test proves most skins in a fraction of numpy's time; only a
        # skin it finds crossings in is searched again here, to name the faces at fault
        from bestiary.adapters.meshlab import self_intersecting_face_ids
        from bestiary.geometry.mesh_checks import fan_folds, touching_vertex_faces

        triangles = mesh.triangles()
        suspects = np.union1d(np.union1d(self_intersecting_face_ids(mesh.points, triangles),
                                         touching_vertex_faces(mesh.points, triangles)),
                              fan_folds(mesh.points, triangles))
        if len(suspects) == 0:
            return report
        # the numpy search decides among the faces MeshLab suspects, those where two sheets
        # touch at a point and the folds in fans, which MeshLab does not count: it takes
        # coplanar triangles that do not overlap for crossings (two of the lizard's sweep
        # cage, side by side on its mirror plane). MESH.002 searches every pair, on what is
        # published.
        report = check_mesh(mesh.points, mesh.face_counts, mesh.face_indices,
                            suspects=suspects)
    return report


def ensure_sound(result: Mesh, skeleton, stage: str, name: str, *, intersections: bool) -> None:
    """Raise Refusal naming the joints near the faults if the mesh is not sound."""
    report = proof(result, intersections=intersections)
    if report.sound:
        return
    near = fault_points(result.points, result.face_counts, result.face_indices, report)
    if report.components != 1 and not len(near):
        near = small_component_points(result.points, result.face_counts, result.face_indices)
    joints = nearest_joints(skeleton, near)
    where = f" near joints {', '.join(joints)}" if joints else ""
    hint = ("Use mesh.mesher = \"implicit\" for this creature, or mesh.sweep_fallback = "
            "\"implicit\"" if "sweep" in stage else
            "Try a smaller mesh.grid_spacing or a larger mesh.triangle_budget")
    # the sweep mesher documents which body plans it declines; the implicit one promises
    # every skin, so an unsound implicit skin is a bug (exit 3)
    error = Refusal if "sweep" in stage else StageError
    raise error(f"stage '{stage}' cannot make a sound skin for {name}: "
                f"{'; '.join(report.problems())}{where}; nothing was written. {hint}")
