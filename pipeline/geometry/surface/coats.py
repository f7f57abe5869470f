"""Procedural coats baked over a UV atlas (no pxr, no images here): every covered texel is
rasterised to its bind-pose surface point, normal and body frame (surface/body_frame.py),
the look's pattern (surface/patterns.py, surface/looks.py) is evaluated there in 3D, so
charts meet without seams. The gutter texels next to a chart (DILATE) are
baked too, at the surface point their nearest chart's triangle extends to, so a bilinear
or mipmapped lookup at a chart's edge reads the coat, not a blur; the rest of the gutter
is filled by push-pull so lookups never bleed black.
"""

from __future__ import annotations

import os
import zlib
from concurrent.futures import ThreadPoolExecutor

import numpy as np

from bestiary.geometry.surface.patterns import coat, to_srgb

TEXEL_CHUNK = 1 << 18   # texels evaluated at once (memory stays bounded at 4096^2)


def threads_for(jobs: int) -> int:
    """Threads for `jobs` independent pieces of numpy or OpenImageIO work (both release the
    GIL): no more than the cores this process may use."""
    cores = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count()
    return max(1, min(jobs, cores or 1))


def bake_looks(mesh, atlas, skeleton, palettes: dict, rng: np.random.Generator, *,
               resolution: int, looks: tuple[str, ...], normal_strength: float = 6.0,
               rd_steps: int = 3000, pattern_scale: float = 1.0, skull: str | None = None
               ) -> dict:
    """{look: {"basecolor" | "normal" | "roughness" [| "occlusion"]: (image, colour space)}}:
    each look's maps (an occlusion map for the FUR looks), (resolution, resolution[, 3])
    float32 in [0, 1], over the atlas (anything with
    `corners()`, UVs (faces, 3, 2)), each in its own palette ({look: {"base", "pattern",
    "belly": sRGB}}, texture.look_palettes); see TextureConfig for the keywords. `skull`,
    the body plan's (anatomy.SKULLS; None for a skeleton genome), paints the face: a dark,
    wet nose on a mammal's, a horn-coloured bill on a beak (face_paint).

    Every look draws from its own seeded stream and every texel is evaluated on its own, so
    the work splits freely: chunks of texels run side by side in threads (numpy releases the
    GIL), each chunk interpolating the surface once for all the looks that share it."""
    from bestiary.geometry.mesh import vertex_normals
    from bestiary.geometry.surface.raster import dilate, push_pull, rasterize, tangent_normals

    res = resolution
    tris = mesh.triangles()
    # Two threads each loading a C extension for the first time can deadlock (numpy.random's
    # and pxr's did, in a trial): what the vertex work and the reaction-diffusion fields
    # below import is loaded here, before any helper starts (rasterising imports nothing)
    import scipy.ndimage  # noqa: F401
    import scipy.sparse.csgraph  # noqa: F401

    import bestiary.geometry.weights  # noqa: F401
    from bestiary.geometry.surface.body_frame import body_frames
    from bestiary.geometry.surface.patterns import Pattern

    corners_uv = atlas.corners()
    with ThreadPoolExecutor(max_workers=1) as helper:
        # the texels' triangles in a helper thread, the body's frames at the vertices here
        rastering = helper.submit(lambda: dilate(rasterize(corners_uv, res), corners_uv,
                                                 DILATE))
        normals_v = vertex_normals(mesh.points, tris)
        frames = body_frames(mesh.points, skeleton)
        raster = rastering.result()
    baked = raster.covered
    texels = np.flatnonzero(baked.ravel())                            # baked, row-major
    # the noises that warp stripes and mottle hides scale with the trunk (a spindly plan's
    # many thin limbs would make them fine enough to twist the trunk's stripes)
    trunk = frames.own.kind[:, 0] == 1
    body_width = float(np.median(frames.own.width[trunk] if trunk.any() else frames.own.width))
    # the texel's size on the skin: the skin's area over the texels that cover it
    edges = np.cross(mesh.points[tris[:, 1]] - mesh.points[tris[:, 0]],
                     mesh.points[tris[:, 2]] - mesh.points[tris[:, 0]])
    area = 0.5 * float(np.linalg.norm(edges, axis=1).sum())
    texel = float(np.sqrt(area / max(len(texels), 1)))
    base_seed = int(rng.integers(2**63))
    mouths = mouth_bones(skeleton)
    noses = nose_tips(skeleton) if skull in FACE_PAINT else []
    packed = frames.pack()

    def attributes(field_v: np.ndarray | None) -> np.ndarray:
        """(n, 6 + frames + 1): point, normal, the body frames, a look's own field."""
        field = field_v if field_v is not None else np.zeros(len(mesh.points))
        # float32: a texel's attributes are gathered from three corners, and half the
        # bytes is half the time; noise and cells work in float32 anyway
        return np.concatenate([mesh.points, normals_v, packed, field[:, None]],
                              axis=1).astype(np.float32)

    with ThreadPoolExecutor(max_workers=threads_for(max(len(looks), 2))) as pool:
        # Each look draws from its own stream, so adding or dropping a look changes no other:
        # first its reaction-diffusion field (the costly part, side by side), then its
        # Pattern here (noise tables and cell jitters)
        streams = [np.random.default_rng([base_seed, zlib.crc32(look.encode())])
                   for look in looks]
        fields = list(pool.map(lambda look, rng: _look_field(look, rng, mesh, rd_steps),
                               looks, streams))
        prepared = [(look, Pattern(look, rng, body_width, pattern_scale, texel), field)
                    for look, rng, field in zip(looks, streams, fields, strict=True)]
        shared = attributes(None)
        own = [attributes(field) if field is not None else None for _, _, field in prepared]
        maps = [(np.zeros((res * res, 3), dtype=np.float32), np.zeros(res * res, np.float32),
                 np.zeros(res * res, np.float32),
                 np.ones(res * res, np.float32) if look in FUR else None)
                for look, _, _ in prepared]

        def chunk(start: int) -> None:
            ids = texels[start:start + TEXEL_CHUNK]
            corners = tris[raster.triangle.ravel()[ids]]
            bary = raster.barycentric.reshape(-1, 3)[ids]
            common = None
            lips = paint = None
            for (look, pattern, _), values, table in zip(prepared, maps, own, strict=True):
                if table is None:      # every look without a field of its own shares these
                    common = common or surface_sample(bary, corners, shared, with_field=False)
                    sample = common
                else:
                    sample = surface_sample(bary, corners, table, with_field=True)
                marks, grain = pattern.marks(sample)
                colour, h, r = coat(look, marks, sample, palettes[look], grain)
                if mouths:
                    lips = mouth_line(sample.points, mouths, texel) if lips is None else lips
                    colour, h = colour * (1.0 - MOUTH_DARK * lips[:, None]), h * (1.0 - lips)
                if noses:
                    paint = face_paint(sample.points, noses, skull) if paint is None else paint
                    tint, wet = FACE_PAINT[skull]
                    colour = colour + paint[:, None] * (np.asarray(tint, np.float32) - colour)
                    h, r = h * (1.0 - paint), r + paint * (wet - r)
                values[0][ids], values[1][ids], values[2][ids] = to_srgb(colour), h, r
                if values[3] is not None:
                    values[3][ids] = junction_occlusion(sample)

        list(pool.map(chunk, range(0, len(texels), TEXEL_CHUNK)))

        def finish(values) -> dict:
            base = push_pull(values[0].reshape(res, res, 3), baked)
            height = push_pull(values[1].reshape(res, res), baked)
            rough = push_pull(values[2].reshape(res, res), baked)
            normal = tangent_normals(height, normal_strength * res / 1024.0)
            out = {"basecolor": (base, "sRGB"), "normal": (0.5 * normal + 0.5, "Raw"),
                   "roughness": (rough, "Raw")}
            if values[3] is not None:
                junctions = push_pull(values[3].reshape(res, res), baked)
                out["occlusion"] = (junctions * cavity(height), "Raw")
            return out

        return dict(zip(looks, pool.map(finish, maps), strict=True))


