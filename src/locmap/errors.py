"""The exceptions a user of locmap can cause, and the one for a run that failed.

Every error a user can provoke (a malformed file, a wrong shape, an unknown option) is a ``LocmapError``;
the CLI prints it on one line and exits with status 2. A ``DivergenceError`` is not a user's mistake but a
failed run (an estimate that became non-finite or a cost without bound): the CLI prints it on one line and
exits with status 3, and leaves any existing output folder as it was. Anything else escaping locmap is a bug.
"""

from __future__ import annotations

__all__ = ["DivergenceError", "FormatError", "GeometryError", "InputError", "LocmapError", "SettingsError"]


class LocmapError(Exception):
    """Base class of every error caused by the user's input."""


class InputError(LocmapError, ValueError):
    """An argument has the wrong shape, type or value. The message names the argument."""


class FormatError(LocmapError):
    """A file does not parse. The message names the file, the line and what was expected."""

    def __init__(self, path, line: int | None, message: str):
        self.path = str(path)
        self.line = line
        where = f"{self.path}:{line}" if line is not None else self.path
        super().__init__(f"{where}: {message}")


class SettingsError(LocmapError):
    """An unknown or invalid pipeline setting, command-line option or dataset name."""


class GeometryError(LocmapError):
    """The measurement geometry cannot support a solution (too few, collinear or coincident beacons)."""


class DivergenceError(Exception):
    """A run that failed: a solve or filter diverged (a non-finite state or cost, a cost growing without bound
    or falling below zero, as an indefinite information matrix makes it).

    Not a user's mistake and not a bug in the input: the CLI prints it on one line and exits with status 3,
    leaving an existing output folder as it was. The message says what diverged and where.
    """
