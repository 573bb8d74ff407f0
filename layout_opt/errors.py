"""Errors of the command line and the search, beside `mss.errors` (all are `MssError`)."""

from mss.errors import MssError


class UsageError(MssError):
    """A command-line argument is unusable."""


class RunDirError(MssError):
    """RUN_DIR cannot be used for this run (foreign, corrupted, or not empty)."""


class WorkersLost(MssError):
    """The processes or the cluster evaluating candidates are gone; the journal keeps what finished."""


class NoAdmissibleLayout(MssError):
    """No layout within the search bounds meets the geometric constraints, after many draws."""
