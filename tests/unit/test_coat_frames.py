"""The body frame's phase across bent joints, and the coat measures' gradients on stripes
only a few texels apart (issue 43: stripes across a leg's length)."""

from types import SimpleNamespace

import numpy as np

from bestiary.geometry.surface.body_frame import body_frames
from bestiary.geometry.surface.coat_measures import gradients


def _bent_leg(bend_degrees: float):
    """A trunk joint and a leg of two 0.4 m bones, the knee bent by `bend_degrees` in the
    y-z plane; radii 0.1 m (trunk) and 0.05 m (leg)."""
    bend = np.radians(bend_degrees)
    hip = np.array([0.0, 1.0, 0.0])
    knee = hip + [0.0, -0.4, 0.0]
    ankle = knee + 0.4 * np.array([0.0, -np.cos(bend), np.sin(bend)])
    return SimpleNamespace(positions=np.array([[0.0, 1.2, 0.0], hip, knee, ankle]),
                           parents=np.array([-1, 0, 1, 2]),
                           roles=(("spine",), ("leg",), ("leg",), ("foot",)),
                           radii=np.array([0.1, 0.05, 0.05, 0.05]))


def test_when_a_knee_bends_then_the_phase_round_its_outer_side_has_no_jump():
    """Round the outside of a knee bent 70 degrees, the skin switches from the thigh's
    bone to the shin's at the bisecting plane; their phases there differed by about
    2 sin(35 deg) = 1.15 widths, which broke a leg's stripes into chevrons."""
    skeleton = _bent_leg(70.0)
    knee = skeleton.positions[2]
    # an arc 0.05 m from the knee round its outer (back, -z) side, from square to the thigh
    # (and a little above) to square to the shin (and a little below)
    angles = np.radians(np.linspace(20.0, -90.0, 400))
    points = knee + 0.05 * np.stack([np.zeros_like(angles), np.sin(angles),
                                     -np.cos(angles)], 1)
    own = body_frames(points, skeleton).own
    steps = np.abs(np.diff(own.phase))
    assert own.phase[-1] > own.phase[0]
    assert steps.max() < 0.05, f"a jump of {steps.max():.2f} widths in the phase"


def _flat_grid(res: int, cell: int, *, alternate: bool = False):
    """A flat sheet of triangles over a res x res texel map, a texel 1 cm, faces `cell`
    texels across (`alternate`: the quads' diagonals alternate, so no one triangle shape
    dominates): points (n, 3), triangles (t, 3), uvs in texels (n, 2)."""
    ticks = np.arange(0, res + 1, cell, dtype=np.float64)
    gx, gy = np.meshgrid(ticks, ticks)
    uv_px = np.stack([gx.ravel(), gy.ravel()], 1)
    n = len(ticks)
    quads = np.array([[r * n + c, r * n + c + 1, (r + 1) * n + c + 1, (r + 1) * n + c]
                      for r in range(n - 1) for c in range(n - 1)])
    flip = ((np.arange(len(quads)) % 2).astype(bool) if alternate
            else np.ones(len(quads), bool))[:, None]
    tris = np.concatenate([np.where(flip, quads[:, [0, 1, 2]], quads[:, [0, 1, 3]]),
                           np.where(flip, quads[:, [0, 2, 3]], quads[:, [1, 2, 3]])])
    points = np.concatenate([uv_px * 0.01, np.zeros((len(uv_px), 1))], 1)
    return points, tris, uv_px


def test_when_stripes_are_six_texels_apart_then_each_faces_gradient_reads_them_across():
    """Stripes of a 6-texel period at 29 degrees to the texel grid, over faces 12 texels
    across (a thin leg on a many-limbed plan's atlas): lookups 2 texels from a face's
    centre span more than half a period, and their plane tilts off the stripes' normal by
    19 degrees (the median face); the measure's gradients must lie along it."""
    res, period, cell, theta = 256, 6.0, 12, 0.5
    points, tris, uv_px = _flat_grid(res, cell, alternate=True)
    col, row = np.meshgrid(np.arange(res) + 0.5, np.arange(res) + 0.5)
    across = np.array([np.cos(theta), np.sin(theta)])                # in texels, v up
    luma = 0.5 + 0.4 * np.cos(2 * np.pi * (col * across[0] + (res - row) * across[1]) / period)
    image = np.repeat(luma[:, :, None], 3, axis=2)
    g = gradients(points, tris, uv_px / res, tris, image)[:, :2]
    size = np.linalg.norm(g, axis=1)
    strong = g[size >= np.median(size)]
    off = np.degrees(np.arccos(np.clip(np.abs(strong @ across) / np.linalg.norm(strong, axis=1),
                                       0, 1)))
    assert np.median(off) < 8.0, f"median face {np.median(off):.1f} deg off the stripes' normal"


