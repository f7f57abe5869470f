"""Posing and baking a clip: the plan of what moves each joint (extra turns, steady joints,
the feet's IK targets, the body's offset), forward kinematics over every frame at once, and
the analytic two-bone IK that plants the feet; baked as joint-local transforms (no pxr here).

Conventions as in skeleton.py: column vectors, world = R @ local, metres, +Z forward, +Y up.
A cycle is authored in place: the body stays near the origin and planted feet slide
backwards at the body's speed, so that adding the root motion (speed x time along +Z, which
the world stage applies) leaves them fixed on the ground.
"""

from __future__ import annotations

import dataclasses
import weakref
from dataclasses import dataclass, field

import numpy as np

from bestiary.geometry.arrays import cross
from bestiary.geometry.motion.legs import Leg
from bestiary.geometry.rotations import align, axis_angle, frame_of, quaternions
from bestiary.geometry.skeleton import Skeleton, first_of_role


@dataclass
class Clip:
    """A baked cycle. Arrays are per frame f (n_frames) and joint j, in joint-local space:
    translations (f, j, 3) metres, rotations (f, j, 4) unit quaternions (w, x, y, z), scales
    (j, 3). world_positions (f, j, 3): the joints in skeleton space, for checks.
    stance: foot joint -> (f,) bool, planted on that frame. root_motion: (3,) metres the body
    travels per cycle; speed in m/s."""

    name: str
    gait: str
    fps: float
    cycle_frames: int
    translations: np.ndarray
    rotations: np.ndarray
    scales: np.ndarray
    world_positions: np.ndarray
    root_motion: np.ndarray
    speed: float
    stance: dict[int, np.ndarray] = field(default_factory=dict)

    @property
    def n_frames(self) -> int:
        return len(self.rotations)


@dataclass(frozen=True)
class GaitParams:
    fps: float = 24.0
    cycle_frames: int = 0          # 0: from the stride frequency
    gait: str = "auto"             # auto | walk | trot | pace | gallop (quadrupeds)
    froude: float = 1.0            # run: Fr = v^2 / (g h)
    gallop_froude: float = 3.0     # a quadruped's run (a gallop, from 2.5), with gait auto
    step_height: float = 0.1       # swing lift at a walk, of the leg's length (more, faster)
    min_frames: int = 72           # clips repeat whole cycles to at least this many frames



@dataclass
class Plan:
    """What moves each joint: extra local rotations (axis in rest world space, angles (f,)),
    joints whose world rotation holds its rest value, and leg IK targets."""

    sway: dict[int, list[tuple[np.ndarray, np.ndarray]]] = field(default_factory=dict)
    steady: set[int] = field(default_factory=set)
    targets: dict[int, np.ndarray] = field(default_factory=dict)   # foot -> (f, 3)
    folds: dict[int, np.ndarray] = field(default_factory=dict)     # foot -> (f,) radians
    elbows: list[int] = field(default_factory=list)                # joints bent to carry arms
    root_offset: np.ndarray | None = None                          # (f, 3)

    def add(self, joint: int, axis, angles: np.ndarray) -> None:
        self.sway.setdefault(joint, []).append((np.asarray(axis, dtype=np.float64), angles))

    def copy(self) -> Plan:
        """A plan to add trial turns to: its own sway lists, the rest shared."""
        return dataclasses.replace(self, sway={j: list(v) for j, v in self.sway.items()})


def chain_shares(skeleton: Skeleton) -> dict:
    """role -> f(total degrees) -> radians per joint: a sway spread over a chain's joints, so
    a 20-joint tail or neck bends as far in all as a 3-joint one (rotations accumulate down
    a chain)."""
    def share(role: str):
        joints = [j for j, r in enumerate(skeleton.roles) if role in r]
        chains = max(len(first_of_role(skeleton, role)), 1)
        if role == "tail":
            # a curl's joints bend about axes that turn with it, so their sways cancel
            # rather than add up: only the joints of the straight run count
            joints = [j for j in joints if not in_curl(skeleton, j)]
        per_chain = max(len(joints) / chains, 1.0)
        return lambda degrees: np.radians(degrees) / per_chain

    return {role: share(role) for role in ("spine", "neck", "tail")}


