"""Progress lines on stderr: one self-updating line on a terminal, plain lines otherwise (a
CI or farm log), nothing at all with `-q`.

Three shapes, one switch (`set_quiet`):
- `Progress`: a line per finished build (count, rate, ETA);
- `phase(what)`: a long step of a world (terrain, erosion, population, props, composition,
  validation): a start line, fraction updates where the step reports them, a done line with
  its time;
- `Heartbeat`: a line every few seconds while one long call runs that cannot report a
  fraction (validating a world), so a log shows it is alive.
"""

from __future__ import annotations

import contextlib
import sys
import threading
import time
from collections.abc import Callable, Iterator

_quiet = False


def set_quiet(quiet: bool) -> None:
    """`-q`: no progress lines at all (errors still go to stderr)."""
    global _quiet
    _quiet = quiet


def quiet() -> bool:
    return _quiet


def _is_tty(stream) -> bool:
    return hasattr(stream, "isatty") and stream.isatty()


class _Line:
    """Writes one progress line: over the previous one on a terminal (`final` ends it with a
    newline), as a plain line elsewhere."""

    def __init__(self, stream=None):
        self.stream = stream or sys.stderr
        self.tty = _is_tty(self.stream)
        self.lock = threading.Lock()

    def write(self, line: str, *, final: bool = True, transient: bool = False) -> None:
        """`transient` lines (fraction updates) are shown only on a terminal."""
        if _quiet or (transient and not self.tty):
            return
        with self.lock:
            if self.tty:
                self.stream.write("\r\x1b[2K" + line + ("\n" if final else ""))
            else:
                self.stream.write(line + "\n")
            self.stream.flush()


def say(text: str, stream=None) -> None:
    """One plain progress line (a stage of an in-process build), unless -q."""
    _Line(stream).write(text)


class Progress:
    """A line per finished build (count, rate, ETA) on stderr, or one self-updating line on
    a terminal; `note` adds a line about the run itself (a retry, a lost worker)."""

    def __init__(self, total: int, stream=None):
        self.total, self.done, self.started = total, 0, time.perf_counter()
        self.line = _Line(stream)

    def update(self, outcome) -> None:
        """`outcome`: an executor.BuildOutcome."""
        self.done += 1
        elapsed = time.perf_counter() - self.started
        rate = self.done / elapsed * 60.0 if elapsed > 0 else 0.0
        left = (self.total - self.done) * elapsed / self.done
        state = f"failed: {outcome.error}" if outcome.error else f"built in {outcome.seconds:.1f} s"
        retry = f" after {outcome.attempts} attempts" if outcome.attempts > 1 else ""
        text = (f"[{self.done}/{self.total}] {outcome.name} {state}{retry} "
                f"({rate:.1f}/min, ETA {int(left // 60)}:{int(left % 60):02d})")
        self.line.write(text, final=self.done == self.total or bool(outcome.error))

    def note(self, text: str) -> None:
        self.line.write(f"[{self.done}/{self.total}] {text}")


@contextlib.contextmanager
def phase(what: str, stream=None) -> Iterator[Callable[[float], None]]:
    """Report one long step: `what...` at the start, `what: done in 12.3 s` at the end. The
    step may call the yielded function with its fraction done (0..1); a terminal shows it,
    a log does not fill up with it."""
    line, started = _Line(stream), time.perf_counter()
    line.write(f"{what} ...", final=not line.tty)

    def fraction(done: float) -> None:
        line.write(f"{what} ... {100.0 * min(max(done, 0.0), 1.0):3.0f}%", final=False,
                   transient=True)

    yield fraction
    line.write(f"{what}: done in {time.perf_counter() - started:.1f} s")


class Heartbeat:
    """A line on stderr every `every` seconds while one long step runs; nothing for a step
    that ends sooner. Use as a context manager or call `stop`."""

    def __init__(self, what: str, every: float = 5.0, stream=None):
        self.what, self.every, self.started = what, every, time.perf_counter()
        self.line = _Line(stream)
        self.done = threading.Event()
        self.thread = threading.Thread(target=self._beat, daemon=True)
        self.thread.start()

    def _beat(self) -> None:
        while not self.done.wait(self.every):
            self.line.write(f"{self.what}: {time.perf_counter() - self.started:.0f} s")

    def stop(self) -> None:
        self.done.set()

    def __enter__(self) -> Heartbeat:
        return self

    def __exit__(self, *exc) -> None:
        self.stop()
