"""Findings, severities and the @rule registry."""

from __future__ import annotations

import enum
from collections.abc import Callable
from dataclasses import dataclass, field


class Severity(enum.IntEnum):
    """ERROR means the rule itself crashed, so the result is unknown."""

    INFO = 0
    WARNING = 1
    FAILURE = 2
    ERROR = 3


@dataclass(frozen=True, order=True)
class Finding:
    """One problem at one USD site. Sorted by file, site and code."""

    file: str
    at: str            # "<prim path>", "<prim.property>", "@asset@" or "<stage>"
    code: str
    severity: Severity = field(compare=False)
    message: str = field(compare=False)
    fix: str = field(default="", compare=False)

    def line(self) -> str:
        return f"{self.file} {self.at} {self.severity.name} {self.code} {self.message}"


@dataclass(frozen=True)
class Rule:
    """A bestiary rule: `func(stage, params) -> iterable of (at, message, fix)`."""

    code: str
    severity: Severity
    func: Callable
    doc: str


RULES: dict[str, Rule] = {}


def rule(code: str, severity: Severity):
    """Register a stage-level rule under a stable code; its docstring is what
    `bestiary explain CODE` prints."""

    def decorate(func: Callable) -> Callable:
        if code in RULES:
            raise ValueError(f"rule code {code} is registered twice: by "
                             f"{RULES[code].func.__module__} and by {func.__module__}")
        RULES[code] = Rule(code, severity, func, (func.__doc__ or "").strip())
        return func

    return decorate
