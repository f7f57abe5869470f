"""Run independent creature builds in-process, on a local process pool, or on Dask.

One interface: `run_builds(genomes, pipeline, out, cache_dir, executor)` yields a
BuildOutcome per genome as each finishes, in completion order. Every back end runs the same
deterministic `build_creature`, so the files are byte-identical whichever runs them.

A build that fails with a pipeline error (bad input, a stage that cannot make its output) is
reported at once: running it again would fail again. A worker that dies, a build that runs
over `timeout` seconds (its worker process is stopped) or a task that raises anything else
is retried up to `retries` times, then reported by name; the other builds go on, and what
finished stays in the stage cache, so a rerun continues where the failure stopped.
"""

from __future__ import annotations

import dataclasses
import logging
import os
import sys
import threading
import time
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

from bestiary.errors import InputError, PipelineError, StageError, environment_problem

KINDS = ("inline", "processes", "dask")


@dataclass(frozen=True)
class ExecutorSpec:
    """kind: inline | processes | dask. jobs: workers (processes, or a LocalCluster's).
    scheduler: a Dask scheduler address (tcp://host:port); with it, kind is dask.
    timeout: seconds a build may take before its worker process is stopped (None: no
    limit). Stopping needs a process of its own, so inline builds with a timeout run in
    one worker process."""

    kind: str = "inline"
    jobs: int = 1
    scheduler: str | None = None
    retries: int = 2
    timeout: float | None = None

    def __post_init__(self):
        problems = []
        if self.kind not in KINDS:
            problems.append(f"--executor: {self.kind!r} is not one of {', '.join(KINDS)}")
        if self.jobs < 1:
            problems.append(f"--jobs: {self.jobs} is less than 1")
        if self.retries < 0:
            problems.append(f"--retries: {self.retries} is negative")
        if self.timeout is not None and not self.timeout > 0:
            problems.append(f"--timeout: {self.timeout} is not a positive number of seconds")
        if self.scheduler is not None and not self.scheduler.startswith(("tcp://", "tls://",
                                                                          "inproc://")):
            problems.append(f"--scheduler: {self.scheduler!r} is not a Dask address like "
                            f"tcp://host:8786")
        if problems:
            raise InputError(problems)


def choose(kind: str | None, jobs: int, scheduler: str | None, retries: int = 2,
           timeout: float | None = None) -> ExecutorSpec:
    """The executor a command line asks for: a scheduler means Dask, --jobs > 1 (or a
    timeout, which needs a process to stop) a process pool, otherwise in-process."""
    if kind is None:
        kind = "dask" if scheduler else ("processes" if jobs > 1 or timeout else "inline")
    return ExecutorSpec(kind=kind, jobs=jobs, scheduler=scheduler, retries=retries,
                        timeout=timeout)


@dataclass(frozen=True)
class BuildOutcome:
    """name: the creature. asset: its interface file when built (under the published
    name); version: the version folder that build published (what a world pins). error: one
    line when it failed, attempts: how many times it ran."""

    name: str
    asset: Path | None
    seconds: float
    error: str = ""
    attempts: int = 1
    version: Path | None = None
    exit_code: int = 0     # the failure's exit code (2 bad input or environment, 3 a bug)


def build_creature(genome, pipeline, out: Path, cache_dir: Path | None) -> BuildOutcome:
    """Build one genome through the pipeline (runs in whichever worker gets it)."""
    from bestiary.cache import StageCache
    from bestiary.runner import run_iter

    started = time.perf_counter()
    cache = StageCache(cache_dir) if cache_dir else None
    published: list[Path] = []
    try:
        for _ in run_iter(genome, pipeline, Path(out), cache, published):   # stage by stage
            pass
    except OSError as exc:   # a full disk or read-only folder is reported, not retried
        problem = environment_problem(exc, out)
        if problem is None:
            raise
        raise problem from exc
    return BuildOutcome(genome.name, Path(out) / "creatures" / genome.name /
                        f"{genome.name}.usda", time.perf_counter() - started,
                        version=published[0])


def _inject_fault(name: str) -> None:
    """Fault injection for the tests: BESTIARY_FAULT="name:marker" kills the worker building
    `name` the first time (creating `marker`), "name:always" every time."""
    fault = os.environ.get("BESTIARY_FAULT", "")
    target, _, marker = fault.partition(":")
    if target != name:
        return
    if marker == "always":
        os._exit(13)
    if marker == "hang":
        time.sleep(3600)
    if marker and not Path(marker).exists():
        Path(marker).write_text("crashed once\n")
        os._exit(13)


