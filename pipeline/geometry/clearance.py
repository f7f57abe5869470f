"""Clearance between a creature's chains (arms with their hands and fingers, necks, tails,
legs with their feet and toes): do two chains that do not meet in the genome go into each
other, as round cones of the joints' radii, at rest or on some frame of a clip? Positions
in metres; depths in sections (the body plan's unit).
"""

from __future__ import annotations

import weakref
from dataclasses import dataclass

import numpy as np

from bestiary.geometry.skeleton import Skeleton

CHAIN_ROLES = ("arm", "neck", "tail", "leg")
# the ends of a chain, which the skin covers as much as its bones: a hand and its fingers
# are the arm's, a foot and its toes the leg's
CHAIN_ENDS = {"hand": "arm", "finger": "arm", "foot": "leg"}


@dataclass(frozen=True)
class ChainSamples:
    """Points along the bones of every chain, each chain's first bone left out (chains that
    leave one joint meet there in the genome): point i lies `t[i]` of the way from joint
    `start[i]` to joint `end[i]` with radius `radius[i]` (metres), on chain `owner[i]`
    (the chain's first joint) of role `role[i]`. Arrays of shape (n,)."""
    start: np.ndarray
    end: np.ndarray
    t: np.ndarray
    radius: np.ndarray
    owner: np.ndarray
    role: np.ndarray

    def points(self, positions: np.ndarray, which: np.ndarray | None = None) -> np.ndarray:
        """(f, n, 3) the points on frames `positions` (f, J, 3); of the samples indexed by
        `which` alone, if given."""
        pick = slice(None) if which is None else which
        t = self.t[None, pick, None]
        return positions[:, self.start[pick]] * (1.0 - t) + positions[:, self.end[pick]] * t


def chain_samples(skel: Skeleton, per_bone: int = 6) -> ChainSamples | None:
    """ChainSamples of the skeleton's arms, necks, tails and legs, hands, fingers, feet and
    toes included (CHAIN_ENDS; None without any bone beyond a chain's first). Made once per
    skeleton and size (a run's keeps ask for them half a dozen times); read-only arrays."""
    cached = _SAMPLES.setdefault(skel, {})
    if per_bone not in cached:
        cached[per_bone] = _chain_samples(skel, per_bone)
    return cached[per_bone]


_SAMPLES: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()


def _chain_samples(skel: Skeleton, per_bone: int) -> ChainSamples | None:
    """chain_samples, made."""
    par, rad = skel.parents, skel.radii
    roles = [{CHAIN_ENDS.get(r, r) for r in joint} for joint in skel.roles]
    chain = np.full(len(par), -1)
    for j in range(len(par)):
        mine = set(roles[j]) & set(CHAIN_ROLES)
        if mine:
            p = par[j]
            chain[j] = chain[p] if p >= 0 and chain[p] >= 0 and mine & set(roles[p]) else j
    bones = [(par[j], j) for j in range(len(par))
             if chain[j] >= 0 and par[j] >= 0 and chain[par[j]] == chain[j]]
    if not bones:
        return None
    a, b = (np.array([bone[k] for bone in bones]) for k in (0, 1))
    t = np.tile(np.linspace(0.0, 1.0, per_bone), len(bones))
    start, end = np.repeat(a, per_bone), np.repeat(b, per_bone)
    owner = chain[end]
    role = np.array([sorted({r for r in roles[c] if r in CHAIN_ROLES})[0] for c in owner])
    arrays = (start, end, t, rad[start] * (1.0 - t) + rad[end] * t, owner, role)
    for array in arrays:
        array.flags.writeable = False       # shared by every caller
    return ChainSamples(*arrays)


