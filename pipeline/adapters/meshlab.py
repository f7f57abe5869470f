"""pymeshlab: decimation, Taubin smoothing and subdivision on triangle meshes.

Every function takes and returns plain arrays, points (n, 3) float64 and triangles (t, 3)
int64, and never modifies its inputs.
"""

from __future__ import annotations

import contextlib
import logging
import os
import sys
from concurrent.futures import ThreadPoolExecutor

import numpy as np

from bestiary.adapters import require

log = logging.getLogger(__name__)


@contextlib.contextmanager
def _quiet_stdout():
    """MeshLab's Catmull-Clark filter prints "Mesh has N vert" lines straight to file
    descriptor 1; they would corrupt a command's stdout (paths, JSON). Point fd 1 at
    /dev/null meanwhile (process-wide, so only around that one call)."""
    sys.stdout.flush()
    saved = os.dup(1)
    try:
        with open(os.devnull, "wb") as null:
            os.dup2(null.fileno(), 1)
        yield
    finally:
        os.dup2(saved, 1)
        os.close(saved)


def _meshset(points: np.ndarray, faces: np.ndarray, stage: str):
    ml = require("pymeshlab", stage, "mesh")
    ms = ml.MeshSet()
    ms.add_mesh(ml.Mesh(vertex_matrix=np.asarray(points, dtype=np.float64),
                        face_matrix=np.asarray(faces, dtype=np.int32)))
    return ms


def _arrays(ms) -> tuple[np.ndarray, np.ndarray]:
    mesh = ms.current_mesh()
    return (np.array(mesh.vertex_matrix(), dtype=np.float64),
            np.array(mesh.face_matrix(), dtype=np.int64))


def decimate(points: np.ndarray, triangles: np.ndarray, target_faces: int, *,
             stage: str = "mesh", preserve_normals: bool = True
             ) -> tuple[np.ndarray, np.ndarray]:
    """Quadric edge collapse to about `target_faces`, keeping topology and preferring
    well-shaped triangles; `preserve_normals` refuses collapses that flip a face."""
    if len(triangles) <= target_faces:
        return np.array(points, dtype=np.float64), np.array(triangles, dtype=np.int64)
    return _compact(*_arrays(_decimated(points, triangles, target_faces, stage,
                                        preserve_normals)))


def _decimated(points: np.ndarray, triangles: np.ndarray, target_faces: int, stage: str,
               preserve_normals: bool = True):
    """The MeshSet after a quadric collapse (see `decimate`)."""
    ms = _meshset(points, triangles, stage)
    ms.meshing_decimation_quadric_edge_collapse(
        targetfacenum=int(target_faces), qualitythr=0.5, preservenormal=preserve_normals,
        preservetopology=True, optimalplacement=True, planarquadric=True, autoclean=True)
    return ms