def _guarded(genome, pipeline, out, cache_dir, timeout: float | None = None) -> BuildOutcome:
    """build_creature, with pipeline errors (a full disk or read-only folder among them)
    returned as outcomes, not retried. With a timeout, a watchdog stops this worker process
    when the build runs over: its executor sees a dead worker and retries or reports the
    build. (Only ever in a worker process: the executors never pass a timeout to an
    in-process build.)"""
    watchdog = None
    if timeout:
        watchdog = threading.Timer(timeout, _time_out, (genome.name, timeout))
        watchdog.daemon = True
        watchdog.start()
    try:
        _inject_fault(genome.name)
        started = time.perf_counter()
        try:
            return build_creature(genome, pipeline, out, cache_dir)
        except PipelineError as exc:
            return BuildOutcome(genome.name, None, time.perf_counter() - started,
                                error=" / ".join(exc.problems), exit_code=exc.exit_code)
    finally:
        if watchdog is not None:
            watchdog.cancel()


TIMEOUT_EXIT = 14


def _time_out(name: str, timeout: float) -> None:
    sys.stderr.write(f"bestiary: build {name} ran over its {timeout:g} s timeout; "
                     f"stopping its worker\n")
    sys.stderr.flush()
    os._exit(TIMEOUT_EXIT)


def failure(lines: list[str], outcomes: list[BuildOutcome]) -> PipelineError:
    """One error for the failed builds, with the exit code of the worst: 3 when any was a
    bug, else 2 (bad input, a refusal, the environment)."""
    error = StageError(lines)
    error.exit_code = max((o.exit_code for o in outcomes), default=3) or 3
    return error


def run_builds(genomes: list, pipeline, out: Path, cache_dir: Path | None,
               spec: ExecutorSpec) -> Iterator[BuildOutcome]:
    """Build every genome on the chosen back end; yields outcomes as builds finish."""
    if spec.kind == "inline" and spec.timeout:
        # only a process of its own can be stopped
        yield from _processes(genomes, pipeline, out, cache_dir, spec)
    elif spec.kind == "inline":
        yield from _inline(genomes, pipeline, out, cache_dir, spec)
    elif spec.kind == "processes":
        yield from _processes(genomes, pipeline, out, cache_dir, spec)
    else:
        yield from _dask(genomes, pipeline, out, cache_dir, spec)


def _inline(genomes, pipeline, out, cache_dir, spec) -> Iterator[BuildOutcome]:
    for genome in genomes:
        yield _with_retries(lambda g=genome: _guarded(g, pipeline, out, cache_dir),
                            genome.name, spec.retries)


def _with_retries(call, name: str, retries: int) -> BuildOutcome:
    error = ""
    for attempt in range(1, retries + 2):
        try:
            outcome = call()
            return dataclasses.replace(outcome, attempts=attempt)
        except Exception as exc:  # a crash outside the pipeline's own errors: retry
            error = f"{type(exc).__name__}: {exc}"
    return BuildOutcome(name, None, 0.0, error=f"failed {retries + 1} times: {error}",
                        attempts=retries + 1, exit_code=3)


