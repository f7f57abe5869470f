"""Render a validation as text, JSON, JUnit XML (one test case per file) or GitHub annotations.

Every input file gets exactly one entry in every format, whether it was checked clean, had
findings, or could not be read at all (`FileReport.error`): a gate that reads the report
never goes green on a file that was not checked.
"""

from __future__ import annotations

import json
import re
from dataclasses import dataclass, field
from xml.etree import ElementTree as ET

from bestiary.validators.base import Finding, Severity


@dataclass
class FileReport:
    """One input file: its findings, or `error`, one line saying why it could not be read or
    checked (then it has no findings)."""

    file: str
    findings: list[Finding] = field(default_factory=list)
    error: str = ""

    def status(self, limit: Severity) -> str:
        """"error" (not checked, or a rule crashed), "failed" (findings at or over `limit`),
        "passed"."""
        if self.error or any(f.severity == Severity.ERROR for f in self.findings):
            return "error"
        return "failed" if any(f.severity >= limit for f in self.findings) else "passed"


def _limit(strict: bool) -> Severity:
    return Severity.WARNING if strict else Severity.FAILURE


def summary(reports: list[FileReport]) -> str:
    findings = [f for r in reports for f in r.findings]
    counts = {s: sum(f.severity == s for f in findings) for s in Severity}
    unread = sum(1 for r in reports if r.error)
    return (f"{len(reports)} files, {len(findings)} findings ("
            + ", ".join(f"{counts[s]} {s.name.lower()}" for s in reversed(Severity)) + ")"
            + (f", {unread} not readable" if unread else ""))


def text(reports: list[FileReport], strict: bool = False) -> str:
    """The findings, a `fix:` line under each, and the summary (which counts the files that
    could not be read; their lines go to stderr, as every command's problems do)."""
    lines = []
    for report in reports:
        for finding in report.findings:
            lines.append(finding.line())
            if finding.fix:
                lines.append(f"    fix: {finding.fix}")
    lines.append(summary(reports))
    return "\n".join(lines) + "\n"


def as_json(reports: list[FileReport], strict: bool = False) -> str:
    """{"files": [{file, status, error, findings: [...]}, ...], "summary": {...}}."""
    limit = _limit(strict)
    files = [{"file": r.file, "status": r.status(limit), "error": r.error,
              "findings": [{"at": f.at, "code": f.code, "severity": f.severity.name,
                            "message": f.message, "fix": f.fix} for f in r.findings]}
             for r in reports]
    statuses = [entry["status"] for entry in files]
    return json.dumps({"files": files, "summary": {
        "files": len(files), "findings": sum(len(r.findings) for r in reports),
        **{status: statuses.count(status) for status in ("passed", "failed", "error")}}},
        indent=2) + "\n"


def junit(reports: list[FileReport], strict: bool) -> str:
    """JUnit XML: a suite "bestiary.validate" with one test case per file; a file that could
    not be read or checked (or whose rule crashed) is an <error>, findings that fail the
    gate a <failure>, the rest go to system-out."""
    limit = _limit(strict)
    statuses = [r.status(limit) for r in reports]
    suite = ET.Element("testsuite", name="bestiary.validate", tests=str(len(reports)),
                       failures=str(statuses.count("failed")),
                       errors=str(statuses.count("error")))
    for report in sorted(reports, key=lambda r: r.file):
        case = ET.SubElement(suite, "testcase", classname="bestiary.validate", name=report.file)
        crashed = [f for f in report.findings if f.severity == Severity.ERROR]
        gated = [f for f in report.findings if Severity.ERROR > f.severity >= limit]
        if report.error:
            ET.SubElement(case, "error", message="not readable", type="unreadable").text = \
                report.error
        if crashed:
            ET.SubElement(case, "error", message=crashed[0].message,
                          type=crashed[0].code).text = "\n".join(f.line() for f in crashed)
        if gated:
            ET.SubElement(case, "failure", message=f"{len(gated)} findings",
                          type=gated[0].code).text = \
                "\n".join(f.line() + (f"\n    fix: {f.fix}" if f.fix else "") for f in gated)
        rest = [f for f in report.findings if f.severity < limit]
        if rest:
            ET.SubElement(case, "system-out").text = "\n".join(f.line() for f in rest)
    root = ET.Element("testsuites")
    root.append(suite)
    return ET.tostring(root, encoding="unicode", xml_declaration=True) + "\n"


def _escape_data(value: str) -> str:
    return value.replace("%", "%25").replace("\r", "%0D").replace("\n", "%0A")


def _escape_property(value: str) -> str:
    return _escape_data(value).replace(":", "%3A").replace(",", "%2C")


def github(reports: list[FileReport], strict: bool) -> str:
    """GitHub workflow commands (::error / ::warning / ::notice), one per finding and one
    ::error per file that could not be read, with properties and data escaped as the
    workflow-command grammar wants."""
    limit = _limit(strict)
    lines = []
    for report in reports:
        if report.error:
            # a parser error names its position ("layer.usda:3:1: Expected ...")
            where = re.search(r"\.usda?:(\d+):(\d+):", report.error)
            position = f",line={where.group(1)},col={where.group(2)}" if where else ""
            lines.append(f"::error file={_escape_property(report.file)}{position},"
                         f"title=bestiary.unreadable::{_escape_data(report.error)}")
        for f in report.findings:
            level = "error" if f.severity >= limit else \
                "warning" if f.severity >= Severity.WARNING else "notice"
            body = f"{f.at} {f.message}" + (f" (fix: {f.fix})" if f.fix else "")
            lines.append(f"::{level} file={_escape_property(f.file)},"
                         f"title={_escape_property(f.code)}::{_escape_data(body)}")
    lines.append(summary(reports))
    return "\n".join(lines) + "\n"
