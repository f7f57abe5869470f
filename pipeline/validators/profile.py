"""Validation profiles: TOML files in configs/validation/ with ruff-style select/ignore globs
and an [options] table of rule limits. Read with the standard library only, so CI needs
nothing beyond pxr and numpy."""

from __future__ import annotations

import dataclasses
import tomllib
from dataclasses import dataclass, field
from pathlib import Path

from bestiary.errors import ConfigError
from bestiary.validators.base import Options


@dataclass(frozen=True)
class Profile:
    select: tuple[str, ...] = ()
    ignore: tuple[str, ...] = ()
    options: Options = field(default_factory=Options)


def load_profile(path: Path) -> Profile:
    """Read and check a profile; every problem is reported at once as `file: $.key: why`."""
    path = Path(path)
    try:
        doc = tomllib.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise ConfigError(f"{path}: $: no such file") from None
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
        raise ConfigError(f"{path}: $: not valid TOML: {exc}") from None
    problems = []
    for key in sorted(set(doc) - {"select", "ignore", "options"}):
        problems.append(f"{path}: $.{key}: unknown key (want select, ignore, options)")
    globs = {}
    for key in ("select", "ignore"):
        value = doc.get(key, [])
        if not isinstance(value, list) or not all(isinstance(v, str) and v for v in value):
            problems.append(f"{path}: $.{key}: want a list of code globs like \"SKEL.*\"")
        else:
            globs[key] = tuple(value)
    known = {f.name: f.type for f in dataclasses.fields(Options)}
    values = {}
    table = doc.get("options", {})
    if not isinstance(table, dict):
        problems.append(f"{path}: $.options: want a table")
        table = {}
    for key, value in table.items():
        if key not in known:
            problems.append(f"{path}: $.options.{key}: unknown option (known: "
                            f"{', '.join(sorted(known))})")
            continue
        want = {"int": int, "float": (int, float), "bool": bool}[known[key]]
        if isinstance(value, bool) != (known[key] == "bool") or not isinstance(value, want):
            problems.append(f"{path}: $.options.{key}: want {known[key]}, got {value!r}")
        elif known[key] != "bool" and value < 0:
            problems.append(f"{path}: $.options.{key}: must not be negative")
        else:
            values[key] = value
    if problems:
        raise ConfigError(problems)
    return Profile(select=globs.get("select", ()), ignore=globs.get("ignore", ()),
                   options=Options(**values))