FUR = ("tiger", "zebra", "leopard", "giraffe", "fur")   # looks with a soft occlusion map
JUNCTION_DARK = 0.45     # occlusion in the fold where a limb, neck or tail meets its body


def junction_occlusion(s) -> np.ndarray:
    """(k,) in [0, 1], 1 unoccluded: a soft fold where a chain leaves its parent (the
    blend between the frames is half way), on the chain's inner and lower side (armpits,
    groin, under the jaw and the tail's root)."""
    from bestiary.geometry.surface.looks import smooth

    fold = 4.0 * s.blend * (1.0 - s.blend)
    return 1.0 - JUNCTION_DARK * fold * smooth(0.3, -0.5, s.own.around)


def cavity(height: np.ndarray) -> np.ndarray:
    """(res, res) in [0.75, 1]: the fur's soft occlusion in its creases, where the height
    field (smoothed over 3 texels, so the fur's grain does not count) lies below its
    neighbourhood's (a 9-texel box mean)."""
    from scipy.ndimage import uniform_filter

    below = uniform_filter(height, size=9, mode="nearest") - \
        uniform_filter(height, size=3, mode="nearest")
    return np.clip(1.0 - 1.5 * np.maximum(below, 0.0), 0.75, 1.0).astype(np.float32)


DILATE = 1            # gutter texels baked beyond each chart's edge (what a bilinear lookup reads)


