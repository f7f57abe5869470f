"""The error types the CLI turns into exit codes.

Exit codes: 0 clean; 1 validation findings; 2 bad invocation, config, genome or unreadable
input; 3 a crashed stage, a rule that raised, or a plugin that failed to import.
"""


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


class MissingDependency(PipelineError):
    """An optional library a stage needs is not installed."""

    exit_code = 3


class ValidationFailed(PipelineError):
    """A built asset has findings; nothing was written (exit 1)."""

    exit_code = 1
