"""What a crowd on the terrain looks like from outside, frame by frame (no pxr here): where
the planted feet are against the ground, how far they slide while planted, and which bodies
overlap. The world stage steers by these, and the benchmarks and tests measure them.

Shapes: k instances, f frames of the shot, n stance joints (feet) per species, F frames of
a species' run clip. Metres, +Y up, headings in radians about +Y with 0 facing +Z.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial import cKDTree

from bestiary.geometry.rotations import rotate

STANCE_TOLERANCE = 1e-3   # metres: a foot joint this close to its lowest height is planted


def stance_mask(feet: np.ndarray) -> np.ndarray:
    """(F, n) bool: which clip frames each stance joint is planted on, from feet (F, n, 3)
    skeleton-space positions (the run holds a planted foot at its lowest height)."""
    return feet[..., 1] <= feet[..., 1].min(axis=0) + STANCE_TOLERANCE


def feet_in_world(translations: np.ndarray, orientations: np.ndarray, feet: np.ndarray,
                  phase: int, scale: float) -> np.ndarray:
    """(f, n, 3) world positions of an instance's stance joints on every shot frame: its root
    translations (f, 3) and unit quaternions (f, 4) (w, x, y, z), playing clip frame
    (frame + phase) % F of feet (F, n, 3) at `scale`."""
    frames = len(translations)
    local = feet[(np.arange(frames) + phase) % len(feet)] * scale
    return translations[:, None] + rotate(orientations[:, None], local)


def stance_slides(world_feet: np.ndarray, planted: np.ndarray) -> np.ndarray:
    """(stances,) metres: how far each planted foot moves over the ground (x, z) from
    touch-down to lift-off, for world_feet (f, n, 3) and planted (f, n) bool. A stance cut
    by the shot's ends counts for the frames it has."""
    out = []
    for j in range(planted.shape[1]):
        on = np.concatenate([[False], planted[:, j], [False]])
        starts = np.flatnonzero(on[1:] & ~on[:-1])
        ends = np.flatnonzero(~on[1:] & on[:-1])
        for a, b in zip(starts, ends, strict=True):
            track = world_feet[a:b, j, [0, 2]]
            out.append(float(np.linalg.norm(track - track[0], axis=1).max()))
    return np.array(out)


def crowd_figures(runs: list[dict], info: dict, height, fps: float) -> dict:
    """What a running crowd shows, for runs (one dict per instance: species, scale, phase
    (clip frames it is ahead), translations (f, 3), orientations (f, 4) (w, x, y, z), and
    for one that plays its own run, feet (f, n, 3) and bones (f, s, 3): its stance joints
    and body spheres in skeleton space, unscaled) of
    species `info` (as the world reads it: feet, low, speed, cycle, footprint) over ground
    height(x, z) -> y. Returns the planted foot-frames' gaps (metres: the foot joint's
    height over the terrain right under it, less its planted height over its sole), the
    stances' slides (fractions of the instance's stride), the overlapping pairs and the
    most at once (footprint rectangles), and the root's largest vertical step change
    between frames (metres per frame, the body popping); and the pairs whose bodies touch
    (their posed body spheres overlap: "bones", "bone_radii") and the most at once; and
    per instance, how deep the spheres of its body, tail, neck and head (not its legs) go
    into the ground at worst (metres; negative: they stay above it); and for every leg of an
    instance that plays its own clip (run["knees"] (f, n): its knees' flex, degrees), how
    much its largest one-frame knee change exceeds the same leg's in the clip
    ("knee_steps") and how much deeper than the clip's deepest its knee folds
    ("knee_folds"), degrees (leg_ik.knee_flex; info's "rig" is the clip's)."""
    gaps, slides, centres, headings, boxes, pops, sinks = [], [], [], [], [], [0.0], []
    knee_steps, knee_folds = [], []
    for run in runs:
        clip, scale, phase = info[run["species"]], run["scale"], run["phase"]
        if "knees" in run:
            steps, folds = knee_excess(run["knees"], clip["rig"])
            knee_steps.append(steps)
            knee_folds.append(folds)
        moves, quats = run["translations"], run["orientations"]
        forward = rotate(quats, np.array([0.0, 0.0, 1.0]))
        centres.append(moves[:, [0, 2]])
        headings.append(np.arctan2(forward[:, 0], forward[:, 2]))
        boxes.append(np.array(clip["footprint"]) * scale)
        if len(moves) > 2:
            pops.append(float(np.abs(np.diff(moves[:, 1], 2)).max()))
        if len(clip.get("bone_radii", ())) and (~clip["bone_on_leg"]).any():
            bones = run["bones"] if "bones" in run else \
                clip["bones"][(np.arange(len(moves)) + phase) % len(clip["bones"])]
            sinks.append(body_sink(moves, quats, bones, clip, scale, height))
        if not clip["feet"].shape[1]:
            continue
        feet = feet_in_world(moves, quats, clip["feet"], phase, scale) if "feet" not in run \
            else moves[:, None] + rotate(quats[:, None], run["feet"] * scale)
        planted = stance_mask(clip["feet"])[(np.arange(len(moves)) + phase)
                                            % len(clip["feet"])]
        rest = (clip["feet"][..., 1].min(axis=0) - clip["low"]) * scale
        gaps.append((feet[..., 1] - height(feet[..., 0], feet[..., 2]) - rest)[planted])
        stride = clip["speed"] * scale * clip["cycle"] / fps
        if stride > 0:                 # a creature standing still has no stride to slide by
            slides.append(stance_slides(feet, planted) / stride)
    pairs, most, touched, most_touching = _footprint_and_body_pairs(
        runs, info, np.stack(centres), np.stack(headings), np.array(boxes))
    return {"gaps": np.concatenate(gaps) if gaps else np.zeros(0),
            "slides": np.concatenate(slides) if slides else np.zeros(0),
            "pairs": pairs, "most_at_once": most, "touching": touched,
            "most_touching": most_touching, "pop": max(pops), "sinks": np.array(sinks),
            "knee_steps": np.concatenate(knee_steps) if knee_steps else np.zeros(0),
            "knee_folds": np.concatenate(knee_folds) if knee_folds else np.zeros(0)}


