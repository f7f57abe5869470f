"""Skinning weights: distance-to-bone falloff, kept to each point's own limb, then smoothed
over the mesh with a few Laplacian steps (no pxr here).

A bone is the round cone from a joint to one of its children, and the joint that rotates it
(the parent) owns it; a leaf joint also owns its own sphere, so feet and fingertips ride on
their own joint. Each point's home is the joint owning the nearest bone. Only the home joint
and its neighbours in the tree (its parent and its children) may influence the point: a
finger never follows its neighbour and a leg never follows the tail, however close.
"""

from __future__ import annotations

import numpy as np
from scipy import sparse

from bestiary.geometry.fields import round_cone_sdf
from bestiary.geometry.skeleton import Skeleton

CANDIDATES = 8   # nearest joints kept per point before the limb mask


def bone_primitives(skeleton: Skeleton) -> tuple[np.ndarray, np.ndarray, np.ndarray,
                                                  np.ndarray, np.ndarray, np.ndarray]:
    """Round cones (a, b, ra, rb) with the joint owning each and a bias (metres) that favours
    leaf spheres over the bone leading into them. Shapes (p, 3), (p, 3), (p,), (p,), (p,), (p,).
    """
    pos, rad, parents = skeleton.positions, skeleton.radii, skeleton.parents
    child = np.flatnonzero(parents >= 0)
    leaf = np.setdiff1d(np.arange(len(parents)), parents[parents >= 0])
    if len(parents) == 1:
        leaf = np.array([0])
    a = np.concatenate([pos[parents[child]], pos[leaf]])
    b = np.concatenate([pos[child], pos[leaf]])
    ra = np.concatenate([rad[parents[child]], rad[leaf]])
    rb = np.concatenate([rad[child], rad[leaf]])
    owner = np.concatenate([parents[child], leaf]).astype(np.int64)
    bias = np.concatenate([np.zeros(len(child)), 0.5 * rad[leaf]])
    return a, b, ra, rb, owner, bias


def joint_distances(points: np.ndarray, skeleton: Skeleton, chunk: int = 4096
                    ) -> tuple[np.ndarray, np.ndarray]:
    """For each point the CANDIDATES nearest joints by the distance to the bones they own.

    points: (n, 3) metres. Returns joints (n, k) int64 and distances (n, k) float64 metres
    (signed: negative inside a bone), nearest first; memory stays at chunk x bones.
    """
    a, b, ra, rb, owner, bias = bone_primitives(skeleton)
    n_joints = len(skeleton.names)
    k = min(CANDIDATES, n_joints)
    out_j = np.zeros((len(points), k), dtype=np.int64)
    out_d = np.zeros((len(points), k))
    for start in range(0, len(points), chunk):
        p = points[start:start + chunk]
        d = round_cone_sdf(p, a, b, ra, rb) - bias[:, None]                # (prims, m)
        per_joint = np.full((n_joints, len(p)), np.inf)
        np.minimum.at(per_joint, owner, d)
        order = np.argpartition(per_joint, k - 1, axis=0)[:k] if k < n_joints else \
            np.broadcast_to(np.arange(n_joints)[:, None], per_joint.shape)
        dist = np.take_along_axis(per_joint, order, axis=0)
        sort = np.argsort(dist, axis=0, kind="stable")
        out_j[start:start + len(p)] = np.take_along_axis(order, sort, axis=0).T
        out_d[start:start + len(p)] = np.take_along_axis(dist, sort, axis=0).T
    return out_j, out_d


def limb_neighbours(parents: np.ndarray) -> sparse.csr_matrix:
    """(j, j) boolean: joint pairs allowed to share a point (itself, parent, children)."""
    n = len(parents)
    child = np.flatnonzero(parents >= 0)
    rows = np.concatenate([np.arange(n), child, parents[child]])
    cols = np.concatenate([np.arange(n), parents[child], child])
    return sparse.csr_matrix((np.ones(len(rows), dtype=bool), (rows, cols)), shape=(n, n))


