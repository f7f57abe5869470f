"""Documents in, frozen dataclasses out: TOML/JSON -> JSON Schema (schemas/) -> dataclasses.

Every problem is reported at once, each located as `file: $.json.path: message`.
`--set stage.key=value` overrides are merged before the schema check, so they get the same
messages as the file itself.
"""

from __future__ import annotations

import dataclasses
import functools
import hashlib
import json
import math
import stat
import tomllib
from pathlib import Path
from typing import Any

from jsonschema import Draft202012Validator
from referencing import Registry, Resource

from bestiary.errors import ConfigError, InputError
from bestiary.paths import SCHEMA_DIR

SCHEMA_BASE = "https://bestiary.dev/schemas/"


# ----------------------------------------------------------------------------- reading files
MAX_DOCUMENT_BYTES = 1 << 20   # 1 MiB: a 4096-joint genome is about 600 KB of TOML
MAX_NESTING = 64               # levels of arrays and tables (the deepest schema needs 5)


def read_document(path: Path, *, error: type[InputError] = InputError) -> dict[str, Any]:
    """Parse a TOML or JSON file (by suffix; TOML otherwise) into a dict.

    Raises `error` with one located line for an unreadable, empty, non-UTF-8 or unparsable file.
    """
    path = Path(path)
    raw = read_bounded(path, error=error)
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise error(f"{path}: $: not UTF-8 text (byte 0x{raw[exc.start]:02x} at offset "
                    f"{exc.start})") from None
    if not text.strip():
        raise error(f"{path}: $: file is empty")
    if path.suffix.lower() == ".json":
        try:
            doc = json.loads(text, object_pairs_hook=_reject_duplicate_keys)
        except _DuplicateKey as exc:
            raise error(f"{path}: $: not valid JSON: the key {exc.key!r} appears twice in one "
                        f"object") from None
        except json.JSONDecodeError as exc:
            raise error(f"{path}: $: not valid JSON: {exc.msg} (line {exc.lineno}, column "
                        f"{exc.colno})") from None
        except RecursionError:
            raise error(_too_deep(path)) from None
        if not isinstance(doc, dict):
            raise error(f"{path}: $: the top level must be an object, not {type(doc).__name__}")
    else:
        try:
            doc = tomllib.loads(text)
        except tomllib.TOMLDecodeError as exc:
            raise error(f"{path}: $: not valid TOML: {exc}") from None
        except RecursionError:
            raise error(_too_deep(path)) from None
    if nesting_depth(doc) > MAX_NESTING:   # the schema checks and hashing recurse too
        raise error(_too_deep(path))
    return doc


def _too_deep(path: Path) -> str:
    return f"{path}: $: nested too deeply; genomes and configs nest at most {MAX_NESTING} levels"


def read_bounded(path: Path, *, error: type[InputError] = InputError,
                 limit: int = MAX_DOCUMENT_BYTES) -> bytes:
    """The bytes of a regular file of at most `limit` bytes. A FIFO, device, socket or folder
    is refused before it is opened (reading one could block or never end)."""
    try:
        info = path.stat()
    except FileNotFoundError:
        raise error(f"{path}: $: no such file") from None
    except OSError as exc:
        raise error(f"{path}: $: cannot read: {exc.strerror}") from None
    if stat.S_ISDIR(info.st_mode):
        raise error(f"{path}: $: is a folder, not a file")
    if not stat.S_ISREG(info.st_mode):
        kind = ("a FIFO" if stat.S_ISFIFO(info.st_mode) else "a device"
                if stat.S_ISCHR(info.st_mode) or stat.S_ISBLK(info.st_mode) else "a socket"
                if stat.S_ISSOCK(info.st_mode) else "not a regular file")
        raise error(f"{path}: $: is {kind}, not a regular file")
    if info.st_size > limit:
        raise error(f"{path}: $: {info.st_size} bytes, over the limit of {limit} bytes "
                    f"({limit // 1024} KB)")
    try:
        with path.open("rb") as handle:
            raw = handle.read(limit + 1)
    except OSError as exc:
        raise error(f"{path}: $: cannot read: {exc.strerror}") from None
    if len(raw) > limit:   # it grew after the stat
        raise error(f"{path}: $: over the limit of {limit} bytes ({limit // 1024} KB)")
    return raw


def nesting_depth(doc: Any) -> int:
    """How deeply arrays and tables nest in a parsed document (iterative: no recursion)."""
    deepest, stack = 0, [(doc, 1)]
    while stack:
        value, depth = stack.pop()
        if isinstance(value, dict | list):
            deepest = max(deepest, depth)
            children = value.values() if isinstance(value, dict) else value
            stack.extend((child, depth + 1) for child in children)
    return deepest


class _DuplicateKey(ValueError):
    def __init__(self, key: str):
        super().__init__(key)
        self.key = key


def _reject_duplicate_keys(pairs: list[tuple[str, Any]]) -> dict[str, Any]:
    """json.loads keeps the last of two equal keys silently; TOML rejects them, so do we."""
    out: dict[str, Any] = {}
    for key, value in pairs:
        if key in out:
            raise _DuplicateKey(key)
        out[key] = value
    return out


