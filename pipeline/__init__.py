"""bestiary: grow UsdSkel-rigged creatures from genomes and build worlds for them.

The stable Python API (see the README's "Python API"):

    bestiary.build(genome, out, config=..., overrides=[...])   -> BuildResult
    bestiary.build_world(world_toml, out, jobs=..., scheduler=...)  -> WorldResult
    bestiary.validate(paths, strict=True)                        -> ValidationReport

Nothing heavy is imported by `import bestiary`: the API loads on first use.
"""

import logging as _logging

__version__ = "0.3.0"

# a library logs, the application decides where it goes (the CLI sends it to stderr)
_logging.getLogger("bestiary").addHandler(_logging.NullHandler())

_API = {"build": "bestiary.api", "build_world": "bestiary.api", "validate": "bestiary.api",
        "BuildResult": "bestiary.api", "WorldResult": "bestiary.api",
        "ValidationReport": "bestiary.api", "FileFindings": "bestiary.api",
        "StageResult": "bestiary.runner", "Finding": "bestiary.validators.base",
        "Severity": "bestiary.validators.base", "PipelineError": "bestiary.errors",
        "InputError": "bestiary.errors"}

__all__ = ["__version__", *_API]


def __getattr__(name: str):
    if name in _API:
        import importlib

        return getattr(importlib.import_module(_API[name]), name)
    raise AttributeError(f"module 'bestiary' has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted(__all__)