def knee_excess(knees: np.ndarray, rig) -> tuple[np.ndarray, np.ndarray]:
    """((m,), (m,)) degrees, for the knees (f, n) of a creature's own clip (leg_ik.knee_flex)
    against its species' clip (rig): how far each leg's largest one-frame knee change
    exceeds the clip's largest, and how far its deepest flex exceeds the clip's deepest;
    one-bone legs (NaN) left out."""
    from bestiary.geometry.leg_ik import knee_flex

    own = knee_flex(rig, rig.pose[1])                                  # (F, n)
    legs = ~np.isnan(own[0])
    if len(knees) < 2 or len(own) < 2 or not legs.any():
        return np.zeros(0), np.zeros(0)
    step = np.abs(np.diff(knees[:, legs], axis=0)).max(axis=0)
    clip_step = np.abs(np.diff(own[:, legs], axis=0)).max(axis=0)
    return step - clip_step, knees[:, legs].max(axis=0) - own[:, legs].max(axis=0)


def with_walks(info: dict) -> dict:
    """species_info's by species name, and for each species with a walk, the walk's figures
    over its own under "<species>:walk" (what a walking instance plays)."""
    out = dict(info)
    for name, clip in info.items():
        if clip.get("walk"):
            out[f"{name}:walk"] = {**clip, **clip["walk"]}
    return out


def body_sink(moves: np.ndarray, quats: np.ndarray, bones: np.ndarray, clip: dict,
              scale: float, height) -> float:
    """How deep (metres; negative: above) the lowest of a creature's body spheres off its
    legs (bones (f, s, 3), skeleton space, unscaled; clip: species_info's bone_radii and
    bone_on_leg) goes into the ground height(x, z) -> y, at worst over the frames, placed
    by moves (f, 3) and quats (f, 4) (w, x, y, z) at `scale`. The legs stand on it."""
    body = ~clip["bone_on_leg"]
    spheres = moves[:, None] + rotate(quats[:, None], bones[:, body] * scale)   # (f, s, 3)
    bottoms = spheres[..., 1] - clip["bone_radii"][body] * scale
    return float((height(spheres[..., 0], spheres[..., 2]) - bottoms).max())


