"""Errors a user sees as one paragraph (no traceback): bad input and broken simulations."""


class ShizukuError(Exception):
    """Base class; ``exit_code`` is the CLI's exit status for it."""

    exit_code = 1


class CaseError(ShizukuError):
    """Bad input: a case file, key, value or command-line option that cannot be used."""

    exit_code = 2


class SimulationError(ShizukuError):
    """The physics broke down (NaN, escape, wall crossing, non-convergence, dt collapse).

    The run loop writes the last good state before raising it."""

    exit_code = 3


class OutputError(ShizukuError):
    """A result file could not be written (no space, no permission, the directory gone).

    The run stops; every file written before is intact (each was written to a temporary name
    and renamed), and the last checkpoint resumes it once the cause is fixed."""

    exit_code = 4


class CheckpointError(CaseError):
    """A checkpoint that cannot be resumed from: missing, truncated, altered, or of another
    format; the message names the file and the damage."""
