"""The looks' marks on straight, known parts (issue 43): tiger strokes that are not a
barcode, hippo mottles sized to the part, leopard legs thick with spots, and cellular edges
that span two texels, so the charts either side of a UV seam draw them alike."""

import numpy as np

from bestiary.geometry.surface.body_frame import KINDS, Frame
from bestiary.geometry.surface.patterns import EDGE_TEXELS, Pattern, SurfaceSample


def _frame(n: int, kind: str, *, phase=None, around=0.5, width=0.1) -> Frame:
    one_hot = np.zeros((n, len(KINDS)))
    one_hot[:, KINDS.index(kind)] = 1.0
    return Frame(phase=np.zeros(n) if phase is None else phase, around=np.full(n, around),
                 width=np.full(n, width), along=np.full(n, 0.5), joint=np.full(n, 1.0),
                 kind=one_hot)


def _line(n: int, length: float) -> np.ndarray:
    """(n, 3) points along x, off the noise lattice's integer planes."""
    return np.column_stack([np.linspace(0.0, length, n), np.full(n, 0.013), np.full(n, 0.071)])


def _sample(points: np.ndarray, kind: str, width: float) -> SurfaceSample:
    frame = _frame(len(points), kind, width=width)
    normals = np.tile([0.0, 1.0, 0.0], (len(points), 1))
    return SurfaceSample(points, normals, frame, frame, np.ones(len(points)))


def _stroke_centres(value: np.ndarray, x: np.ndarray) -> np.ndarray:
    """The middles of the runs where value > 0.5."""
    inside = np.concatenate([[False], value > 0.5, [False]]).astype(int)
    starts = np.flatnonzero(np.diff(inside) == 1)
    ends = np.flatnonzero(np.diff(inside) == -1) - 1
    return 0.5 * (x[starts] + x[ends])


def test_tiger_strokes_are_unevenly_spaced_and_each_leans_its_own_way():
    """Evenly spaced upright strokes read as a barcode (the art director's word): the gaps
    between neighbours must vary, and a stroke's place must shift down the flank by its own
    amount. Before, with the warp's noise held at zero, the gaps were all one period and
    no stroke moved between the back and the flank."""
    from bestiary.geometry.surface.looks import TIGER_STRIPES, tiger

    pattern = Pattern("tiger", np.random.default_rng(5), 0.2)
    phase = np.linspace(0.0, 30.0, 30000)           # 30 widths of trunk: about 96 strokes
    centres = {}
    for around in (0.7, 0.4):
        value = tiger(pattern, _frame(len(phase), "trunk", phase=phase, around=around),
                      np.zeros((len(phase), 2)))
        centres[around] = _stroke_centres(value, phase * TIGER_STRIPES[0])   # in periods
    gaps = np.diff(centres[0.7])
    assert len(gaps) > 80
    assert gaps.std() / gaps.mean() > 0.12, f"gaps vary by {gaps.std() / gaps.mean():.3f}"
    high, low = centres[0.7], centres[0.4]
    nearest = low[np.abs(low[None, :] - high[:, None]).argmin(axis=1)]
    shift = nearest - high
    near = np.abs(shift) < 0.5           # the same stroke (a few close pairs merge)
    assert near.mean() > 0.9
    assert shift[near].std() > 0.03, f"strokes shift alike down the flank ({shift.std():.3f})"


def test_hippo_mottles_are_sized_to_the_part_they_lie_on():
    """A leg a quarter the trunk's width carries mottles about a quarter the size (their
    luminance changes about four times as fast along it); they were one size per body."""
    from bestiary.geometry.surface.looks import hippo

    pattern = Pattern("hippo", np.random.default_rng(6), 0.2)
    points = _line(40000, 8.0)
    slopes = []
    for width in (0.2, 0.05):
        mottle, _ = hippo(pattern, _sample(points, "limb", width), np.full(len(points), width))
        slopes.append(np.abs(np.diff(mottle)).mean())
    assert 2.5 < slopes[1] / slopes[0] < 6.0, slopes


