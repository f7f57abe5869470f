"""`python -m bestiary.usd.schema_gen --check | --write`: regenerate the codeless CreatureAPI
schema (generatedSchema.usda, plugInfo.json) from schemas/usd/creature/schema.usda with
usd-core's own usdGenSchema, and compare it with (or write it over) the checked-in files.

usdGenSchema leaves build-time placeholders in plugInfo.json; a codeless plugin loaded from
its own folder wants Root and ResourcePath "." and no LibraryPath, so those are filled in
the same way every time."""

from __future__ import annotations

import argparse
import difflib
import subprocess
import sys
import tempfile
from pathlib import Path

from bestiary.paths import CREATURE_SCHEMA_DIR

GENERATED = ("generatedSchema.usda", "plugInfo.json")
PLACEHOLDERS = {'"@PLUG_INFO_RESOURCE_PATH@"': '"."', '"@PLUG_INFO_ROOT@"': '"."'}


def generate(schema_dir: Path = CREATURE_SCHEMA_DIR) -> dict[str, str]:
    """The files usdGenSchema makes from `schema_dir`/schema.usda: {file name: text}."""
    with tempfile.TemporaryDirectory(prefix="bestiary-schema-") as scratch:
        run = subprocess.run([sys.executable, "-m", "pxr.Usd.usdGenSchema", "--quiet",
                              str(schema_dir / "schema.usda"), scratch],
                             capture_output=True, text=True, cwd=schema_dir)
        if run.returncode != 0:
            raise SystemExit(f"usdGenSchema failed ({run.returncode}):\n{run.stderr}")
        made = {name: (Path(scratch) / name).read_text(encoding="utf-8") for name in GENERATED}
    lines = [line for line in made["plugInfo.json"].splitlines(keepends=True)
             if '"LibraryPath"' not in line]          # codeless: no library to load
    text = "".join(lines)
    for placeholder, value in PLACEHOLDERS.items():
        text = text.replace(placeholder, value)
    made["plugInfo.json"] = text
    return made


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m bestiary.usd.schema_gen",
                                     description=__doc__.splitlines()[0])
    mode = parser.add_mutually_exclusive_group(required=True)
    mode.add_argument("--check", action="store_true",
                      help="exit 1 with a diff when the checked-in files drift")
    mode.add_argument("--write", action="store_true", help="write the generated files")
    args = parser.parse_args(argv)
    drifted = 0
    for name, text in generate().items():
        path = CREATURE_SCHEMA_DIR / name
        current = path.read_text(encoding="utf-8") if path.exists() else ""
        if current == text:
            continue
        if args.write:
            path.write_text(text, encoding="utf-8")
            sys.stdout.write(f"wrote {path}\n")
            continue
        drifted += 1
        sys.stdout.writelines(difflib.unified_diff(
            current.splitlines(keepends=True), text.splitlines(keepends=True),
            f"{path} (checked in)", f"{path} (usdGenSchema)"))
    if drifted:
        sys.stderr.write(f"schemas-check: {drifted} generated file(s) drift from schema.usda; "
                         f"run `python -m bestiary.usd.schema_gen --write`\n")
        return 1
    if args.check:
        sys.stdout.write(f"schemas-check: {', '.join(GENERATED)} match schema.usda\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
