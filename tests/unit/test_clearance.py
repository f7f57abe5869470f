"""depth_between's screening (boxes of bones, then of samples) against measuring every pair
of samples on every frame: the same depth, to the bit, wherever it is above -within."""

import numpy as np
import pytest
from conftest import body_plan

from bestiary.genome.formats import check_genome
from bestiary.geometry import motion
from bestiary.geometry.clearance import chain_samples, depth_between
from bestiary.runner import run_artifacts


def every_pair(samples, positions, a, b):
    """The slow reference: (depth, i, k) of every pair of samples a, b on different chains,
    measured on every frame."""
    ia, ib = np.flatnonzero(a), np.flatnonzero(b)
    pa, pb = samples.points(positions, ia), samples.points(positions, ib)
    diff = pa[:, :, None] - pb[:, None, :]                                   # (f, m, n, 3)
    nearest = np.add.reduce(diff * diff, axis=-1).min(axis=0)
    depth = samples.radius[ia][:, None] + samples.radius[ib][None] - np.sqrt(nearest)
    depth[samples.owner[ia][:, None] == samples.owner[ib][None]] = -np.inf
    return depth, ia, ib


@pytest.mark.parametrize("plan", [body_plan(1, 2, 2, 2, 2, 5, 2, "insect", "monkey", 1.0),
                                  body_plan(2, 3, 3, 1, 3, 8, 3, "mammal", "cat", 1.2)])
def test_screened_depths_are_every_pairs_depths_where_they_matter(plan):
    skel = run_artifacts(check_genome(plan, "<test>"), ("genome", "skeleton"))["skeleton"]
    run = motion.run_cycle(skel)
    samples = chain_samples(skel)
    roles = {role: samples.role == role for role in ("arm", "leg", "tail", "neck")}
    every = np.ones(len(samples.t), dtype=bool)
    compared = 0
    for a, b in ((roles["arm"], every), (roles["tail"], roles["leg"]),
                 (roles["leg"], roles["leg"]), (roles["neck"], roles["arm"])):
        reference, ia, ib = every_pair(samples, run.world_positions, a, b)
        worst = reference.max()
        for within in (0.0, 0.01, 0.05, 1.0):
            depth, i, k = depth_between(samples, run.world_positions, a, b, within=within)
            if worst > -within:
                best = np.unravel_index(np.argmax(reference), reference.shape)
                assert depth == worst and (i, k) == (ia[best[0]], ib[best[1]])
                compared += 1
            else:
                assert depth <= -within
        assert depth_between(samples, run.world_positions, a, b)[0] == worst
    assert compared >= 4
