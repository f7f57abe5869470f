"""The built-in stages, in their default order. Importing this package registers them."""

from pipeline.stages import (  # noqa: F401
    animate,
    asset,
    genome,
    mesh,
    rig,
    skeleton,
    smooth,
    validate,
)

BUILTIN_ORDER = ("genome", "skeleton", "mesh", "smooth", "rig", "animate", "asset", "validate")