def own_bones(clip: dict, rig, legs: dict, clip_frames: np.ndarray) -> np.ndarray:
    """(f, s, 3) posed_bones of a creature playing its own clip: rig's (leg_ik.Rig) on
    clip_frames (f,), with its legs' joints turned to legs["rotations"] (plant_feet's)."""
    from bestiary.geometry.leg_ik import own_rotations, posed_joints

    return posed_bones(clip, posed_joints(rig, own_rotations(rig, clip_frames, legs),
                                          clip_frames))


def posed_bones(clip: dict, joints: np.ndarray) -> np.ndarray:
    """(f, s, 3) a species' body sphere centres (clip: species_info's bone_parent,
    bone_joint, bone_share) for its skeleton posed as joints (f, J, 3)."""
    share = clip["bone_share"][None, :, None]
    return (1 - share) * joints[:, clip["bone_parent"]] + share * joints[:, clip["bone_joint"]]


def touching(runs: list[dict], info: dict, among: np.ndarray | None = None
             ) -> set[tuple[int, int]]:
    """The pairs (i < j) of runs (as crowd_figures takes them) whose posed body spheres
    overlap on some frame; with `among` (len(runs),) bool, only pairs with one of those (the
    others' runs need no "bones")."""
    return _footprint_and_body_pairs(runs, info, *_footprints(runs, info), among)[2]


def footprint_pairs(runs: list[dict], info: dict) -> set[tuple[int, int]]:
    """The pairs (i < j) of runs whose footprint rectangles overlap on some frame (the
    candidates touching confirms)."""
    return overlapping_pairs(*_footprints(runs, info))[0]


