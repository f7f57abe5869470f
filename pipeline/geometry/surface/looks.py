"""Each look's marks, laid out in the body frame (geometry/surface/body_frame.py; no pxr).

A look returns Marks at n surface samples: `value` (n,) in [0, 1], 1 where the pattern
colour shows; `light` (n,), where the belly colour shows besides the countershading (a
tiger's face); `height` (n,) the relief in [0, 1] and `roughness` (n,). Stripes follow the
frame's phase (distance along the chain in local widths), so they run across the chain's
length and bend with it, and their spacing follows the part's width; spots, patches and
scales are cellular noise whose cell follows the local width (Pattern.cells).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


def smooth(a: float, b: float, x: np.ndarray) -> np.ndarray:
    """Hermite step from 0 at a to 1 at b (a > b steps down)."""
    t = np.clip((x - a) / (b - a), 0.0, 1.0)
    return t * t * (3 - 2 * t)


def edge(a: float | np.ndarray, b: float | np.ndarray, x: np.ndarray, soft) -> np.ndarray:
    """smooth(a, b, x) widened about its middle to a half-width of at least `soft` (the
    pattern's texel in x's units, Pattern.texel_in): marks whose edges would be sharper than
    two texels of the map keep two."""
    middle = 0.5 * (a + b)
    half = np.maximum(0.5 * np.abs(np.asarray(b) - a), soft) * np.sign(np.asarray(b) - a)
    return smooth(middle - half, middle + half, x)


@dataclass
class Marks:
    value: np.ndarray
    light: np.ndarray
    height: np.ndarray
    roughness: np.ndarray


# stripes per local width along each kind of chain: trunk, neck, head, tail, limb
TIGER_STRIPES = (3.2, 2.6, 3.0, 2.2, 2.2)
ZEBRA_BANDS = (1.9, 2.2, 3.2, 2.4, 2.3)


def _per_kind(frame, values) -> np.ndarray:
    return frame.kind @ np.asarray(values, dtype=np.float64)


def _stripe_distance(x: np.ndarray, pattern, fork: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(distance to the nearest stripe's centre line in periods (n,), that stripe's random
    draw in [0, 1] (n,)). Where `fork` (n,) > 0 a stripe splits into two prongs that far
    apart (in periods), so it reads as a Y."""
    index = np.floor(x + 0.5)
    draw = pattern.noise.lattice[(index.astype(np.int64) * 7 + 3) % 768]
    offset = x - index
    prong = np.where(draw > 0.45, fork, 0.0)
    return np.minimum(np.abs(offset - prong), np.abs(offset + prong)), draw


def cap_fade(frame) -> np.ndarray:
    """(n,) 1 along a trunk or a head, falling to 0 over its domed ends (Frame.beyond): marks
    laid across a chain close into concentric rings there, a bullseye seen from behind or
    from above (an abdomen's tip, a rump, the back of a skull)."""
    return 1.0 - frame.is_kind("trunk", "head") * smooth(0.2, 0.7, frame.past_ends())


def sample_cap_fade(s) -> np.ndarray:
    """cap_fade of a SurfaceSample, blended between its frames."""
    return (1 - s.blend) * cap_fade(s.parent) + s.blend * cap_fade(s.own)


def stripe_noises(pattern, points: np.ndarray, frequency: float) -> np.ndarray:
    """(n, 3) what a framed look reads at its samples besides the frame, drawn once however
    many frames a sample is evaluated in: a warp of the stripes' phase (fBm about
    `frequency` per body width), a jitter of the angle round the body, and the body's side
    (+1 left, -1 right of the midline plane x = 0, where the creature faces +z)."""
    p = points / pattern.body_width
    return np.stack([pattern.noise.fbm(p * frequency, 2) - 0.5,
                     pattern.grain.value(p * 2.0) - 0.5,
                     np.where(points[:, 0] < 0.0, -1.0, 1.0)], axis=1)


