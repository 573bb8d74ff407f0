"""Errors of the search and its outputs, beside `mss.errors` (all are `MssError`).

Library modules raise the domain error that says what is unusable; only `layout_opt.commands`
raises `UsageError`, for a flag that is unusable by itself. The command line prints any of them
as one line and exits 2.
"""

from mss import MssError


class UsageError(MssError):
    """A command-line argument is unusable by itself (raised by `layout_opt.commands` only)."""


class RunDirError(MssError):
    """RUN_DIR cannot be used for this run (foreign, corrupted, or not empty)."""


class RunSettingsError(MssError):
    """A run's settings (flags or the experiment file's optimiser keys) would exhaust the machine,
    or differ from those RUN_DIR was started with."""


class SearchSpaceError(MssError):
    """The chosen optimiser cannot search this design space."""


class SchedulerError(MssError):
    """The Dask scheduler is not an address, or cannot be reached."""


class CandidateError(MssError):
    """The candidate named (or a run's best) cannot be used: unknown, not evaluated, not a solution."""


class ComparisonError(MssError):
    """Two layouts cannot be compared: a side is neither a scene nor a run, or their grids differ."""


class OutputFolderError(MssError):
    """An output folder cannot be used: not a folder, or not empty and not a bundle of ours."""


class WorkersLost(MssError):
    """The processes or the cluster evaluating candidates are gone; the journal keeps what finished."""


class NoAdmissibleLayout(MssError):
    """No layout within the search bounds meets the geometric constraints, after many draws."""
