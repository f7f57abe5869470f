"""The swing's knee fold (motion/legs.py: tuck_swing) on a hand-made leg."""

import math

import numpy as np

from bestiary.geometry import motion
from bestiary.geometry.motion.legs import KNEE_FLEX_AIM, knee_angle, tuck_swing
from bestiary.geometry.skeleton import Skeleton


def _splayed_leg() -> tuple[Skeleton, motion.Leg]:
    """A hip 0.3 m up, a knee out and up, and a foot 0.5 m out beside the hip."""
    positions = np.array([[0.0, 0.3, 0.0], [0.25, 0.4, 0.0], [0.5, 0.0, 0.0]])
    skel = Skeleton(names=("hip", "knee", "foot"), parents=np.array([-1, 0, 1]),
                    roles=(("leg",), ("leg",), ("foot",)), radii=np.full(3, 0.03),
                    positions=positions, frames=np.broadcast_to(np.eye(3), (3, 3, 3)).copy(),
                    joint_paths=("hip", "hip/knee", "hip/knee/foot"), spheres=np.zeros((0, 4)),
                    sphere_joint=np.zeros(0, dtype=np.int64))
    return skel, motion.Leg(0, 1, 2, (0, 1, 2), "L")


def test_when_a_splayed_leg_strides_across_its_reach_then_the_swing_folds_the_knee():
    skel, leg = _splayed_leg()
    s = np.linspace(0.0, 1.0, 20, endpoint=False)
    on = s < 0.5
    swing = np.where(on, 0.0, 0.5 * (1.0 - np.cos(2 * np.pi * (s - 0.5) / 0.5)))
    targets = np.stack([np.full(20, 0.5), np.zeros(20), np.where(on, 0.1 - 0.4 * s,
                                                                -0.1 + 0.4 * (s - 0.5))], -1)
    hips = np.broadcast_to(skel.positions[0], (20, 3))
    thigh, shin = np.linalg.norm(skel.positions[1] - skel.positions[0]), \
        np.linalg.norm(skel.positions[2] - skel.positions[1])
    before = knee_angle(thigh, shin, np.linalg.norm(targets - hips, axis=1))
    assert np.ptp(before) < math.radians(10.0)           # across the reach: barely bends
    tucked = tuck_swing(skel, leg, targets, hips, swing)
    after = knee_angle(thigh, shin, np.linalg.norm(tucked - hips, axis=1))
    assert np.ptp(after) >= KNEE_FLEX_AIM - 1e-9
    assert np.array_equal(tucked[on], targets[on])       # the stance is untouched
    # drawn in towards the hip, not sideways: each frame's foot stays on its hip-ray
    ray = np.cross(tucked - hips, targets - hips)
    assert np.abs(ray).max() < 1e-12
    # a knee that already flexes enough keeps its targets (this one: to rounding)
    assert np.allclose(tuck_swing(skel, leg, tucked, hips, swing), tucked, rtol=0, atol=1e-12)
    assert tuck_swing(skel, leg, tucked, hips, np.zeros(20)) is tucked     # no swing