def in_curl(skeleton: Skeleton, joint: int) -> bool:
    """Whether the bone into tail joint `joint` turns over 60 degrees from its tail's second
    bone (the first can leave the body at an angle of its own): a curled tail's spiral."""
    roles, parents, positions = skeleton.roles, skeleton.parents, skeleton.positions
    chain = [joint]                  # from the joint back to its tail's first joint
    while parents[chain[-1]] >= 0 and "tail" in roles[parents[chain[-1]]]:
        chain.append(int(parents[chain[-1]]))
    reference = chain[-2] if len(chain) > 1 else joint
    if parents[joint] < 0:
        return False
    bone = positions[joint] - positions[parents[joint]]
    start = positions[reference] - positions[parents[reference]]
    cos = bone @ start / max(np.linalg.norm(bone) * np.linalg.norm(start), 1e-12)
    return bool(cos < 0.5)


def with_ancestors(parents: np.ndarray, joints) -> set[int]:
    """`joints` and every joint above them: a set pose can pose alone."""
    closed: set[int] = set()
    for j in joints:
        j = int(j)
        while j >= 0 and j not in closed:
            closed.add(j)
            j = int(parents[j])
    return closed


def bake(skeleton: Skeleton, plan: Plan, legs: list[Leg], name: str, gait: str,
          fps: float, cycle: int) -> Clip:
    """Forward kinematics with the plan's sways, steady joints and leg IK, frame-vectorised."""
    parents = skeleton.parents
    n_joints = len(parents)
    world_r, world_p, offsets = pose(skeleton, plan, legs)
    n_frames = len(world_p)
    local_r = world_r.copy()
    child = np.flatnonzero(parents >= 0)
    local_r[:, child] = np.swapaxes(world_r[:, parents[child]], -1, -2) @ world_r[:, child]
    translations = np.broadcast_to(offsets, (n_frames, n_joints, 3)).copy()
    roots = np.flatnonzero(parents < 0)
    translations[:, roots] = world_p[:, roots]
    return Clip(name=name, gait=gait, fps=fps, cycle_frames=cycle,
                translations=translations, rotations=quaternions(local_r),
                scales=np.ones((n_joints, 3)), world_positions=world_p,
                root_motion=np.zeros(3), speed=0.0)


