"""Where the package finds its data: the JSON Schemas, the CreatureAPI plugin and the default
configs, profiles and starter part library.

A wheel holds them inside the package (`bestiary/schemas`, `bestiary/configs`: the build maps
the repository's root folders there). An editable install runs from the source folder
`pipeline/`, whose data still sits beside it at the repository root. Both resolve to the same
files and nothing else reads the layout.
"""

from pathlib import Path

PACKAGE_DIR = Path(__file__).resolve().parent


def _data_dir(name: str) -> Path:
    inside = PACKAGE_DIR / name            # a wheel install
    if inside.is_dir():
        return inside
    beside = PACKAGE_DIR.parent / name     # a source checkout: pipeline/ + schemas/ + configs/
    if PACKAGE_DIR.name == "pipeline" and (PACKAGE_DIR.parent / "pyproject.toml").is_file():
        return beside
    raise RuntimeError(f"bestiary is installed without its data folder {name!r} "
                       f"(looked in {inside}); reinstall the wheel")


SCHEMA_DIR = _data_dir("schemas")
CONFIG_DIR = _data_dir("configs")
CREATURE_SCHEMA_DIR = SCHEMA_DIR / "usd" / "creature"