STROKE_JITTER = 0.32   # a tiger stroke's place off the even spacing, in periods (+-half)
STROKE_TILT = 0.45     # how far a stroke leans along the body from back to belly (periods)
STROKE_WAVE = 0.07     # and how far it wavers on the way down (periods)
STROKE_SPINE = 0.3     # how far its left and right halves end apart over the spine (periods)


def _strokes(x: np.ndarray, around: np.ndarray, pattern, fork: np.ndarray,
             side: np.ndarray | float = 1.0) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(distance to the nearest stroke's centre line in periods (n,), its random draw and a
    second one, each (n,) in [0, 1]) for strokes that are not a barcode: each sits off the
    even spacing by its own jitter, leans its own way down the flank (`around` from 1 on
    the back) and wavers as it goes, so neighbours close up, pair and part as a real
    tiger's do; over the spine the left and right halves of a stroke (`side` (n,) +-1) end
    apart (STROKE_SPINE), so they zigzag there rather than close into a hoop. Where `fork`
    (n,) > 0 a stroke splits into two prongs that far apart."""
    base = np.floor(x + 0.5)
    # within a stroke's cell, in float32 (a few thousandths of a period is plenty, and the
    # three strokes tried a sample are the look's bulk)
    local = (x - base).astype(np.float32)
    cell = base.astype(np.int64)
    table = _stroke_table(pattern)
    # the per-sample parts of every stroke's offset, once for the three strokes tried
    spin = (2 * np.pi * 1.4 * around).astype(np.float32)
    sin_a, cos_a = np.sin(spin), np.cos(spin)
    lean_at = (STROKE_TILT * (1.0 - around)).astype(np.float32)
    spine_at = (STROKE_SPINE * smooth(0.55, 0.95, around)).astype(np.float32)
    right = np.asarray(side) < 0
    best = np.full(len(x), np.inf, dtype=np.float32)
    draw = np.zeros(len(x), dtype=np.float32)
    other = np.zeros(len(x), dtype=np.float32)
    for step in (-1, 0, 1):
        row = table[(cell + step) % 768]    # (n, 8): one gather for the stroke's draws
        halves = np.where(right, row[:, 7], row[:, 6])
        centre = (np.float32(step) + STROKE_JITTER * row[:, 5] + lean_at * row[:, 2]
                  + STROKE_WAVE * (sin_a * row[:, 3] + cos_a * row[:, 4])
                  + spine_at * halves)
        offset = local - centre
        prong = np.where(row[:, 0] > 0.45, fork, 0.0)
        distance = np.minimum(np.abs(offset - prong), np.abs(offset + prong))
        closer = distance < best
        best = np.where(closer, distance, best)
        draw = np.where(closer, row[:, 0], draw)
        other = np.where(closer, row[:, 1], other)
    return best.astype(np.float64), draw.astype(np.float64), other.astype(np.float64)


def _stroke_table(pattern) -> np.ndarray:
    """(768, 8) each stroke's draws by its index mod 768: two draws, its lean, the cosine
    and sine of its wave's phase, its jitter and its left and right halves' ends over the
    spine (each centred on 0 but the draws), from the pattern's lattice (made once)."""
    table = getattr(pattern, "_strokes", None)
    if table is None:
        i = np.arange(768)
        lattice = pattern.noise.lattice.astype(np.float64)
        wave = 2 * np.pi * lattice[(i * 3 + 4) % 768]
        table = np.stack([lattice[(i * 7 + 3) % 768], lattice[(i * 13 + 5) % 768],
                          lattice[(i * 5 + 2) % 768] - 0.5, np.cos(wave), np.sin(wave),
                          lattice[(i * 17 + 9) % 768] - 0.5, lattice[(i * 19) % 768] - 0.5,
                          lattice[(i * 19 + 1) % 768] - 0.5], axis=1).astype(np.float32)
        pattern._strokes = table
    return table


