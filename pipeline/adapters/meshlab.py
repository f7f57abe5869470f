"""pymeshlab: decimation, Taubin smoothing, remeshing, subdivision, fold relaxation and the
crossing test on triangle meshes. A thin adapter: each function is one MeshLab filter (or a
fixed sequence of them); what to do when a result is not sound is the policy of
bestiary.geometry.decimation and the stages.

Every function takes and returns plain arrays, points (n, 3) float64 and triangles (t, 3)
int64, and never modifies its inputs.
"""

from __future__ import annotations

import contextlib
import logging
import os
import sys

import numpy as np

from bestiary.adapters import drop_unused_points, require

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


def _meshset(points: np.ndarray, faces: np.ndarray, stage: str,
             quality: np.ndarray | None = None):
    """A MeshSet of the mesh; `quality` (n,): per-vertex quality (the collapse's weights)."""
    ml = require("pymeshlab", stage, "mesh")
    ms = ml.MeshSet()
    extra = {} if quality is None else {"v_scalar_array": np.asarray(quality, np.float64)}
    ms.add_mesh(ml.Mesh(vertex_matrix=np.asarray(points, dtype=np.float64),
                        face_matrix=np.asarray(faces, dtype=np.int32), **extra))
    return ms


def _meshset_selecting(points: np.ndarray, faces: np.ndarray, selected: np.ndarray,
                       stage: str, quality: np.ndarray | None = None):
    """A MeshSet of the mesh with the faces where `selected` (t,) bool is true selected."""
    ml = require("pymeshlab", stage, "mesh")
    ms = ml.MeshSet()
    extra = {} if quality is None else {"v_scalar_array": np.asarray(quality, np.float64)}
    ms.add_mesh(ml.Mesh(vertex_matrix=np.asarray(points, dtype=np.float64),
                        face_matrix=np.asarray(faces, dtype=np.int32),
                        f_scalar_array=np.asarray(selected, dtype=np.float64), **extra))
    ms.compute_selection_by_condition_per_face(condselect="fq > 0.5")
    return ms


def _relax_selection(ms) -> None:
    """The selection grown twice, then three Laplacian steps on it."""
    ms.apply_selection_dilatation()
    ms.apply_selection_dilatation()
    ms.apply_coord_laplacian_smoothing(stepsmoothnum=3, cotangentweight=False, selected=True)


def _arrays(ms) -> tuple[np.ndarray, np.ndarray]:
    mesh = ms.current_mesh()
    return (np.array(mesh.vertex_matrix(), dtype=np.float64),
            np.array(mesh.face_matrix(), dtype=np.int64))


def decimate(points: np.ndarray, triangles: np.ndarray, target_faces: int, *,
             stage: str = "mesh", preserve_normals: bool = True,
             preserve_boundary: bool = False, weights: np.ndarray | None = None
             ) -> tuple[np.ndarray, np.ndarray]:
    """Quadric edge collapse to about `target_faces`, keeping topology and preferring
    well-shaped triangles; `preserve_normals` refuses collapses that flip a face,
    `preserve_boundary` keeps open edges where they are. Unused vertices are dropped.
    `weights` (n,) >= 1 per vertex amplify the collapse's error there (MeshLab's weighted
    simplification). MeshLab maps them from their own range onto its weight factor (100):
    only their order counts, so a region weighted 2 and one weighted 8 fare alike."""
    if len(triangles) <= target_faces:
        return np.array(points, dtype=np.float64), np.array(triangles, dtype=np.int64)
    p, t, _ = decimate_with_meshset(points, triangles, target_faces, stage=stage,
                                    preserve_normals=preserve_normals,
                                    preserve_boundary=preserve_boundary, weights=weights)
    return p, t


def decimate_with_meshset(points: np.ndarray, triangles: np.ndarray, target_faces: int, *,
                          stage: str = "mesh", preserve_normals: bool = True,
                          preserve_boundary: bool = False, locked: np.ndarray | None = None,
                          weights: np.ndarray | None = None):
    """`decimate`, also returning MeshLab's MeshSet holding the result, for a crossing test
    on it (self_intersecting_face_count(meshset=)) without building it again. The arrays are
    compacted; the MeshSet's unused vertices do not change which faces cross. `locked`
    (t,) bool: triangles no collapse may touch (MeshLab collapses only the selected rest)."""
    if locked is None:
        ms = _meshset(points, triangles, stage, weights)
        options = {}
    else:
        ms = _meshset_selecting(points, triangles, ~np.asarray(locked, dtype=bool), stage,
                                weights)
        options = {"selected": True}
    # said on every call: MeshLab keeps a filter's last `qualityweight` for the next call
    # that leaves it out, so one weighted collapse would weigh every later one in the process
    options |= {"qualityweight": weights is not None, "preserveboundary": preserve_boundary,
                "boundaryweight": 1.0}
    ms.meshing_decimation_quadric_edge_collapse(
        targetfacenum=int(target_faces), qualitythr=0.5, preservenormal=preserve_normals,
        preservetopology=True, optimalplacement=True, planarquadric=True, autoclean=True,
        **options)
    return (*drop_unused_points(*_arrays(ms)), ms)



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


def relax_crossings(points: np.ndarray, triangles: np.ndarray, *, rounds: int = 3,
                    stage: str = "mesh") -> tuple[np.ndarray, np.ndarray]:
    """Relax the neighbourhood of self-intersecting faces: up to `rounds` times, select the
    crossing faces (none: stop), grow the selection twice and take three Laplacian steps
    on it. Decimation leaves such folds in narrow creases. Topology is unchanged."""
    ms = _meshset(points, triangles, stage)
    for _ in range(rounds):
        ms.compute_selection_by_self_intersections_per_face()
        if ms.current_mesh().selected_face_number() == 0:
            break
        _relax_selection(ms)
    return _arrays(ms)


def relax_faces(points: np.ndarray, triangles: np.ndarray, faces: np.ndarray, *,
                stage: str = "mesh") -> tuple[np.ndarray, np.ndarray]:
    """Relax the neighbourhood of the given faces (indices): select them, grow the selection
    twice and take three Laplacian steps on it, as relax_crossings does for the faces
    MeshLab's own test finds. Topology is unchanged."""
    chosen = np.zeros(len(triangles), dtype=bool)
    chosen[np.asarray(faces, dtype=np.int64)] = True
    ms = _meshset_selecting(points, triangles, chosen, stage)
    _relax_selection(ms)
    return _arrays(ms)


def self_intersecting_face_count(points: np.ndarray, triangles: np.ndarray, *,
                                 stage: str = "mesh", meshset=None) -> int:
    """How many triangles cross another one (MeshLab's per-face self-intersection test);
    `meshset`, the MeshSet a `decimate_with_meshset` returned for exactly these arrays,
    saves building it again."""
    return len(self_intersecting_face_ids(points, triangles, stage=stage, meshset=meshset))


def self_intersecting_face_ids(points: np.ndarray, triangles: np.ndarray, *,
                               stage: str = "mesh", meshset=None) -> np.ndarray:
    """The triangles (indices, ascending) MeshLab's per-face test finds crossing another;
    `meshset` as for self_intersecting_face_count."""
    ms = meshset if meshset is not None else _meshset(points, triangles, stage)
    ms.compute_selection_by_self_intersections_per_face()
    return np.flatnonzero(ms.current_mesh().face_selection_array())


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
