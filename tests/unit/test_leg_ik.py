"""Per-instance leg IK (geometry/leg_ik.py) on a small leg: feet on uneven ground, planted
feet held still, the body lowered where a leg cannot reach, and extents that hold the pose."""

import numpy as np

from bestiary.geometry.leg_ik import (
    Rig,
    forward_kinematics,
    joint_bounds,
    lift_chains,
    own_rotations,
    plant_feet,
    posed_joints,
)
from bestiary.geometry.rotations import axis_angle, matrices, quaternions

FRAMES = 24


def leg_rig() -> Rig:
    """pelvis -> hip -> knee -> foot -> toe, one leg a side; the hips swing about X: planted
    (hip straight back) on frames 0-11, swung forward and up on 12-23."""
    parents = np.array([-1, 0, 1, 2, 3, 0, 5, 6, 7])
    offsets = np.array([[0.0, 0.5, 0.0],
                        [0.1, -0.05, 0.0], [0.0, -0.22, 0.03], [0.0, -0.2, -0.03],
                        [0.0, -0.02, 0.06],
                        [-0.1, -0.05, 0.0], [0.0, -0.22, 0.03], [0.0, -0.2, -0.03],
                        [0.0, -0.02, 0.06]])
    swing = np.where(np.arange(FRAMES) < 12, 0.0,
                     0.6 * np.sin(np.pi * (np.arange(FRAMES) - 11) / 13))
    local = np.broadcast_to(np.eye(3), (FRAMES, len(parents), 3, 3)).copy()
    local[:, 1] = axis_angle(np.array([1.0, 0.0, 0.0]), -swing)
    local[:, 5] = axis_angle(np.array([1.0, 0.0, 0.0]), -swing[::-1])
    local[:, 2] = axis_angle(np.array([1.0, 0.0, 0.0]), np.full(FRAMES, 0.3))
    local[:, 6] = local[:, 2]
    return Rig(parents=parents, translations=np.broadcast_to(offsets, (FRAMES, 9, 3)).copy(),
               rotations=quaternions(local), feet=np.array([3, 7]), hips=np.array([1, 5]),
               knees=np.array([2, 6]))


def bumpy(x, z):
    return 0.06 * np.sin(4.0 * x) * np.cos(3.0 * z) + 0.05 * z


def run(rig: Rig, height, drift: float = 0.0, k: int = 3, frames: int = 48):
    """Creatures walking +Z over `height` at the clip's pace, each a phase apart, stood
    rigidly at the clip's own height, with a sideways `drift` (m a frame) of the root."""
    clip_frames = (np.arange(frames)[None] + 5 * np.arange(k)[:, None]) % FRAMES
    roots = np.zeros((k, frames, 3))
    roots[..., 0] = np.arange(k)[:, None] + drift * np.arange(frames)
    roots[..., 2] = 0.02 * np.arange(frames)
    roots[..., 1] = height(roots[..., 0], roots[..., 2])
    quats = np.tile([1.0, 0.0, 0.0, 0.0], (k, frames, 1))
    low = rig.pose[1][:, rig.feet, 1].min()
    rest = np.full(2, 0.03)              # the foot joint's height over the sole
    roots[..., 1] -= low - 0.03
    return clip_frames, roots, quats, rest


def posed_feet(rig, clip_frames, roots, joints, rotations):
    """(k, f, n, 3) world feet of creatures playing their own rotations."""
    out = []
    for c, r, own in zip(clip_frames, roots, rotations, strict=True):
        full = own_rotations(rig, c, {"joints": joints, "rotations": own})
        out.append(r[:, None] + posed_joints(rig, full, c)[:, rig.feet])
    return np.array(out)


def test_when_the_ground_is_uneven_then_every_foot_meets_it_and_the_rest_plays_the_clip():
    rig = leg_rig()
    clip_frames, roots, quats, rest = run(rig, bumpy)
    roots_out, joints, rotations, targets, need = plant_feet(rig, clip_frames, roots, quats,
                                                       np.ones(3), bumpy, rest)
    assert sorted(joints.tolist()) == [1, 2, 3, 5, 6, 7]    # hips, knees, feet
    feet = posed_feet(rig, clip_frames, roots_out, joints, rotations)
    assert np.abs(feet - targets).max() < 2e-4     # float32 rotations
    planted = rig.planted[clip_frames]
    gap = feet[..., 1] - bumpy(feet[..., 0], feet[..., 2]) - rest
    assert np.abs(gap[planted]).max() < 2e-4
    # without the IK the same rigid bodies leave planted feet centimetres off the ground
    rigid = roots[..., None, :] + rig.pose[1][:, rig.feet][clip_frames]
    off = np.abs((rigid[..., 1] - bumpy(rigid[..., 0], rigid[..., 2]) - rest)[planted]).max()
    assert off > 0.02 and need.max() >= off - 1e-9
    # the feet keep the clip's pose (soles as planted), and the toes ride them
    for c, own in zip(clip_frames, rotations, strict=True):
        full = own_rotations(rig, c, {"joints": joints, "rotations": own})
        world_r, _ = forward_kinematics(rig.parents, matrices(full), rig.translations[c])
        assert np.abs(world_r[:, rig.feet] - rig.pose[0][c][:, rig.feet]).max() < 1e-5


