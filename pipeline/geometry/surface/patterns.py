"""Procedural coats evaluated at 3D surface points in the body frame (no seams across UV
charts), their colours, and Gray-Scott reaction-diffusion on the mesh itself (no pxr, no
images here). The looks' marks are looks.py.

Points are (n, 3) in metres (bind pose) and values in [0, 1]; randomness comes only from
the seeded Generator passed in.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from bestiary.geometry.noise import Noise
from bestiary.geometry.surface.body_frame import Frame
from bestiary.geometry.surface.looks import Marks, leg_share, smooth

PRESETS = ("tiger", "zebra", "leopard", "giraffe", "hippo", "fur", "reptile", "insect",
           "reaction_diffusion")


@dataclass(frozen=True)
class SurfaceSample:
    """Where texels land on the body: points (n, 3) metres, normals (n, 3) unit, the body
    frames there (body_frame.Frame: the parent chain's, the own chain's, and the blend
    between them (n,) in [0, 1]), and a look's own per-vertex field (n,) if it has one."""

    points: np.ndarray
    normals: np.ndarray
    parent: Frame
    own: Frame
    blend: np.ndarray
    field: np.ndarray | None = None

    @property
    def around(self) -> np.ndarray:
        """(n,) cosine of the angle from the back, blended between the frames."""
        return (1 - self.blend) * self.parent.around + self.blend * self.own.around

    @property
    def width(self) -> np.ndarray:
        """(n,) the local width (metres), blended between the frames."""
        return (1 - self.blend) * self.parent.width + self.blend * self.own.width

    def extremity(self) -> np.ndarray:
        """(n,) in [0, 1]: 1 on legs, arms, head and tails, 0 on the trunk and neck."""
        kinds = ("limb", "head", "tail")
        return ((1 - self.blend) * self.parent.is_kind(*kinds)
                + self.blend * self.own.is_kind(*kinds))


MIN_TEXELS = 6.0      # the smallest stripe period or cell a look draws, in map texels
EDGE_TEXELS = 0.75    # the least half-width of a mark's edge, in map texels (Pattern.texel_in)