def test_when_a_tiger_leg_stripe_narrows_under_a_texel_then_it_fades_not_breaks_into_dots():
    """Towards the foot a leg's stripes narrow to nothing; narrower than a texel, whether a
    stroke showed at all depended on where the texel centres fell (rows of dots). Read a
    texel apart across the strokes, every grid offset must see about the same peak."""
    from bestiary.geometry.surface.body_frame import KINDS, Frame
    from bestiary.geometry.surface.looks import tiger
    from bestiary.geometry.surface.patterns import Pattern

    width, texel = 0.1, 0.01       # a 10 cm leg, a 1 cm texel: stripes at the 6-texel floor
    pattern = Pattern("tiger", np.random.default_rng(3), 0.2, texel=texel)
    peaks = []
    for offset in np.linspace(0.0, 1.0, 8, endpoint=False):
        s = (np.arange(400) + offset) * texel          # metres along the leg
        n = len(s)
        kind = np.zeros((n, len(KINDS)))
        kind[:, KINDS.index("limb")] = 1.0
        frame = Frame(phase=s / width, around=np.full(n, 0.5), width=np.full(n, width),
                      along=np.full(n, 0.75), joint=np.full(n, 1.0), kind=kind)
        peaks.append(tiger(pattern, frame, np.zeros((n, 2))).max())
    assert max(peaks) > 0.05, "the strokes vanished"
    assert max(peaks) - min(peaks) < 0.25 * max(peaks), f"peaks {np.round(peaks, 2)}"


def test_when_stripes_of_a_known_period_are_sized_then_the_feature_is_half_a_period():
    """The feature size is a mark's or a gap's width (half a period), whatever share of the
    coat the marks take: thin tiger strokes and even zebra bands of one period read alike
    (the measure before, twice the luminance's spread over its gradient, read a 20 % duty
    as 0.8 of a 50 % one). Stripes 8, 16 and 32 texels a period, at 29 degrees to the grid,
    with one-texel soft edges."""
    from bestiary.geometry.surface.body_frame import KINDS
    from bestiary.geometry.surface.coat_measures import feature_sizes

    res, cell, theta = 256, 8, 0.5
    points, tris, uv_px = _flat_grid(res, cell)
    uv = uv_px / res
    col, row = np.meshgrid(np.arange(res) + 0.5, np.arange(res) + 0.5)
    across = col * np.cos(theta) + (res - row) * np.sin(theta)
    n = len(points)
    kind = np.zeros((n, len(KINDS)))
    kind[:, 0] = 1.0
    frame = SimpleNamespace(around=np.full(n, 0.5), width=np.full(n, 0.1),
                            along=np.full(n, 0.5), kind=kind, tangent=np.tile([1.0, 0, 0], (n, 1)))
    frames = SimpleNamespace(blend=np.zeros(n), parent=frame, own=frame, chain=np.zeros(n, int))
    for period in (8.0, 16.0, 32.0):
        for duty in (0.2, 0.5):
            phase = (across / period) % 1.0
            edge = np.minimum(phase, 1.0 - phase) * period      # texels from a stripe's centre
            mark = np.clip(duty * period / 2 + 0.5 - edge, 0.0, 1.0)
            image = np.repeat((0.8 - 0.7 * mark)[:, :, None], 3, axis=2)
            size = feature_sizes(points, tris, uv, tris, image, frames)
            half_period = period / 2 * 0.01 / 0.1               # in widths
            got = size["feature_over_width_median"]
            assert abs(got / half_period - 1) < 0.15, (period, duty, got, half_period)


