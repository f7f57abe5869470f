"""Signed distance and metaball fields of a skeleton's round cones.

A bone is the round cone (tapered capsule) between its parent's sphere and its child's sphere.
Sign: negative inside. Lengths in metres.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np


@dataclass(frozen=True, eq=False)
class Primitives:
    """Round cones: a (b, 3), b_ (b, 3) endpoints; ra, rb (b,) radii at them.
    joint (b,) the child joint of each bone (the joint itself for a lone root sphere).
    groups: per joint, the primitive indices that meet at it (its own bone and its children's);
    blending happens only within a group, so parts that meet only by coming close (two
    fingers) are joined by a hard union and never fuse across a gap."""

    a: np.ndarray
    b: np.ndarray
    ra: np.ndarray
    rb: np.ndarray
    joint: np.ndarray
    groups: tuple[np.ndarray, ...]
    min_gap: float = np.inf   # narrowest gap between two parts that do not overlap, metres
    gaps: np.ndarray | None = None  # (b, 9) that gap at 9 points along each (inf: none)

    def __len__(self) -> int:
        return len(self.ra)

    @cached_property
    def group_members(self) -> tuple[np.ndarray, np.ndarray]:
        """The groups flattened: (m,) group index and (m,) primitive index of each member."""
        group_of = np.repeat(np.arange(len(self.groups)), [len(g) for g in self.groups])
        member = np.concatenate(self.groups) if self.groups else np.zeros(0, dtype=np.int64)
        return group_of, member

    def bounds(self, margin: float) -> tuple[np.ndarray, np.ndarray]:
        """(b, 3) min and max corners of each primitive, grown by `margin`."""
        lo = np.minimum(self.a - self.ra[:, None], self.b - self.rb[:, None]) - margin
        hi = np.maximum(self.a + self.ra[:, None], self.b + self.rb[:, None]) + margin
        return lo, hi


def skeleton_primitives(positions: np.ndarray, radii: np.ndarray,
                        parents: np.ndarray) -> Primitives:
    """One round cone per bone, plus a sphere for a root with no children."""
    children = np.flatnonzero(parents >= 0)
    a, ra = positions[parents[children]], radii[parents[children]]
    b, rb = positions[children], radii[children]
    joint = children.copy()
    lonely_roots = [r for r in np.flatnonzero(parents < 0) if not np.any(parents == r)]
    if lonely_roots:
        a = np.concatenate([a, positions[lonely_roots]])
        b = np.concatenate([b, positions[lonely_roots]])
        ra = np.concatenate([ra, radii[lonely_roots]])
        rb = np.concatenate([rb, radii[lonely_roots]])
        joint = np.concatenate([joint, lonely_roots])
    prim_of_joint = {int(j): i for i, j in enumerate(joint)}
    groups = []
    for j in range(len(parents)):
        members = [prim_of_joint[int(c)] for c in np.flatnonzero(parents == j)]
        if j in prim_of_joint:
            members.insert(0, prim_of_joint[j])
        if members:
            groups.append(np.array(members, dtype=np.int64))
    _, gaps = overlapping_pairs(a, b, ra, rb, far_apart=_far_apart(joint, parents))
    return Primitives(a=a, b=b, ra=ra, rb=rb, joint=joint.astype(np.int64), groups=tuple(groups),
                      min_gap=float(gaps.min(initial=np.inf)), gaps=gaps)


GAP_SAMPLES = 9     # spheres along each cone at which overlapping_pairs measures gaps


def _far_apart(joint: np.ndarray, parents: np.ndarray):
    """A test: are primitive i's joint and each of primitives js's joints at least three bones
    apart in the tree? Only such parts (two fingers, not a finger and its own palm, nor two
    siblings) count as separate parts. Vectorised over js: a 4,096-spike star has 8 million
    pairs."""
    n = len(parents)
    up = np.append(np.where(parents >= 0, parents, n), n)     # index n: above the root
    grand = up[up]

    def far(i: int, js: np.ndarray) -> np.ndarray:
        x, y = int(joint[i]), joint[js]
        px, py = up[x], up[y]
        close = ((y == x) | (py == x) | (y == px) | (grand[y] == x) | (y == grand[x])
                 | ((py == px) & (px != n)))
        return ~close

    return far


def overlapping_pairs(a, b, ra, rb, samples: int = GAP_SAMPLES,
                      far_apart=None) -> tuple[list[tuple[int, int]], np.ndarray]:
    """Pairs of round cones whose volumes intersect (tested on spheres sampled along each)
    among the separate parts, and (p, samples) the narrowest gap from each of a cone's
    spheres (evenly spaced from a to b) to a separate part it does not intersect (inf if
    none); `far_apart(i, js) -> (len(js),) bool` says which pairs are separate parts
    (all when None). Work is bounded: only pairs whose boxes lie within the largest radius
    are measured, in chunks."""
    t = np.linspace(0.0, 1.0, samples)
    centres = a[:, None, :] + t[None, :, None] * (b - a)[:, None, :]       # (p, s, 3)
    radii = ra[:, None] + t[None, :] * (rb - ra)[:, None]                  # (p, s)
    lo = np.minimum(a - ra[:, None], b - rb[:, None])
    hi = np.maximum(a + ra[:, None], b + rb[:, None])
    reach = float(np.max(np.maximum(ra, rb), initial=0.0))
    # For gaps, only the part of a bone outside its parent's sphere is exposed: every finger
    # bone starts at the palm centre, inside the palm, and those starts are not near misses.
    exposed = np.linalg.norm(centres - a[:, None, :], axis=2) >= ra[:, None] * 0.999
    pairs, gaps_of = [], np.full((len(a), samples), np.inf)
    for i in range(len(a)):
        near = np.all((lo[i + 1:] <= hi[i] + reach) & (lo[i] - reach <= hi[i + 1:]), axis=1)
        js = np.flatnonzero(near) + i + 1
        if far_apart is not None and len(js):
            js = js[far_apart(i, js)]
        for start in range(0, len(js), 512):          # (512, s, s) gaps at a time
            chunk = js[start:start + 512]
            gaps = (np.linalg.norm(centres[i][None, :, None] - centres[chunk][:, None], axis=3)
                    - radii[i][None, :, None] - radii[chunk][:, None, :])
            overlap = gaps.min(axis=(1, 2)) < -1e-9
            pairs += [(i, int(j)) for j in chunk[overlap]]
            seen = np.where(exposed[i][None, :, None] & exposed[chunk][:, None, :], gaps,
                            np.inf)
            seen[overlap] = np.inf
            if seen.size:
                gaps_of[i] = np.minimum(gaps_of[i], seen.min(axis=(0, 2)))
                np.minimum.at(gaps_of, chunk, seen.min(axis=1))
    return pairs, gaps_of


def round_cone_sdf(p: np.ndarray, a: np.ndarray, b: np.ndarray, ra, rb) -> np.ndarray:
    """Exact signed distance from points p (n, 3) to round cones a-b with radii ra, rb.

    a, b: (3,) or (c, 3); ra, rb: scalars or (c,). Returns (n,) for one cone, (c, n) for c.
    After Inigo Quilez's sdRoundCone; a cone whose one sphere holds the other is that sphere.
    Written per axis so that no (c, n, 3) temporaries are built.
    """
    single = np.ndim(a) == 1
    a, b = np.atleast_2d(a), np.atleast_2d(b)
    ra, rb = np.atleast_1d(ra)[:, None], np.atleast_1d(rb)[:, None]         # (c, 1)
    ba = b - a                                                              # (c, 3)
    l2 = np.sum(ba * ba, axis=1)[:, None]                                   # (c, 1)
    rr = ra - rb
    contained = l2 <= rr * rr                       # one sphere holds the other
    safe_l2 = np.where(contained, 1.0, l2)
    a2 = np.where(contained, 1.0, l2 - rr * rr)
    il2 = 1.0 / safe_l2
    pa = [p[None, :, i] - a[:, i, None] for i in range(3)]                 # 3 x (c, n)
    bac = [ba[:, i, None] for i in range(3)]
    y = pa[0] * bac[0] + pa[1] * bac[1] + pa[2] * bac[2]                    # (c, n)
    z = y - l2
    x2 = sum((pa[i] * safe_l2 - y * bac[i]) ** 2 for i in range(3))
    y2 = y * y * safe_l2
    z2 = z * z * safe_l2
    k = np.sign(rr) * rr * rr * x2
    out = (np.sqrt(x2 * a2 * il2) + y * rr) * il2 - ra
    out = np.where(np.sign(y) * a2 * y2 < k, np.sqrt(x2 + y2) * il2 - ra, out)
    out = np.where(np.sign(z) * a2 * z2 > k, np.sqrt(x2 + z2) * il2 - rb, out)
    if np.any(contained):
        centre = np.where(ra >= rb, a, b)                                  # (c, 3)
        sphere = np.sqrt(sum((p[None, :, i] - centre[:, i, None]) ** 2 for i in range(3)))
        out = np.where(contained, sphere - np.maximum(ra, rb), out)
    return out[0] if single else out


def smooth_union(distances: np.ndarray, k: float) -> np.ndarray:
    """Order-independent quadratic smooth minimum over axis 0 of (g, n) distances.

    m - sum_i max(k - (d_i - m), 0)^2 / 4k + k/4, with m the minimum: for two inputs it is the
    usual polynomial smin; it does not depend on the order of the inputs, so mirrored parts
    blend identically on both sides. k = 0 is the hard union.
    """
    m = distances.min(axis=0)
    if k <= 0.0 or len(distances) == 1:
        return m
    h = np.maximum(k - (distances - m), 0.0)
    return m - (np.sum(h * h, axis=0) / (4.0 * k) - 0.25 * k)


def blended_sdf(points: np.ndarray, prims: Primitives, candidates: np.ndarray,
                blend: float) -> np.ndarray:
    """The skin field at points (n, 3) from the primitives listed in `candidates`: a smooth
    union within each joint group, a hard union across groups. Points far (> blend) from every
    candidate read as at least that far."""
    d = round_cone_sdf(points, prims.a[candidates], prims.b[candidates], prims.ra[candidates],
                       prims.rb[candidates])                                    # (c, n)
    field = d.min(axis=0)
    if blend > 0.0 and len(candidates) > 1:
        # only the groups with two or more members among the candidates blend anything
        group_of, member = prims.group_members
        local = np.full(len(prims), -1)
        local[candidates] = np.arange(len(candidates))
        present = local[member] >= 0
        for group in np.flatnonzero(np.bincount(group_of[present],
                                                minlength=len(prims.groups)) > 1):
            members = local[member[present & (group_of == group)]]
            field = np.minimum(field, smooth_union(d[members], blend))
    return field


def metaball_field(points: np.ndarray, centres: np.ndarray, radii: np.ndarray,
                   spread: float) -> np.ndarray:
    """Parsley's metaball field, as 1 - score so that it is negative inside.

    score = sum over spheres of (1 - (d - r) / spread)^2 where d - r < spread (compact support),
    with d the distance to a sphere's centre; a point is inside where the score reaches 1.
    points (n, 3); centres (s, 3); radii (s,); spread in metres.
    """
    score = np.zeros(len(points))
    for centre, radius in zip(centres, radii, strict=True):
        t = (np.linalg.norm(points - centre, axis=1) - radius) / spread
        score += np.where(t < 1.0, (1.0 - np.minimum(t, 1.0)) ** 2, 0.0)
    return 1.0 - score