def tiger(pattern, frame, noises) -> np.ndarray:
    """Tapering, forking strokes, unevenly spaced, leaning and wavering (_strokes): broad
    over the back, each narrowing to a point down the flank (where it may fork), none on
    the belly; partial bands on the outer legs, rings that close towards the tail's tip,
    which is black."""
    f = pattern.per_width(_per_kind(frame, TIGER_STRIPES), frame.width)
    x = f * frame.phase + 0.6 * noises[:, 0]
    around = frame.around + 0.3 * noises[:, 1]
    fork = 0.14 * smooth(0.15, -0.35, around)
    side = noises[:, 2] if noises.shape[1] > 2 else 1.0
    distance, draw, second = _strokes(x, around, pattern, fork, side)
    # each stroke reaches its own way down the flank, then tapers to a point
    reach = -0.25 - 0.55 * draw
    taper = smooth(reach, 0.75, around) ** 0.8
    limb = frame.is_kind("limb")
    tail = frame.is_kind("tail")
    head = frame.is_kind("head")
    # and narrows over the spine too, where the two halves meet (both ends taper)
    half = (0.18 + 0.14 * second) * taper * (1.0 - 0.45 * smooth(0.82, 0.99, around))
    # a leg's stripes are thinner bars on its outer face only, fading before the foot (full
    # rings round it read as a barber's pole: all three reviews)
    half = np.where(limb > 0.5, 0.14 * smooth(-0.05, 0.55, around) *
                    smooth(0.85, 0.6, frame.along), half)
    ring = smooth(0.35, 0.7, frame.along) * tail
    half = half * (1 - ring) + 0.22 * ring
    # on the head: stripes over the brow and cheeks, none on the muzzle (rings there read
    # as a bullseye seen from the front)
    half = half * (1 - head) + head * 0.12 * smooth(0.0, 0.7, around) * \
        smooth(0.85, 0.6, frame.along)
    half = half * np.where(fork > 0.02, 0.75, 1.0)
    # a stroke thinner than a texel would break into dots (a leg's stripes narrowing to
    # its foot, a taper's tip): it is drawn 1.5 texels wide, so every texel grid hits it,
    # and fades instead
    thinnest = _thinnest_half(pattern, f, frame.width)
    drawn = np.maximum(half, thinnest)
    value = _stripe(distance, drawn, 0.03, pattern.texel_in(frame.width / f)) * \
        np.clip(half / thinnest, 0, 1) * cap_fade(frame)
    return np.maximum(value, tail * smooth(0.9, 0.96, frame.along))


def _stripe(distance: np.ndarray, half, sharp: float, soft) -> np.ndarray:
    """(n,) in [0, 1]: 1 within `half` (periods) of a stripe's centre line, its edge
    `sharp` either side, widened to `soft` (Pattern.texel_in: a texel and a half at the
    least) and grown outwards by half the widening, so a thin stroke keeps its core."""
    grow = 0.5 * np.maximum(soft - sharp, 0.0)
    return edge(half + sharp + grow, half - sharp + grow, distance, soft)


def leg_share(s) -> np.ndarray:
    """(n,) how much a SurfaceSample lies on a leg (its own frame's, blended in)."""
    return s.blend * s.own.is_kind("limb")


def _thinnest_half(pattern, per_width: np.ndarray, width: np.ndarray) -> np.ndarray:
    """(n,) 0.75 texels of the map (the half width of a 1.5-texel stroke), in stripe
    periods (per_width (n,) stripes a local width (n,) metres); 1e-6 when the texel is
    unknown."""
    if pattern.texel <= 0:
        return np.full(len(width), 1e-6)
    return np.maximum(0.75 * pattern.texel * per_width / np.maximum(width, 1e-9), 1e-6)