def _sheet_atlas(res: int, charts: list[tuple[int, int, int]], quads: int, texels: float,
                 rng):
    """A flat 1 m sheet of quads x quads quads, cut into square charts (row, col, size in
    quads), each packed into a res^2 atlas at a random sub-texel offset and a random
    quarter turn, a quad `texels` texels across: (triangles, uv values, uv indices, the
    face's chart (t,), a bake(f) that paints f(points (k, 2) metres) into every chart and
    its 2-texel gutter exactly)."""
    t = np.linspace(0.0, 1.0, quads + 1)
    gx, gy = np.meshgrid(t, t)
    points = np.stack([gx.ravel(), gy.ravel()], 1)
    texel = 1.0 / (quads * texels)
    tris, index, values, label, placed = [], [], [], [], []
    x0 = y0 = 3.0
    row_height = 0.0
    for k, (r0, c0, size) in enumerate(charts):
        w = size * texels
        if x0 + w + 3 > res:
            x0, y0, row_height = 3.0, y0 + row_height + 5, 0.0
        ox, oy, turn = x0 + rng.random(), y0 + rng.random(), int(rng.integers(4))
        x0, row_height = x0 + w + 5, max(row_height, w)
        local = {}
        for r in range(r0, r0 + size + 1):
            for c in range(c0, c0 + size + 1):
                d = (points[r * (quads + 1) + c] - [c0 / quads, r0 / quads]) / texel
                for _ in range(turn):
                    d = np.array([w - d[1], d[0]])
                local[r, c] = len(values)
                values.append([(ox + d[0]) / res, (oy + d[1]) / res])
        for r in range(r0, r0 + size):
            for c in range(c0, c0 + size):
                v = [r * (quads + 1) + c, r * (quads + 1) + c + 1,
                     (r + 1) * (quads + 1) + c + 1, (r + 1) * (quads + 1) + c]
                u = [local[r, c], local[r, c + 1], local[r + 1, c + 1], local[r + 1, c]]
                for a, b, c_ in ((0, 1, 2), (0, 2, 3)) if (r + c) % 2 else ((0, 1, 3), (1, 2, 3)):
                    tris.append([v[a], v[b], v[c_]])
                    index.append([u[a], u[b], u[c_]])
                    label.append(k)
        placed.append((ox, oy, turn, w, c0 / quads, r0 / quads))
    col, row = np.meshgrid(np.arange(res) + 0.5, np.arange(res) + 0.5)
    u_px, v_px = col, res - row

    def bake(f):
        image = np.full((res, res), 0.5)
        for ox, oy, turn, w, sx, sy in placed:
            inside = (u_px > ox - 2) & (u_px < ox + w + 2) & (v_px > oy - 2) & (v_px < oy + w + 2)
            d = np.stack([u_px[inside] - ox, v_px[inside] - oy], 1)
            for _ in range(turn):
                d = np.stack([d[:, 1], w - d[:, 0]], 1)
            image[inside] = f(d * texel + [sx, sy])
        return np.repeat(image[:, :, None], 3, axis=2)

    return np.array(tris), np.array(values), np.array(index), np.array(label), bake


def test_the_seam_measure_compares_like_parts_with_like():
    """A seam-free bake (every chart painted from the sheet's own points) where the left
    half carries dense marks on small charts and the right half is plain on big ones: its
    seams lie mostly where the marks are, so the pooled ratio reads them as a seam defect;
    compared part by part (the seam edges' jumps over the same parts' interior edges') it
    reads about 1, and the charts agree on the seams themselves."""
    from bestiary.geometry.surface.coat_measures import seam_ratio
    from bestiary.geometry.surface.looks import smooth

    quads, texels = 32, 6.0
    charts = [(r, c, 2) for r in range(0, quads, 2) for c in range(0, quads // 2, 2)]
    charts += [(r, c, 8) for r in range(0, quads, 8) for c in range(quads // 2, quads, 8)]
    tris, values, index, chart, bake = _sheet_atlas(1024, charts, quads, texels,
                                                    np.random.default_rng(2))
    texel = 1.0 / (quads * texels)
    k = 2 * np.pi / (9 * texel)

    def marks(p):
        waves = np.sin(k * (0.8 * p[:, 0] + 0.6 * p[:, 1])) + np.sin(k * 1.1 * p[:, 1])
        return 0.1 + 0.8 * smooth(0.0, 2.0, waves) * smooth(0.52, 0.48, p[:, 0])

    half = (chart >= sum(1 for c in charts if c[2] == 2)).astype(int)    # 0 left, 1 right
    found = seam_ratio(tris, values, index, bake(marks), half)
    assert found["seam_disagree_share"] < 0.01
    assert found["seam_ratio"] > 1.3, found
    assert 0.75 < found["seam_ratio_by_part"] < 1.15, found
