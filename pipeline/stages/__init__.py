"""The built-in stages, in their default order. Importing this package registers them."""

from pipeline.stages import asset, genome, mesh, skeleton, smooth, validate  # noqa: F401

BUILTIN_ORDER = ("genome", "skeleton", "mesh", "smooth", "asset", "validate")
