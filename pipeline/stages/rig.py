"""rig stage: smooth skinning weights for every skin mesh (each LOD), at most 4 influences.

Distance-to-bone falloff restricted to each point's own limb, then Laplacian smoothing over
the mesh (pipeline/geometry/weights.py). Weights are sorted, normalised and checked here;
pipeline/usd writes them as primvars:skel:jointIndices / jointWeights.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from bestiary.errors import StageError
from bestiary.geometry.arrays import unique
from bestiary.registry import register_stage


@dataclass(frozen=True, kw_only=True)
class RigConfig:
    max_influences: int = 4        # joints per point (realtime targets cap at 4)
    falloff: float = 0.35          # blend width between bones, in home-joint radii
    smoothing_steps: int = 4       # Laplacian steps over the mesh after the falloff


@dataclass(frozen=True)
class Weights:
    """joint_indices (n, k) int32 and joint_weights (n, k) float32 for one mesh, sorted by
    weight and summing to 1 per point; home (n,) each point's own joint."""

    joint_indices: np.ndarray
    joint_weights: np.ndarray
    home: np.ndarray


@register_stage(name="rig", config=RigConfig, requires=("skeleton", "mesh"),
                provides=("weights",), uses=("lods",))
def rig(ctx, cfg: RigConfig) -> None:
    """Bind every LOD of the skin to the skeleton."""
    from bestiary.geometry.mesh_checks import polygon_edges
    from bestiary.geometry.weights import skin_weights

    skeleton = ctx.artifacts["skeleton"]
    lods = ctx.artifacts.get("lods") or (ctx.artifacts["mesh"],)
    out = []
    for lod in lods:
        edges = polygon_edges(lod.face_counts, lod.face_indices)
        indices, weights, home = skin_weights(
            lod.points, edges, skeleton, falloff=cfg.falloff,
            smoothing_steps=cfg.smoothing_steps, influences=cfg.max_influences)
        error = float(np.abs(weights.sum(axis=1) - 1.0).max(initial=0.0))
        if error > 1e-5 or not np.all(np.isfinite(weights)):
            raise StageError(f"stage 'rig' made weights that do not sum to 1 (off by {error:.2g})"
                             f" for {ctx.name}; this is a bug")
        out.append(Weights(indices, weights, home))
    ctx.artifacts["weights"] = tuple(out)
    used = len(unique(np.concatenate([w.joint_indices[w.joint_weights > 0] for w in out])))
    ctx.summary = (f"{sum(len(w.home) for w in out)} points on {len(out)} LODs, "
                   f"{used}/{len(skeleton)} joints used, <= {cfg.max_influences} influences")
