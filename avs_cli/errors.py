"""One small error hierarchy, so the CLI can turn every expected failure into one line, exit 2."""


class AvsError(Exception):
    """An expected failure the user can fix; its message is one line that says what to fix."""


class ScenarioError(AvsError):
    """The scenario YAML (or a ``--set`` override) is invalid."""


class LogError(AvsError):
    """A log cannot be written or read as asked."""


class SimError(AvsError):
    """The simulation cannot be built or stepped as configured."""


class ServoError(AvsError):
    """The servo pipeline cannot proceed (e.g. markers not found in the first image)."""


class OutputError(AvsError):
    """An output path cannot be written as asked (exists, read-only, full disk, an input, busy)."""


class LogWarning(UserWarning):
    """A log was read with damage skipped (e.g. a chunk that failed its CRC); one line each."""


class ExecutorError(AvsError):
    """Many runs cannot be executed as asked (e.g. a Dask scheduler that cannot be reached)."""