def _compact(points: np.ndarray, triangles: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Drop the vertices no triangle uses (collapsed ones), renumbering the triangles."""
    used = np.zeros(len(points), dtype=bool)
    used[triangles.ravel()] = True
    if used.all():
        return points, triangles
    remap = np.cumsum(used) - 1
    return points[used], remap[triangles]


def taubin(points: np.ndarray, triangles: np.ndarray, *, steps: int, lambda_: float,
           mu: float, stage: str = "smooth") -> tuple[np.ndarray, np.ndarray]:
    """Taubin lambda|mu smoothing (low-pass; keeps the volume where plain Laplacian shrinks)."""
    if steps <= 0:
        return np.array(points, dtype=np.float64), np.array(triangles, dtype=np.int64)
    ms = _meshset(points, triangles, stage)
    ms.apply_coord_taubin_smoothing(lambda_=float(lambda_), mu=float(mu),
                                    stepsmoothnum=int(steps))
    return _arrays(ms)


def loop_subdivide(points: np.ndarray, triangles: np.ndarray, iterations: int, *,
                   stage: str = "smooth") -> tuple[np.ndarray, np.ndarray]:
    """Loop subdivision of a triangle mesh, `iterations` times."""
    if iterations <= 0:
        return np.array(points, dtype=np.float64), np.array(triangles, dtype=np.int64)
    ml = require("pymeshlab", stage, "mesh")
    ms = _meshset(points, triangles, stage)
    ms.meshing_surface_subdivision_loop(iterations=int(iterations),
                                        threshold=ml.PercentageValue(0.0))
    return _arrays(ms)


def isotropic_remesh(points: np.ndarray, triangles: np.ndarray, target_faces: int, *,
                     stage: str = "mesh") -> tuple[np.ndarray, np.ndarray]:
    """Isotropic explicit remeshing towards `target_faces` near-equilateral triangles."""
    ml = require("pymeshlab", stage, "mesh")
    c = points[triangles]
    area = 0.5 * np.linalg.norm(np.cross(c[:, 1] - c[:, 0], c[:, 2] - c[:, 0]), axis=1).sum()
    edge = float(np.sqrt(4.0 * area / (np.sqrt(3.0) * max(target_faces, 1))))
    ms = _meshset(points, triangles, stage)
    ms.meshing_isotropic_explicit_remeshing(iterations=4, targetlen=ml.PureValue(edge))
    ms.meshing_remove_unreferenced_vertices()
    return _arrays(ms)


def untangle(points: np.ndarray, triangles: np.ndarray, *, rounds: int = 3,
             stage: str = "mesh") -> tuple[np.ndarray, np.ndarray]:
    """Relax the neighbourhood of self-intersecting faces with a few selected Laplacian steps;
    decimation leaves such folds in narrow creases. Topology is unchanged."""
    ms = _meshset(points, triangles, stage)
    for _ in range(rounds):
        ms.compute_selection_by_self_intersections_per_face()
        if ms.current_mesh().selected_face_number() == 0:
            break
        ms.apply_selection_dilatation()
        ms.apply_selection_dilatation()
        ms.apply_coord_laplacian_smoothing(stepsmoothnum=3, cotangentweight=False, selected=True)
    return _arrays(ms)


def self_intersecting_face_count(points: np.ndarray, triangles: np.ndarray, *,
                                 stage: str = "mesh") -> int:
    """How many triangles cross another one (MeshLab's per-face self-intersection test)."""
    ms = _meshset(points, triangles, stage)
    ms.compute_selection_by_self_intersections_per_face()
    return int(ms.current_mesh().selected_face_number())


SLAB_TRIANGLES = 500_000      # decimate meshes above this many triangles slab by slab


def decimate_in_slabs(points: np.ndarray, triangles: np.ndarray, target_faces: int, *,
                      stage: str = "mesh") -> tuple[np.ndarray, np.ndarray]:
    """Quadric collapse of a huge mesh in slabs of at most SLAB_TRIANGLES along its longest
    axis. Each slab keeps its cut edges where they are (MeshLab's boundary preservation), so
    the slabs weld back together point for point; peak memory follows one slab."""
    centroids = points[triangles].mean(axis=1)
    axis = int(np.argmax(np.ptp(points, axis=0)))
    slabs = -(-len(triangles) // SLAB_TRIANGLES)
    cuts = np.quantile(centroids[:, axis], np.linspace(0.0, 1.0, slabs + 1)[1:-1])
    slab_of = np.searchsorted(cuts, centroids[:, axis])
    del centroids
    out_points, out_tris, offset = [], [], 0
    for slab in range(slabs):
        part = triangles[slab_of == slab]
        used, local = np.unique(part, return_inverse=True)
        ms = _meshset(points[used], local.reshape(-1, 3), stage)
        ms.meshing_decimation_quadric_edge_collapse(
            targetfacenum=max(int(target_faces * len(part) / len(triangles)), 4),
            qualitythr=0.5, preservenormal=True, preservetopology=True, optimalplacement=True,
            planarquadric=True, autoclean=True, preserveboundary=True, boundaryweight=1.0)
        p, t = _compact(*_arrays(ms))
        del ms
        out_points.append(p)
        out_tris.append(t + offset)
        offset += len(p)
    merged = np.concatenate(out_points)
    _, first, inverse = np.unique(merged, axis=0, return_index=True, return_inverse=True)
    return merged[first], inverse.reshape(-1)[np.concatenate(out_tris)]


def decimate_soundly(points: np.ndarray, triangles: np.ndarray, target: int, *,
                     intersections: bool = True, stage: str = "mesh",
                     back_off=(1.0, 1.25, 1.6, 2.0, 2.5, 4.0, 8.0),
                     ) -> tuple[np.ndarray, np.ndarray, bool]:
    """Decimate towards `target` and keep the result only if it is sound; folds are relaxed
    with `untangle`, and failing that the target backs off (more triangles). The input is
    returned unchanged when no back-off is sound, so a sound input stays sound.

    Returns points, triangles and whether the returned mesh was proven sound here (False for
    the unchanged input, which the caller must still check)."""
    from bestiary.geometry.mesh_checks import check_mesh

    def crossings(p, t, ms) -> int:
        if ms is None:
            return self_intersecting_face_count(p, t, stage=stage)
        ms.compute_selection_by_self_intersections_per_face()
        return ms.current_mesh().selected_face_number()

    def sound(p, t, ms=None):
        # topology, orientation and slivers in numpy; the crossing test, the costly part, in
        # MeshLab's C++ (the tests and the benchmark re-check with mesh_checks' own), on the
        # MeshSet that made the mesh when there is one. MeshLab lets go of the GIL, so the
        # two run side by side.
        if not intersections:
            return check_mesh(p, np.full(len(t), 3), t.ravel(), intersections=False).sound
        with ThreadPoolExecutor(max_workers=1) as pool:
            crossing = pool.submit(crossings, p, t, ms)
            topology = check_mesh(p, np.full(len(t), 3), t.ravel(), intersections=False)
            return topology.sound and crossing.result() == 0

    # MeshLab's normal check costs a third of a collapse. A light pass (a fifth of the
    # triangles, as from marching cubes at 1.25x the budget) folds no more without it (41
    # genomes: 1.2 % of triangles under 10 degrees either way), and the proof below catches
    # any fold; a deep one needs it, or it folds and backs off to 8x the target.
    preserve_normals = len(triangles) > 1.5 * target
    source_points, source_tris = points, triangles
    if len(triangles) > 4 * target * back_off[-1]:
        # One coarse pass first, so each back-off starts from a smaller mesh; kept only if it
        # is sound itself (folds relaxed). A huge mesh goes through in slabs, so MeshLab's
        # collapse heap (about 400 bytes a triangle) never holds all of it at once.
        coarse = int(2 * target * back_off[-1])
        p, t = (decimate_in_slabs(points, triangles, coarse, stage=stage)
                if len(triangles) > SLAB_TRIANGLES else
                decimate(points, triangles, coarse, stage=stage))
        if not sound(p, t):
            p, t = untangle(p, t, stage=stage)
        if sound(p, t):
            source_points, source_tris = p, t
    for factor in back_off:
        target_faces = int(target * factor)
        if len(source_tris) <= target_faces:
            p, t, ms = (np.array(source_points, dtype=np.float64),
                        np.array(source_tris, dtype=np.int64), None)
        else:
            ms = _decimated(source_points, source_tris, target_faces, stage,
                            preserve_normals)
            p, t = _compact(*_arrays(ms))
        if not sound(p, t, ms):
            p, t = untangle(p, t, stage=stage)
            if not sound(p, t):
                continue
        if factor > 1.0:
            log.info("decimation backed off to %d triangles to stay sound", len(t))
        return p, t, True
    log.warning("decimating to %d triangles folds the skin; keeping %d",
                int(target * back_off[-1]), len(triangles))
    return np.array(points, dtype=np.float64), np.array(triangles, dtype=np.int64), False


def catmull_clark(points: np.ndarray, counts: np.ndarray, indices: np.ndarray,
                  iterations: int, *, stage: str = "mesh"
                  ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Catmull-Clark subdivision of a polygon cage, `iterations` times; returns points (n, 3),
    face_counts and face_indices of an all-quad mesh. MeshLab stores polygons as triangles
    with faux edges, so the cage goes in as a polygon list and comes out as one."""
    ml = require("pymeshlab", stage, "mesh")
    counts, indices = np.asarray(counts, dtype=np.int64), np.asarray(indices, dtype=np.int64)
    starts = np.concatenate([[0], np.cumsum(counts)[:-1]])
    polygons = [indices[s:s + c].astype(np.uint32) for s, c in zip(starts, counts, strict=True)]
    ms = ml.MeshSet()
    ms.add_mesh(ml.Mesh(np.asarray(points, dtype=np.float64), polygons))
    if iterations > 0:
        with _quiet_stdout():
            ms.meshing_surface_subdivision_catmull_clark(iterations=int(iterations))
    mesh = ms.current_mesh()
    out = mesh.polygonal_face_list()
    return (np.array(mesh.vertex_matrix(), dtype=np.float64),
            np.array([len(f) for f in out], dtype=np.int64),
            np.concatenate(out).astype(np.int64))
