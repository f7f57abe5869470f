"""The built-in stages: the creature stages in BUILTIN_ORDER (and OPTIONAL, which a stage
list may add), the world stages (the `world` subpackage) in WORLD_ORDER. Importing this
package registers them all."""

from bestiary.stages import (  # noqa: F401
    animate,
    asset,
    eyes,
    genome,
    mesh,
    rig,
    skeleton,
    smooth,
    texture,
    thumbnail,
    uv,
    validate,
    world,
)
from bestiary.stages.world import WORLD_ORDER  # noqa: F401

BUILTIN_ORDER = ("genome", "skeleton", "mesh", "smooth", "eyes", "uv", "texture", "rig",
                 "animate", "asset", "validate")
OPTIONAL = ("thumbnail",)    # built-in creature stages a stage list may add
