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
