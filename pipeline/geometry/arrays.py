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