def depth_between(samples: ChainSamples, positions: np.ndarray, a: np.ndarray,
                  b: np.ndarray, within: float = np.inf) -> tuple[float, int, int]:
    """(how far (metres) a point of the samples picked by mask `a` goes into one of a
    different chain picked by mask `b`, at worst over the frames `positions` (f, J, 3);
    <= 0: apart; -inf when nothing is compared, and the two points' indices). With
    `within` (metres), only pairs that may come within that of touching are measured
    (their boxes over the frames, grown by the radii and `within`, meet: _boxes_meet):
    exact wherever the depth is above -within, -inf when no pair is."""
    ia, ib = np.flatnonzero(a), np.flatnonzero(b)
    if not len(ia) or not len(ib):
        return -np.inf, -1, -1
    pa, pb = samples.points(positions, ia), samples.points(positions, ib)
    ra, rb = samples.radius[ia], samples.radius[ib]
    if np.isfinite(within):
        grow_a, grow_b = (ra + within)[:, None], rb[:, None]
        boxes_a = (pa.min(axis=0) - grow_a, pa.max(axis=0) + grow_a)
        boxes_b = (pb.min(axis=0) - grow_b, pb.max(axis=0) + grow_b)
        i_pair, k_pair = _boxes_meet(samples, positions.shape[1], ia, ib, boxes_a, boxes_b)
    else:
        i_pair, k_pair = np.nonzero(samples.owner[ia][:, None] != samples.owner[ib][None])
    if not len(i_pair):
        return -np.inf, -1, -1
    nearest = np.full(len(i_pair), np.inf)     # least squared distance over the frames
    for start in range(0, len(i_pair), PAIR_CHUNK):   # memory stays small
        i, k = i_pair[start:start + PAIR_CHUNK], k_pair[start:start + PAIR_CHUNK]
        diff = pa[:, i] - pb[:, k]                                             # (f, p, 3)
        nearest[start:start + PAIR_CHUNK] = np.add.reduce(diff * diff, axis=-1).min(axis=0)
    # np.linalg.norm's own sum, so the depths are the same to the bit; one square root
    depth = ra[i_pair] + rb[k_pair] - np.sqrt(nearest)
    best = int(np.argmax(depth))
    return float(depth[best]), int(ia[i_pair[best]]), int(ib[k_pair[best]])


PAIR_CHUNK = 512   # sample pairs measured at once over every frame


def _boxes_meet(samples: ChainSamples, n_joints: int, ia: np.ndarray, ib: np.ndarray,
                boxes_a: tuple[np.ndarray, np.ndarray], boxes_b: tuple[np.ndarray, np.ndarray]
                ) -> tuple[np.ndarray, np.ndarray]:
    """(i, k): the pairs of samples ia[i] and ib[k] on different chains whose boxes meet,
    boxes_a = (low, high) (m, 3) and boxes_b (n, 3), in row-major order (as np.nonzero
    gives them). The boxes of each bone's samples are met first: a bone pair stands for a
    few dozen sample pairs, and most bones are far apart; only the sample pairs of bones
    whose boxes meet are tested, the same test, so the pairs are the same."""
    bones = []
    for picked, (low, high) in ((ia, boxes_a), (ib, boxes_b)):
        key, of_bone = np.unique(samples.start[picked] * n_joints + samples.end[picked],
                                 return_inverse=True)
        counts = np.bincount(of_bone, minlength=len(key))
        order = np.argsort(of_bone, kind="stable")
        table = np.full((len(key), int(counts.max())), -1, dtype=np.intp)
        table[of_bone[order], np.arange(len(picked)) - np.repeat(np.cumsum(counts) - counts,
                                                                 counts)] = order
        bone_low = np.full((len(key), 3), np.inf)
        bone_high = np.full((len(key), 3), -np.inf)
        np.minimum.at(bone_low, of_bone, low)
        np.maximum.at(bone_high, of_bone, high)
        bones.append((table, bone_low, bone_high))
    (table_a, low_a, high_a), (table_b, low_b, high_b) = bones
    bone_i, bone_k = np.nonzero(((low_a[:, None] <= high_b[None])
                                 & (low_b[None] <= high_a[:, None])).all(-1))
    i = np.broadcast_to(table_a[bone_i][:, :, None], (len(bone_i), table_a.shape[1],
                                                      table_b.shape[1])).ravel()
    k = np.broadcast_to(table_b[bone_k][:, None, :], (len(bone_k), table_a.shape[1],
                                                      table_b.shape[1])).ravel()
    keep = (i >= 0) & (k >= 0)
    i, k = i[keep], k[keep]
    (low_a, high_a), (low_b, high_b) = boxes_a, boxes_b
    keep = (samples.owner[ia][i] != samples.owner[ib][k]) \
        & ((low_a[i] <= high_b[k]) & (low_b[k] <= high_a[i])).all(-1)
    i, k = i[keep], k[keep]
    order = np.argsort(i * len(ib) + k)      # each sample pair comes from one bone pair
    return i[order], k[order]


def chain_overlap(skel: Skeleton, section: float, positions: np.ndarray | None = None
                  ) -> tuple[float, tuple[str, str]]:
    """(how far (sections) the bones of two different chains (arms, necks, tails, legs) go
    into each other, as round cones of the joints' radii, at worst (<= 0: apart), and the
    two chains' roles): at rest, or on the worst of the frames `positions` (f, J, 3) of a
    clip. Each chain's first bone is left out: chains that leave one joint meet there in
    the genome."""
    samples = chain_samples(skel)
    if samples is None:
        return -np.inf, ("", "")
    frames = skel.positions[None] if positions is None else np.asarray(positions)
    every = np.ones(len(samples.t), dtype=bool)
    depth, i, k = depth_between(samples, frames, every, every)
    return depth / section, tuple(sorted((str(samples.role[i]), str(samples.role[k]))))