def test_when_the_body_drifts_then_planted_feet_stay_put_for_their_stance():
    rig = leg_rig()
    clip_frames, roots, quats, rest = run(rig, bumpy, drift=0.004)
    roots_out, joints, rotations, _, _ = plant_feet(rig, clip_frames, roots, quats,
                                                 np.ones(3), bumpy, rest)
    feet = posed_feet(rig, clip_frames, roots_out, joints, rotations)
    planted = rig.planted[clip_frames]
    for k in range(len(feet)):
        for n in range(2):
            on = np.concatenate([[False], planted[k, :, n], [False]])
            starts, ends = np.flatnonzero(on[1:] & ~on[:-1]), np.flatnonzero(~on[1:] & on[:-1])
            for a, b in zip(starts, ends, strict=True):
                track = feet[k, a:b, n][:, [0, 2]]
                assert np.linalg.norm(track - track[0], axis=1).max() < 2e-4
    # the rigid body's feet slide 4 mm a frame with it
    rigid = roots[..., None, :] + rig.pose[1][:, rig.feet][clip_frames]
    assert np.ptp(rigid[0, :12, 0, 0]) > 0.04


def test_when_the_ground_falls_away_under_a_foot_then_the_body_comes_down_to_reach_it():
    rig = leg_rig()

    def ditch(x, z):   # 12 cm down under the left feet only
        return np.where(np.asarray(x) % 1.0 < 0.5, -0.12, 0.0) + 0.0 * np.asarray(z)

    clip_frames, roots, quats, rest = run(rig, lambda x, z: np.zeros_like(x))
    roots_out, joints, rotations, targets, need = plant_feet(rig, clip_frames, roots, quats,
                                                       np.ones(3), ditch, rest)
    assert (roots_out[..., 1] < roots[..., 1] - 0.05).all()
    feet = posed_feet(rig, clip_frames, roots_out, joints, rotations)
    planted = rig.planted[clip_frames]
    assert np.abs((feet - targets)[..., 1][planted]).max() < 0.005
    # eased: the body comes down smoothly
    assert np.abs(np.diff(roots_out[..., 1], 2, axis=1)).max() < 0.01


def test_the_joint_bounds_hold_every_joint_of_the_bent_pose():
    rig = leg_rig()
    clip_frames, roots, quats, rest = run(rig, bumpy)
    _, joints, rotations, _, _ = plant_feet(rig, clip_frames, roots, quats, np.ones(3), bumpy,
                                         rest)
    boxes = joint_bounds(rig, clip_frames, joints, rotations)
    for c, own, box in zip(clip_frames, rotations, boxes, strict=True):
        full = own_rotations(rig, c, {"joints": joints, "rotations": own})
        _, world_p = forward_kinematics(rig.parents, matrices(full), rig.translations[c])
        assert np.allclose(box[:, 0], world_p.min(axis=1), atol=1e-6)
        assert np.allclose(box[:, 1], world_p.max(axis=1), atol=1e-6)


def test_when_the_ground_is_flat_then_the_legs_need_no_bending():
    rig = leg_rig()
    flat = lambda x, z: np.zeros_like(x)   # noqa: E731
    clip_frames, roots, quats, rest = run(rig, flat)
    roots_out, _, _, _, need = plant_feet(rig, clip_frames, roots, quats, np.ones(3), flat,
                                          rest)
    assert need.max() < 1e-6 and np.array_equal(roots_out, roots)


def tailed_rig() -> tuple[Rig, np.ndarray, np.ndarray, np.ndarray]:
    """leg_rig with a three-bone tail off the pelvis, straight back and a little down; its
    body spheres (F, s, 3) at the tail joints, their radii and the joints they ride."""
    legs = leg_rig()
    parents = np.concatenate([legs.parents, [0, 9, 10]])
    offsets = np.concatenate([legs.translations[0], [[0.0, -0.02, -0.15], [0.0, -0.03, -0.2],
                                                     [0.0, -0.03, -0.2]]])
    rotations = np.concatenate([legs.rotations, np.tile([1.0, 0.0, 0.0, 0.0],
                                                        (FRAMES, 3, 1))], axis=1)
    rig = Rig(parents=parents, translations=np.broadcast_to(offsets, (FRAMES, 12, 3)).copy(),
              rotations=rotations, feet=legs.feet, hips=legs.hips, knees=legs.knees,
              chains=np.array([9]))
    bone_joint = np.array([9, 10, 11])
    return rig, rig.pose[1][:, bone_joint], np.full(3, 0.03), bone_joint


