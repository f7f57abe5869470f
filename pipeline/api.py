"""The Python API for pipeline TDs: `bestiary.build`, `bestiary.build_world` and
`bestiary.validate`, the same work as the commands of those names, with results as values.

    import bestiary

    built = bestiary.build("lizard.toml", "out", overrides=["texture.resolution=256"])
    built.asset            # Path: out/creatures/lizard/lizard.usda (the published name)
    report = bestiary.validate([built.asset], strict=True)
    assert report.ok, report.findings

Errors are the command's: `bestiary.InputError` (bad genome, config or USD file; exit 2 at
the command line) carries one line per problem in `.problems`; `bestiary.PipelineError` is
the base of every error bestiary raises on purpose. Everything the functions return is
published and whole: a build that fails leaves the previous version in place.

The names in `bestiary.__all__` are the stable API; anything reached through a submodule
may change between minor versions.
"""

from __future__ import annotations

import os
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from bestiary.errors import InputError
from bestiary.runner import StageResult
from bestiary.validators.base import Finding, Severity

PathLike = str | os.PathLike


@dataclass(frozen=True)
class BuildResult:
    """One creature, published. asset: OUT/creatures/<name>/<name>.usda (open or reference
    this); payload: its heavy layer; folder: OUT/creatures/<name> (the published link);
    version: the version folder the link points at now (what a world pins); files: every
    published file, under `folder`, sorted; stages: what each stage did, in order."""

    name: str
    asset: Path
    payload: Path
    folder: Path
    version: Path
    files: tuple[Path, ...]
    stages: tuple[StageResult, ...]


@dataclass(frozen=True)
class WorldResult:
    """A world, published and validated. stage: OUT/world/world.usda; folder: OUT/world;
    version: its version folder; files: every published file, sorted; stages: what each
    world stage did (bestiary.stages.world), in order."""

    stage: Path
    folder: Path
    version: Path
    files: tuple[Path, ...]
    stages: tuple[StageResult, ...] = ()


@dataclass(frozen=True)
class FileFindings:
    """One validated file: its findings, or `error` when it could not be read or checked."""

    file: Path
    findings: tuple[Finding, ...] = ()
    error: str = ""


@dataclass(frozen=True)
class ValidationReport:
    """Every input file, in order. ok: nothing at or over the failing severity (warnings
    count under strict) and no file that could not be checked; exit_code: what
    `bestiary validate` would exit with (0, 1, 2 or 3)."""

    files: tuple[FileFindings, ...]
    strict: bool
    exit_code: int

    @property
    def ok(self) -> bool:
        return self.exit_code == 0

    @property
    def findings(self) -> list[Finding]:
        return [finding for entry in self.files for finding in entry.findings]


def resolve_cache_dir(cache: bool | PathLike | None) -> Path | None:
    """The absolute cache folder `cache=` names: True the default one, False or None none."""
    from bestiary.cache import default_cache_dir

    if cache is False or cache is None:
        return None
    return default_cache_dir() if cache is True else Path(cache).expanduser().resolve()


def _genome(genome):
    """A GenomeDoc from a path, a parsed document (dict) or a GenomeDoc."""
    from bestiary.genome.formats import GenomeDoc, check_genome, load_genome

    if isinstance(genome, GenomeDoc):
        return genome
    if isinstance(genome, dict):
        return check_genome(genome, f"<genome {genome.get('name', '?')!s}>")
    if isinstance(genome, str | os.PathLike):
        return load_genome(Path(genome))
    raise InputError(f"build: a genome is a path, a dict or a GenomeDoc, not "
                     f"{type(genome).__name__}")


def build(genome: PathLike | dict | Any, out: PathLike = "out", *,
          config: PathLike | None = None, overrides: Sequence[str] = (),
          cache: bool | PathLike = True) -> BuildResult:
    """Build one creature and publish it under OUT/creatures/<name>/.

    genome: a genome file (.toml or .json), a genome document as a dict, or a GenomeDoc.
    config: a pipeline config file (default: the built-in stage list and defaults).
    overrides: "stage.key=value" strings, as `--set` takes them.
    cache: True for the default stage cache ($BESTIARY_CACHE_DIR or the user cache
    folder), a folder for another, False for none."""
    from bestiary.cache import StageCache
    from bestiary.publish import walk_files
    from bestiary.runner import load_pipeline_config, run_iter

    doc = _genome(genome)
    pipeline = load_pipeline_config(Path(config) if config else None, list(overrides))
    out = Path(out)
    published: list[Path] = []
    cache_dir = resolve_cache_dir(cache)
    stages = tuple(run_iter(doc, pipeline, out, StageCache(cache_dir) if cache_dir else None,
                            published))
    folder = out / "creatures" / doc.name
    return BuildResult(name=doc.name, asset=folder / f"{doc.name}.usda",
                       payload=folder / f"{doc.name}_payload.usdc", folder=folder,
                       version=published[0], files=tuple(sorted(walk_files(folder))),
                       stages=stages)


