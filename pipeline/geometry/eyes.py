"""Eyes: a pair of eyeballs on every head (pure numpy); the iris they show is
surface/irises.py.

Each head (a joint with the "head" role whose parent has none) gets a left and a right eye,
up and out to the side of its gaze, set into the skin so that a little over half of each
eyeball stands out. The eyeball is an icosphere whose st is a planar projection along its
own gaze: the middle of the texture (pupil, iris) looks out of the head, and the back half,
which maps onto the same disc, stays inside the skin. Lengths are metres.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from bestiary.geometry.mesh import Mesh, icosphere
from bestiary.geometry.skeleton import Skeleton, first_of_role, head_children

# where an eye sits on its head: weights of forward, up and outward in its direction from
# the head's centre (a little over 45 degrees out to the side, as on most mammals)
EYE_DIRECTION = (0.62, 0.45, 0.64)
# a short face (a cat's, an owl's, a bear's) looks forward: its eyes sit on the front of the
# head, 30 degrees out; from FACE_SHORT to FACE_LONG head radii of reach ahead of the head's
# centre (its snout's front) they move out to EYE_DIRECTION, where a dog's, a deer's, a
# lizard's and a bird's stay (seed 2468's blind review: "a cat with a prey animal's eyes")
FRONTAL_DIRECTION = (0.78, 0.42, 0.46)
FACE_SHORT, FACE_LONG = 1.5, 2.5
SHOWS = 0.36          # share of the eyeball's radius that stands out of the skin: lids and
# sockets hide the rest (at 0.55 the eyes bulged like a frog's, two blind reviews said; at
# 0.4, with eyes of 0.26 head radii, a third review still read frogs' heads)
SUBDIVISIONS = 3      # icosphere levels: 1280 triangles an eye
# a head with mandibles is an insect's, a spider's or a centipede's: its eyes are compound
# domes, large, bulging and set on the sides of the head (a fly's, an ant's), not a mammal's
# small eyes in sockets looking half forward
COMPOUND_DIRECTION = (0.42, 0.42, 0.8)
COMPOUND_SIZE = 1.45  # x the configured eye size
COMPOUND_SHOWS = 0.62


@dataclass(frozen=True, eq=False)
class Eye:
    """One eyeball, rigidly bound to its head. joint: the head joint's index; name: its prim
    name ("Eye_head1_L"); mesh: a closed, outward-wound triangle Mesh in bind pose (metres);
    st: (n, 2) float32, one per point."""

    joint: int
    name: str
    mesh: Mesh
    st: np.ndarray
    compound: bool = False


def head_frame(skeleton: Skeleton, joint: int) -> np.ndarray:
    """(3, 3) rows forward, up, left of a head: forward towards its snout (the mean of its
    "head" children other than a lower jaw), else along the neck into it, else +Z; up is +Y
    made square to it."""
    centre = skeleton.positions[joint]
    muzzles, jaws = head_children(skeleton, joint)
    children = muzzles or jaws          # a lower jaw hangs below the line of sight
    if children:
        forward = skeleton.positions[children].mean(axis=0) - centre
    elif skeleton.parents[joint] >= 0:
        forward = centre - skeleton.positions[skeleton.parents[joint]]
    else:
        forward = np.array([0.0, 0.0, 1.0])
    forward = _unit(forward, np.array([0.0, 0.0, 1.0]))
    up = np.array([0.0, 1.0, 0.0]) - forward[1] * forward
    up = _unit(up, np.array([0.0, 0.0, -1.0]) if forward[1] > 0 else np.array([0.0, 0.0, 1.0]))
    return np.stack([forward, up, np.cross(up, forward)])


def has_mandibles(skeleton: Skeleton, joint: int) -> bool:
    """Whether head `joint` carries a pair of mandibles (the body plan's "mandibles" skull
    names them mandible<n>_L and _R): an arthropod's head, whose eyes are compound."""
    return any(skeleton.names[c].startswith("mandible")
               for c in np.flatnonzero(skeleton.parents == joint))


def foremost(skeleton: Skeleton, roots: list[int], forward: np.ndarray) -> int | None:
    """The joint of the subtrees below `roots` (roots included) whose sphere reaches
    farthest along unit `forward` (a face's nose tip), None when there is none."""
    from bestiary.geometry.leg_ik import subtrees

    joints = np.flatnonzero(subtrees(skeleton.parents, roots)) if roots else []
    if not len(joints):
        return None
    return int(joints[np.argmax(skeleton.positions[joints] @ forward
                                + skeleton.radii[joints])])


