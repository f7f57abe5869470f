"""uv stage: a UV atlas for the skin (LOD 0) with xatlas, charts padded, the mesh's own
points and topology kept for skinning; reports utilisation, charts and stretch."""

from __future__ import annotations

import logging
from dataclasses import dataclass

import numpy as np

from bestiary.registry import register_stage

log = logging.getLogger(__name__)


@dataclass(frozen=True, kw_only=True)
class UVConfig:
    resolution: int = 1024         # texels the charts are packed for (match texture.resolution)
    padding: int = 4               # texels between charts
    max_chart_cost: float = 0.4    # xatlas chart growth limit: lower = more, flatter charts
    chart_iterations: int = 0      # xatlas refinement passes: 0 = grow once (fastest, flattest)
    pack_divisor: int = 2          # pack on a grid this much coarser (padding scaled with it)


@dataclass(frozen=True)
class Atlas:
    """st for one mesh: values (m, 2) in [0, 1] and indices (face-vertices,) into them, in the
    mesh's face-vertex order (faceVarying, indexed). stats: utilisation, charts, stretch."""

    values: np.ndarray
    indices: np.ndarray
    stats: dict

    def corners(self) -> np.ndarray:
        """(t, 3, 2) uv of each triangle's corners."""
        return self.values[self.indices].reshape(-1, 3, 2)


@register_stage(name="uv", config=UVConfig, requires=("mesh",), provides=("uv",))
def uv(ctx, cfg: UVConfig) -> None:
    """Unwrap LOD 0 into a padded atlas; a Catmull-Clark cage is left without UVs."""
    from bestiary.adapters.uvatlas import atlas

    mesh = ctx.artifacts["mesh"]
    if mesh.subdivision != "none" or not mesh.is_triangles:
        ctx.artifacts["uv"] = None
        ctx.summary = "no UVs for a Catmull-Clark cage (it keeps its displayColor)"
        return
    tris = mesh.triangles()
    # packing on a coarser grid keeps the gutters (padding scales too) and halves the time
    divisor = cfg.pack_divisor
    packed = atlas(mesh.points, tris, resolution=max(cfg.resolution // divisor, 16),
                   padding=-(-cfg.padding // divisor), max_cost=cfg.max_chart_cost,
                   iterations=cfg.chart_iterations)
    values = packed["uv"]
    indices = packed["indices"].reshape(-1)
    stats = {"charts": packed["charts"], "utilization": packed["utilization"],
             **stretch(mesh.points[tris], values[packed["indices"]])}
    ctx.artifacts["uv"] = Atlas(values, indices, stats)
    ctx.summary = (f"{stats['charts']} charts, utilisation {stats['utilization']:.2f}, area "
                   f"stretch mean {stats['area_stretch_mean']:.2f} worst "
                   f"{stats['area_stretch_worst']:.2f}, angle stretch mean "
                   f"{stats['angle_stretch_mean']:.2f} worst {stats['angle_stretch_worst']:.2f}")


def stretch(corners3: np.ndarray, corners2: np.ndarray) -> dict:
    """Per-triangle distortion of the map from the surface (t, 3, 3) to uv (t, 3, 2): area
    stretch (uv area over 3D area, relative to the whole mesh's ratio, folded so 1 is best)
    and angle stretch (the ratio of the map's singular values, 1 for conformal)."""
    e1, e2 = corners3[:, 1] - corners3[:, 0], corners3[:, 2] - corners3[:, 0]
    x = e1 / np.maximum(np.linalg.norm(e1, axis=1, keepdims=True), 1e-30)
    normal = np.cross(e1, e2)
    area3 = 0.5 * np.linalg.norm(normal, axis=1)
    y = np.cross(normal / np.maximum(2 * area3[:, None], 1e-30), x)
    p = np.stack([np.zeros(len(e1)), np.einsum("ij,ij->i", e1, x),
                  np.einsum("ij,ij->i", e2, x)], 1)
    q = np.stack([np.zeros(len(e1)), np.zeros(len(e1)), np.einsum("ij,ij->i", e2, y)], 1)
    u1, u2 = corners2[:, 1] - corners2[:, 0], corners2[:, 2] - corners2[:, 0]
    area2 = 0.5 * np.abs(u1[:, 0] * u2[:, 1] - u1[:, 1] * u2[:, 0])
    ok = (area3 > 1e-20) & (area2 > 1e-20)
    # Jacobian J with J @ [p1 - p0, p2 - p0] = [u1, u2]
    src = np.stack([np.stack([p[:, 1], q[:, 1]], 1), np.stack([p[:, 2], q[:, 2]], 1)], 2)
    dst = np.stack([u1, u2], 2)
    jac = dst[ok] @ np.linalg.inv(src[ok])
    sigma = np.linalg.svd(jac, compute_uv=False)
    ratio = area2[ok] / area3[ok] / (area2[ok].sum() / area3[ok].sum())
    area = np.maximum(ratio, 1.0 / ratio)
    angle = sigma[:, 0] / np.maximum(sigma[:, 1], 1e-30)
    weight = area3[ok] / area3[ok].sum()
    return {"area_stretch_mean": float(np.sum(area * weight)),
            "area_stretch_worst": float(area.max()),
            "angle_stretch_mean": float(np.sum(angle * weight)),
            "angle_stretch_worst": float(angle.max())}