def test_when_the_ground_rises_behind_then_the_tail_is_lifted_clear_of_it():
    rig, bones, radii, bone_joint = tailed_rig()

    def rising_behind(x, z):   # a bank behind the creatures, 66 cm up at 55 cm back
        return np.clip(-np.asarray(z), 0.0, None) * 1.2 + 0.0 * np.asarray(x)

    clip_frames, roots, quats, rest = run(rig, lambda x, z: np.zeros_like(x), k=2,
                                          frames=24)
    roots[..., 2] = 0.0                     # standing at the foot of the bank
    joints, rotations, sinks = lift_chains(rig, [9], bones, radii, bone_joint, clip_frames,
                                           roots, quats, np.ones(2), rising_behind)
    assert joints.tolist() == [9] and sinks.min() > 0.05     # the clip's tail is in the bank
    for c, own, r in zip(clip_frames, rotations, roots, strict=True):
        full = own_rotations(rig, c, {"joints": joints, "rotations": own})
        _, world_p = forward_kinematics(rig.parents, matrices(full), rig.translations[c])
        tail = r[:, None] + world_p[:, bone_joint]
        bottoms = tail[..., 1] - radii
        assert (bottoms >= rising_behind(tail[..., 0], tail[..., 2]) - 1e-3).all()
        # only the tail moved
        assert np.allclose(world_p[:, :9], rig.pose[1][c][:, :9])


def test_a_turning_creature_leads_with_its_head_and_a_straight_one_keeps_its_clip():
    """Before, a creature turned as a board on a turntable: its head kept the clip's pose.
    Now its neck turns about the body's up towards the heading of the next HEAD_LEAD
    seconds (HEAD_SHARE of it, at most HEAD_LIMIT), and running straight it keeps the
    clip's rotation exactly."""
    from bestiary.geometry.leg_ik import HEAD_LEAD, HEAD_LIMIT, HEAD_SHARE, turn_heads

    rig = leg_rig()
    # a neck and a head off the pelvis, reaching forward
    parents = np.concatenate([rig.parents, [0, 9]])
    translations = np.concatenate([rig.translations, np.broadcast_to(
        [[0.0, 0.1, 0.3], [0.0, 0.0, 0.25]], (FRAMES, 2, 3))], axis=1)
    rotations = np.concatenate([rig.rotations, np.broadcast_to(
        quaternions(axis_angle(np.array([1.0, 0.0, 0.0]), np.array([-0.4, 0.2]))),
        (FRAMES, 2, 4))], axis=1)
    rig = Rig(parents=parents, translations=translations, rotations=rotations, feet=rig.feet,
              hips=rig.hips, knees=rig.knees, heads=np.array([9]))
    fps, f = 24.0, 48
    frames = (np.arange(f) % FRAMES)[None].repeat(2, axis=0)
    # one runs straight; the other turns towards +X at 1 rad/s from frame 24 on
    headings = np.zeros((2, f))
    headings[1] = np.maximum(np.arange(f) - 24, 0) / fps
    joints, looks = turn_heads(rig, frames, headings, fps)
    assert joints.tolist() == [9]
    straight = own_rotations(rig, frames[0], {"joints": joints, "rotations": looks[0]})
    assert np.allclose(straight, rig.rotations[frames[0]], atol=1e-6)
    turned = posed_joints(rig, own_rotations(rig, frames[1], {"joints": joints,
                                                               "rotations": looks[1]}), frames[1])
    clip = rig.pose[1][frames[1]]
    # the head's yaw against the clip's, seen from above: towards +X ahead of the body's turn
    gaze = turned[:, 10] - turned[:, 9]
    plain = clip[:, 10] - clip[:, 9]
    yaw = np.arctan2(gaze[:, 0], gaze[:, 2]) - np.arctan2(plain[:, 0], plain[:, 2])
    lead = round(HEAD_LEAD * fps)
    expect = np.clip(HEAD_SHARE * (headings[1][np.minimum(np.arange(f) + lead, f - 1)]
                                   - headings[1]), 0.0, HEAD_LIMIT)
    assert np.allclose(yaw, expect, atol=1e-5)
    assert yaw[:24 - lead].max() < 1e-9 and yaw[24 - lead + 2] > 0.0   # before the body turns
    # nothing but the neck and what hangs off it moves
    assert np.allclose(turned[:, :9], clip[:, :9], atol=1e-9)
