"""The stage registry: each stage declares its name, config class, `requires` (inputs it
cannot run without), `uses` (inputs it reads when an earlier stage made them), `provides`
and its `scope`: a "creature" stage builds one asset, a "world" stage one world.
A stage reads only what it declares and writes only what it provides (the runner enforces
both), so the plan check sees every dependency.

Built-in stages are listed in `bestiary.stages.BUILTIN_ORDER` (creature) and
`bestiary.stages.world.WORLD_ORDER` (world); they and third-party stages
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
    scope: str = "creature"

    @property
    def reads(self) -> frozenset[str]:
        return frozenset(self.requires + self.uses + self.provides)


_STAGES: dict[str, StageSpec] = {}
# what each runner holds before the first stage runs: the creature runner the checked genome,
# the world runner the shot (bestiary.context.Shot) and the built species
INPUTS = {"creature": ("genome_doc",), "world": ("shot", "species")}
SCOPES = tuple(INPUTS)


def register_stage(*, name: str, config: type, requires=(), provides=(), uses=(),
                   cacheable=True, scope: str = "creature"):
    """Decorator: register `func(ctx, cfg) -> None` as stage `name` of `scope` ("creature"
    or "world")."""
    if scope not in SCOPES:
        raise PipelineError(f"stage '{name}': scope must be one of {list(SCOPES)}, not "
                            f"{scope!r}")

    def decorate(func: Callable) -> Callable:
        origin = f"{func.__module__}.{func.__qualname__}"
        if name in _STAGES and _STAGES[name].origin != origin:
            raise PipelineError(f"stage '{name}' is registered twice: by {_STAGES[name].origin} "
                                f"and by {origin}")
        _STAGES[name] = StageSpec(name, config, tuple(requires), tuple(provides), func, origin,
                                  cacheable, tuple(uses), scope)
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


def stages(scope: str | None = None) -> dict[str, StageSpec]:
    """Every registered stage by name (of one scope, if given)."""
    _load_plugins()
    return {name: spec for name, spec in _STAGES.items() if scope in (None, spec.scope)}


def plan(names: list[str] | tuple[str, ...], scope: str = "creature") -> list[StageSpec]:
    """Check a stage list of `scope` before any work: every stage exists and belongs to the
    scope, every `requires` is provided earlier (or is one of the scope's INPUTS), and no
    stage runs before a stage that provides what it `uses`. Raises PlanError listing every
    problem."""
    everything = stages()
    registered = {name: spec for name, spec in everything.items() if spec.scope == scope}
    problems, provided, specs = [], set(INPUTS[scope]), []
    for index, name in enumerate(names):
        spec = registered.get(name)
        if spec is None:
            problems.append(f"stage '{name}' is a {everything[name].scope} stage, not a "
                            f"{scope} stage" if name in everything else
                            f"stage '{name}' is not registered (known: "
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