def _footprints(runs: list[dict], info: dict) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(centres (k, f, 2), headings (k, f), footprints (k, 3) scaled) of runs."""
    centres = np.stack([run["translations"][:, [0, 2]] for run in runs])
    forward = np.stack([rotate(run["orientations"], np.array([0.0, 0.0, 1.0])) for run in runs])
    boxes = np.array([np.array(info[run["species"]]["footprint"]) * run["scale"]
                      for run in runs])
    return centres, np.arctan2(forward[..., 0], forward[..., 2]), boxes


def _footprint_and_body_pairs(runs, info, centres, headings, boxes, among=None):
    """overlapping_pairs of the runs' footprints, confirmed by their body spheres (only for
    pairs with one of `among`, when given)."""
    blocks: dict[int, tuple] = {}   # instance -> (first frame, its spheres on BODY_BLOCK frames)

    def confirm(f: int, a: np.ndarray, b: np.ndarray) -> np.ndarray:
        # an instance is in several pairs on a frame: pose its spheres and build their tree
        # once a frame; and near another on one frame, it mostly is on the next: its spheres
        # are posed for BODY_BLOCK frames at once
        posed: dict[int, tuple] = {}

        def body(k: int) -> tuple:
            if k not in posed:
                block = blocks.get(k)
                if block is None or not 0 <= f - block[0] < len(block[1]):
                    block = blocks[k] = (f, body_spheres_over(
                        runs[k], info[runs[k]["species"]], f, BODY_BLOCK))
                start, centres = block
                radii = info[runs[k]["species"]]["bone_radii"] * runs[k]["scale"]
                at = centres[f - start]
                posed[k] = (at, radii, cKDTree(at) if len(radii) else None)
            return posed[k]

        return np.array([(among is None or among[i] or among[j]) and
                         _spheres_touch(body(i), body(j))
                         for i, j in zip(a.tolist(), b.tolist(), strict=True)], dtype=bool)

    return overlapping_pairs(centres, headings, boxes, confirm=confirm)


def body_spheres_over(run: dict, clip: dict, first: int, count: int) -> np.ndarray:
    """(n, s, 3) world centres of an instance's body spheres on shot frames first..first+n
    (n = count, fewer at the shot's end): its run's bones (its own, or its species' clip
    `phase` frames on), scaled, turned and moved by its root on each frame (elementwise
    arithmetic, so a frame's centres are the same bits whichever block holds it)."""
    frames = np.arange(first, min(first + count, len(run["translations"])))
    bones = clip["bones"]
    local = (run["bones"][frames] if "bones" in run else
             bones[(frames + run["phase"]) % len(bones)]) * run["scale"]
    return run["translations"][frames, None] + rotate(run["orientations"][frames, None], local)


BODY_BLOCK = 24   # frames of an instance's spheres posed at once (about 0.3 MB)


def _spheres_touch(a: tuple, b: tuple) -> bool:
    """Whether two posed bodies' spheres overlap: a and b are (centres (s, 3), radii (s,),
    the centres' cKDTree or None when there are none)."""
    pa, ra, tree_a = a
    pb, rb, tree_b = b
    if tree_a is None or tree_b is None:
        return False
    # every pair of centres near enough that some two spheres could meet, from both trees
    # at once, then the exact test on those
    near = tree_a.sparse_distance_matrix(tree_b, float(ra.max() + rb.max()),
                                         output_type="ndarray")
    i, j = near["i"], near["j"]
    return bool(len(i)) and bool(np.any(np.linalg.norm(pb[j] - pa[i], axis=1) < ra[i] + rb[j]))


def body_boxes(centres: np.ndarray, headings: np.ndarray, footprint: np.ndarray
               ) -> np.ndarray:
    """(k, f, 4, 2) corners (x, z) of each body's footprint rectangle on each frame: centres
    (k, f, 2), headings (k, f), footprint (k, 3) (forward reach, backward reach (negative),
    half width), already scaled."""
    forward = np.stack([np.sin(headings), np.cos(headings)], -1)          # (k, f, 2)
    right = np.stack([np.cos(headings), -np.sin(headings)], -1)
    front, back, half = (footprint[:, k, None, None] for k in range(3))
    corners = [front * forward + half * right, front * forward - half * right,
               back * forward - half * right, back * forward + half * right]
    return centres[:, :, None] + np.stack(corners, axis=2)


def overlapping_pairs(centres: np.ndarray, headings: np.ndarray, footprint: np.ndarray,
                      margin: float = 0.0, confirm=None
                      ) -> tuple[set[tuple[int, int]], int, set[tuple[int, int]], int]:
    """(the pairs of instances whose footprint rectangles, grown by `margin` metres, overlap
    on some frame, the most pairs overlapping on one frame, and the same two for the pairs
    `confirm(frame, a (m,), b (m,)) -> (m,) bool` then confirms; without it, the same
    again). Candidate pairs come from a k-d tree of bounding circles; each is then decided
    by the separating-axis test."""
    boxes = body_boxes(centres, headings, footprint + np.array([margin, -margin, margin]))
    reach = np.hypot(np.maximum(footprint[:, 0], -footprint[:, 1]), footprint[:, 2]) + margin
    pairs: set[tuple[int, int]] = set()
    confirmed: set[tuple[int, int]] = set()
    most = most_confirmed = 0
    for f in range(centres.shape[1]):
        tree = cKDTree(centres[:, f])
        near = tree.query_pairs(2.0 * float(reach.max()), output_type="ndarray")
        if not len(near):
            continue
        a, b = near[:, 0], near[:, 1]
        close = np.linalg.norm(centres[a, f] - centres[b, f], axis=1) <= reach[a] + reach[b]
        a, b = a[close], b[close]
        hit = _rectangles_overlap(boxes[a, f], boxes[b, f])
        most = max(most, int(hit.sum()))
        pairs.update(zip(a[hit].tolist(), b[hit].tolist(), strict=True))
        if confirm is not None and hit.any():
            hit[hit] = confirm(f, a[hit], b[hit])
        most_confirmed = max(most_confirmed, int(hit.sum()))
        confirmed.update(zip(a[hit].tolist(), b[hit].tolist(), strict=True))
    return pairs, most, confirmed, most_confirmed


def _rectangles_overlap(p: np.ndarray, q: np.ndarray) -> np.ndarray:
    """(m,) bool: whether convex quadrilaterals p[i] and q[i] (m, 4, 2) overlap, by the
    separating-axis test on both rectangles' edge normals."""
    hit = np.ones(len(p), dtype=bool)
    for shape in (p, q):
        for e in range(2):   # a rectangle has two edge directions
            edge = shape[:, e + 1] - shape[:, e]
            axis = np.stack([-edge[:, 1], edge[:, 0]], -1)
            sp = np.einsum("mcd,md->mc", p, axis)
            sq = np.einsum("mcd,md->mc", q, axis)
            hit &= (sp.max(1) >= sq.min(1)) & (sq.max(1) >= sp.min(1))
    return hit
