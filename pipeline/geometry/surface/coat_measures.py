"""Measures of a baked coat read back from its base colour map (numpy only): seams,
countershading, stripe orientation and feature size against the body frame.

Inputs: points (n, 3) and triangles (t, 3) of the LOD 0 skin, its atlas as uv values (m, 2)
and indices (t, 3), the base colour map (res, res, 3) sRGB in [0, 1], and the body frames
at the points (body_frame.body_frames)."""

from __future__ import annotations

import numpy as np

LUMA = np.array([0.2126, 0.7152, 0.0722])
JUMP = 0.15          # a colour jump: any channel differing by more, across an edge
LOOKUP_REACH = 0.7   # texels from a face's centre to its three gradient lookups


def sample(image: np.ndarray, uv: np.ndarray) -> np.ndarray:
    """Bilinear lookup of image (res, res, c) at uv (k, 2), v up (as a renderer reads it)."""
    res = image.shape[0]
    x = uv[:, 0] * res - 0.5
    y = (1.0 - uv[:, 1]) * res - 0.5
    x0, y0 = np.floor(x).astype(int), np.floor(y).astype(int)
    fx, fy = (x - x0)[:, None], (y - y0)[:, None]
    x0, y0 = np.clip(x0, 0, res - 1), np.clip(y0, 0, res - 1)
    x1, y1 = np.clip(x0 + 1, 0, res - 1), np.clip(y0 + 1, 0, res - 1)
    return (image[y0, x0] * (1 - fx) * (1 - fy) + image[y0, x1] * fx * (1 - fy)
            + image[y1, x0] * (1 - fx) * fy + image[y1, x1] * fx * fy)


def seam_ratio(triangles: np.ndarray, uv_values: np.ndarray, uv_index: np.ndarray,
               image: np.ndarray, parts: np.ndarray | None = None) -> dict:
    """The share of edges whose two sides differ by more than JUMP, on seam edges (the two
    faces reach the edge through different uvs) over interior ones. Each side is read at
    the edge's midpoint nudged half a texel into its own face, so both kinds of edge
    compare two lookups a texel apart. `seam_disagree_share`: the share of seam edges whose
    two charts, each read at the edge's midpoint itself, differ by more than JUMP.

    `parts` (t,), a label per face (its chain): `seam_ratio_by_part` compares like with
    like, the seam edges' jumps over what the interior edges of the same parts would give
    them (their shares weighted by where the seams lie). A thin leg's dense marks jump on
    many of its edges, and xatlas cuts thin parts into many charts, so the pooled ratio
    reads the seams' share of the legs as a seam defect (a leopard's 1.18 pooled against
    0.25 - 1.0 part by part on the trunk, neck, legs and tail)."""
    res = image.shape[0]
    t = len(triangles)
    a = triangles[:, [0, 1, 2]].ravel()
    b = triangles[:, [1, 2, 0]].ravel()
    ua = uv_index[:, [0, 1, 2]].ravel()
    ub = uv_index[:, [1, 2, 0]].ravel()
    face = np.repeat(np.arange(t), 3)
    key = np.minimum(a, b) * (int(a.max()) + 1) + np.maximum(a, b)
    order = np.argsort(key, kind="stable")
    key_sorted = key[order]
    first = np.flatnonzero(key_sorted[:-1] == key_sorted[1:])
    i, j = order[first], order[first + 1]                 # the two half-edges of an edge
    # the uv of the same two points from either side (b->a on the other face)
    same_a = np.where(a[i] == a[j], ua[j], ub[j])
    same_b = np.where(a[i] == a[j], ub[j], ua[j])
    seam = ~(np.all(np.isclose(uv_values[ua[i]], uv_values[same_a]), axis=1) &
             np.all(np.isclose(uv_values[ub[i]], uv_values[same_b]), axis=1))
    centre = uv_values[uv_index].mean(axis=1)

    def side(half, ua_, ub_, texels=0.5):
        mid = 0.5 * (uv_values[ua_] + uv_values[ub_])
        towards = centre[face[half]] - mid
        towards /= np.maximum(np.linalg.norm(towards, axis=1, keepdims=True), 1e-12)
        return sample(image, mid + towards * texels / res)

    jump = np.abs(side(i, ua[i], ub[i]) - side(j, same_a, same_b)).max(axis=1) > JUMP
    seam_share = float(jump[seam].mean()) if seam.any() else 0.0
    inner_share = float(jump[~seam].mean()) if (~seam).any() else 0.0
    # what a renderer shows: the two charts read on the seam itself (an interior edge's
    # two faces read the same texels there, so only seams can disagree)
    on_edge = np.abs(side(i[seam], ua[i][seam], ub[i][seam], 0.0) -
                     side(j[seam], same_a[seam], same_b[seam], 0.0)).max(axis=1) > JUMP
    out = {}
    if parts is not None:
        label = np.asarray(parts)[face[i]]
        expected = 0.0
        for part in np.unique(label[seam]):
            inner = ~seam & (label == part)
            rate = jump[inner].mean() if inner.sum() >= 20 else inner_share
            expected += rate * int((seam & (label == part)).sum())
        out["seam_ratio_by_part"] = round(float(jump[seam].sum() / max(expected, 1e-9)), 3)
    return {**out, "seam_edges": int(seam.sum()), "seam_jump_share": round(seam_share, 4),
            "interior_jump_share": round(inner_share, 4),
            "seam_ratio": round(seam_share / max(inner_share, 1e-9), 3),
            "seam_disagree_share": round(float(on_edge.mean()) if seam.any() else 0.0, 4)}