def face_reach(skeleton: Skeleton, joint: int, forward: np.ndarray) -> float:
    """How far ahead of head `joint`'s centre its face reaches, in head radii: the farthest
    front, along `forward`, of the spheres below the head (snout, nose, jaw)."""
    tip = foremost(skeleton, [int(c) for c in np.flatnonzero(skeleton.parents == joint)],
                   forward)
    if tip is None:
        return 1.0
    ahead = (skeleton.positions[tip] - skeleton.positions[joint]) @ forward \
        + skeleton.radii[tip]
    return float(max(ahead, 0.0) / skeleton.radii[joint])


def gaze_weights(skeleton: Skeleton, joint: int, forward: np.ndarray) -> np.ndarray:
    """(3,) the forward, up and outward weights of an eye's direction on head `joint`:
    FRONTAL_DIRECTION on a short face, EYE_DIRECTION on a long one, between them by the
    face's reach (face_reach) from FACE_SHORT to FACE_LONG."""
    t = np.clip((face_reach(skeleton, joint, forward) - FACE_SHORT) / (FACE_LONG - FACE_SHORT),
                0.0, 1.0)
    if t >= 1.0:
        return np.asarray(EYE_DIRECTION)
    return (1.0 - t) * np.asarray(FRONTAL_DIRECTION) + t * np.asarray(EYE_DIRECTION)


def place_eyes(skeleton: Skeleton, skin: Mesh, *, size: float) -> list[Eye]:
    """Two eyes a head, each of radius `size` x the head joint's radius, centred where the
    skin along its direction from the head's centre (gaze_weights: forward on a short face)
    lies, less (1 - SHOWS) of a radius; on a head with mandibles, compound eyes
    (COMPOUND_SIZE, _SHOWS, _DIRECTION). A head whose skin that ray misses (a skin built
    without it) keeps the joint's radius."""
    triangles = skin.triangles()
    unit_points, unit_triangles = icosphere(SUBDIVISIONS)
    eyes = []
    for joint in first_of_role(skeleton, "head"):
        forward, up, left = head_frame(skeleton, joint)
        centre, head_radius = skeleton.positions[joint], float(skeleton.radii[joint])
        compound = has_mandibles(skeleton, joint)
        radius = size * head_radius * (COMPOUND_SIZE if compound else 1.0)
        shows = COMPOUND_SHOWS if compound else SHOWS
        a, b, c = COMPOUND_DIRECTION if compound else gaze_weights(skeleton, joint, forward)
        for side, sign in (("L", 1.0), ("R", -1.0)):
            gaze = _unit(a * forward + b * up + sign * c * left, forward)
            reach = ray_exit(centre, gaze, skin.points, triangles)
            reach = head_radius if reach is None else reach
            middle = centre + gaze * (reach - (1.0 - shows) * radius)
            tilt = _unit(up - (up @ gaze) * gaze, forward)     # the texture's v, up the face
            across = np.cross(tilt, gaze)                       # right-handed: (across, tilt, gaze)
            basis = np.stack([across, tilt, gaze])             # rows
            points = middle + radius * (unit_points @ basis)
            st = (0.5 + 0.5 * unit_points[:, :2]).astype(np.float32)
            name = f"Eye_{skeleton.names[joint]}_{side}"
            eyes.append(Eye(joint, name, Mesh.from_triangles(points, unit_triangles), st,
                            compound))
    return eyes


def ray_exit(origin: np.ndarray, direction: np.ndarray, points: np.ndarray,
             triangles: np.ndarray) -> float | None:
    """Distance along unit `direction` from `origin` to the nearest triangle it crosses
    ahead (Moller-Trumbore over all triangles at once), None when it crosses none.
    points (n, 3), triangles (t, 3)."""
    v0, v1, v2 = (points[triangles[:, k]] for k in range(3))
    e1, e2 = v1 - v0, v2 - v0
    p = np.cross(direction, e2)
    det = np.einsum("ij,ij->i", e1, p)
    ok = np.abs(det) > 1e-15
    inv = np.divide(1.0, det, out=np.zeros_like(det), where=ok)
    s = origin - v0
    u = np.einsum("ij,ij->i", s, p) * inv
    q = np.cross(s, e1)
    v = (q @ direction) * inv
    t = np.einsum("ij,ij->i", e2, q) * inv
    hit = ok & (u >= 0) & (v >= 0) & (u + v <= 1) & (t > 0)
    return float(t[hit].min()) if hit.any() else None


def _unit(v: np.ndarray, fallback: np.ndarray) -> np.ndarray:
    n = float(np.linalg.norm(v))
    return v / n if n > 1e-12 else fallback