MOUTH_DARK = 0.8      # how much the line where the lips meet darkens the coat
MOUTH_WIDTH = 0.25    # its width, in radii of the lower jaw's tip
MOUTH_FROM = 0.35     # it starts this far along the jaw from the head's centre


def mouth_bones(skeleton) -> list[tuple[np.ndarray, ...]]:
    """For every head with a lower jaw (a "jaw" joint beside another "head" child, the
    muzzle): (head centre (3,), muzzle tip (3,), jaw tip (3,), head radius, muzzle radius,
    jaw radius), metres."""
    from bestiary.geometry.skeleton import head_children

    out = []
    for head, roles in enumerate(skeleton.roles):
        if "head" not in roles:
            continue
        muzzles, jaws = head_children(skeleton, head)
        for jaw in jaws if muzzles else ():
            m = muzzles[0]
            out.append((skeleton.positions[head], skeleton.positions[m], skeleton.positions[jaw],
                        float(skeleton.radii[head]), float(skeleton.radii[m]),
                        float(skeleton.radii[jaw])))
    return out


# the face's own colour (linear RGB) and roughness, by skull: a mammal's nose is near black
# and wet; a bird's bill is horn, a little glossy (the review: "the beak of the same fur as
# the face"; "no dark nose")
FACE_PAINT = {"mammal": ((0.018, 0.015, 0.015), 0.25), "beak": ((0.33, 0.22, 0.07), 0.35)}
NOSE_CORE, NOSE_EDGE = 0.55, 1.0   # the nose patch: whole within, gone beyond (tip radii)
BEAK_FROM = (0.8, 1.05)            # a bill starts this far ahead of the head's centre (radii)


def nose_tips(skeleton) -> list[tuple[np.ndarray, ...]]:
    """For every head with a muzzle: (head centre (3,), forward unit (3,), the face's
    foremost joint (3,), its radius, the head's radius), metres: the tip of the muzzle's
    chain (a nose, or the snout itself)."""
    from bestiary.geometry.eyes import foremost, head_frame
    from bestiary.geometry.skeleton import first_of_role, head_children

    out = []
    for head in first_of_role(skeleton, "head"):
        muzzles, _ = head_children(skeleton, head)
        if not muzzles:
            continue
        forward = head_frame(skeleton, head)[0]
        tip = foremost(skeleton, muzzles[:1], forward)
        out.append((skeleton.positions[head], forward, skeleton.positions[tip],
                    float(skeleton.radii[tip]), float(skeleton.radii[head])))
    return out


def face_paint(points: np.ndarray, noses: list, skull: str) -> np.ndarray:
    """(k,) in [0, 1]: how much each surface point (k, 3) takes the face's own colour: on a
    mammal, the front of the nose (within NOSE_CORE to NOSE_EDGE tip radii of the tip's
    front); on a beak, the bill ahead of the cranium (BEAK_FROM), near the bill's line."""
    from bestiary.geometry.surface.looks import smooth

    paint = np.zeros(len(points))
    for head, forward, tip, r_tip, r_head in noses:
        if skull == "beak":
            ahead = (points - head) @ forward / r_head
            bone = tip - head
            t = np.clip((points - head) @ bone / max(float(bone @ bone), 1e-30), 0.0, 1.0)
            off = np.linalg.norm(points - (head + t[:, None] * bone), axis=1) / r_head
            paint = np.maximum(paint, smooth(BEAK_FROM[0], BEAK_FROM[1], ahead)
                               * smooth(0.75, 0.5, off))
        else:
            front = tip + 0.5 * r_tip * forward
            reach = np.linalg.norm(points - front, axis=1) / r_tip
            paint = np.maximum(paint, smooth(NOSE_EDGE, NOSE_CORE, reach))
    return paint.astype(np.float32)


