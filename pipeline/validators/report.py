"""Render findings as text, JSON, JUnit XML (one test case per file) or GitHub annotations."""

from __future__ import annotations

import json
from xml.etree import ElementTree as ET

from pipeline.validators.base import Finding, Severity


def summary(files: list, findings: list[Finding]) -> str:
    counts = {s: sum(f.severity == s for f in findings) for s in Severity}
    return (f"{len(files)} files, {len(findings)} findings ("
            + ", ".join(f"{counts[s]} {s.name.lower()}" for s in reversed(Severity)) + ")")


def text(files: list, findings: list[Finding]) -> str:
    lines = []
    for finding in findings:
        lines.append(finding.line())
        if finding.fix:
            lines.append(f"    fix: {finding.fix}")
    lines.append(summary(files, findings))
    return "\n".join(lines) + "\n"


def as_json(files: list, findings: list[Finding]) -> str:
    return json.dumps([{"file": f.file, "at": f.at, "code": f.code,
                        "severity": f.severity.name, "message": f.message, "fix": f.fix}
                       for f in findings], indent=2) + "\n"


def junit(files: list, findings: list[Finding], strict: bool) -> str:
    """JUnit XML: a suite "bestiary.validate" with one test case per file; each finding that
    fails the gate is a <failure> (a crashed rule an <error>), the rest go to system-out."""
    limit = Severity.WARNING if strict else Severity.FAILURE
    by_file: dict[str, list[Finding]] = {str(f): [] for f in files}
    for finding in findings:
        by_file.setdefault(finding.file, []).append(finding)
    failing = sum(1 for items in by_file.values()
                  if any(Severity.ERROR > f.severity >= limit for f in items))
    errors = sum(1 for items in by_file.values() if any(f.severity == Severity.ERROR
                                                        for f in items))
    suite = ET.Element("testsuite", name="bestiary.validate", tests=str(len(by_file)),
                       failures=str(failing), errors=str(errors))
    for file, items in sorted(by_file.items()):
        case = ET.SubElement(suite, "testcase", classname="bestiary.validate", name=file)
        crashed = [f for f in items if f.severity == Severity.ERROR]
        gated = [f for f in items if Severity.ERROR > f.severity >= limit]
        if crashed:
            ET.SubElement(case, "error", message=crashed[0].message).text = \
                "\n".join(f.line() for f in crashed)
        if gated:
            ET.SubElement(case, "failure", message=f"{len(gated)} findings",
                          type=gated[0].code).text = \
                "\n".join(f.line() + (f"\n    fix: {f.fix}" if f.fix else "") for f in gated)
        rest = [f for f in items if f.severity < limit]
        if rest:
            ET.SubElement(case, "system-out").text = "\n".join(f.line() for f in rest)
    root = ET.Element("testsuites")
    root.append(suite)
    return ET.tostring(root, encoding="unicode", xml_declaration=True) + "\n"


def github(files: list, findings: list[Finding], strict: bool) -> str:
    """GitHub workflow commands (::error / ::warning / ::notice), one per finding."""
    limit = Severity.WARNING if strict else Severity.FAILURE
    lines = []
    for f in findings:
        level = "error" if f.severity >= limit else \
            "warning" if f.severity >= Severity.WARNING else "notice"
        body = f"{f.at} {f.message}" + (f" (fix: {f.fix})" if f.fix else "")
        body = body.replace("%", "%25").replace("\r", "%0D").replace("\n", "%0A")
        title = f"{f.code}".replace(",", "%2C").replace(":", "%3A")
        lines.append(f"::{level} file={f.file},title={title}::{body}")
    lines.append(summary(files, findings))
    return "\n".join(lines) + "\n"