def pose(skeleton: Skeleton, plan: Plan, legs: list[Leg], joints: set[int] | None = None
          ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(world rotations (f, j, 3, 3), world positions (f, j, 3), rest offsets (j, 3) in the
    parent's frame) of every joint, or of `joints` alone (a set closed under parents; the
    others stay zero)."""
    parents, frames, pos = skeleton.parents, skeleton.frames, skeleton.positions
    n_joints = len(parents)
    n_frames = len(plan.root_offset)
    rest_local, offsets = _rest(skeleton)
    world_r = np.zeros((n_frames, n_joints, 3, 3))
    world_p = np.zeros((n_frames, n_joints, 3))
    ik: dict[int, np.ndarray] = {}
    by_hip = {leg.hip: leg for leg in legs}
    for j in range(n_joints):
        if joints is not None and j not in joints:
            continue
        p = parents[j]
        if p < 0:
            world_r[:, j] = frames[j]
            world_p[:, j] = pos[j] + plan.root_offset
        else:
            world_r[:, j] = world_r[:, p] @ rest_local[j]
            world_p[:, j] = world_p[:, p] + np.einsum("fab,b->fa", world_r[:, p], offsets[j])
        for axis, angles in plan.sway.get(j, []):
            # turn about a rest-world axis, carried along by the parent's motion
            carried = (world_r[:, p] @ frames[p].T @ axis) if p >= 0 else \
                np.broadcast_to(axis, (n_frames, 3))
            world_r[:, j] = axis_angle(carried, angles) @ world_r[:, j]
        if j in plan.steady:
            world_r[:, j] = frames[j]
        if j in by_hip and by_hip[j].foot in plan.targets:
            ik.update(_two_bone(skeleton, by_hip[j], world_r, world_p, plan.targets,
                                plan.folds.get(by_hip[j].foot)))
        if j in ik:
            world_r[:, j] = ik[j]
    return world_r, world_p, offsets


# per skeleton: its rest pose's local rotations and offsets, and each leg's rest bend; a
# clip's stride search poses one skeleton a dozen times, and these cost a tenth of a posing
_REST: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()


def _rest(skeleton: Skeleton) -> tuple[np.ndarray, np.ndarray]:
    """(rest local rotations (j, 3, 3), rest offsets (j, 3) in the parent's frame, metres),
    made once per skeleton (its arrays are never changed in place)."""
    cached = _REST.setdefault(skeleton, {})
    if "rest" not in cached:
        parents, frames, pos = skeleton.parents, skeleton.frames, skeleton.positions
        rest_local = frames.copy()
        offsets = np.zeros((len(parents), 3))
        for j in range(len(parents)):
            p = parents[j]
            if p >= 0:
                rest_local[j] = frames[p].T @ frames[j]
                offsets[j] = frames[p].T @ (pos[j] - pos[p])
        cached["rest"] = rest_local, offsets
    return cached["rest"]


def _leg_rest(skeleton: Skeleton, leg: Leg) -> tuple:
    """(thigh, shin (metres), bend axis (3,), side (+-1), the thigh's and the shin's rest
    frames transposed (1, 3, 3)): a two-bone leg's rest bend, made once per leg."""
    cached = _REST.setdefault(skeleton, {})
    if leg not in cached:
        pos, frames = skeleton.positions, skeleton.frames
        h0, k0, f0 = pos[leg.hip], pos[leg.knee], pos[leg.foot]
        a, b = np.linalg.norm(k0 - h0), np.linalg.norm(f0 - k0)
        bend = np.cross(k0 - h0, f0 - k0)
        if np.linalg.norm(bend) < 1e-9 * a * b:   # a straight leg: bend about the hip's X axis
            bend = frames[leg.hip][:, 0]
        bend = bend / np.linalg.norm(bend)
        u0 = (f0 - h0) / np.linalg.norm(f0 - h0)
        side = np.sign(np.dot(np.cross(bend, u0), k0 - h0)) or 1.0
        # align()'s second factor, the same for every frame
        thigh_t, shin_t = (np.swapaxes(frame_of(v, bend), -1, -2) for v in (k0 - h0, f0 - k0))
        cached[leg] = a, b, bend, side, thigh_t, shin_t
    return cached[leg]


def _two_bone(skeleton: Skeleton, leg: Leg, world_r, world_p, targets,
              fold: np.ndarray | None = None) -> dict[int, np.ndarray]:
    """World rotations (f, 3, 3) for the hip, knee and foot that put the foot on its target:
    the knee bends in the rest pose's bend plane (carried by the body), the joints between
    knee and foot ride rigidly, and the foot keeps its rest orientation (planted flat)."""
    frames, pos, parents = skeleton.frames, skeleton.positions, skeleton.parents
    hip, knee, foot = leg.hip, leg.knee, leg.foot
    target = targets[foot]
    h_now = world_p[:, hip]
    parent = parents[hip]
    carry = world_r[:, parent] @ frames[parent].T if parent >= 0 else \
        np.broadcast_to(np.eye(3), (len(target), 3, 3))
    out = {foot: np.broadcast_to(frames[foot], (len(target), 3, 3)).copy()}
    if fold is not None:
        # in swing the foot folds its toes back and up, about the body's side axis
        side_axis = np.einsum("fab,b->fa", carry, [1.0, 0.0, 0.0])
        out[foot] = axis_angle(side_axis, fold) @ out[foot]
    if knee < 0:   # one bone: aim it
        rest_dir = pos[foot] - pos[hip]
        side = frames[hip][:, 0]
        out[hip] = align(rest_dir, side, target - h_now,
                         np.einsum("fab,b->fa", carry, side)) @ frames[hip]
        return out
    a, b, bend, side, thigh_t, shin_t = _leg_rest(skeleton, leg)
    axis = np.einsum("fab,b->fa", carry, bend)                                   # (f, 3)
    reach = target - h_now
    d = np.clip(np.linalg.norm(reach, axis=1), abs(a - b) + 1e-9, (a + b) * (1 - 1e-9))
    u = reach / np.linalg.norm(reach, axis=1, keepdims=True)
    w = side * cross(axis, u)
    w /= np.linalg.norm(w, axis=1, keepdims=True)
    cos_hip = np.clip((a * a + d * d - b * b) / (2 * a * d), -1.0, 1.0)
    knee_now = h_now + a * (cos_hip[:, None] * u + np.sqrt(1 - cos_hip ** 2)[:, None] * w)
    # align(rest bone, bend, bone now, axis), its rest half made once
    out[hip] = frame_of(knee_now - h_now, axis) @ thigh_t @ frames[hip]
    out[knee] = frame_of(target - knee_now, axis) @ shin_t @ frames[knee]
    return out
