"""A body-aligned frame at every skin point, for laying coats out along the anatomy (no pxr).

The skeleton is cut into chains of one kind (trunk, neck, head, tail, limb): a bone belongs
to the chain of the joint it leads into, and a chain starts where a joint's kind differs
from its parent's. At every point, for the chain of the bone nearest it (a round cone of the
joints' radii, as the skin is), the frame gives:

- phase: the distance along the chain from its start, in local widths (the integral of
  ds / width, so a pattern of so many features a phase unit has its feature size follow
  the part's width, as reaction-diffusion's do (Murray));
- around: the cosine of the angle around the chain from its dorsal side (1 on the back, 0
  on the flank, -1 on the belly; on a limb hanging down, 1 on its outer side);
- width: the chain's local radius (metres; the joints' radii, interpolated);
- along: 0 at the chain's start, 1 at its farthest tip;
- joint: the distance to the nearest joint, in widths (creases, segment grooves);
- kind: one-hot over KINDS; tangent: the chain's unit direction there;
- beyond: how far past the chain's domed ends the point lies, in widths (0 along it): behind
  the root chain's first joint (a rump) and past a joint with no children (an abdomen's
  tip, a snout), not where chains join; marks laid across the chain close into a bullseye
  there.

A limb's pattern should continue from the body it hangs on, so each point has two frames:
`own` (its chain's) and `parent` (the chain its chain grows from, the point projected onto
that chain's bones), and a blend weight that is 0 where the chain leaves its parent and 1
two widths further on. A coat evaluated in both and blended by it has no seam where a leg,
neck or tail meets the body: near the body the leg carries the body's stripes down.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

KINDS = ("trunk", "neck", "head", "tail", "limb")
KIND_OF_ROLE = {"spine": "trunk", "neck": "neck", "head": "head", "jaw": "head", "tail": "tail",
                "leg": "limb", "foot": "limb", "arm": "limb", "hand": "limb", "finger": "limb"}
BLEND_WIDTHS = 2.0     # a chain takes over from its parent's frame over this many widths
FRAME_FIELDS = ("phase", "around", "width", "along", "joint", "kind", "tangent", "beyond")
FIELDS = 11            # floats a frame packs: phase, around, width, along, joint, beyond,
#                        kind (5)


@dataclass(frozen=True)
class Frame:
    """One body frame at n points (see the module docstring); arrays (n,), kind (n, 5),
    tangent (n, 3) or None (it is only packed when asked for), beyond (n,) or None (0)."""

    phase: np.ndarray
    around: np.ndarray
    width: np.ndarray
    along: np.ndarray
    joint: np.ndarray
    kind: np.ndarray
    tangent: np.ndarray | None = None
    beyond: np.ndarray | None = None

    def pack(self) -> np.ndarray:
        """(n, FIELDS) for interpolating over triangles."""
        return np.concatenate([np.stack([self.phase, self.around, self.width, self.along,
                                         self.joint, self.past_ends()], 1), self.kind], axis=1)

    @staticmethod
    def unpack(values: np.ndarray, tangent: np.ndarray | None = None) -> Frame:
        """The Frame of packed (interpolated) values (n, FIELDS)."""
        return Frame(values[:, 0], np.clip(values[:, 1], -1.0, 1.0),
                     np.maximum(values[:, 2], 1e-6), values[:, 3], values[:, 4],
                     values[:, 6:6 + len(KINDS)], tangent, np.maximum(values[:, 5], 0.0))

    def past_ends(self) -> np.ndarray:
        """(n,) `beyond`, 0 where it was not given."""
        return np.zeros(len(self.phase)) if self.beyond is None else self.beyond

    def take(self, rows: np.ndarray) -> Frame:
        """The frame at the points `rows`."""
        return Frame(*(None if getattr(self, f) is None else getattr(self, f)[rows]
                       for f in FRAME_FIELDS))

    def is_kind(self, *names: str) -> np.ndarray:
        """(n,) in [0, 1]: how much the points lie on chains of these kinds."""
        return sum(self.kind[:, KINDS.index(name)] for name in names)


@dataclass(frozen=True)
class Chains:
    """The skeleton's bones as chains. For each bone b (parent -> child joint): start,
    end (b, 3), radius at either end (b,), the chain it belongs to (b,), its phase and
    arc length at its start (b,); per chain: kind index, total arc length, parent chain
    (-1 for the root's), and the first bone's length and end radius (where it leaves its
    parent); prev and next link a bone to its neighbours in its chain."""

    start: np.ndarray
    end: np.ndarray
    prev: np.ndarray        # (b,) int: the chain's bone before b (-1 at a chain's start)
    next: np.ndarray        # (b,) int: its only bone after b (-1 at a tip or a fork)
    r_start: np.ndarray
    r_end: np.ndarray
    dorsal_start: np.ndarray
    dorsal_end: np.ndarray
    chain: np.ndarray
    phase0: np.ndarray
    arc0: np.ndarray
    kind: np.ndarray
    length: np.ndarray
    parent: np.ndarray
    leave_arc: np.ndarray
    leave_radius: np.ndarray
    dome_start: np.ndarray  # (b,) bool: b starts the root chain, alone at the root (a rump)
    dome_end: np.ndarray    # (b,) bool: b ends in a joint with no children (a tip)


def skeleton_chains(skeleton) -> Chains:
    """The chains of a skeleton (positions (n, 3) m, parents (n,), roles, radii (n,) m)."""
    pos, parents, radii = skeleton.positions, skeleton.parents, np.asarray(skeleton.radii)
    kinds = [next((KINDS.index(KIND_OF_ROLE[r]) for r in roles if r in KIND_OF_ROLE and
                   KIND_OF_ROLE[r] != "trunk"), 0) for roles in skeleton.roles]
    n = len(parents)
    chain_of = np.zeros(n, dtype=np.int64)
    chain_kind, chain_parent = [kinds[0]], [-1]
    arc, phase = np.zeros(n), np.zeros(n)
    for j in range(n):               # parents come first
        p = int(parents[j])
        if p < 0:
            continue
        if kinds[j] == kinds[p]:
            chain_of[j] = chain_of[p]
            arc0, phase0 = arc[p], phase[p]
        else:
            chain_of[j] = len(chain_kind)
            chain_kind.append(kinds[j])
            chain_parent.append(int(chain_of[p]))
            arc0 = phase0 = 0.0
        length = float(np.linalg.norm(pos[j] - pos[p]))
        arc[j] = arc0 + length
        phase[j] = phase0 + _phase_along(length, radii[p], radii[j], 1.0)
    bones = np.flatnonzero(parents >= 0)
    if len(bones) == 0:      # a lone joint: one bone of no length
        bones = np.array([0])
        par = np.array([0])
    else:
        par = parents[bones]
    chains = np.asarray(chain_of[bones])
    count = len(chain_kind)
    total = np.zeros(count)
    np.maximum.at(total, chain_of, arc)
    leave_arc = np.full(count, np.inf)
    leave_radius = np.zeros(count)
    for b, j in enumerate(bones):
        c = chain_of[j]
        if par[b] != j and chain_of[par[b]] != c and arc[j] < leave_arc[c]:
            leave_arc[c], leave_radius[c] = arc[j], radii[j]
    leave_arc[~np.isfinite(leave_arc)] = 0.0
    dorsal = _dorsal_directions(skeleton)
    first = np.array([chain_of[par[b]] != chains[b] for b in range(len(bones))])
    prev, after = _neighbours(bones, par, chains)
    children = np.bincount(parents[parents >= 0], minlength=n)
    # the root's bones in its own chain: one, and the trunk's start is a dome (a rump); two
    # (a body rooted mid-trunk), and the root is mid-body
    same = np.bincount(par[chain_of[par] == chains], minlength=n)
    return Chains(start=pos[par], end=pos[bones], prev=prev, next=after,
                  dome_start=(prev < 0) & (parents[par] < 0) & (same[par] == 1),
                  dome_end=(children[bones] == 0) & (parents[bones] >= 0),
                  r_start=radii[par], r_end=radii[bones],
                  dorsal_start=dorsal[par], dorsal_end=dorsal[bones], chain=chains,
                  phase0=np.where(first, 0.0, phase[par]), arc0=np.where(first, 0.0, arc[par]),
                  kind=np.asarray(chain_kind), length=np.maximum(total, 1e-9),
                  parent=np.asarray(chain_parent), leave_arc=leave_arc,
                  leave_radius=np.maximum(leave_radius, 1e-6))


def _neighbours(bones: np.ndarray, par: np.ndarray, chains: np.ndarray
                ) -> tuple[np.ndarray, np.ndarray]:
    """(prev, next) (b,) of bones (b,) (child joints) with parent joints par (b,) in chains
    (b,): the bone before each in its chain and the only one after it (-1 for none, or for
    a fork into several)."""
    by_child = {int(j): b for b, j in enumerate(bones)}
    prev = np.array([by_child.get(int(p), -1) for p in par], dtype=np.int64)
    prev = np.where((prev >= 0) & (chains[np.maximum(prev, 0)] == chains), prev, -1)
    after = np.full(len(bones), -1, dtype=np.int64)
    count = np.zeros(len(bones), dtype=np.int64)
    for b in np.flatnonzero(prev >= 0):
        after[prev[b]] = b
        count[prev[b]] += 1
    return prev, np.where(count == 1, after, -1)


def _phase_along(length, r0, r1, t):
    """Integral of ds / r(s) over the first t of a bone of `length` whose radius goes
    linearly from r0 to r1 (arrays broadcast)."""
    r0 = np.maximum(r0, 1e-6)
    r1 = np.maximum(r1, 1e-6)
    slope = r1 - r0
    rt = r0 + t * slope
    flat = np.abs(slope) < 1e-6 * np.maximum(r0, r1)
    safe = np.where(flat, 1.0, slope)
    return np.where(flat, length * t / r0, length / safe * np.log(rt / r0))


def _dorsal_directions(skeleton) -> np.ndarray:
    """(n, 3) unit dorsal direction at every joint, across its chain's tangent: up, or for a
    chain nearly upright (a leg, a raised neck) out to its side (backwards on the midline)."""
    pos, parents = skeleton.positions, skeleton.parents
    n = len(parents)
    tangent = np.zeros((n, 3))
    for j in range(n):
        p = int(parents[j])
        if p >= 0:
            d = pos[j] - pos[p]
            tangent[j] += d
            tangent[p] += d
    tangent /= np.maximum(np.linalg.norm(tangent, axis=1, keepdims=True), 1e-12)
    span = float(np.ptp(pos, axis=0).max()) if n > 1 else 1.0
    side = np.where(np.abs(pos[:, 0:1]) > 0.02 * span,
                    np.concatenate([np.sign(pos[:, 0:1]), np.zeros((n, 2))], 1),
                    np.array([[0.0, 0.0, -1.0]]))
    up = np.array([0.0, 1.0, 0.0])
    want = up[None] + 0.35 * side
    want = want - np.einsum("ij,ij->i", want, tangent)[:, None] * tangent
    norm = np.linalg.norm(want, axis=1, keepdims=True)
    fallback = np.cross(tangent, np.array([0.0, 0.0, 1.0]))
    want = np.where(norm > 1e-6, want / np.maximum(norm, 1e-12), fallback)
    return want / np.maximum(np.linalg.norm(want, axis=1, keepdims=True), 1e-12)


def _phase_on(points: np.ndarray, chains: Chains, bones: np.ndarray):
    """(phase (k,) in unscaled widths, arc (k,) metres, reach (k,) along the bone in its
    lengths, unclamped; distance (k,) metres from the bone's segment) of points (k, 3) on
    bones (k,)."""
    a, b = chains.start[bones], chains.end[bones]
    axis = b - a
    length = np.linalg.norm(axis, axis=1)
    reach = np.einsum("ij,ij->i", points - a, axis) / np.maximum(length * length, 1e-24)
    t = np.clip(reach, 0.0, 1.0)
    r0, r1 = chains.r_start[bones], chains.r_end[bones]
    # past either end of the bone the phase runs on at the end's rate, so the skin behind
    # a pelvis or beyond a chest (and a limb's points projected onto its parent chain)
    # does not all share one phase
    beyond = np.where(reach < 0, reach * length / np.maximum(r0, 1e-6),
                      np.where(reach > 1, (reach - 1) * length / np.maximum(r1, 1e-6), 0.0))
    phase = chains.phase0[bones] + _phase_along(length, r0, r1, t) + beyond
    arc = chains.arc0[bones] + t * length
    distance = np.linalg.norm(points - (a + t[:, None] * axis), axis=1)
    return phase, arc, reach, distance


def _joint_phase(points: np.ndarray, chains: Chains, bones: np.ndarray):
    """(phase (k,), arc (k,)) of points (k, 3) nearest bones (k,), continuous across the
    joints inside a chain. At a bent joint (a knee, a hock) the skin on either side of the
    bisecting plane projects onto two bones whose phases there differ by up to
    2 sin(bend / 2) widths, so stripes broke into chevrons; near the plane the two bones'
    phases are blended, half and half on it, each alone half a width off it."""
    phase, arc, reach, distance = _phase_on(points, chains, bones)
    other = np.where(reach < 0.5, chains.prev[bones], chains.next[bones])
    rows = np.flatnonzero(other >= 0)
    if len(rows):
        o_phase, o_arc, _, o_distance = _phase_on(points[rows], chains, other[rows])
        width = np.maximum(np.minimum(chains.r_start[bones[rows]], chains.r_end[bones[rows]]),
                           1e-6)
        w = 0.5 * _smooth_step(np.clip(1.0 - (o_distance - distance[rows]) / (0.5 * width),
                                      0.0, 1.0))
        phase[rows] += w * (o_phase - phase[rows])
        arc[rows] += w * (o_arc - arc[rows])
    return phase, arc


def _smooth_step(x: np.ndarray) -> np.ndarray:
    """Hermite 3x^2 - 2x^3 of x in [0, 1]."""
    return x * x * (3 - 2 * x)


def _frame_on(points: np.ndarray, chains: Chains, bones: np.ndarray, radius_scale: float,
              ) -> Frame:
    """The Frame of each point (k, 3) on bone `bones` (k,) of `chains`."""
    a, b = chains.start[bones], chains.end[bones]
    axis = b - a
    length = np.linalg.norm(axis, axis=1)
    unit = axis / np.maximum(length, 1e-12)[:, None]
    reach = np.einsum("ij,ij->i", points - a, unit) / np.maximum(length, 1e-12)
    t = np.clip(reach, 0.0, 1.0)
    r0, r1 = chains.r_start[bones], chains.r_end[bones]
    chain = chains.chain[bones]
    phase, arc = _joint_phase(points, chains, bones)
    radial = points - (a + t[:, None] * axis)
    radial -= np.einsum("ij,ij->i", radial, unit)[:, None] * unit
    radial /= np.maximum(np.linalg.norm(radial, axis=1, keepdims=True), 1e-12)
    dorsal = (1 - t)[:, None] * chains.dorsal_start[bones] + t[:, None] * chains.dorsal_end[bones]
    dorsal -= np.einsum("ij,ij->i", dorsal, unit)[:, None] * unit
    dorsal /= np.maximum(np.linalg.norm(dorsal, axis=1, keepdims=True), 1e-12)
    width = radius_scale * (r0 + t * (r1 - r0))
    joint = np.minimum(t, 1 - t) * length / np.maximum(width, 1e-9)
    kind = np.zeros((len(points), len(KINDS)))
    kind[np.arange(len(points)), chains.kind[chain]] = 1.0
    # past the first bone's start or the last one's end: the chain's domed ends
    past = (np.where(chains.dome_start[bones] & (reach < 0), -reach, 0.0)
            + np.where(chains.dome_end[bones] & (reach > 1), reach - 1, 0.0))
    return Frame(phase=phase / radius_scale, around=np.einsum("ij,ij->i", radial, dorsal),
                 width=width, along=np.clip(arc / chains.length[chain], 0, 1), joint=joint,
                 kind=kind, tangent=unit, beyond=past * length / np.maximum(width, 1e-9))


def _nearest_bone(points: np.ndarray, chains: Chains, allowed: np.ndarray | None = None,
                  chunk: int = 8192) -> np.ndarray:
    """(k,) index of the bone (round cone) nearest each point, among bones where `allowed`
    (k, b) is True when given."""
    from bestiary.geometry.fields import round_cone_sdf

    out = np.zeros(len(points), dtype=np.int64)
    for s in range(0, len(points), chunk):
        d = round_cone_sdf(points[s:s + chunk], chains.start, chains.end, chains.r_start,
                           chains.r_end)                                      # (b, m)
        if allowed is not None:
            d = np.where(allowed[s:s + chunk].T, d, np.inf)
        out[s:s + chunk] = np.argmin(d, axis=0)
    return out


@dataclass(frozen=True)
class BodyFrames:
    """Per point (n,): the own and parent frames, the blend weight between them (0: the
    parent's, 1: the own chain's) and the own chain."""

    own: Frame
    parent: Frame
    blend: np.ndarray
    chain: np.ndarray       # (n,) int: the own chain's index

    def pack(self, tangents: bool = False) -> np.ndarray:
        """(n, 2 FIELDS + 1 [+ 6]): parent, own, blend [, and both tangents]."""
        extra = [self.parent.tangent, self.own.tangent] if tangents else []
        return np.concatenate([self.parent.pack(), self.own.pack(), self.blend[:, None],
                               *extra], axis=1)


def body_frames(points: np.ndarray, skeleton, normals: np.ndarray | None = None) -> BodyFrames:
    """The body frames at skin points (n, 3), metres (see the module docstring). Widths are
    the joints' radii scaled so that they match the skin's median distance from its bones
    (the skin swells past the radii where spheres blend)."""
    chains = skeleton_chains(skeleton)
    bone = _nearest_bone(points, chains)
    raw = _frame_on(points, chains, bone, 1.0)
    a, b = chains.start[bone], chains.end[bone]
    axis = b - a
    t = np.clip(np.einsum("ij,ij->i", points - a, axis)
                / np.maximum(np.einsum("ij,ij->i", axis, axis), 1e-18), 0, 1)
    distance = np.linalg.norm(points - (a + t[:, None] * axis), axis=1)
    scale = float(np.median(distance / raw.width)) if len(points) else 1.0
    scale = float(np.clip(scale, 0.5, 3.0))
    own = _frame_on(points, chains, bone, scale)
    chain = chains.chain[bone]
    parent_chain = chains.parent[chain]
    # the parent frame: the point projected onto its chain's parent chain's bones
    parent = own
    has_parent = parent_chain >= 0
    blend = np.zeros(len(points))
    if has_parent.any():
        ids = np.flatnonzero(has_parent)
        allowed = chains.chain[None, :] == parent_chain[ids, None]          # (k, b)
        bone_p = _nearest_bone(points[ids], chains, allowed)
        # (a point projected onto its parent chain is where the two join, not on a dome)
        projected = replace(_frame_on(points[ids], chains, bone_p, scale),
                            beyond=np.zeros(len(ids)))
        arc = own.along[ids] * chains.length[chain[ids]]
        leave = chains.leave_arc[chain[ids]]
        reach = BLEND_WIDTHS * scale * chains.leave_radius[chain[ids]]
        x = np.clip((arc - leave) / np.maximum(reach, 1e-9), 0, 1)
        blend[ids] = x * x * (3 - 2 * x)
        # past the blend, the parent frame is the own one, so a chain's children (a head
        # on a neck) blend from their parent's own frame without a jump
        keep = blend[ids] < 0.999
        parent = _merge(own, projected, ids[keep], np.flatnonzero(keep))
    return BodyFrames(own=own, parent=parent, blend=blend, chain=chain)


def _merge(base: Frame, other: Frame, where: np.ndarray, rows: np.ndarray) -> Frame:
    """`base` with the points `where` taken from `other`'s rows `rows`."""
    def put(x, y):
        out = x.copy()
        out[where] = y[rows]
        return out
    return Frame(*(put(getattr(base, f), getattr(other, f)) for f in FRAME_FIELDS))
