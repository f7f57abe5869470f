"""The iris an eyeball shows (pure numpy): a base colour map seen down the eye's gaze, and
the seeded choice of its colour and pupil."""

from __future__ import annotations

import numpy as np

IRIS_COLOURS = {      # sRGB, from photographs of animal eyes
    "amber": (0.80, 0.50, 0.12), "gold": (0.78, 0.64, 0.22), "brown": (0.40, 0.22, 0.09),
    "dark": (0.20, 0.11, 0.05), "green": (0.46, 0.55, 0.20), "blue": (0.52, 0.66, 0.76)}
IRIS_ODDS = {"amber": 0.25, "gold": 0.15, "brown": 0.3, "dark": 0.2, "green": 0.07, "blue": 0.03}
PUPILS = ("round", "slit", "bar")      # bar: the horizontal pupil of goats and sheep
PUPIL_ODDS = (0.6, 0.3, 0.1)
# an insect's or a spider's eye has no iris or pupil: a dark dome of facets (ommatidia)
COMPOUND = "compound"
FACETS_ACROSS = 26     # facets across the eye's front, as on a fly seen at a body's length
COMPOUND_TINT = 0.32   # of the iris colour: compound eyes are dark brown, red-brown or green


def eye_texture(resolution: int, iris: tuple[float, float, float], pupil: str,
                rng: np.random.Generator) -> np.ndarray:
    """(resolution, resolution, 3) sRGB base colour in [0, 1] of the eye's front, seen down
    its gaze with v up: a pupil (round, a vertical slit or a horizontal bar) in an iris with
    radial fibres, darker towards the pupil and ringed at its rim (the limbus)."""
    if pupil not in (*PUPILS, COMPOUND):
        raise ValueError(f"pupil {pupil!r} is not one of {', '.join((*PUPILS, COMPOUND))}")
    texel = 2.0 / resolution
    axis = (np.arange(resolution) + 0.5) * texel - 1.0
    x, y = np.meshgrid(axis, axis[::-1])           # row 0 is the top of the image (v = 1)
    if pupil == COMPOUND:
        return _compound(x, y, iris, texel)
    rho, angle = np.hypot(x, y), np.arctan2(y, x)
    # radial fibres: a few seeded sines around the iris, finer towards the rim
    fibres = np.zeros_like(rho)
    for count, weight in ((17, 0.5), (31, 0.3), (53, 0.2)):
        fibres += weight * np.sin(count * angle + rng.uniform(0, 2 * np.pi)
                                  + 2.0 * np.sin(3 * angle + rng.uniform(0, 2 * np.pi)))
    shade = 0.82 + 0.12 * fibres + 0.25 * _step(rho, 0.32, 0.6, texel)
    colour = np.asarray(iris)[None, None, :] * np.clip(shade, 0.0, 1.2)[..., None]
    limbus = _step(rho, 0.74, 0.84, texel)                 # 0 inside the iris, 1 beyond
    colour = colour * (1.0 - 0.85 * limbus[..., None])
    if pupil == "round":
        inside = 0.3 - rho
    elif pupil == "slit":
        inside = (1.0 - np.hypot(x / 0.1, y / 0.5)) * 0.1
    else:
        inside = (1.0 - np.hypot(x / 0.42, y / 0.13)) * 0.13
    dark = np.clip(0.5 + inside / texel, 0.0, 1.0)        # antialiased over a texel
    colour = colour * (1.0 - dark[..., None]) + 0.02 * dark[..., None]
    return np.clip(colour, 0.0, 1.0).astype(np.float32)


def _compound(x: np.ndarray, y: np.ndarray, tint: tuple[float, float, float],
              texel: float) -> np.ndarray:
    """(h, w, 3) sRGB of a compound eye's front at texture coordinates x, y in [-1, 1]: a
    hexagonal lattice of facets, each a little dome (lighter at its middle), dark seams
    between them, darker towards the rim where the facets turn away; no pupil."""
    spacing = 2.0 / FACETS_ACROSS
    rows = np.sqrt(3.0) * spacing                  # a hexagonal lattice: two offset grids
    nearest = np.full(x.shape, np.inf)
    for dx, dy in ((0.0, 0.0), (0.5 * spacing, 0.5 * rows)):
        gx = (x - dx) - spacing * np.round((x - dx) / spacing)
        gy = (y - dy) - rows * np.round((y - dy) / rows)
        nearest = np.minimum(nearest, np.hypot(gx, gy))
    inradius = 0.5 * spacing                       # a facet's middle to its seam
    dome = np.clip(1.0 - (nearest / inradius) ** 2, 0.0, 1.0)
    seam = _step(nearest, inradius - 1.5 * texel, inradius, texel)
    rho = np.hypot(x, y)
    shade = (0.7 + 0.5 * dome) * (1.0 - 0.55 * seam) * (1.0 - 0.45 * _step(rho, 0.5, 1.0, texel))
    colour = COMPOUND_TINT * np.asarray(tint)[None, None, :] * shade[..., None]
    return np.clip(colour + 0.015, 0.0, 1.0).astype(np.float32)


def choose_iris(name: str, rng: np.random.Generator) -> tuple[float, float, float]:
    """The iris colour `name`, or for "auto" one drawn from IRIS_ODDS."""
    if name == "auto":
        names = list(IRIS_ODDS)
        name = names[int(rng.choice(len(names), p=list(IRIS_ODDS.values())))]
    return IRIS_COLOURS[name]


def choose_pupil(name: str, rng: np.random.Generator) -> str:
    """The pupil shape `name`, or for "auto" one drawn from PUPIL_ODDS."""
    return PUPILS[int(rng.choice(len(PUPILS), p=PUPIL_ODDS))] if name == "auto" else name


def _step(value: np.ndarray, low: float, high: float, texel: float) -> np.ndarray:
    """A smooth 0 -> 1 ramp from `low` to `high` (at least a texel wide)."""
    width = max(high - low, texel)
    t = np.clip((value - low) / width, 0.0, 1.0)
    return t * t * (3.0 - 2.0 * t)
