"""The stage registry: each stage declares its name, config class, `requires` (inputs it
cannot run without), `uses` (inputs it reads when an earlier stage made them) and `provides`.
A stage reads only what it declares and writes only what it provides (the runner enforces
both), so the plan check sees every dependency.

Built-in stages are listed in `bestiary.stages.BUILTIN_ORDER`; they and third-party stages
come in through the `bestiary.stages` entry point group. A duplicate name is an error naming
both origins.
"""

from __future__ import annotations

import importlib.metadata
from collections.abc import Callable
from dataclasses import dataclass

from bestiary.errors import PipelineError, PlanError


@dataclass(frozen=True)
class StageSpec:
    """A registered stage. `func(ctx, cfg)` reads and writes `ctx.artifacts`. A stage that
    is not `cacheable` runs every time (validation: it must judge what is published)."""

    name: str
    config: type
    requires: tuple[str, ...]
    provides: tuple[str, ...]
    func: Callable
    origin: str
    cacheable: bool = True
    uses: tuple[str, ...] = ()

    @property
    def reads(self) -> frozenset[str]:
        return frozenset(self.requires + self.uses + self.provides)


_STAGES: dict[str, StageSpec] = {}
INPUTS = ("genome_doc",)   # what the runner holds before the first stage runs


def register_stage(*, name: str, config: type, requires=(), provides=(), uses=(),
                   cacheable=True):
    """Decorator: register `func(ctx, cfg) -> None` as stage `name`."""

    def decorate(func: Callable) -> Callable:
        origin = f"{func.__module__}.{func.__qualname__}"
        if name in _STAGES and _STAGES[name].origin != origin:
            raise PipelineError(f"stage '{name}' is registered twice: by {_STAGES[name].origin} "
                                f"and by {origin}")
        _STAGES[name] = StageSpec(name, config, tuple(requires), tuple(provides), func, origin,
                                  cacheable, tuple(uses))
        return func

    return decorate


_loaded = False


def _load_plugins() -> None:
    """Import every `bestiary.stages` entry point (the built-ins are one, `builtin`, so this
    module imports no stage), once per process; a plugin that failed is tried again, and
    fails the run again."""
    global _loaded
    if _loaded:
        return
    for entry in importlib.metadata.entry_points(group="bestiary.stages"):
        try:
            entry.load()
        except Exception as exc:  # a plugin that fails to import fails the run (exit 3)
            raise PipelineError(f"stage plugin {entry.name} ({entry.value}) failed to import: "
                                f"{type(exc).__name__}: {exc}") from exc
    _loaded = True


def stages() -> dict[str, StageSpec]:
    """Every registered stage by name."""
    _load_plugins()
    return dict(_STAGES)


def plan(names: list[str] | tuple[str, ...], available: tuple[str, ...] = INPUTS
         ) -> list[StageSpec]:
    """Check a stage list before any work: every stage exists, every `requires` is provided
    earlier (or is in `available`), and no stage runs before a stage that provides what it
    `uses`. Raises PlanError listing every problem."""
    registered = stages()
    problems, provided, specs = [], set(available), []
    for index, name in enumerate(names):
        spec = registered.get(name)
        if spec is None:
            problems.append(f"stage '{name}' is not registered (known: "
                            f"{', '.join(sorted(registered))})")
            continue
        missing = [r for r in spec.requires if r not in provided]
        if missing:
            problems.append(f"stage '{name}' needs {missing} but no earlier stage provides it")
        later = {}      # what the stages after this one provide, and the nearest of them
        for other in reversed(names[index + 1:]):
            for item in registered[other].provides if other in registered else ():
                later[item] = other
        for item in spec.uses:
            if item not in provided and item in later:
                problems.append(f"stage '{name}' uses ['{item}'], which stage '{later[item]}' "
                                f"provides only after it runs")
        provided.update(spec.provides)
        specs.append(spec)
    if len(set(names)) != len(names):
        problems.append(f"stage list repeats a stage: {list(names)}")
    if problems:
        raise PlanError(problems)
    return specs