def _processes(genomes, pipeline, out, cache_dir, spec) -> Iterator[BuildOutcome]:
    """A shared pool first. A worker that dies breaks the whole pool and every build in
    flight with it, so the culprit is unknown: the builds left then run each in a pool of
    its own, where a crash is charged to the build that caused it."""
    from concurrent.futures import ProcessPoolExecutor, ThreadPoolExecutor, as_completed
    from concurrent.futures.process import BrokenProcessPool

    pending = {genome.name: (genome, 0) for genome in genomes}
    caught: set[str] = set()     # in flight when the shared pool broke: one attempt more
    args = (pipeline, out, cache_dir, spec.timeout)
    with ProcessPoolExecutor(max_workers=min(spec.jobs, len(pending))) as pool:
        futures = {pool.submit(_guarded, genome, *args): name
                   for name, (genome, _) in pending.items()}
        for future in as_completed(futures):
            name = futures[future]
            try:
                outcome = future.result()
            except BrokenProcessPool:
                caught.add(name)               # unknown culprit: rerun it isolated
                continue
            except Exception as exc:
                pending[name] = (pending[name][0], 1)
                if spec.retries < 1:
                    del pending[name]
                    yield _failed(name, 1, exc)
                continue
            del pending[name]
            yield outcome

    def isolated(genome):
        with ProcessPoolExecutor(max_workers=1) as own:
            return own.submit(_guarded, genome, *args).result()

    while pending:
        with ThreadPoolExecutor(max_workers=spec.jobs) as threads:
            futures = {threads.submit(isolated, genome): name
                       for name, (genome, _) in pending.items()}
            for future in as_completed(futures):
                name = futures[future]
                genome, tries = pending[name]
                extra = 1 if name in caught else 0
                try:
                    outcome = future.result()
                except Exception as exc:  # this build's own worker died or it crashed
                    if tries + 1 > spec.retries:
                        del pending[name]
                        yield _failed(name, tries + 1 + extra, exc, spec.timeout)
                    else:
                        pending[name] = (genome, tries + 1)
                    continue
                del pending[name]
                yield dataclasses.replace(outcome, attempts=tries + 1 + extra)


def _failed(name: str, attempts: int, exc: Exception, timeout: float | None = None
            ) -> BuildOutcome:
    why = f"{type(exc).__name__}: {exc}"
    if timeout:
        why += f" (its worker crashed or ran over the {timeout:g} s timeout)"
    return BuildOutcome(name, None, 0.0, attempts=attempts, exit_code=3,
                        error=f"failed {attempts} times: {why}")


def _dask(genomes, pipeline, out, cache_dir, spec) -> Iterator[BuildOutcome]:
    from bestiary.adapters import require

    distributed = require("distributed", "world", "dist")
    for noisy in ("distributed", "tornado", "bokeh"):   # keep stderr to our progress lines
        logging.getLogger(noisy).setLevel(logging.WARNING)
    cluster = None
    if spec.scheduler:
        # a running cluster keeps its own distributed.scheduler.allowed-failures for
        # workers that die (a timeout stops the worker)
        client = distributed.Client(spec.scheduler)
    else:
        import dask

        # a worker that dies (or is stopped by a timeout) counts against the same retries
        with dask.config.set({"distributed.scheduler.allowed-failures": spec.retries}):
            cluster = distributed.LocalCluster(n_workers=spec.jobs, threads_per_worker=1,
                                               processes=True, dashboard_address=None)
        client = distributed.Client(cluster)
    try:
        futures = {client.submit(_guarded, genome, pipeline, out, cache_dir, spec.timeout,
                                 pure=False, retries=spec.retries,
                                 key=f"build-{genome.name}"):
                   genome.name for genome in genomes}
        for future in distributed.as_completed(futures):
            name = futures[future]
            try:
                outcome = future.result()
            except Exception as exc:  # retries used up, or the worker kept dying
                yield _failed(name, spec.retries + 1, exc, spec.timeout)
            else:
                yield outcome
    finally:
        client.close()
        if cluster is not None:
            cluster.close()


class Progress:
    """A line per finished build (count, rate, ETA) on stderr, or one self-updating line on
    a terminal."""

    def __init__(self, total: int, stream=None):
        self.total, self.done, self.started = total, 0, time.perf_counter()
        self.stream = stream or sys.stderr
        self.tty = hasattr(self.stream, "isatty") and self.stream.isatty()

    def update(self, outcome: BuildOutcome) -> None:
        self.done += 1
        elapsed = time.perf_counter() - self.started
        rate = self.done / elapsed * 60.0 if elapsed > 0 else 0.0
        left = (self.total - self.done) * elapsed / self.done
        state = f"failed: {outcome.error}" if outcome.error else f"built in {outcome.seconds:.1f} s"
        retry = f" after {outcome.attempts} attempts" if outcome.attempts > 1 else ""
        line = (f"[{self.done}/{self.total}] {outcome.name} {state}{retry} "
                f"({rate:.1f}/min, ETA {int(left // 60)}:{int(left % 60):02d})")
        if self.tty:
            end = "\n" if self.done == self.total or outcome.error else ""
            self.stream.write("\r\x1b[2K" + line + end)
        else:
            self.stream.write(line + "\n")
        self.stream.flush()
