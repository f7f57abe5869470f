"""validate stage: check the staged asset exactly as `bestiary validate` would.

A failure stops the run before anything is moved into the output folder.
"""

from dataclasses import dataclass

from bestiary.errors import ValidationFailed
from bestiary.registry import register_stage


@dataclass(frozen=True, kw_only=True)
class ValidateConfig:
    strict: bool = True      # warnings fail the build too
    variants: str = "all"    # all: every lod x animation x look combination; default: one


@register_stage(name="validate", config=ValidateConfig, requires=("asset",),
                provides=("report",), cacheable=False)
def validate(ctx, cfg: ValidateConfig) -> None:
    """Run the stock UsdValidation validators and bestiary's rules on the staged interface."""
    from bestiary.validators import Severity, check_file

    interface = ctx.staging_dir / ctx.artifacts["asset"].interface
    findings = check_file(interface, variants=cfg.variants)
    limit = Severity.WARNING if cfg.strict else Severity.FAILURE
    failing = [f for f in findings if f.severity >= limit]
    if failing:
        final = str(ctx.out_dir / ctx.artifacts["asset"].interface)
        raise ValidationFailed([f.line().replace(str(interface), final, 1) for f in failing])
    ctx.artifacts["report"] = tuple(findings)
    ctx.summary = f"{len(findings)} findings"