# ----------------------------------------------------------------------------- schemas
@functools.cache
def schema_registry() -> Registry:
    """Every `*.schema.json` under schemas/, keyed by its `$id`, so `$ref`s resolve offline."""
    resources = []
    for file in sorted(SCHEMA_DIR.rglob("*.schema.json")):
        contents = json.loads(file.read_text(encoding="utf-8"))
        resources.append((contents["$id"], Resource.from_contents(contents)))
    return Registry().with_resources(resources)


def schema(schema_id: str) -> dict[str, Any]:
    """The schema with `$id` SCHEMA_BASE + `schema_id`, e.g. "config/pipeline.schema.json"."""
    return schema_registry().contents(SCHEMA_BASE + schema_id)


def _json_path(error) -> str:
    """jsonschema's JSON path, made stable for errors at the root."""
    return error.json_path or "$"


def schema_problems(doc: Any, schema_id: str, file: Path | str) -> list[str]:
    """One `file: $.path: message` line per schema violation, sorted by path."""
    validator = Draft202012Validator(schema(schema_id), registry=schema_registry())
    errors = sorted(validator.iter_errors(doc), key=lambda e: (_json_path(e), e.message))
    return [f"{file}: {_json_path(e)}: {_clean_message(e)}" for e in errors]


def _clean_message(error) -> str:
    """jsonschema's message, shortened where it would quote a whole object back."""
    if error.validator == "additionalProperties":
        return error.message
    if error.validator in ("maxItems", "minItems") and isinstance(error.instance, list):
        word = "most" if error.validator == "maxItems" else "least"
        return f"has {len(error.instance)} items; at {word} {error.validator_value} are allowed"
    if len(repr(error.instance)) > 80:
        return f"{error.validator} check failed: " + error.message[-160:]
    return error.message


def non_finite_problems(doc: Any, file: Path | str, at: str = "$") -> list[str]:
    """Every NaN or infinite number anywhere in `doc` (TOML and JSON both allow them)."""
    found: list[str] = []
    if isinstance(doc, float) and not math.isfinite(doc):
        found.append(f"{file}: {at}: {doc!r} is not a finite number")
    elif isinstance(doc, dict):
        for key, value in doc.items():
            found += non_finite_problems(value, file, f"{at}.{key}")
    elif isinstance(doc, list):
        for index, value in enumerate(doc):
            found += non_finite_problems(value, file, f"{at}[{index}]")
    return found


# ----------------------------------------------------------------------------- overrides
def parse_override(text: str) -> tuple[list[str], Any]:
    """`stage.key=value` -> (["stage", "key"], value); the value is read as a TOML value.

    A value that is not valid TOML (e.g. `mesher=sweep`) is taken as a plain string.
    """
    if "=" not in text:
        raise ConfigError(f"--set {text}: $: want stage.key=value")
    dotted, _, value_text = text.partition("=")
    keys = [k.strip() for k in dotted.split(".")]
    if not all(keys):
        raise ConfigError(f"--set {text}: $: want stage.key=value")
    try:
        value = tomllib.loads(f"v = {value_text.strip()}")["v"]
    except tomllib.TOMLDecodeError:
        value = value_text.strip()
    return keys, value


def apply_overrides(doc: dict[str, Any], overrides: list[str]) -> dict[str, Any]:
    """A deep copy of `doc` with each `a.b.c=value` override set."""
    merged = json.loads(json.dumps(doc))
    for text in overrides:
        keys, value = parse_override(text)
        node = merged
        for key in keys[:-1]:
            child = node.setdefault(key, {})
            if not isinstance(child, dict):
                raise ConfigError(f"--set {text}: $.{'.'.join(keys[:-1])}: is not a table")
            node = child
        node[keys[-1]] = value
    return merged


# ----------------------------------------------------------------------------- dataclasses
def dataclass_from_section(cls: type, section: dict[str, Any]):
    """Build the frozen config dataclass `cls` from an already schema-checked table."""
    names = {f.name for f in dataclasses.fields(cls)}
    values = {}
    for key, value in section.items():
        if key in names:
            values[key] = tuple(value) if isinstance(value, list) else value
    return cls(**values)


def as_plain(value: Any) -> Any:
    """Dataclasses, tuples and paths as JSON-ready values (for hashing and --resolved)."""
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        return {f.name: as_plain(getattr(value, f.name)) for f in dataclasses.fields(value)}
    if isinstance(value, dict):
        return {str(k): as_plain(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [as_plain(v) for v in value]
    if isinstance(value, Path):
        return str(value)
    return value


def stable_hash(value: Any) -> str:
    """sha256 of the canonical JSON of `value` (sorted keys, no whitespace)."""
    text = json.dumps(as_plain(value), sort_keys=True, separators=(",", ":"), allow_nan=True)
    return hashlib.sha256(text.encode("utf-8")).hexdigest()