def zebra(pattern, frame, noises) -> np.ndarray:
    """Bands of even width across the body that widen and turn diagonal on the haunch,
    horizontal bands (rings) on the legs, all meeting along the belly."""
    f = pattern.per_width(_per_kind(frame, ZEBRA_BANDS), frame.width)
    trunk = frame.is_kind("trunk")
    # on the haunch (the trunk's first widths from the pelvis) the bands are up to twice as
    # wide: the phase runs slower there, and tilts with the height around the body
    phi0, slow = 1.4, 0.5
    rump = np.exp(-np.maximum(frame.phase, 0.0) / phi0)
    phase = frame.phase - trunk * slow * phi0 * (1 - rump)
    tilt = trunk * 0.45 * frame.around * rump
    x = f * phase + tilt + 0.22 * noises[:, 0]
    distance, _ = _stripe_distance(x, pattern, np.zeros(len(x)))
    bands = _stripe(distance, 0.24, 0.025, pattern.texel_in(frame.width / f)) * cap_fade(frame)
    # a black muzzle, not rings round the snout's tip
    muzzle = frame.is_kind("head") * smooth(0.72, 0.85, frame.along)
    return np.maximum(bands, muzzle)


def leopard_tail_rings(pattern, frame, noises) -> np.ndarray:
    """(n,) a leopard's rings near its tail's tip (0 elsewhere)."""
    tail = frame.is_kind("tail") * smooth(0.6, 0.75, frame.along)
    x = pattern.per_width(np.full(len(frame.phase), 2.0), frame.width) * frame.phase
    distance, _ = _stripe_distance(x, pattern, np.zeros(len(x)))
    return tail * smooth(0.2, 0.15, distance)


def leopard(pattern, s, width, extremity) -> np.ndarray:
    """Dense rosettes (rings broken into three to five spots round a centre a little darker
    than the coat) on the trunk and neck, solid spots on the legs, head and lower flanks."""
    f1, _, _ = pattern.cells(s.points, 0.42 * width, 0)
    cell = pattern.cell_size(0.42 * width)
    soft = pattern.texel_in(cell)
    p = s.points / pattern.body_width
    f1 = f1 + 0.15 * (pattern.noise.fbm(p * 6.0, 2) - 0.5)
    ring = edge(0.20, 0.27, f1, soft) * (1 - edge(0.38, 0.46, f1, soft))
    # the ring broken into three to five spots: gaps a quarter of a cell apart (value noise
    # changes up to twice a unit, hence the half-unit texel)
    gaps = pattern.scaled_fbm(pattern.grain, s.points, 0.25 * cell / pattern.size, 1)
    broken = edge(0.38, 0.52, gaps, pattern.texel_in(0.125 * cell))
    centre = 0.22 * (1 - edge(0.18, 0.24, f1, soft))
    rosettes = np.clip(ring * broken + centre, 0, 1)
    solid = np.clip(extremity + smooth(-0.25, -0.6, s.around), 0, 1)
    if not solid.any():
        return rosettes
    # small, dense spots (a real leopard's legs and face are thick with them; at the
    # rosettes' cell and F1 under 0.3 they took 0.14 of the skin, sparse beside them)
    g1, _, _ = pattern.cells(s.points, 0.2 * width, 1)
    g1 = g1 + 0.12 * (pattern.noise.fbm(p * 9.0, 2) - 0.5)
    spots = 1 - edge(0.33, 0.41, g1, pattern.texel_in(pattern.cell_size(0.2 * width)))
    blend = smooth(0.3, 0.7, solid)
    return rosettes * (1 - blend) + spots * blend


def giraffe(pattern, s, width) -> np.ndarray:
    """Polygonal patches in a pale network (Worley F2 - F1), smaller where the body is
    narrower (legs, head, neck)."""
    f1, f2, _ = pattern.cells(s.points, 0.75 * width, 0)
    web = f2 - f1 + 0.08 * (pattern.noise.fbm(s.points / pattern.body_width * 4.0, 2) - 0.5)
    # the patches shrink and part down the flank (no waterline where the belly starts)
    web = web - 0.22 * smooth(0.35, -0.75, s.around)
    # 1 in the patches, 0 on the pale web (F2 - F1 changes up to twice as fast as a
    # distance, both moving opposite ways: its edge spans a texel and a half at the least)
    return edge(0.05, 0.11, web, pattern.texel_in(pattern.cell_size(0.75 * width)))


