"""Where the package finds its data: `schemas/` and `configs/` beside the package."""

from pathlib import Path

PACKAGE_DIR = Path(__file__).resolve().parent
REPO_DIR = PACKAGE_DIR.parent
SCHEMA_DIR = REPO_DIR / "schemas"
CONFIG_DIR = REPO_DIR / "configs"
CREATURE_SCHEMA_DIR = SCHEMA_DIR / "usd" / "creature"
