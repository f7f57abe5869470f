"""Thin wrappers that import pymeshlab, xatlas and OpenImageIO lazily, so the base install
(and `bestiary validate`) never needs them."""

import importlib

from bestiary.errors import MissingDependency


def require(module: str, stage: str, extra: str):
    """Import `module`, or raise MissingDependency naming the stage and the extra to install."""
    try:
        return importlib.import_module(module)
    except ImportError as exc:
        raise MissingDependency(f"stage '{stage}' needs {module}, which is not installed: "
                                f"pip install 'bestiary[{extra}]' ({exc})") from None
