"""validate_world stage: check the staged world.usda exactly as `bestiary validate` would.
Never cached; a finding (a warning or worse) stops the run before the world is published.
"""

from __future__ import annotations

from dataclasses import dataclass

from bestiary.errors import ValidationFailed
from bestiary.progress import Heartbeat, phase
from bestiary.registry import register_stage


@dataclass(frozen=True, kw_only=True)
class ValidateWorldConfig:
    """No keys: a world is always validated strictly (warnings fail it)."""


@register_stage(name="validate_world", config=ValidateWorldConfig, requires=("layers",),
                provides=("world_report",), cacheable=False, scope="world")
def validate_world(ctx, cfg: ValidateWorldConfig) -> None:
    """Run the stock UsdValidation validators and bestiary's rules on the staged world."""
    from bestiary.validators import Severity, check_file

    root = ctx.artifacts["layers"][0]
    with phase(f"world: validating {root}"), \
            Heartbeat(f"world: still validating {root}", every=10.0):
        findings = check_file(ctx.staging_dir / root)
    failing = [f for f in findings if f.severity >= Severity.WARNING]
    if failing:
        raise ValidationFailed([f.line().replace(str(ctx.staging_dir), str(ctx.out_dir))
                                for f in failing])
    ctx.artifacts["world_report"] = tuple(findings)
    ctx.summary = f"{len(findings)} findings"
