"""The built-in stages, in their default order. Importing this package registers them."""

from bestiary.stages import (  # noqa: F401
    animate,
    asset,
    genome,
    mesh,
    rig,
    skeleton,
    smooth,
    texture,
    uv,
    validate,
)

BUILTIN_ORDER = ("genome", "skeleton", "mesh", "smooth", "uv", "texture", "rig", "animate",
                 "asset", "validate")