def _linear(srgb):
    return np.where(srgb <= 0.04045, srgb / 12.92, ((srgb + 0.055) / 1.055) ** 2.4)


def _face_frames(frames, triangles):
    """Per-face means of the blended frame quantities: around, blend, trunk and limb shares
    of the parent and own kinds, width and the own and parent tangents."""
    from bestiary.geometry.surface.body_frame import KINDS

    def mean(x):
        return x[triangles].mean(axis=1)
    blend = mean(frames.blend)
    around = (1 - blend) * mean(frames.parent.around) + blend * mean(frames.own.around)
    width = (1 - blend) * mean(frames.parent.width) + blend * mean(frames.own.width)
    trunk = KINDS.index("trunk")
    limb = KINDS.index("limb")
    return {"blend": blend, "around": around, "width": width,
            "along": mean(frames.own.along),
            "trunk": mean(frames.parent.kind[:, trunk]) * (1 - blend) +
            mean(frames.own.kind[:, trunk]) * blend,
            "limb": mean(frames.own.kind[:, limb]) * blend,
            "tangent": np.where(blend[:, None] > 0.5, mean(frames.own.tangent),
                                mean(frames.parent.tangent)),
            "chain": frames.chain[triangles[:, 0]]}


def countershading(points, triangles, uv_values, uv_index, image, frames) -> dict:
    """Mean linear luminance of the trunk's belly (around < -0.6) over its back's
    (around > 0.6), and the shares of dark texels (luminance < 0.1) there (the zebra's
    bands meet under the belly), read at the faces' centres."""
    f = _face_frames(frames, triangles)
    colour = sample(image, uv_values[uv_index].mean(axis=1))
    luma = _linear(colour) @ LUMA
    trunk = (f["trunk"] > 0.95) & (f["blend"] < 0.05)
    belly, back = trunk & (f["around"] < -0.6), trunk & (f["around"] > 0.6)
    if not belly.any() or not back.any():
        return {"belly_over_back": None, "dark_share_belly_over_back": None}
    dark_back = float((luma[back] < 0.1).mean())
    return {"belly_over_back": round(float(luma[belly].mean() / max(luma[back].mean(), 1e-9)),
                                     3),
            "dark_share_belly_over_back": round(float((luma[belly] < 0.1).mean()) /
                                                max(dark_back, 1e-9), 3)}


def gradients(points, triangles, uv_values, uv_index, image, reach_texels: float = LOOKUP_REACH
              ) -> np.ndarray:
    """(t, 3) the gradient of the map's luminance over each face (per metre, in the face's
    plane), from three bilinear lookups `reach_texels` from its centre."""
    corners = points[triangles]
    uv = uv_values[uv_index]
    centre_uv = uv.mean(axis=1, keepdims=True)
    # the plane through three lookups is the gradient only while they lie well within a
    # period: at 2 texels out (3.5 apart) stripes of 6 - 8 texels, a thin leg's, read as
    # running round it (tests/unit/test_coat_measures.py); at 0.7 the bilinear map's own
    # slope is read, right down to 4-texel periods
    reach = np.linalg.norm(uv - centre_uv, axis=2).max(axis=1)
    shrink = np.clip(reach_texels / image.shape[0] / np.maximum(reach, 1e-12), 0.0, 0.6)
    shrink = shrink[:, None, None]
    inner = centre_uv + shrink * (uv - centre_uv)
    luma = sample(image, inner.reshape(-1, 2)).reshape(-1, 3, image.shape[2]) @ LUMA
    centre = corners.mean(axis=1, keepdims=True)
    p = centre + shrink * (corners - centre)
    e1, e2 = p[:, 1] - p[:, 0], p[:, 2] - p[:, 0]
    d1, d2 = luma[:, 1] - luma[:, 0], luma[:, 2] - luma[:, 0]
    # g = alpha e1 + beta e2 with g.e1 = d1, g.e2 = d2
    g11, g12, g22 = (np.einsum("ij,ij->i", e1, e1), np.einsum("ij,ij->i", e1, e2),
                     np.einsum("ij,ij->i", e2, e2))
    det = np.maximum(g11 * g22 - g12 * g12, 1e-30)
    alpha = (d1 * g22 - d2 * g12) / det
    beta = (d2 * g11 - d1 * g12) / det
    return alpha[:, None] * e1 + beta[:, None] * e2


