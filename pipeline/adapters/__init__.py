"""Thin wrappers that import pymeshlab, xatlas and OpenImageIO lazily, so the base install
(and `bestiary validate`) never needs them."""

import importlib

import numpy as np

from bestiary.errors import MissingDependency


def require(module: str, stage: str, extra: str):
    """Import `module`, or raise MissingDependency naming the stage and the extra to install."""
    try:
        return importlib.import_module(module)
    except ImportError as exc:
        raise MissingDependency(f"stage '{stage}' needs {module}, which is not installed: "
                                f"pip install 'bestiary[{extra}]' ({exc})") from None


def drop_unused_points(points: np.ndarray, triangles: np.ndarray
                       ) -> tuple[np.ndarray, np.ndarray]:
    """points (n, 3) and triangles (t, 3) without the points no triangle uses (a collapse's
    leftovers), the triangles renumbered; both as they were when all are used."""
    used = np.zeros(len(points), dtype=bool)
    used[np.asarray(triangles).ravel()] = True
    if used.all():
        return points, triangles
    return points[used], (np.cumsum(used) - 1)[triangles]
