"""bestiary: grow UsdSkel-rigged creatures from genomes and build worlds for them.

Nothing heavy is imported here; `bestiary.cli` and the stages pull in what they need.
"""

__version__ = "0.3.0"

__all__ = ["__version__"]
