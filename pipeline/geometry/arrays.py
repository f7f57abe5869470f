"""Array helpers numpy lacks or gets slow.

`np.unique(x)` without return_* options takes a hash-table path in numpy 2.3+ that is one to
two orders of magnitude slower than sorting for a million integers or more (1.7 s against
0.02 s for 3M vertex ids on this machine, numpy 2.4.6). Every plain unique in bestiary goes
through `unique` below.
"""

from __future__ import annotations

import numpy as np


def unique(values) -> np.ndarray:
    """The sorted distinct values of a 1-d array (or of any array, flattened)."""
    flat = np.sort(np.asarray(values).ravel())
    if flat.size == 0:
        return flat
    return flat[np.concatenate([[True], flat[1:] != flat[:-1]])]


def cross3(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """The cross product of two 3-vectors (3,): np.cross's axis handling costs it some 15 us a
    call, and the sweep builds its rings one at a time."""
    return np.array([a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2],
                     a[0] * b[1] - a[1] * b[0]])


def cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """(..., 3) cross products of (..., 3) arrays, bit for bit np.cross's, without its axis
    shuffling: twice as fast on a few hundred vectors, a fifth faster on a creature's frames."""
    a0, a1, a2 = a[..., 0], a[..., 1], a[..., 2]
    b0, b1, b2 = b[..., 0], b[..., 1], b[..., 2]
    return np.stack([a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0], axis=-1)
