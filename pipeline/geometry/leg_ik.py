"""Per-instance leg IK on the terrain (no pxr here): a species' run as one creature plays it
over its own ground. A rigid body stood on the plane under its feet leaves some feet above
uneven ground and others in it; here every stance foot joint is put at its clip height over
the terrain right under it, and every planted foot is held where it stands for its whole
stance, by bending the knee and swinging the hip (two-bone IK, the joints between knee and
foot riding rigidly, the foot keeping its pose so the sole stays as the run planted it).

Shapes: k instances of one species, f shot frames, F clip frames, J joints, n stance feet.
Skeleton space is the species' own (unscaled); metres, +Y up; quaternions (w, x, y, z);
column vectors (world = R @ local), as in geometry/motion/pose.py.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import cached_property

import numpy as np

from bestiary.geometry.rotations import axis_angle, matrices, quaternions, rotate

STANCE_TOLERANCE = 1e-3   # metres: a foot joint this close to its lowest height is planted
REACH = 0.995             # share of hip-to-foot length a leg may stretch to (never locked)


@dataclass(frozen=True, eq=False)
class Rig:
    """A species' skeleton and run as the world reads them from its asset: parents (J,)
    (-1 for the root), the run's joint-local translations (F, J, 3) metres and rotations
    (F, J, 4), and for each stance foot (n,) its joint, its leg's hip joint and knee joint
    (-1 for a one-bone leg); chains: the first joints of the chains that hang off the body
    (tails, arms), which lift_chains may lift off the ground; heads: the joints that turn
    the heads into a turn (each neck's first joint, else each head's own)."""

    parents: np.ndarray
    translations: np.ndarray
    rotations: np.ndarray
    feet: np.ndarray
    hips: np.ndarray
    knees: np.ndarray
    chains: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=np.int64))
    heads: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=np.int64))

    @cached_property
    def pose(self) -> tuple[np.ndarray, np.ndarray]:
        """(skeleton-space rotations (F, J, 3, 3), positions (F, J, 3)) of every clip frame."""
        return forward_kinematics(self.parents, matrices(self.rotations), self.translations)

    @cached_property
    def spans(self) -> np.ndarray:
        """(F, n) metres: each stance leg's hip-to-foot distance on every clip frame."""
        joints = self.pose[1]
        return np.linalg.norm(joints[:, self.feet] - joints[:, self.hips], axis=-1)

    @cached_property
    def planted(self) -> np.ndarray:
        """(F, n) bool: the clip frames each foot is planted on (held at its lowest)."""
        y = self.pose[1][:, self.feet, 1]
        return y <= y.min(axis=0) + STANCE_TOLERANCE


def forward_kinematics(parents: np.ndarray, local_r: np.ndarray, translations: np.ndarray
                       ) -> tuple[np.ndarray, np.ndarray]:
    """(rotations (..., J, 3, 3), positions (..., J, 3)) in skeleton space from joint-local
    rotations (..., J, 3, 3) and translations (..., J, 3); parents come before children."""
    world_r = np.zeros_like(local_r)
    world_p = np.zeros(local_r.shape[:-1])
    for j, p in enumerate(parents):
        if p < 0:
            world_r[..., j, :, :] = local_r[..., j, :, :]
            world_p[..., j, :] = translations[..., j, :]
        else:
            world_r[..., j, :, :] = world_r[..., p, :, :] @ local_r[..., j, :, :]
            world_p[..., j, :] = world_p[..., p, :] + np.einsum(
                "...ab,...b->...a", world_r[..., p, :, :], translations[..., j, :])
    return world_r, world_p


def own_rotations(rig: Rig, clip_frames: np.ndarray, legs: dict) -> np.ndarray:
    """(f, J, 4) a creature's own joint-local rotations on clip frames (f,): the clip's, with
    legs["joints"] (m,) turned to legs["rotations"] (f, m, 4) (plant_feet's, lift_chains')."""
    rotations = rig.rotations[clip_frames].copy()
    rotations[:, legs["joints"]] = legs["rotations"]
    return rotations


def posed_joints(rig: Rig, rotations: np.ndarray, clip_frames: np.ndarray) -> np.ndarray:
    """(f, J, 3) skeleton-space joints of a creature posed by its own joint rotations
    (f, J, 4) on clip frames (f,) (the translations are the clip's)."""
    return forward_kinematics(rig.parents, matrices(rotations),
                              rig.translations[clip_frames])[1]


