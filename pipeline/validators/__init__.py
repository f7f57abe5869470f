"""Validation: Pixar's UsdValidation validators plus bestiary's rules, as one system.

Imports only pxr and numpy, so a CI job can validate with the base install.
"""

from bestiary.validators.base import Finding, Severity
from bestiary.validators.engine import check_file, check_stage

__all__ = ["Finding", "Severity", "check_file", "check_stage"]
