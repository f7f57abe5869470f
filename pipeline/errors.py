"""The error types the CLI turns into exit codes.

Exit codes: 0 done; 1 validation findings; 2 bad input (an invocation, config, genome or USD
file that is wrong or unreadable), a refusal the docs describe, a missing optional
dependency, or an environment problem (disk full, read-only folder); 3 only for a bug in
bestiary (a crashed stage, a rule that raised, a plugin that failed to import).
"""

import errno
import os
import shutil
from pathlib import Path


class PipelineError(Exception):
    """Base class. `problems` holds one line per problem, already located."""

    exit_code = 3

    def __init__(self, problems: str | list[str]):
        self.problems = [problems] if isinstance(problems, str) else list(problems)
        super().__init__("\n".join(self.problems))


class InputError(PipelineError):
    """Bad user input: a genome, config or USD file that is wrong or unreadable (exit 2)."""

    exit_code = 2


class ConfigError(InputError):
    """A stage or world config that fails its schema, or a bad --set override."""


class GenomeError(InputError):
    """A genome that fails its schema or its semantic checks (cycles, parents, radii)."""


class PlanError(InputError):
    """A stage list that cannot run: unknown stage, or a requirement nothing provides."""


class StageError(PipelineError):
    """A stage that could not deliver its contract (e.g. a mesher that names faulty joints)."""

    exit_code = 3


class Refusal(InputError):
    """A stage declines this input in a way its docs describe (a mesher that cannot make a
    sound skin for a body plan), naming what to change (exit 2)."""


class MissingDependency(InputError):
    """An optional library a stage needs is not installed; the message names the
    `pip install 'bestiary[extra]'` that brings it (exit 2)."""


class EnvironmentProblem(InputError):
    """The machine, not the input: a full disk, a read-only or missing folder (exit 2)."""


_HINTS = {
    errno.ENOSPC: "the disk is full: free some space or write elsewhere (-o)",
    errno.EDQUOT: "the disk quota is used up: free some space or write elsewhere (-o)",
    errno.EROFS: "the file system is read-only: write elsewhere (-o)",
    errno.EACCES: "no permission to write here: write elsewhere (-o) or fix the permissions",
    errno.EPERM: "no permission to write here: write elsewhere (-o) or fix the permissions",
    errno.ENOTDIR: "a file stands where a folder should be: remove it or write elsewhere",
    errno.EEXIST: "a file stands where a folder should be: remove it or write elsewhere",
    errno.ENAMETOOLONG: "the path is too long for this file system",
}


def environment_problem(exc: BaseException, where: Path | str | None = None
                        ) -> EnvironmentProblem | None:
    """The EnvironmentProblem behind an OSError, or None when it is not one (then it is a
    bug). An error without an errno (a library's failed write) counts when the folder
    `where` is full or read-only."""
    if not isinstance(exc, OSError):
        return None
    code = exc.errno
    if code is None and where is not None:
        code = _folder_state(Path(where))
    if code not in _HINTS:
        return None
    path = exc.filename or where or "the output folder"
    return EnvironmentProblem(f"{path}: {_HINTS[code]}")


def _folder_state(where: Path) -> int | None:
    folder = where if where.is_dir() else where.parent
    try:
        if shutil.disk_usage(folder).free < 1 << 20:
            return errno.ENOSPC
    except OSError:
        return None
    return None if os.access(folder, os.W_OK) else errno.EACCES


class ValidationFailed(PipelineError):
    """A built asset has findings; nothing was written (exit 1)."""

    exit_code = 1
