"""Run every registered `pxr.UsdValidation` validator (usd-conventions 9.2)."""

from __future__ import annotations

from pxr import Usd, UsdValidation

from pipeline.validators.base import Severity

_SEVERITY = {
    UsdValidation.ValidationErrorType.Error: Severity.FAILURE,
    UsdValidation.ValidationErrorType.Warn: Severity.WARNING,
    UsdValidation.ValidationErrorType.Info: Severity.INFO,
}


def site_text(site) -> str:
    """`<prim path>`, `<property path>` or `@layer@` for a UsdValidation error site."""
    if site.IsProperty():
        return f"<{site.GetProperty().GetPath()}>"
    if site.IsPrim():
        return f"<{site.GetPrim().GetPath()}>"
    layer = site.GetLayer()
    return f"@{layer.identifier}@" if layer else "<stage>"


def stock_findings(stage: Usd.Stage, keywords: list[str] | None = None):
    """(code, severity, site, message) for every stock validator error on `stage`."""
    if keywords:  # by keyword: a positional list is taken as schema types and raises
        context = UsdValidation.ValidationContext(keywords=list(keywords))
    else:
        every = UsdValidation.ValidationRegistry().GetOrLoadAllValidators()
        context = UsdValidation.ValidationContext(validators=every)
    out = []
    for error in context.Validate(stage):
        sites = [site_text(s) for s in error.GetSites()] or ["<stage>"]
        severity = _SEVERITY.get(error.GetType(), Severity.FAILURE)
        for site in sites:
            out.append((error.GetIdentifier(), severity, site, error.GetMessage()))
    return out
