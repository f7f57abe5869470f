"""Open a file, run the stock validators and our rules in one UsdValidation context, and
return sorted findings."""

from __future__ import annotations

import fnmatch
import threading
from collections.abc import Iterable
from pathlib import Path

from pxr import Sdf, Tf, Usd, UsdUtils

import pipeline.usd  # noqa: F401  (registers CreatureAPI before any stage opens)
from pipeline.errors import InputError
from pipeline.validators import (  # noqa: F401  (register the rules)
    anim,
    mesh_rules,
    shading,
    skel,
    stage_rules,
    world_rules,
)
from pipeline.validators.base import CURRENT, RULES, Finding, Options, Severity
from pipeline.validators.usd_native import all_findings

_LOCK = threading.Lock()   # one validation at a time sets the rule options


def selected(code: str, select: Iterable[str] | None, ignore: Iterable[str] | None) -> bool:
    """ruff-style: a code runs when it matches a select glob (or none are given) and no
    ignore glob. Stock validators are matched by their identifier
    ("usdGeomValidators:StageMetadataChecker...")."""
    if select and not any(fnmatch.fnmatchcase(code, pattern) for pattern in select):
        return False
    return not (ignore and any(fnmatch.fnmatchcase(code, pattern) for pattern in ignore))


def open_stage(path: Path) -> tuple[Usd.Stage, list[str]]:
    """Open `path`, returning the stage and the warnings USD raised while composing it.
    Raises InputError (exit 2) for a missing or unreadable file."""
    path = Path(path)
    if not path.is_file():
        raise InputError(f"{path}: @{path.name}@: no such file")
    delegate = UsdUtils.CoalescingDiagnosticDelegate()
    try:
        stage = Usd.Stage.Open(str(path))
    except Tf.ErrorException as exc:
        text = " ".join(str(exc).split())
        raise InputError(f"{path}: @{path.name}@: USD cannot open it: {text[:300]}") from None
    if stage is None:
        raise InputError(f"{path}: @{path.name}@: USD cannot open it")
    messages = [" ".join(d.commentary.split()) for d in delegate.TakeUncoalescedDiagnostics()]
    return stage, messages


def check_file(path: Path | str, *, select: Iterable[str] | None = None,
               ignore: Iterable[str] | None = None,
               options: Options | None = None) -> list[Finding]:
    """Every finding for one USD file, sorted."""
    if not Sdf.FileFormat.FindByExtension(Path(path).suffix.lstrip(".")):
        raise InputError(f"{path}: @{Path(path).name}@: not a USD file (want .usd, .usda, "
                         f".usdc or .usdz)")
    stage, diagnostics = open_stage(Path(path))
    findings = [Finding(str(path), "<stage>", "STAGE.001", Severity.FAILURE,
                        f"USD reported while composing: {message}",
                        "fix the asset path or layer it names")
                for message in diagnostics]
    findings += check_stage(stage, str(path), select=select, ignore=ignore, options=options)
    return sorted(f for f in findings if selected(f.code, select, ignore))


def check_stage(stage: Usd.Stage, file: str, *, select: Iterable[str] | None = None,
                ignore: Iterable[str] | None = None,
                options: Options | None = None) -> list[Finding]:
    """Stock validators and bestiary's rules, as one UsdValidation run, on an open stage."""
    codes = {code for code in RULES if selected(code, select, ignore)}
    # rules may open layers or compute bounds; their own USD chatter is not a finding
    delegate = UsdUtils.CoalescingDiagnosticDelegate()
    with _LOCK:
        CURRENT.value = options or Options()
        try:
            rows = all_findings(stage, codes)
        finally:
            CURRENT.value = Options()
            delegate.TakeUncoalescedDiagnostics()
    return sorted(Finding(file, site, code, severity, message, fix)
                  for code, severity, site, message, fix in rows
                  if selected(code, select, ignore))