def mouth_line(points: np.ndarray, mouths: list, texel: float = 0.0) -> np.ndarray:
    """(k,) in [0, 1]: how much each surface point (k, 3) lies on a mouth, the seam where
    the skin stops being nearer the muzzle's bone and starts being nearer the jaw's (the
    round cones' distances are equal there), from MOUTH_FROM along the jaw to its tip; at
    least a texel and a half wide either side (`texel`, metres: the map's on the skin), so
    the charts either side of a UV seam draw it alike."""
    from bestiary.geometry.fields import round_cone_sdf

    line = np.zeros(len(points))
    for head, muzzle, jaw, r_head, r_muzzle, r_jaw in mouths:
        bone = jaw - head
        along = (points - head) @ bone / max(float(bone @ bone), 1e-30)
        near = along > MOUTH_FROM
        if not near.any():
            continue
        p = points[near]
        to_jaw = round_cone_sdf(p, head, jaw, r_head, r_jaw)
        to_muzzle = round_cone_sdf(p, head, muzzle, r_head, r_muzzle)
        gap = to_jaw - to_muzzle
        # (the gap between two distances changes up to twice as fast as either)
        width = max(MOUTH_WIDTH * r_jaw, 3.0 * texel)
        fade = np.clip((along[near] - MOUTH_FROM) / 0.15, 0.0, 1.0)     # no hard start
        # only on the head's skin: far from both bones (a foreleg under the chin) the two
        # distances are as equal as on the seam, and the legs were painted as lips
        on_head = np.clip(2.0 - np.minimum(to_jaw, to_muzzle) / r_jaw, 0.0, 1.0)
        line[near] = np.maximum(line[near], fade * on_head *
                                np.clip(1.0 - np.abs(gap) / width, 0, 1))
    return line


def _look_field(look: str, rng: np.random.Generator, mesh, rd_steps: int) -> np.ndarray | None:
    """The look's per-point reaction-diffusion field (n,), drawn from `rng`, or None for a
    look without one."""
    if look != "reaction_diffusion":
        return None
    from bestiary.geometry.mesh_checks import polygon_edges
    from bestiary.geometry.surface.patterns import gray_scott
    from bestiary.geometry.weights import mesh_adjacency

    adjacency = mesh_adjacency(len(mesh.points), polygon_edges(mesh.face_counts, mesh.face_indices))
    return gray_scott(adjacency, len(mesh.points), rng, steps=rd_steps)


def surface_sample(bary: np.ndarray, corners: np.ndarray, attributes: np.ndarray, *,
                   with_field: bool):
    """The SurfaceSample of texels with barycentric weights bary (k, 3) over their
    triangle's corners (k, 3 point indices) of per-point `attributes` (n, m) (bake_looks's
    `attributes`)."""
    from bestiary.geometry.surface.body_frame import FIELDS, Frame
    from bestiary.geometry.surface.patterns import SurfaceSample

    # three gathered rows a texel, weighted and summed (an einsum over (k, 3, m) was 10x
    # slower for the frames' 34 columns)
    at = np.take(attributes, corners[:, 0], axis=0) * bary[:, 0:1]
    at += np.take(attributes, corners[:, 1], axis=0) * bary[:, 1:2]
    at += np.take(attributes, corners[:, 2], axis=0) * bary[:, 2:3]
    normals = at[:, 3:6]
    normals /= np.maximum(np.linalg.norm(normals, axis=1, keepdims=True), 1e-12)
    f, g = 6, 6 + 2 * FIELDS         # the frames' fields, then the blend
    parent = Frame.unpack(at[:, f:f + FIELDS])
    own = Frame.unpack(at[:, f + FIELDS:g])
    blend = np.clip(at[:, g], 0.0, 1.0)
    return SurfaceSample(points=at[:, :3], normals=normals, parent=parent, own=own, blend=blend,
                         field=at[:, -1] if with_field else None)