def knee_flex(rig: Rig, joints: np.ndarray) -> np.ndarray:
    """(..., n) degrees each stance leg's knee is bent (0: straight; the angle between the
    hip-to-knee and knee-to-foot bones) in joints (..., J, 3); NaN for a one-bone leg."""
    knees = np.where(rig.knees >= 0, rig.knees, rig.hips)
    thigh = joints[..., knees, :] - joints[..., rig.hips, :]
    shin = joints[..., rig.feet, :] - joints[..., knees, :]
    cos = np.einsum("...i,...i->...", thigh, shin) / np.maximum(
        np.linalg.norm(thigh, axis=-1) * np.linalg.norm(shin, axis=-1), 1e-12)
    return np.where(rig.knees >= 0, np.degrees(np.arccos(np.clip(cos, -1.0, 1.0))), np.nan)


def plant_feet(rig: Rig, clip_frames: np.ndarray, roots: np.ndarray, quats: np.ndarray,
               scales: np.ndarray, height, rest: np.ndarray
               ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Joint rotations that put k creatures' feet on the terrain along their paths.

    clip_frames (k, f): the clip frame each plays on each shot frame; roots (k, f, 3) and
    quats (k, f, 4): its root on every shot frame (as stood on the ground); scales (k,);
    height(x, z) -> y the terrain; rest (n,) each foot joint's planted height over the sole
    (unscaled). Each foot's target: on a stance, the middle of where the rigid body would
    put it over the stance (so it does not slide), on the terrain at its planted height; in
    swing, its rigid place moved by a smoothstep blend of the moves of the stances either
    side (_swing_blend), kept over the ground and within the clip's hip-to-foot range
    (_within_clip_range). The body comes down where a leg cannot reach its target and
    rises where a planted knee would fold deeper than the clip's, eased over a few frames
    (_levelled).

    Returns (roots (k, f, 3): lowered where a leg needed it; joints (m,): the legs' hips,
    knees and feet; their joint-local rotations (k, f, m, 4) float32, re-solved (every
    other joint plays the clip as it is); targets (k, f, n, 3): where each foot was sent,
    world metres; need (k,): how far the rigid body's planted feet were from their targets
    at worst, metres, so a caller may keep the clip where the legs need no bending)."""
    world_r, world_p = rig.pose
    s = scales[:, None, None, None]
    local = world_p[:, rig.feet][clip_frames]                               # (k, f, n, 3)
    placed = roots[..., None, :] + rotate(quats[..., None, :], local * s)   # (k, f, n, 3)
    planted = rig.planted[clip_frames]                                      # (k, f, n)
    pin = _stance_pins(placed[..., [0, 2]], planted)
    # on a stance: the pin, on the ground; in swing, the rigid foot moved by a smooth blend
    # of where the stances either side moved it (so the knee swings as the clip swings it,
    # not snapping straight over each dip under the foot), kept over the ground
    sole = rest * s[..., 0]
    stance = np.concatenate([pin, (height(pin[..., 0], pin[..., 1]) + sole)[..., None]], -1)
    moved = _swing_blend(stance[..., [0, 2, 1]] - placed, planted)
    targets = placed + moved
    floor = height(targets[..., 0], targets[..., 2]) + sole
    targets[..., 1] = np.where(planted, floor, np.maximum(targets[..., 1], floor))
    need = np.where(planted, np.linalg.norm(targets - placed, axis=-1), 0.0).max(axis=(1, 2))
    roots = _levelled(rig, world_p[clip_frames], roots, quats, scales, targets, planted)
    targets = _within_clip_range(rig, world_p[clip_frames], roots, quats, scales, targets,
                                 planted, floor)
    conjugate = quats * np.array([1.0, -1.0, -1.0, -1.0])
    goal = rotate(conjugate[..., None, :], targets - roots[..., None, :]) / s   # skeleton

    solved: dict[int, np.ndarray] = {}
    for i, (foot, hip, knee) in enumerate(zip(rig.feet, rig.hips, rig.knees, strict=True)):
        # only the joints this leg's solve reads, on the frames played
        leg = [int(rig.parents[hip]), int(hip), int(knee), int(rig.parents[foot]), int(foot)]
        joints = sorted({j for j in leg if j >= 0})
        at = {j: n for n, j in enumerate(joints)}
        parents = np.full(len(joints), -1)
        for j in (hip, foot):
            if rig.parents[j] >= 0:
                parents[at[j]] = at[int(rig.parents[j])]
        result = two_bone(world_r[:, joints][clip_frames], world_p[:, joints][clip_frames],
                          parents, at[hip], at[knee] if knee >= 0 else -1, at[foot],
                          goal[..., i, :])
        solved.update({joints[j]: local_r for j, local_r in result.items()})
    order = np.array(sorted(solved), dtype=np.int64)
    rotations = np.stack([quaternions(solved[j]) for j in order], axis=-2)
    return roots, order, rotations.astype(np.float32), targets, need


REACH_SPARE = 0.5       # share of a leg's length past the clip's straightest it may reach
LOWER_EASE = (9, 2.0)   # frames: the largest drop or rise nearby, then a Gaussian over it


def _within_clip_range(rig: Rig, posed: np.ndarray, roots: np.ndarray, quats: np.ndarray,
                       scales: np.ndarray, targets: np.ndarray, planted: np.ndarray,
                       floor: np.ndarray) -> np.ndarray:
    """targets (k, f, n, 3) with each swinging foot's moved up or down (never below its
    floor (k, f, n): the ground under it plus its sole height) so its hip-to-foot distance stays
    within the clip's range for that leg (posed: (k, f, J, 3) skeleton-space joints): the
    knee then swings no straighter and folds no deeper than the clip's, wherever the ground
    either side of the swing lies."""
    s = scales[:, None, None]
    hips = roots[..., None, :] + rotate(quats[..., None, :], posed[..., rig.hips, :] * s[..., None])
    shortest, longest = rig.spans.min(axis=0) * s, rig.spans.max(axis=0) * s   # (k, 1, n)
    v = targets - hips
    level = v[..., 0] ** 2 + v[..., 2] ** 2
    # the foot's depth below the hip that puts it at each end of the range
    deepest = np.sqrt(np.maximum(longest ** 2 - level, 0.0))
    shallowest = np.sqrt(np.maximum(shortest ** 2 - level, 0.0))
    depth = np.clip(-v[..., 1], shallowest, np.maximum(deepest, shallowest))
    out = targets.copy()
    out[..., 1] = np.where(planted, targets[..., 1], np.maximum(hips[..., 1] - depth, floor))
    return out


def _levelled(rig: Rig, posed: np.ndarray, roots: np.ndarray, quats: np.ndarray,
              scales: np.ndarray, targets: np.ndarray, planted: np.ndarray,
              settle: bool = False) -> np.ndarray:
    """roots (k, f, 3) lowered by the least that lets every leg's hip (posed: (k, f, J, 3)
    skeleton-space joints) reach its foot's target (k, f, n, 3) at REACH of its length, or
    where no leg needs that, raised by the least (as far as every leg still reaches) that
    keeps each planted leg's (planted (k, f, n)) hip-to-foot distance within the clip's
    shortest, so no knee folds deeper than the clip folds it where the ground rises under
    a foot. Each is taken as the largest within LOWER_EASE[0] frames and eased by a
    Gaussian (so the body sinks and rises smoothly; at a sharp dip the ease may leave a
    few millimetres of the drop, which the leg's stretch then lacks). Where a rise eased
    over its neighbours leaves a leg short, a second pass (`settle`) lowers it again."""
    from scipy.ndimage import gaussian_filter1d, maximum_filter1d

    s = scales[:, None, None]
    hips = roots[..., None, :] + rotate(quats[..., None, :], posed[..., rig.hips, :] * s[..., None])
    length = np.zeros(len(rig.feet))
    for i, (foot, hip, knee) in enumerate(zip(rig.feet, rig.hips, rig.knees, strict=True)):
        joints = [hip, knee, foot] if knee >= 0 else [hip, foot]
        length[i] = sum(float(np.linalg.norm(posed[0, 0, b] - posed[0, 0, a]))
                        for a, b in zip(joints[:-1], joints[1:], strict=True))
    # a leg reaches out at most halfway from the straightest the clip holds it to its
    # full length (so it seldom locks straight before a swing), and folds no deeper
    longest = rig.spans.max(axis=0)
    reach = np.minimum(REACH * length, longest + REACH_SPARE * (length - longest)) * s
    shortest = rig.spans.min(axis=0) * s                                    # (k, 1, n)
    v = targets - hips
    level = v[..., 0] ** 2 + v[..., 2] ** 2
    depth = -v[..., 1]                           # how far each target lies below its hip
    deepest = np.sqrt(np.maximum(reach ** 2 - level, 0.0))     # ...at most, to reach it
    shallowest = np.sqrt(np.maximum(shortest ** 2 - level, 0.0))  # ...at least, not to fold
    drop = np.maximum(depth - deepest, 0.0).max(axis=-1)                    # (k, f)
    rise = np.where(planted, np.maximum(shallowest - depth, 0.0), 0.0).max(axis=-1)
    rise = np.where((drop > 0.0) | settle, 0.0,
                    np.minimum(rise, np.maximum(deepest - depth, 0.0).min(axis=-1)))
    if not drop.any() and not rise.any():
        return roots
    size, sigma = LOWER_EASE

    def eased(values: np.ndarray) -> np.ndarray:
        return gaussian_filter1d(maximum_filter1d(values, size, axis=-1), sigma, axis=-1,
                                 mode="nearest")

    out = roots.copy()
    out[..., 1] += eased(rise) - eased(drop)
    if rise.any() and not settle:    # an eased rise may overshoot a leg's reach nearby
        return _levelled(rig, posed, out, quats, scales, targets, planted, settle=True)
    return out


def joint_bounds(rig: Rig, clip_frames: np.ndarray, joints: np.ndarray,
                 rotations: np.ndarray) -> np.ndarray:
    """(..., 2, 3) the skeleton-space box of every joint of creatures playing clip_frames
    (...) with joints (m,) turned to their own rotations (..., m, 4) (plant_feet's and
    lift_chains'): the box UsdSkel pads by the skin's reach for a SkelRoot's extent. Only
    the subtrees of those joints are posed again; the other joints' boxes come from the
    clip."""
    world_r, world_p = rig.pose
    parents = rig.parents
    legs = subtrees(parents, joints)
    rest = ~legs
    lo = world_p[:, rest].min(axis=1)[clip_frames]
    hi = world_p[:, rest].max(axis=1)[clip_frames]
    own = {int(j): n for n, j in enumerate(joints)}
    new_r: dict[int, np.ndarray] = {}
    new_p: dict[int, np.ndarray] = {}
    for j in np.flatnonzero(legs):
        p = int(parents[j])
        local = matrices(rotations[..., own[j], :] if j in own else
                         rig.rotations[:, j][clip_frames])
        r_parent = new_r[p] if p in new_r else world_r[:, p][clip_frames]
        p_parent = new_p[p] if p in new_p else world_p[:, p][clip_frames]
        new_r[j] = r_parent @ local
        new_p[j] = p_parent + np.einsum("...ab,...b->...a", r_parent,
                                        rig.translations[:, j][clip_frames])
        lo, hi = np.minimum(lo, new_p[j]), np.maximum(hi, new_p[j])
    return np.stack([lo, hi], axis=-2)


HEAD_LEAD = 0.4                  # seconds: a head turns towards where the body will face
HEAD_SHARE = 0.8                 # ...by this share of the heading still to come
HEAD_LIMIT = np.radians(35.0)    # ...and no further


def turn_heads(rig: Rig, clip_frames: np.ndarray, headings: np.ndarray, fps: float
               ) -> tuple[np.ndarray, np.ndarray]:
    """(joints (m,), rotations (k, f, m, 4) float32): the heads led into each turn, as
    animals look where they go: the joint-local rotations of rig.heads on clip_frames
    (k, f), turned about the body's up by HEAD_SHARE of the heading change over the next
    HEAD_LEAD seconds (headings (k, f), radians about +Y), at most HEAD_LIMIT. Each neck
    and head turns with its joint; nothing else moves."""
    k, f = clip_frames.shape
    m = len(rig.heads)
    if not m or not f:
        return np.zeros(0, dtype=np.int64), np.zeros((k, f, 0, 4), np.float32)
    unwrapped = np.unwrap(headings, axis=1)
    ahead = unwrapped[:, np.minimum(np.arange(f) + round(HEAD_LEAD * fps), f - 1)]
    look = np.clip(HEAD_SHARE * (ahead - unwrapped), -HEAD_LIMIT, HEAD_LIMIT)   # (k, f)
    yaw = axis_angle(np.broadcast_to([0.0, 1.0, 0.0], (k * f, 3)),
                     look.ravel()).reshape(k, f, 1, 3, 3)
    world_r = rig.pose[0]
    own = world_r[:, rig.heads][clip_frames]                            # (k, f, m, 3, 3)
    parents = rig.parents[rig.heads]
    above = np.where((parents >= 0)[:, None, None], world_r[:, np.maximum(parents, 0)],
                     np.eye(3))[clip_frames]
    local = np.swapaxes(above, -1, -2) @ yaw @ own
    return rig.heads.astype(np.int64), quaternions(local).astype(np.float32)


def subtrees(parents: np.ndarray, joints) -> np.ndarray:
    """(J,) bool: the joints and everything below them (parents come before children)."""
    inside = np.zeros(len(parents), dtype=bool)
    inside[np.asarray(joints, dtype=np.int64)] = True
    for j in range(len(parents)):
        if parents[j] >= 0 and inside[parents[j]]:
            inside[j] = True
    return inside


CHAIN_ROOM = 0.01            # metres a lifted chain's spheres keep above the ground
CHAIN_LIFT_LIMIT = 1.0       # radians a chain may be lifted by at most
LIFT_EASE = (9, 2.0)         # frames: the largest lift nearby, then a Gaussian over it


def lift_chains(rig: Rig, roots: list[int], bones: np.ndarray, radii: np.ndarray,
                bone_joint: np.ndarray, clip_frames: np.ndarray, moves: np.ndarray,
                quats: np.ndarray, scales: np.ndarray, height
                ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Joint rotations that lift chains hanging off the body (tails, arms: roots, their
    first joints) clear of the terrain wherever a creature's path takes them into it, by
    turning each chain at its root up (about the axis across the chain and skeleton up),
    as little as keeps every one of its body spheres CHAIN_ROOM above the ground, eased
    over the frames.

    bones (F, s, 3) and radii (s,): the run's body spheres (skeleton space, unscaled) and
    bone_joint (s,) the joint each rides; clip_frames (k, f); moves (k, f, 3) and quats
    (k, f, 4) the creatures' roots; scales (k,); height(x, z) -> y.

    Returns (joints (m,): the chain roots lifted on some frame, rotations (k, f, m, 4)
    float32 their joint-local rotations, sinks (k,): how deep the chains went into the
    ground at worst before, metres)."""
    from scipy.ndimage import gaussian_filter1d, maximum_filter1d

    world_r, world_p = rig.pose
    s = scales[:, None, None, None]
    conjugate = quats * np.array([1.0, -1.0, -1.0, -1.0])
    up = rotate(conjugate, np.array([0.0, 1.0, 0.0]))      # world up in skeleton space
    done, sinks = {}, np.zeros(len(moves))
    for root in roots:
        mine = subtrees(rig.parents, [root])[bone_joint]
        if not mine.any():
            continue
        centres = bones[:, mine][clip_frames]                                # (k, f, c, 3)
        r = radii[mine] * scales[:, None, None]
        pivot = world_p[:, root][clip_frames]                               # (k, f, 3)
        arm = centres - pivot[..., None, :]
        d = arm.mean(axis=-2)
        axis = np.cross(d, up)
        size = np.linalg.norm(axis, axis=-1, keepdims=True)
        # a chain hanging straight down swings away from the body's middle
        behind = np.sign(pivot[..., 2] - world_p[:, 0, 2][clip_frames])[..., None]
        fallback = np.where(behind <= 0, 1.0, -1.0) * np.array([1.0, 0.0, 0.0])
        axis = np.where(size > 1e-6, axis / np.maximum(size, 1e-30), fallback)

        angle = np.zeros(clip_frames.shape)
        first, _ = _chain_depth(angle, (axis, pivot, arm, r), moves, quats, s, height)
        sinks = np.maximum(sinks, (first - CHAIN_ROOM).max(axis=(1, 2)))
        if first.max() <= 0:
            continue
        # Newton steps on the deepest sphere of each frame, only on the frames that sink (a
        # frame clear of the ground keeps angle 0 throughout)
        sinking = np.nonzero(first.max(axis=-1) > 0)
        chain = (axis[sinking], pivot[sinking], arm[sinking],
                 np.broadcast_to(r, first.shape)[sinking])
        lift = np.zeros(len(sinking[0]))
        for _ in range(4):
            below, lifted = _chain_depth(lift, chain, moves[sinking], quats[sinking],
                                         s[sinking[0], 0], height)
            rise = rotate(quats[sinking][:, None], np.cross(
                chain[0][:, None], lifted - chain[1][:, None]) * s[sinking[0], 0])
            step = np.where(below > 0, below / np.maximum(rise[..., 1], 1e-3), 0.0)
            lift = np.clip(lift + np.minimum(step.max(axis=-1), 0.3), 0.0, CHAIN_LIFT_LIMIT)
        angle[sinking] = lift
        size, sigma = LIFT_EASE
        angle = gaussian_filter1d(maximum_filter1d(angle, size, axis=-1), sigma, axis=-1,
                                  mode="nearest")
        turn = axis_angle(axis.reshape(-1, 3), angle.ravel()).reshape(axis.shape + (3,))
        parent = rig.parents[root]
        w_parent = world_r[:, parent][clip_frames]
        done[root] = np.swapaxes(w_parent, -1, -2) @ turn @ world_r[:, root][clip_frames]
    order = np.array(sorted(done), dtype=np.int64)
    rotations = np.stack([quaternions(done[j]) for j in order], axis=-2) if len(order) else \
        np.zeros(clip_frames.shape + (0, 4))
    return order, rotations.astype(np.float32), sinks


def _chain_depth(angle: np.ndarray, chain: tuple, moves: np.ndarray, quats: np.ndarray,
                 s: np.ndarray, height) -> tuple[np.ndarray, np.ndarray]:
    """((..., c) how far each sphere of a chain (axis (..., 3), pivot (..., 3), arm
    (..., c, 3) from the pivot, radii broadcasting to (..., c)) turned up by angle (...) is
    below CHAIN_ROOM over the ground (metres; negative: above), and its centres (skeleton
    space)). The leading axes: (k, f) creatures and frames, or (n,) chosen frames, with
    moves (..., 3), quats (..., 4) and scales s (..., 1, 1) alike."""
    axis, pivot, arm, r = chain
    turn = axis_angle(axis.reshape(-1, 3), angle.ravel()).reshape(axis.shape + (3,))
    lifted = pivot[..., None, :] + np.einsum("...ab,...cb->...ca", turn, arm)
    world = moves[..., None, :] + rotate(quats[..., None, :], lifted * s)
    return height(world[..., 0], world[..., 2]) + r + CHAIN_ROOM - world[..., 1], lifted


def two_bone(world_r: np.ndarray, world_p: np.ndarray, parents: np.ndarray, hip: int,
             knee: int, foot: int, goal: np.ndarray) -> dict[int, np.ndarray]:
    """Joint-local rotations (..., 3, 3) of the hip, the knee and the foot that put the foot
    joint on goal (..., 3), for a pose in skeleton space (world_r (..., J, 3, 3), world_p
    (..., J, 3)). The knee bends in the leg's own plane to the goal's distance (stretching
    no further than REACH of the leg), the hip then aims the leg at it by the least rotation,
    and the foot keeps its pose. A one-bone leg (knee -1) only aims."""
    h, p = world_p[..., hip, :], world_p[..., foot, :]
    w_hip, w_foot = world_r[..., hip, :, :], world_r[..., foot, :, :]
    bend = np.broadcast_to(np.eye(3), w_hip.shape).copy()
    tip = p
    out = {}
    if knee >= 0:
        k = world_p[..., knee, :]
        upper, lower = k - h, p - k
        a, b = np.linalg.norm(upper, axis=-1), np.linalg.norm(lower, axis=-1)
        normal = np.cross(upper, lower)
        size = np.linalg.norm(normal, axis=-1, keepdims=True)
        # a straight leg bends about the hip's own X axis, as the run bends it
        normal = np.where(size > 1e-9 * (a * b)[..., None], normal / np.maximum(size, 1e-30),
                          w_hip[..., :, 0])
        want = np.clip(np.linalg.norm(goal - h, axis=-1), np.abs(a - b) + 1e-6,
                       REACH * (a + b))
        now = np.linalg.norm(p - h, axis=-1)
        angle_now = np.arccos(np.clip((a * a + b * b - now * now) / (2 * a * b), -1, 1))
        angle_want = np.arccos(np.clip((a * a + b * b - want * want) / (2 * a * b), -1, 1))
        # about (knee - hip) x (foot - knee) the lower leg turns towards the hip: closing
        bend = axis_angle(normal.reshape(-1, 3), (angle_now - angle_want).ravel()
                          ).reshape(bend.shape)
        tip = k + np.einsum("...ab,...b->...a", bend, lower)
        out[knee] = np.swapaxes(w_hip, -1, -2) @ bend @ world_r[..., knee, :, :]
    swing = _least_rotation(tip - h, goal - h)
    parent = parents[hip]
    w_parent = world_r[..., parent, :, :] if parent >= 0 else np.broadcast_to(
        np.eye(3), w_hip.shape)
    out[hip] = np.swapaxes(w_parent, -1, -2) @ swing @ w_hip
    # the foot keeps its pose: undo what its parent now turns by
    w_foot_parent = swing @ bend @ world_r[..., parents[foot], :, :]
    out[foot] = np.swapaxes(w_foot_parent, -1, -2) @ w_foot
    return out


def _least_rotation(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """(..., 3, 3) the smallest rotations taking directions a (..., 3) to b (..., 3)."""
    a = a / np.linalg.norm(a, axis=-1, keepdims=True)
    b = b / np.linalg.norm(b, axis=-1, keepdims=True)
    axis = np.cross(a, b)
    sin = np.linalg.norm(axis, axis=-1)
    cos = np.clip(np.sum(a * b, axis=-1), -1.0, 1.0)
    axis = np.where(sin[..., None] > 1e-12, axis / np.maximum(sin, 1e-30)[..., None],
                    np.array([1.0, 0.0, 0.0]))
    shape = a.shape[:-1]
    return axis_angle(axis.reshape(-1, 3), np.arctan2(sin, cos).ravel()).reshape(shape + (3, 3))


def _swing_blend(moves: np.ndarray, planted: np.ndarray) -> np.ndarray:
    """(k, f, n, 3) each foot's move from its rigid place: on a planted frame, moves
    (k, f, n, 3) there; in swing, from the last stance frame's move to the next's, eased by
    a smoothstep (the nearer stance's where only one is in the shot; none for a foot with
    no stance in the shot, which keeps its rigid place)."""
    k, f, n = planted.shape
    frame = np.arange(f)[None, :, None]
    last = np.maximum.accumulate(np.where(planted, frame, -1), axis=1)
    following = np.minimum.accumulate(np.where(planted, frame, f)[:, ::-1], axis=1)[:, ::-1]
    ks, ns = np.arange(k)[:, None, None], np.arange(n)[None, None]
    before = moves[ks, np.maximum(last, 0), ns]
    after = moves[ks, np.minimum(following, f - 1), ns]
    u = np.clip((frame - last) / np.maximum(following - last, 1), 0.0, 1.0)
    u = u * u * (3.0 - 2.0 * u)
    blend = np.where((last >= 0)[..., None], before, after)
    both = ((last >= 0) & (following < f))[..., None]
    blend = np.where(both, before + u[..., None] * (after - before), blend)
    blend = np.where(((last < 0) & (following >= f))[..., None], 0.0, blend)
    return np.where(planted[..., None], moves, blend)


def _stance_pins(xz: np.ndarray, planted: np.ndarray) -> np.ndarray:
    """(k, f, n, 2) for feet at xz (k, f, n, 2) planted (k, f, n): on each planted frame,
    the mean of the foot's places over that stance, where it is pinned so it does not
    slide (off a stance: the last stance's, or 0 before the first; _swing_blend reads the
    planted frames only)."""
    k, f, n = planted.shape
    before = np.concatenate([np.zeros((k, 1, n), bool), planted[:, :-1]], axis=1)
    run = np.cumsum(planted & ~before, axis=1)                      # stance number per foot
    key = (np.arange(k)[:, None, None] * n + np.arange(n)[None, None]) * (f + 1) + run
    count = np.bincount(key[planted], minlength=k * n * (f + 1))
    means = np.stack([np.bincount(key[planted], weights=xz[..., d][planted],
                                  minlength=k * n * (f + 1)) for d in range(2)], -1)
    means /= np.maximum(count, 1)[:, None]
    return means[key]
