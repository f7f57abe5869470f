"""One system: bestiary's rules are registered as `pxr.UsdValidation` stage validators
(`bestiary:<CODE>`, keyword "Bestiary") and run in the same context as every stock validator
(usd-conventions 9.2, 9.3).

Our findings travel through UsdValidation as errors whose message is JSON (site, message,
fix), so nothing is lost on the way; a rule that raises becomes a `RuleCrashed` error.
"""

from __future__ import annotations

import json

from pxr import Sdf, Tf, Usd, UsdGeom, UsdValidation

from bestiary.validators.base import RULES, Severity

PREFIX = "bestiary:"
KEYWORD = "Bestiary"
_TYPE = {Severity.FAILURE: UsdValidation.ValidationErrorType.Error,
         Severity.WARNING: UsdValidation.ValidationErrorType.Warn,
         Severity.INFO: UsdValidation.ValidationErrorType.Info}
_SEVERITY = {
    UsdValidation.ValidationErrorType.Error: Severity.FAILURE,
    UsdValidation.ValidationErrorType.Warn: Severity.WARNING,
    UsdValidation.ValidationErrorType.Info: Severity.INFO,
}
_registered: set[str] = set()


TYPE_VALIDATORS = ("usdValidation:AttributeTypeMismatch",
                   "usdShadeValidators:ShaderSdrCompliance")


def mistyped_attributes(stage: Usd.Stage) -> str:
    """What USD's own type validators find on `stage` (attributes authored with another type
    than their schema declares, shader inputs of another type than their shader's), as one
    line: how many, and the first; "" when nothing."""
    registry = UsdValidation.ValidationRegistry()
    validators = [registry.GetOrLoadValidatorByName(name) for name in TYPE_VALIDATORS]
    errors = []
    for prim in Usd.PrimRange.Stage(stage, Usd.TraverseInstanceProxies()):
        errors += [" ".join(error.GetMessage().split()) for validator in validators
                   if validator for error in validator.Validate(prim)]
        if prim.IsA(UsdGeom.Xformable):       # xformOps are no schema's: USD checks none
            for op in UsdGeom.Xformable(prim).GetOrderedXformOps():
                try:
                    op.GetOpTransform(Usd.TimeCode.EarliestTime())
                except Tf.ErrorException:
                    errors.append(f"<{op.GetAttr().GetPath()}> is {op.GetTypeName()}, not a "
                                  f"type its op ({op.GetOpType()}) takes")
    if not errors:
        return ""
    first = errors[0]
    return (f"{len(errors)} attribute(s) hold another type than declared, so this rule cannot "
            f"read them (first: {first[:200]})")


def register_rules() -> None:
    """Register every rule in RULES with UsdValidation, once per process."""
    registry = UsdValidation.ValidationRegistry()
    for code, spec in sorted(RULES.items()):
        if code in _registered:
            continue
        meta = UsdValidation.ValidatorMetadata(
            name=PREFIX + code, doc=spec.doc.splitlines()[0] if spec.doc else code,
            keywords=[KEYWORD, code.split(".")[0]], schemaTypes=[], isSuite=False)
        registry.RegisterStageValidator(meta, _task(code))
        _registered.add(code)


def _task(code: str):
    def task(stage: Usd.Stage, time_range=None):
        spec = RULES[code]   # looked up per run, so a replaced rule takes effect
        site = [UsdValidation.ValidationErrorSite(stage, Sdf.Path.absoluteRootPath)]
        try:
            found = list(spec.func(stage))
        except Exception as exc:  # noqa: BLE001  the rule crashed: exit 3, keep going
            mistyped = mistyped_attributes(stage)
            if mistyped:
                # the input's fault, not ours: an attribute of another type than its schema
                # or shader declares reaches a rule that reads it as declared
                payload = {"at": "<stage>", "message": f"not checked: {mistyped}",
                           "fix": "author each attribute with the type its schema or shader "
                                  "declares (the stock validators name each)"}
                return [UsdValidation.ValidationError("Finding", _TYPE[Severity.FAILURE],
                                                      site, json.dumps(payload))]
            payload = {"at": "<stage>", "message": f"rule crashed: {type(exc).__name__}: {exc}",
                       "fix": "report this as a bestiary bug"}
            return [UsdValidation.ValidationError("RuleCrashed", _TYPE[Severity.FAILURE], site,
                                                  json.dumps(payload))]
        return [UsdValidation.ValidationError(
            "Finding", _TYPE[spec.severity], site,
            json.dumps({"at": at, "message": message, "fix": fix}))
            for at, message, fix in found]

    return task


def site_text(site) -> str:
    """`<prim path>`, `<property path>` or `@layer@` for a UsdValidation error site."""
    if site.IsProperty():
        return f"<{site.GetProperty().GetPath()}>"
    if site.IsPrim():
        return f"<{site.GetPrim().GetPath()}>"
    layer = site.GetLayer()
    # the file name, as our rules write layer sites: the same finding reads the same however
    # the file was opened
    return f"@{layer.identifier.rsplit('/', 1)[-1]}@" if layer else "<stage>"


def all_findings(stage: Usd.Stage, codes: set[str] | None = None):
    """(code, severity, site, message, fix) from every stock validator and every bestiary
    rule in `codes` (all when None), in one UsdValidation context."""
    register_rules()
    registry = UsdValidation.ValidationRegistry()
    every = [v for v in registry.GetOrLoadAllValidators()
             if not v.GetMetadata().name.startswith(PREFIX)
             or codes is None or v.GetMetadata().name[len(PREFIX):] in codes]
    out = []
    for error in UsdValidation.ValidationContext(validators=every).Validate(stage):
        name = error.GetValidator().GetMetadata().name if error.GetValidator() else ""
        if name.startswith(PREFIX):
            data = json.loads(error.GetMessage())
            code = name[len(PREFIX):]
            severity = Severity.ERROR if error.GetName() == "RuleCrashed" else \
                _SEVERITY.get(error.GetType(), Severity.FAILURE)
            out.append((code, severity, data["at"], data["message"], data["fix"]))
            continue
        sites = [site_text(s) for s in error.GetSites()] or ["<stage>"]
        severity = _SEVERITY.get(error.GetType(), Severity.FAILURE)
        for site in sites:
            out.append((error.GetIdentifier(), severity, site, error.GetMessage(), ""))
    return out