def fur(pattern, s) -> tuple[np.ndarray, np.ndarray]:
    """(marks (n,), strands (n,)): a plain coat (a dog's, a bear's): soft darker patches over
    the body, legs, tail and head a shade darker than the trunk, and fine strands in the
    relief (no stripes or spots: the countershading and the dark back do the rest)."""
    p = s.points / pattern.body_width
    # a gentle, broad unevenness (stronger blotches read as a hyena's spots or bands)
    patches = 0.18 * smooth(0.35, 0.85, pattern.noise.fbm(p * 0.8, 3))
    marks = np.clip(patches + 0.25 * s.extremity(), 0.0, 1.0)
    strands = pattern.grain.fbm(p * 40.0, 2)
    return marks, strands


def hippo(pattern, s, width) -> tuple[np.ndarray, np.ndarray]:
    """(mottles (n,), creases (n,)): soft darker blotches over the hide, sized to the part
    they lie on (a leg's smaller than the trunk's), and parallel creases where limbs and
    necks bend."""
    p = s.points / pattern.body_width
    # soft, low tonal changes (hard-edged blotches read as a cow's or camouflage)
    # (the fine grain at the body's own scale; the blotches, which read, at the part's)
    mottle = 0.35 * pattern.noise.fbm(p * 3.0, 2) + \
        0.45 * smooth(0.38, 0.75, pattern.scaled_fbm(pattern.noise, s.points, width / 1.2, 2))
    joint = (1 - s.blend) * s.parent.joint + s.blend * s.own.joint
    bends = 1 - s.own.is_kind("trunk", "head") * (1 - s.blend)
    lines = 0.5 + 0.5 * np.cos(2 * np.pi * joint / 0.11 +
                               2.0 * pattern.grain.value(p * 4.0))
    crease = bends * smooth(0.45, 0.15, joint) * smooth(0.75, 0.95, lines) * sample_cap_fade(s)
    return mottle, crease


def reptile(pattern, s, width) -> tuple[np.ndarray, np.ndarray]:
    """(marks (n,), relief (n,)): scales sized to the part, larger on the back and finer on
    the belly and head, with dark saddles across the back and a few dark scales."""
    size = 0.22 * width * (1.0 + 0.35 * s.around)
    f1, f2, draw = pattern.cells(s.points, size, 0)
    groove = smooth(0.0, 0.2, f2 - f1)
    dome = np.clip(1.0 - 0.8 * f1, 0, 1)
    relief = groove * (0.4 + 0.6 * dome)
    phase = (1 - s.blend) * s.parent.phase + s.blend * s.own.phase
    saddles = 0.5 + 0.5 * np.sin(2 * np.pi * (0.45 / pattern.size * phase +
                                              0.3 * pattern.noise.fbm(s.points /
                                                                      pattern.body_width, 2)))
    # saddles across the back, not rings down the legs
    bands = (smooth(0.55, 0.75, saddles) * smooth(-0.2, 0.3, s.around) * sample_cap_fade(s)
             * (1 - 0.85 * leg_share(s)))
    marks = np.clip(0.85 * bands + 0.35 * (draw > 0.8), 0, 1) * (0.35 + 0.65 * groove)
    return marks, relief


def insect(pattern, s) -> tuple[np.ndarray, np.ndarray]:
    """(marks (n,), grooves (n,)): chitin plates, a pale rim at the back of each segment
    (a band every so many widths along the chain) and a dark groove between segments; a
    leg is one colour, grooved only at its joints (rings all down it read as a barber's
    pole)."""
    phase = (1 - s.blend) * s.parent.phase + s.blend * s.own.phase
    x = 1.1 / pattern.size * phase
    frac = x - np.floor(x)
    fade = sample_cap_fade(s)
    leg = leg_share(s)
    rim = smooth(0.62, 0.7, frac) * smooth(0.95, 0.88, frac) * fade * (1 - leg)
    groove = smooth(0.05, 0.0, np.minimum(frac, 1 - frac) / 1.0) * fade * (1 - leg)
    groove = np.maximum(groove, leg * smooth(0.25, 0.05, s.own.joint))
    return rim, groove