class Pattern:
    """One look's pattern: its noise tables and cell jitters are drawn once from `rng`, so
    any chunk of samples can be evaluated on its own and they all agree. `body_width`: the
    creature's median local width (metres), the scale of the noises that warp and mottle;
    `size` multiplies every feature's size (texture.pattern_scale); `texel`: the map's
    texel on the skin (metres; 0: unknown), below which no feature shrinks (MIN_TEXELS):
    a thin neck's stripes would otherwise alias to grey."""

    def per_width(self, features: np.ndarray, width: np.ndarray) -> np.ndarray:
        """(n,) stripes per local width: `features` (n,) at pattern_scale 1, fewer where
        their period would be under MIN_TEXELS texels of the map."""
        wanted = features / self.size
        if self.texel <= 0:
            return wanted
        return np.minimum(wanted, width / (MIN_TEXELS * self.texel))

    def __init__(self, preset: str, rng: np.random.Generator, body_width: float,
                 size: float = 1.0, texel: float = 0.0):
        if preset not in PRESETS:
            raise ValueError(f"unknown preset {preset!r} (known: {', '.join(PRESETS)})")
        self.preset, self.body_width, self.size = preset, float(body_width), float(size)
        self.texel = float(texel)
        self.noise = Noise(rng)
        self.grain = Noise(rng)
        self.jitter = rng.random((768, 3)).astype(np.float32)

    def texel_in(self, unit: np.ndarray) -> np.ndarray | float:
        """The map's texel in units of `unit` (n,) metres (a stripe period, a cell): the
        least half-width of a mark's edge, so the edge spans two texels and the charts either
        side of a UV seam, whose texel grids fall differently on the skin, draw it alike
        (a sharper edge read back bilinearly from two grids differs by up to its whole
        contrast). 0 when the texel is unknown."""
        if self.texel <= 0:
            return 0.0
        return EDGE_TEXELS * self.texel / np.maximum(unit, 1e-12)

    def cell_size(self, size: np.ndarray) -> np.ndarray:
        """(n,) the cell (metres) cells() draws for `size` (n,) metres, before its rounding
        to powers of two."""
        return np.maximum(size * self.size, max(MIN_TEXELS * self.texel, 1e-6))

    def cells(self, points: np.ndarray, size: np.ndarray, layer: int
              ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Worley noise whose cell follows `size` (n,) metres: (F1, F2 in cells, the nearest
        feature's random draw in [0, 1]), each (n,). Cells come in powers of two, so a
        feature is never more than 1.4x from the size asked; between two powers the two
        lattices blend over a narrow band. `layer` picks an independent set of features."""
        f1, f2, draw = (np.zeros(len(points)) for _ in range(3))
        for rows, at, weight in self._levels(size):
            g = self._worley(points[rows], 2.0 ** at, at + 40 * layer)
            for out, value in zip((f1, f2, draw), g, strict=True):
                out[rows] += weight * value
        return f1, f2, draw

    def _levels(self, size: np.ndarray):
        """(rows, level (k,), weight (k,)) for the two powers of two either side of each
        sample's cell_size(size) (log2 metres), the upper one blended in over a narrow band;
        rows with no weight at a level are left out of it."""
        level = np.log2(self.cell_size(size))
        low = np.floor(level)
        up = smooth(0.4, 0.6, level - low)
        for step, weight in ((0.0, 1 - up), (1.0, up)):
            rows = np.flatnonzero(weight > 0)
            if len(rows):
                yield rows, low[rows] + step, weight[rows]

    def scaled_fbm(self, noise: Noise, points: np.ndarray, size: np.ndarray, octaves: int
                   ) -> np.ndarray:
        """(n,) fBm of `noise` in [0, 1] whose feature follows `size` (n,) metres (a noise
        unit), as cells' does: in powers of two, the two levels either side blended over a
        narrow band, each level its own offset into the noise (no feature shrinks under
        MIN_TEXELS texels)."""
        out = np.zeros(len(points))
        for rows, at, weight in self._levels(size):
            p = points[rows] / (2.0 ** at)[:, None] + (13.7 * at)[:, None]
            out[rows] += weight * noise.fbm(p, octaves)
        return out

    def _worley(self, points: np.ndarray, cell: np.ndarray, salt: np.ndarray):
        """F1, F2 (in cells) and the nearest feature's draw at points (k, 3), one jittered
        feature per cube of side `cell` (k,), hashed from the cube's integer coordinates."""
        p = (points / cell[:, None]).astype(np.float64)
        base = np.floor(p)
        f = (p - base).astype(np.float32)
        ib = base.astype(np.int64) + (salt.astype(np.int64) * 17)[:, None]
        perm = self.noise.perm
        best1 = np.full(len(p), np.inf, dtype=np.float32)
        best2 = np.full(len(p), np.inf, dtype=np.float32)
        draw = np.zeros(len(p), dtype=np.float32)
        for dx in (-1, 0, 1):
            hx = perm[(ib[:, 0] + dx) & 255]
            for dy in (-1, 0, 1):
                hxy = perm[(hx + ib[:, 1] + dy) & 511]
                for dz in (-1, 0, 1):
                    h = perm[(hxy + ib[:, 2] + dz) & 511]
                    j = self.jitter[h]
                    d = ((dx + j[:, 0] - f[:, 0]) ** 2 + (dy + j[:, 1] - f[:, 1]) ** 2
                         + (dz + j[:, 2] - f[:, 2]) ** 2)
                    closer = d < best1
                    best2 = np.where(closer, best1, np.minimum(best2, d))
                    draw = np.where(closer, self.noise.lattice[h], draw)
                    best1 = np.where(closer, d, best1)
        return np.sqrt(best1).astype(np.float64), np.sqrt(best2).astype(np.float64), draw

    def framed(self, s: SurfaceSample, look, noises: np.ndarray) -> np.ndarray:
        """(n,) look(self, frame, noises) evaluated in the parent frame, the own frame, or
        both blended, as each sample's blend asks; noises (n, m) are the look's noises at
        the samples (looks.stripe_noises), drawn once for both frames."""
        blend = s.blend
        if noises.shape[1] > 1:
            # two stripe layouts half and half wash out into a pale gap where a leg leaves
            # the body: switch from one to the other along a ragged line instead (as a
            # zebra's bands turn at the shoulder), blended over a tenth of the way
            at = np.clip(0.5 + 1.2 * noises[:, 1], 0.15, 0.85)
            blend = smooth(at - 0.1, at + 0.1, blend)
        out = np.zeros(len(blend))
        for frame, weight in ((s.parent, 1 - blend), (s.own, blend)):
            rows = np.flatnonzero(weight > 1e-3)
            if len(rows):
                out[rows] += weight[rows] * look(self, frame.take(rows), noises[rows])
        return out

    def marks(self, s: SurfaceSample) -> Marks:
        """The look's Marks at the samples (see looks.py)."""
        from bestiary.geometry.surface import looks

        n = len(s.points)
        zero = np.zeros(n)
        preset, width = self.preset, s.width
        grain = self.grain.fbm(s.points / self.body_width * 24.0, 2)
        height, rough = None, np.clip(0.55 + 0.25 * grain, 0.05, 1.0)
        light = zero
        if preset == "tiger":
            value = self.framed(s, looks.tiger, looks.stripe_noises(self, s.points, 0.7))
            # white chin, cheeks and throat on the head, below its midline
            light = (1 - s.blend) * s.parent.is_kind("head") + s.blend * s.own.is_kind("head")
            light = light * smooth(0.15, -0.35, s.around)
        elif preset == "zebra":
            value = self.framed(s, looks.zebra, looks.stripe_noises(self, s.points, 1.2))
        elif preset == "leopard":
            value = looks.leopard(self, s, width, s.extremity())
            tail = s.own.is_kind("tail") > 0
            if tail.any():        # rings near the tail's tip
                rings = self.framed(s, looks.leopard_tail_rings, np.zeros((n, 0)))
                value = np.maximum(value, rings)
        elif preset == "giraffe":
            value = looks.giraffe(self, s, width)
        elif preset == "hippo":
            value, crease = looks.hippo(self, s, width)
            value = np.clip(value + 0.6 * crease, 0, 1)
            height = np.clip(0.5 + 0.25 * grain - 0.5 * crease, 0, 1)
            # wet: glossy where the hide is smooth, duller in the creases
            rough = np.clip(0.18 + 0.1 * grain + 0.3 * crease, 0.05, 1.0)
        elif preset == "fur":
            value, strands = looks.fur(self, s)
            height = np.clip(0.5 + 0.6 * (strands - 0.5) + 0.2 * (grain - 0.5), 0, 1)
            rough = np.clip(0.8 + 0.1 * grain, 0.05, 1.0)       # matte: hair, not hide
        elif preset == "reptile":
            value, relief = looks.reptile(self, s, width)
            height = relief
            rough = np.clip(0.5 - 0.15 * relief + 0.1 * grain, 0.05, 1.0)
        elif preset == "insect":
            value, groove = looks.insect(self, s)
            height = np.clip(0.8 - 0.7 * groove + 0.05 * grain, 0, 1)
            rough = np.clip(0.18 + 0.08 * grain + 0.3 * groove, 0.05, 1.0)
        else:
            if s.field is None:
                raise ValueError("reaction_diffusion needs the mesh's vertex field")
            value = smooth(0.2, 0.35, s.field)
        if height is None:
            height = np.clip(0.6 * value + 0.4 * grain, 0, 1)
            rough = np.clip(rough - 0.1 * value, 0.05, 1.0)
        return Marks(value, light, height, rough), grain


def gray_scott(adjacency, n: int, rng: np.random.Generator, *, steps: int = 3000,
               feed: float = 0.037, kill: float = 0.06) -> np.ndarray:
    """(n,) the V concentration of Gray-Scott reaction-diffusion run on the mesh graph
    (row-normalised adjacency (n, n)): spots near feed 0.035 / kill 0.065, stripes and
    labyrinths near 0.037 / 0.06. Seeded by a sprinkle of V."""
    import scipy.sparse

    u = np.ones(n)
    v = np.zeros(n)
    seeds = rng.random(n) < 0.05
    u[seeds], v[seeds] = 0.5, 0.25
    du, dv, dt = 0.16 * 4, 0.08 * 4, 1.0
    csr = scipy.sparse.csr_matrix(adjacency, dtype=np.float64)
    product = _sparse_product(csr)
    lu, lv, uvv, tmp = np.zeros(n), np.zeros(n), np.zeros(n), np.zeros(n)
    for _ in range(steps):
        # the same arithmetic as u += dt * (du * (A u - u) - u v^2 + feed (1 - u)), in place:
        # 3000 steps on a small mesh are bound by Python overhead, not by the maths
        product(u, lu)
        lu -= u
        product(v, lv)
        lv -= v
        np.multiply(u, v, out=uvv)
        uvv *= v
        np.subtract(1.0, u, out=tmp)
        tmp *= feed
        lu *= du
        lu -= uvv
        lu += tmp
        lu *= dt
        np.multiply(v, feed + kill, out=tmp)
        lv *= dv
        lv += uvv
        lv -= tmp
        lv *= dt
        u += lu
        v += lv
    return np.clip(v / max(float(v.max()), 1e-9), 0, 1)


def _sparse_product(csr):
    """out[:] = csr @ x, without SciPy's per-call dispatch (3000 steps of a small mesh spend
    more in dispatch than in the product). Falls back to the public operator when SciPy's
    kernel module moves."""
    try:
        from scipy.sparse._sparsetools import csr_matvec
    except ImportError:   # pragma: no cover - a SciPy without the private kernel
        def product(x, out):
            out[:] = csr @ x
        return product
    rows, cols = csr.shape
    indptr, indices, data = csr.indptr, csr.indices, csr.data

    def product(x, out):
        out.fill(0.0)
        csr_matvec(rows, cols, indptr, indices, data, x, out)
    return product


# Each look's colours within the real animal's, as (hue in turns, saturation, value) ranges
# of sRGB, from the reference descriptions in docs/surface.md. A colour the genome's palette
# leaves out is drawn from these, per look and per creature (palette_for).
ANIMAL_COLOURS = {
    "tiger": {"base": ((0.062, 0.092), (0.70, 0.86), (0.76, 0.92)),      # rufous orange
              "pattern": ((0.02, 0.08), (0.30, 0.60), (0.05, 0.12)),     # black-brown
              "belly": ((0.09, 0.13), (0.03, 0.12), (0.88, 0.97))},      # white, cream
    "zebra": {"base": ((0.10, 0.14), (0.02, 0.08), (0.88, 0.96)),        # off-white
              "pattern": ((0.05, 0.10), (0.10, 0.30), (0.04, 0.09)),     # black
              "belly": ((0.10, 0.14), (0.02, 0.08), (0.88, 0.96))},
    "leopard": {"base": ((0.085, 0.110), (0.55, 0.70), (0.72, 0.86)),    # golden tawny
                "pattern": ((0.05, 0.09), (0.40, 0.70), (0.06, 0.14)),   # black-brown rosettes
                "belly": ((0.10, 0.14), (0.05, 0.15), (0.88, 0.96))},    # cream
    "giraffe": {"base": ((0.10, 0.13), (0.10, 0.22), (0.85, 0.95)),      # the cream network
                "pattern": ((0.04, 0.08), (0.60, 0.80), (0.38, 0.55)),   # chestnut patches
                "belly": ((0.10, 0.13), (0.08, 0.18), (0.85, 0.95))},
    "hippo": {"base": ((0.00, 0.07), (0.12, 0.28), (0.38, 0.52)),        # grey-brown hide
              "pattern": ((0.00, 0.06), (0.12, 0.25), (0.24, 0.34)),     # darker mottles
              "belly": ((0.00, 0.04), (0.18, 0.30), (0.60, 0.72))},      # pinkish underside
    "fur": {"base": ((0.05, 0.11), (0.35, 0.70), (0.28, 0.62)),         # tan to dark brown
            "pattern": ((0.04, 0.09), (0.40, 0.70), (0.08, 0.20)),       # near-black brown
            "belly": ((0.08, 0.12), (0.15, 0.35), (0.66, 0.84))},        # buff underside
    "reptile": {"base": ((0.16, 0.26), (0.35, 0.60), (0.40, 0.58)),      # olive, khaki
                "pattern": ((0.06, 0.12), (0.40, 0.65), (0.14, 0.24)),   # dark brown saddles
                "belly": ((0.12, 0.16), (0.18, 0.35), (0.80, 0.90))},    # pale yellow
    "insect": {"base": ((0.00, 0.10), (0.55, 0.85), (0.16, 0.30)),       # chestnut, black-red
               "pattern": ((0.09, 0.13), (0.75, 0.95), (0.70, 0.85)),    # amber segment rims
               "belly": ((0.05, 0.10), (0.40, 0.60), (0.55, 0.70))},     # lighter underside
}


def palette_for(preset: str, given: dict, rng: np.random.Generator) -> dict:
    """sRGB 0..1 colours {"base", "pattern", "belly"} for one look: the genome's `given`
    ones as they are, the rest drawn from the animal's ranges (ANIMAL_COLOURS). A look with
    no animal (reaction_diffusion) draws an earthy base of one hue, a darker pattern colour
    and a pale belly. For giraffe, `base` is the network between the patches."""
    import colorsys

    ranges = ANIMAL_COLOURS.get(preset)
    if ranges is None:
        hue = float(rng.uniform(0.03, 0.14))
        drawn = {"base": (hue, 0.65, 0.8), "pattern": (hue, 0.5, 0.12), "belly": (hue, 0.15, 0.92)}
    else:
        drawn = {key: tuple(float(rng.uniform(*bounds)) % 1.0 if k == 0 else
                            float(rng.uniform(*bounds)) for k, bounds in enumerate(ranges[key]))
                 for key in ("base", "pattern", "belly")}
    return {key: tuple(given[key]) if key in given else colorsys.hsv_to_rgb(*drawn[key])
            for key in ("base", "pattern", "belly")}


# how strongly each look countershades: (belly colour's share at the belly, back darkening)
COUNTERSHADE = {"zebra": (0.0, 0.0), "tiger": (0.9, 0.22), "giraffe": (0.6, 0.15),
                "insect": (0.85, 0.3), "reptile": (0.85, 0.2), "hippo": (0.85, 0.2),
                "fur": (0.7, 0.3)}
# where the belly colour starts and is whole (`around`), when not (0.05, -0.6): a tiger's
# orange flank reaches low, its strokes ending at their own heights above a white belly
BELLY_LINE = {"tiger": (-0.2, -0.75)}
CLEAN_BELLY = {"tiger": 1.0, "leopard": 0.55, "giraffe": 0.6, "hippo": 0.5, "fur": 0.8,
               "reptile": 0.8, "insect": 1.0, "reaction_diffusion": 0.7, "zebra": 0.0}


def coat(preset: str, marks: Marks, s: SurfaceSample, palette: dict, grain: np.ndarray
         ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Linear RGB colour (n, 3), height (n,) in [0, 1] and roughness (n,) of a look's Marks:
    the base colour, the pattern colour where the value is 1, countershaded (Thayer): the
    belly colour from the lower flank down, over a soft boundary, and a darker back."""
    base = _linear(np.asarray(palette["base"], dtype=np.float64))
    mark = _linear(np.asarray(palette["pattern"], dtype=np.float64))
    belly = _linear(np.asarray(palette["belly"], dtype=np.float64))
    share, dark = COUNTERSHADE.get(preset, (0.85, 0.2))
    around = s.around + 0.15 * (grain - 0.5)              # a soft, slightly ragged boundary
    under = smooth(*BELLY_LINE.get(preset, (0.05, -0.6)), around)
    # a leg is pale on its inner side only near the body: the lower leg and the foot wear
    # the coat all round (seen from the side, the far legs matched the near ones nowhere)
    under = under * (1.0 - leg_share(s) * smooth(0.3, 0.65, s.own.along))
    value = marks.value * (1 - CLEAN_BELLY.get(preset, 0.6) * under)
    colour = base[None] * (1 - value[:, None]) + mark[None] * value[:, None]
    lighter = np.clip(share * under + marks.light, 0, 1)[:, None]
    colour = colour * (1 - lighter) + belly[None] * lighter
    colour *= (1 - dark * smooth(0.2, 0.95, around))[:, None]
    colour *= (0.9 + 0.2 * grain)[:, None]
    return np.clip(colour, 0, 1), marks.height, marks.roughness


def _linear(srgb: np.ndarray) -> np.ndarray:
    return np.where(srgb <= 0.04045, srgb / 12.92, ((srgb + 0.055) / 1.055) ** 2.4)


def to_srgb(linear: np.ndarray) -> np.ndarray:
    linear = np.clip(linear, 0, 1)
    return np.where(linear <= 0.0031308, linear * 12.92, 1.055 * linear ** (1 / 2.4) - 0.055)