def test_a_leopards_legs_are_thick_with_small_spots():
    """Solid spots on the legs cover about a quarter of them (a real leopard's are dense;
    they covered 0.14), each smaller than the trunk's rosettes."""
    from bestiary.geometry.surface.looks import leopard

    pattern = Pattern("leopard", np.random.default_rng(7), 0.2)
    points = _line(40000, 6.0)
    width = np.full(len(points), 0.1)
    legs = leopard(pattern, _sample(points, "limb", 0.1), width, np.ones(len(points)))
    assert 0.18 < (legs > 0.5).mean() < 0.45, (legs > 0.5).mean()


def test_cellular_edges_span_two_texels_of_the_map():
    """A leopard's rosettes drawn at the map's floor (cells of MIN_TEXELS texels) keep
    edges at least 2 * EDGE_TEXELS texels wide: a smoothstep that wide changes by at most
    1.5 / (2 EDGE_TEXELS) a texel; a giraffe's web (F2 - F1, which changes up to twice as
    fast as a distance) by at most twice that. Sharper, the two charts at a UV seam read
    the edge back differently from their own texel grids (4.5 % of a giraffe's seam edges
    jumped by over 0.15 read on the edge itself, against 0.5 - 1 % now)."""
    from bestiary.geometry.surface.looks import giraffe, leopard

    texel = 0.004
    steps = 8                                        # samples a texel
    points = _line(8000, 8000 * texel / steps)
    width = np.full(len(points), 0.02)               # cells below the floor: at MIN_TEXELS
    sample = _sample(points, "trunk", 0.02)
    most = {"leopard": 1.5 / (2 * EDGE_TEXELS) * 1.05, "giraffe": 1.5 / EDGE_TEXELS * 1.05}
    for look, value in (
            ("giraffe", giraffe(Pattern("giraffe", np.random.default_rng(8), 0.2, texel=texel),
                                sample, width)),
            ("leopard", leopard(Pattern("leopard", np.random.default_rng(8), 0.2, texel=texel),
                                sample, width, np.zeros(len(points))))):
        per_texel = np.abs(np.diff(value)).max() * steps
        assert value.max() - value.min() > 0.5, look
        assert per_texel <= most[look], f"{look}: {per_texel:.2f} a texel"


def test_marks_fade_over_a_trunks_domed_ends_not_along_it():
    """Stripes laid across a chain close into concentric rings over its domed ends (an
    abdomen's tip, a rump seen from behind): the body frame says how far past the chain's
    ends a point lies (Frame.beyond, in widths), and the stripes fade out there. Before,
    the tiger's and zebra's rings ran on over the dome."""
    from types import SimpleNamespace

    from bestiary.geometry.surface.body_frame import body_frames
    from bestiary.geometry.surface.looks import stripe_noises, tiger, zebra

    trunk = SimpleNamespace(positions=np.array([[0.0, 1.0, 0.0], [0.0, 1.0, 0.5],
                                                [0.0, 1.0, 1.0]]),
                            parents=np.array([-1, 0, 1]),
                            roles=(("spine",), ("spine",), ("spine",)),
                            radii=np.array([0.1, 0.1, 0.1]))
    # on the back along the trunk, and over the dome past its front end
    along = np.column_stack([np.full(50, 0.0), np.full(50, 1.1), np.linspace(0.1, 0.9, 50)])
    angles = np.linspace(0.0, 1.3, 50)        # from the top of the end joint to its tip
    dome = np.column_stack([np.zeros(50), 1.0 + 0.1 * np.cos(angles), 1.0 + 0.1 * np.sin(angles)])
    frames = body_frames(np.concatenate([along, dome]), trunk)
    beyond = frames.own.past_ends()
    assert np.all(beyond[:50] == 0.0)
    assert beyond[-1] > 0.9 and np.all(np.diff(beyond[50:]) >= -1e-9)
    for look in (tiger, zebra):
        pattern = Pattern(look.__name__, np.random.default_rng(9), 0.2)
        value = look(pattern, frames.own, stripe_noises(pattern, np.concatenate([along, dome]),
                                                         0.7))
        assert value[:50].max() > 0.9, look.__name__
        assert value[beyond > 0.7].max() < 0.01, look.__name__
