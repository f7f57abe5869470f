"""Validation: Pixar's UsdValidation validators plus bestiary's rules, as one system.

Imports only pxr and numpy, so a CI job can validate with the base install. pxr loads with
the engine, on first use of check_file or check_stage: a command that only needs Finding or
Severity (the CLI, as it starts) does not wait for it.
"""

from bestiary.validators.base import Finding, Severity

__all__ = ["Finding", "Severity", "check_file", "check_stage"]


def __getattr__(name: str):
    if name in ("check_file", "check_stage"):
        from bestiary.validators import engine

        return getattr(engine, name)
    raise AttributeError(f"module 'bestiary.validators' has no attribute {name!r}")
