"""The sweep's parameters, its error, and the chain and cap records it plans with."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np


class SweepError(ValueError):
    """The sweep cannot make a sound cage here; `joints` names where."""

    def __init__(self, message: str, joints: list[str]):
        super().__init__(message)
        self.joints = joints


@dataclass(frozen=True)
class SweepParams:
    ring_vertices: int = 8         # points per ring (even, so mirrored rings match)
    ring_spacing: float = 1.2      # rings every this many radii along a bone
    node_inflation: float = 1.19   # hull sphere radius over joint radius, for the CC limit


@dataclass
class _Chain:
    joints: list[int]              # joint ids from the parent side to the child side
    centres: np.ndarray            # (k, 3) sample centres, metres
    radii: np.ndarray              # (k,) sample radii, metres
    owner: np.ndarray              # (k,) joint nearest each sample (for fault messages)
    at_joint: np.ndarray           # (k,) bool: the sample is a joint's own sphere


@dataclass
class _Cap:
    """Where a chain leaves a hull joint. A sphere cap is a disc on the joint's sphere; when
    sibling chains overlap near the joint (fanned tails, close fingers) the hull takes in
    their first `absorbed` samples and the cap is the ring of the next sample instead."""

    node: int                      # the hull joint
    node_centre: np.ndarray        # (3,) metres
    node_radius: float             # metres, inflated
    direction: np.ndarray          # (3,) unit normal of the cap plane, out along the chain
    half_angle: float              # sphere caps: radians on the joint's sphere
    outward: np.ndarray            # (k, 3) the chain's samples from the joint out, metres
    outward_radii: np.ndarray      # (k,) their radii, metres
    limit: float                   # ring radius over sample radius (the limit-surface factor)
    absorbed: int = 0              # samples taken into the hull; k means the whole chain
    locked: bool = False           # widened to clear the cap facing it; never shrunk
    ring: list[int] | None = None  # cage vertex ids, once the chain is swept

    @property
    def whole(self) -> bool:
        return self.absorbed >= len(self.outward_radii)

    def disc(self) -> tuple[np.ndarray, float]:
        """The cap ring's centre (3,) and radius, metres."""
        if self.absorbed == 0:
            return (self.node_centre + self.node_radius * math.cos(self.half_angle)
                    * self.direction, self.node_radius * math.sin(self.half_angle))
        return self.outward[self.absorbed], float(self.outward_radii[self.absorbed]) * self.limit

    def absorb_one(self) -> None:
        """Move the cap one sample further out; its plane follows the chain there."""
        self.absorbed += 1
        if self.whole:
            return
        k, out = self.absorbed, self.outward
        ahead = out[k + 1] if k + 1 < len(out) else out[k]
        d = ahead - out[k - 1]
        self.direction = d / np.linalg.norm(d)


DEFAULT_PARAMS = SweepParams()   # a frozen default, shared