def build_world(config: PathLike, out: PathLike = "out", *, overrides: Sequence[str] = (),
                cache: bool | PathLike = True, jobs: int = 1, scheduler: str | None = None,
                retries: int = 2, timeout: float | None = None,
                worker_wait: float = 60.0,
                progress: Callable[[str], None] | None = None) -> WorldResult:
    """Build the world a world config describes (every species, the terrain, the
    population), validate it and publish OUT/world/ whole.

    jobs > 1 builds species on a local process pool; scheduler ("tcp://host:8786") on a
    Dask cluster whose workers share OUT and the cache folder. overrides are world keys
    ("terrain.resolution=257") or creature pipeline keys, as `--set` takes them. progress,
    if given, is called with each progress line (a species built, a world phase done);
    nothing is printed."""
    from bestiary.executor import choose
    from bestiary.progress import CallbackSink, reporting
    from bestiary.publish import live_version, walk_files
    from bestiary.world import build_world as _build_world

    spec = choose(None, jobs, scheduler, retries, timeout, worker_wait=worker_wait)
    results: list[StageResult] = []
    with reporting(CallbackSink(progress) if progress else None):
        stage = _build_world(Path(config), Path(out), cache_dir=resolve_cache_dir(cache),
                             overrides=list(overrides), executor=spec, results=results)
    folder = stage.parent
    return WorldResult(stage=stage, folder=folder, version=live_version(folder),
                       files=tuple(sorted(walk_files(folder))), stages=tuple(results))


def validate(paths: PathLike | Iterable[PathLike], *, strict: bool = False,
             profile: PathLike | None = None, select: Sequence[str] = (),
             ignore: Sequence[str] = (), variants: str = "all") -> ValidationReport:
    """Validate USD files (folders are searched) with the stock validators and bestiary's
    rules, as `bestiary validate` does. An unknown select or ignore pattern, or an
    unreadable profile, raises InputError; an unreadable USD file is an entry with `error`.
    """
    paths = [Path(paths)] if isinstance(paths, str | os.PathLike) else [Path(p) for p in paths]
    reports, crashed = check_paths(paths, profile=Path(profile) if profile else None,
                                   select=list(select), ignore=list(ignore), variants=variants)
    return ValidationReport(
        files=tuple(FileFindings(Path(r.file), tuple(r.findings), r.error) for r in reports),
        strict=strict, exit_code=validation_exit_code(reports, crashed, strict))


def check_paths(paths: list[Path], *, profile: Path | None, select: list[str],
                ignore: list[str], variants: str = "all", heartbeat: bool = False):
    """The FileReports of `bestiary validate` (one per input file, in order) and whether a
    rule crashed on any file. The command and `validate` share it."""
    from bestiary.progress import Heartbeat
    from bestiary.validators import check_file, report
    from bestiary.validators.profile import Profile, load_profile

    loaded = load_profile(profile) if profile else Profile()
    select = list(loaded.select) + list(select)
    ignore = list(loaded.ignore) + list(ignore)
    _checked_selectors(loaded, profile, select, ignore)
    files, missing = usd_files(paths)
    reports = [report.FileReport(str(path), error=problem) for path, problem in missing]
    crashed = False
    for index, path in enumerate(files, 1):
        beat = Heartbeat(f"validate: checking {path} ({index} of {len(files)})") \
            if heartbeat else None
        try:
            findings = check_file(path, select=select or None, ignore=ignore or None,
                                  options=loaded.options, variants=variants)
            reports.append(report.FileReport(str(path), findings))
        except InputError as exc:   # unreadable: an error entry; the rest are still checked
            reports.append(report.FileReport(str(path), error=" / ".join(exc.problems)))
        except Exception as exc:  # a bug while checking this file: report it, go on, exit 3
            crashed = True
            reports.append(report.FileReport(
                str(path), error=f"{path}: internal error while checking it: "
                                 f"{type(exc).__name__}: {exc}"))
        finally:
            if beat is not None:
                beat.stop()
    return reports, crashed


def validation_exit_code(reports, crashed: bool, strict: bool) -> int:
    """3 an ERROR finding or a crashed rule; 2 a file that could not be read; 1 findings at
    the failing severity (warnings too under strict); else 0."""
    findings = [f for entry in reports for f in entry.findings]
    if crashed or any(f.severity == Severity.ERROR for f in findings):
        return 3
    if any(entry.error for entry in reports):
        return 2
    limit = Severity.WARNING if strict else Severity.FAILURE
    return 1 if any(f.severity >= limit for f in findings) else 0


def usd_files(paths: list[Path]) -> tuple[list[Path], list[tuple[Path, str]]]:
    """The USD files under `paths` (folders searched through the published links, hidden
    staging and version folders left out), and (path, problem) for each path that holds
    none: every input path ends up in the report."""
    from bestiary.publish import walk_files

    files, problems = [], []
    for path in paths:
        if path.is_dir():
            found = [p for p in walk_files(path) if p.suffix in (".usd", ".usda", ".usdc",
                                                                 ".usdz")]
            if not found:
                problems.append((path, f"{path}: $: no USD files in this folder"))
            files += found
        elif path.exists():
            files.append(path)
        else:
            problems.append((path, f"{path}: @{path.name}@: no such file"))
    return files, problems


def _checked_selectors(profile, profile_path, select: list[str], ignore: list[str]) -> None:
    """InputError naming every --select, --ignore or profile glob that matches no code."""
    from bestiary.validators.engine import unknown_selectors

    problems = []
    for key in ("select", "ignore"):
        from_profile = list(getattr(profile, key))
        for pattern in unknown_selectors(from_profile):
            problems.append(f"{profile_path}: $.{key}[{from_profile.index(pattern)}]: "
                            f"{pattern!r} matches no rule code, ours or stock")
        own = {"select": select, "ignore": ignore}[key][len(from_profile):]
        for pattern in unknown_selectors(own):
            problems.append(f"--{key}: {pattern!r} matches no rule code, ours or stock "
                            f"(`bestiary explain` lists bestiary's; stock ones look like "
                            f"\"usdGeomValidators:*\")")
    if problems:
        raise InputError(problems)
