"""Typed errors of qpshare.

Every error the library raises on bad input derives from :class:`QPShareError` and from the
built-in exception it resembles, so callers may catch either.
"""

from __future__ import annotations


class QPShareError(Exception):
    """Base class of every error raised by qpshare on bad input or a failed computation."""


class MapError(QPShareError, ValueError):
    """A map file is missing, malformed, or describes an invalid grid."""


class GoalError(QPShareError, ValueError):
    """A goal lies outside the map, inside an obstacle, or cannot be reached."""


class ScenarioError(QPShareError, ValueError):
    """A scenario file or dictionary is missing a field or has an invalid value."""


class SolverError(QPShareError, RuntimeError):
    """A QP backend is unknown, not installed, or failed to return a usable answer."""


class RecordingError(QPShareError, ValueError):
    """A recording (a CARMEN log, a ROS bag) is missing, truncated or garbled, or lacks data.

    Attributes:
        path: The file the problem is in.
        line: The line (CARMEN) or message (bag) number, from 1, or None for the whole file.
    """

    def __init__(self, path: object, line: int | None, what: str) -> None:
        self.path = str(path)
        self.line = line
        self.what = what
        where = self.path if line is None else f"{self.path}:{line}"
        super().__init__(f"{where}: {what}")


class InputError(QPShareError, ValueError):
    """A programming error in what the control layer was handed: a wrong type or shape.

    The message names the argument.  Value faults of sensors and estimators (a NaN range, an
    infinite pose) are not programming errors: the tick builder turns them into a safe decision
    with a flag instead (see :mod:`qpshare.control.tick`).
    """


def one_line(exc: BaseException) -> str:
    """An exception's message on one line (for the one-line errors of files qpshare reads)."""
    return " ".join(str(exc).split())