def stripe_orientation(points, triangles, uv_values, uv_index, image, frames) -> dict:
    """How far the stripes lie from across their chain, in degrees (0: straight across),
    on the upper flanks of the trunk and of the legs (0.1 < around < 0.7, above the
    countershading's boundary, whose gradient runs round the chain), over the strongest
    half of the luminance gradients there:

    - `<part>_degrees`: the stripes' mean direction, the principal axis of the gradients'
      structure tensor (sum of g g^T in the face's (chain, round) axes) against the chain;
    - `<part>_median_degrees`: the median of each face's own angle, weighted by the
      gradient (stricter: a stroke's tapering tip or a fork counts against it)."""
    f = _face_frames(frames, triangles)
    g = gradients(points, triangles, uv_values, uv_index, image)
    size = np.linalg.norm(g, axis=1)
    e1 = points[triangles[:, 1]] - points[triangles[:, 0]]
    e2 = points[triangles[:, 2]] - points[triangles[:, 0]]
    normal = np.cross(e1, e2)
    normal /= np.maximum(np.linalg.norm(normal, axis=1, keepdims=True), 1e-30)
    along = f["tangent"] - np.einsum("ij,ij->i", f["tangent"], normal)[:, None] * normal
    along /= np.maximum(np.linalg.norm(along, axis=1, keepdims=True), 1e-12)
    round_ = np.cross(normal, along)
    gx, gy = np.einsum("ij,ij->i", g, along), np.einsum("ij,ij->i", g, round_)
    angle = np.degrees(np.arctan2(np.abs(gy), np.abs(gx)))
    flank = (f["around"] > 0.1) & (f["around"] < 0.7)
    out = {}
    for part, where in (("torso", (f["trunk"] > 0.95) & (f["blend"] < 0.05) & flank),
                        ("legs", (f["limb"] > 0.95) & (f["blend"] > 0.95) & flank)):
        if where.sum() < 20:
            out[f"{part}_degrees"] = out[f"{part}_median_degrees"] = None
            continue
        strong = where & (size >= np.median(size[where]))
        sxx, syy = float((gx[strong] ** 2).sum()), float((gy[strong] ** 2).sum())
        sxy = float((gx[strong] * gy[strong]).sum())
        principal = 0.5 * np.degrees(np.arctan2(2 * sxy, sxx - syy))
        out[f"{part}_degrees"] = round(abs(float(principal)), 1)
        out[f"{part}_median_degrees"] = round(_weighted_median(angle[strong], size[strong]), 1)
    return out


PATTERNED = -0.3     # feature sizes are read above this `around` (the belly is plain)
TIP = 0.85          # and short of a chain's tip (along), where looks paint solid ends


def feature_sizes(points, triangles, uv_values, uv_index, image, frames) -> dict:
    """Per chain with at least 3 % of the skin's faces: its feature size over its mean
    local width, their spread (largest over smallest) and their median.

    The feature size is a mark's or a gap's mean width across (metres): the luminance's
    range (5th to 95th percentile) over its mean gradient (area-weighted), so half a
    period whatever share of the coat the marks take (a range of C crossed twice a period
    P gives a mean gradient of 2C / P). Read on the patterned skin only: above the belly
    (`around` > PATTERNED, where the countershading's plain colour lies) and short of the
    chain's tip (a tiger's black tail tip, a zebra's muzzle: one patch, not a pattern)."""
    f = _face_frames(frames, triangles)
    g = np.linalg.norm(gradients(points, triangles, uv_values, uv_index, image), axis=1)
    luma = sample(image, uv_values[uv_index].mean(axis=1)) @ LUMA
    corners = points[triangles]
    area = 0.5 * np.linalg.norm(np.cross(corners[:, 1] - corners[:, 0],
                                         corners[:, 2] - corners[:, 0]), axis=1)
    ratios = []
    pure = (f["blend"] < 0.05) | (f["blend"] > 0.95)
    patterned = pure & (f["around"] > PATTERNED) & (f["along"] < TIP)
    for chain in np.unique(f["chain"]):
        part = f["chain"] == chain
        where = patterned & part
        if (pure & part).sum() < 0.03 * len(triangles) or where.sum() < 20:
            continue
        low, high = np.percentile(luma[where], [5, 95])
        slope = float((g[where] * area[where]).sum() / max(area[where].sum(), 1e-30))
        if high - low < 0.02 or slope <= 0:        # plain: no features to size
            continue
        ratios.append((high - low) / slope / float(f["width"][where].mean()))
    if not ratios:
        return {"feature_over_width_median": None, "feature_over_width_spread": None}
    return {"feature_over_width_median": round(float(np.median(ratios)), 3),
            "feature_over_width_spread": round(float(max(ratios) / min(ratios)), 3),
            "parts": len(ratios)}


def _weighted_median(x: np.ndarray, w: np.ndarray) -> float:
    order = np.argsort(x)
    cum = np.cumsum(w[order])
    return float(x[order][np.searchsorted(cum, 0.5 * cum[-1])])
