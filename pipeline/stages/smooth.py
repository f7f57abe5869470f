"""smooth stage: Taubin smoothing that keeps the volume, optional subdivision, and LODs.

A sweep cage (Catmull-Clark) passes through unchanged, with LODs decimated from its limit
surface; a quad-dominant union passes through as it is, with decimated LODs. Smoothing that
would break the skin's soundness (thin parts can fold) is retried with fewer steps and,
failing that, skipped with a warning: the stage never passes on a broken mesh.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass

import numpy as np

from bestiary.geometry.mesh import Mesh
from bestiary.geometry.mesh_checks import judged
from bestiary.geometry.subdivision import catmull_clark
from bestiary.registry import register_stage

log = logging.getLogger(__name__)


@dataclass(frozen=True, kw_only=True)
class SmoothConfig:
    taubin_steps: int = 6            # lambda|mu pairs; 0 turns smoothing off
    taubin_lambda: float = 0.5
    taubin_mu: float = -0.53
    subdivision_levels: int = 0      # Loop subdivision of triangle meshes after smoothing
    lod_budgets: tuple[int, ...] = (4000, 1500)  # triangles of the extra LODs, finest first
    # (a skin within a budget gets that LOD at 0.4 of the LOD before)


@register_stage(name="smooth", config=SmoothConfig, requires=("mesh", "skeleton"),
                provides=("mesh", "lods"))
def smooth(ctx, cfg: SmoothConfig) -> None:
    """Smooth the skin, subdivide it if asked, and derive LOD meshes by decimation."""
    from bestiary.adapters import meshlab
    from bestiary.geometry.decimation import decimate_soundly

    mesh: Mesh = ctx.artifacts["mesh"]
    if mesh.subdivision == "catmullClark":
        # A sweep cage is smooth by construction, and triangulating it for Taubin would lose
        # the edge loops it is chosen for. Its LODs are what it draws, its limit, decimated.
        lods = _decimated_lods(Mesh(*catmull_clark(mesh.points, mesh.face_counts,
                                                   mesh.face_indices, 2)),
                               cfg.lod_budgets, meshlab, decimate_soundly)
        ctx.artifacts["lods"] = (mesh, *lods)
        ctx.summary = (f"kept the Catmull-Clark cage as it is ({len(mesh.face_counts)} faces); "
                       f"LODs from its limit {[len(m.face_counts) for m in lods]}")
        return
    if not mesh.is_triangles:
        # a quad-dominant union (mesh.sweep_union_quads): its quads are why it was kept, so
        # it is not smoothed; its LODs are decimated triangles
        lods = _decimated_lods(mesh, cfg.lod_budgets, meshlab, decimate_soundly)
        ctx.artifacts["lods"] = (mesh, *lods)
        ctx.summary = (f"kept the quad mesh as it is ({len(mesh.face_counts)} faces); LODs "
                       f"{[len(m.face_counts) for m in lods]}")
        return
    points, tris = mesh.points, mesh.triangles()
    steps = cfg.taubin_steps
    while steps > 0:
        p, t = meshlab.taubin(points, tris, steps=steps, lambda_=cfg.taubin_lambda,
                              mu=cfg.taubin_mu)
        sound = published_sound(p, t)
        if not sound:       # relax the folds, then prove it again
            p, t = meshlab.relax_crossings(p, t, stage="smooth")
            sound = published_sound(p, t)
        if sound:
            points, tris = p, t
            break
        log.warning("Taubin smoothing with %d steps folded the skin; retrying with fewer", steps)
        steps //= 2
    if cfg.subdivision_levels:
        points, tris = meshlab.loop_subdivide(points, tris, cfg.subdivision_levels)
    lods = [Mesh.from_triangles(points, tris)]
    lods += _decimated_lods(lods[0], cfg.lod_budgets, meshlab, decimate_soundly)
    ctx.artifacts["mesh"] = lods[0]
    ctx.artifacts["lods"] = tuple(lods)
    ctx.summary = (f"{steps} Taubin steps, {len(tris)} triangles, LODs "
                   f"{[len(m.face_counts) for m in lods]}")


def published_sound(points: np.ndarray, triangles: np.ndarray) -> bool:
    """Whether a skin (points (n, 3) metres, triangles (m, 3)) is sound as it will be
    published: its points rounded to USD's float32 and its topology in USD's int32, the
    arrays the validator's MESH.002 reads back, so that its judgement is found again there
    (mesh_checks.judged) instead of made twice."""
    return judged(points.astype(np.float32).astype(np.float64), np.full(len(triangles), 3,
                  dtype=np.int32), triangles.astype(np.int32).ravel()).sound


def _decimated_lods(finest: Mesh, budgets: tuple[int, ...], meshlab, decimate_soundly
                    ) -> list[Mesh]:
    """Sound triangle LODs of `finest` (any polygons, fanned), one per budget, each
    decimated from the one before. A skin already within a budget (a small creature, a
    union of few pieces) gets that LOD at LOD_STEP of the one before instead, so every asset
    has all its LODs; none is made below MIN_LOD_TRIANGLES."""
    lods, last = [], finest
    for budget in budgets:
        have = len(last.triangles())
        target = budget if budget < have else int(LOD_STEP * have)
        if target < MIN_LOD_TRIANGLES:
            break
        p, t, _ = decimate_soundly(last.points, last.triangles(), target, ops=meshlab,
                                   stage="smooth")
        if len(t) < len(last.triangles()):
            last = Mesh.from_triangles(p, t)
            lods.append(last)
        else:
            log.warning("no sound LOD below %d triangles; dropped", len(t))
    return lods


LOD_STEP = 0.4              # a LOD whose budget is not below the one before: this share of it
MIN_LOD_TRIANGLES = 96      # no LOD coarser than this (a cube sphere's cage has 48 quads)