def mesh_adjacency(n_points: int, edges: np.ndarray) -> sparse.csr_matrix:
    """Row-normalised (n, n) adjacency of the mesh's edge graph (for Laplacian steps)."""
    edges = np.asarray(edges, dtype=np.int64)
    rows = np.concatenate([edges[:, 0], edges[:, 1]])
    cols = np.concatenate([edges[:, 1], edges[:, 0]])
    adj = sparse.csr_matrix((np.ones(len(rows)), (rows, cols)), shape=(n_points, n_points))
    adj.data[:] = 1.0   # duplicate edges (shared by two faces) count once
    degree = np.asarray(adj.sum(axis=1)).ravel()
    return sparse.diags(1.0 / np.maximum(degree, 1.0)) @ adj


def skin_weights(points: np.ndarray, edges: np.ndarray, skeleton: Skeleton, *,
                 falloff: float = 0.35, smoothing_steps: int = 4, influences: int = 4
                 ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Smooth skinning weights with at most `influences` per point, sorted and normalised.

    points: (n, 3) metres, edges: (e, 2) mesh edges. falloff: width of the blend between
    neighbouring bones, as a fraction of the home bone's radius there. Returns
    joint_indices (n, influences) int32, joint_weights (n, influences) float32 (unused slots
    index 0, weight 0) and home (n,) int64, each point's own joint.
    """
    n, n_joints = len(points), len(skeleton.names)
    joints, dist = joint_distances(points, skeleton)
    home = joints[:, 0]
    allowed = limb_neighbours(skeleton.parents)
    # width: the radius of the home joint, so thin fingers blend over a short span
    width = falloff * skeleton.radii[home][:, None]
    raw = np.exp(-np.square(np.maximum(dist - dist[:, :1], 0.0) / width))
    ok = np.asarray(allowed[home[:, None].repeat(joints.shape[1], 1).ravel(),
                            joints.ravel()]).reshape(joints.shape)
    raw = np.where(ok, raw, 0.0)
    weights = sparse.csr_matrix((raw.ravel(), (np.repeat(np.arange(n), joints.shape[1]),
                                               joints.ravel())), shape=(n, n_joints))
    if smoothing_steps and len(edges):
        step = mesh_adjacency(n, edges)
        for _ in range(smoothing_steps):
            weights = 0.5 * weights + 0.5 * (step @ weights)
        # smoothing carries weight across limb boundaries; keep each point to its own limb
        mask = allowed[home]
        weights = weights.multiply(mask).tocsr()
    return (*top_influences(weights, influences, home), home)


def top_influences(weights: sparse.csr_matrix, k: int, fallback: np.ndarray
                   ) -> tuple[np.ndarray, np.ndarray]:
    """The k largest weights per row, sorted descending and normalised to sum 1; a row with
    no weight goes wholly to `fallback` (n,). Returns (n, k) int32 indices, float32 weights."""
    n = weights.shape[0]
    weights = weights.tocsr()
    weights.eliminate_zeros()
    counts = np.diff(weights.indptr)
    width = max(int(counts.max(initial=0)), k)
    dense_w = np.zeros((n, width))
    dense_j = np.zeros((n, width), dtype=np.int64)
    rows = np.repeat(np.arange(n), counts)
    slot = np.arange(len(rows)) - np.repeat(weights.indptr[:-1], counts)
    dense_w[rows, slot] = weights.data
    dense_j[rows, slot] = weights.indices
    order = np.argsort(-dense_w, axis=1, kind="stable")[:, :k]
    top_w = np.take_along_axis(dense_w, order, axis=1)
    top_j = np.take_along_axis(dense_j, order, axis=1)
    empty = top_w[:, 0] <= 0.0
    top_w[empty, 0], top_j[empty, 0] = 1.0, fallback[empty]
    top_w /= top_w.sum(axis=1, keepdims=True)
    top_j[top_w == 0.0] = 0
    return top_j.astype(np.int32), top_w.astype(np.float32)
