"""User-facing errors.

Every error a user can cause (bad scene, bad file, bad argument) is a :class:`TmillError`: the CLI
prints its message as a single line and exits with ``exit_code``; it never shows a traceback.
"""

from __future__ import annotations


class TmillError(Exception):
    """An error the user can fix. ``str(err)`` is one line naming what is wrong and the fix."""

    exit_code = 2

    def __init__(self, message: str) -> None:
        # One line, always: newlines in user-facing messages would break log parsing and the
        # "one-line error" promise of the CLI.
        super().__init__(" ".join(str(message).split()))


class SceneError(TmillError):
    """Invalid scene or study input. ``key`` is the dotted path of the offending key."""

    def __init__(self, key: str, message: str, source: str | None = None) -> None:
        self.key = key
        self.source = source
        where = f"{source}: " if source else ""
        super().__init__(f"{where}{key}: {message}")


class RunFileError(TmillError):
    """A run file that is missing, not a tmill run, truncated beyond use, or lacks a dataset."""


class OutputError(TmillError):
    """An output that cannot be written (exists without --overwrite, unwritable, disk full)."""


class SimulationError(TmillError):
    """The integration blew up (NaN, excessive overlap, escaped grain, energy gain).

    Not the user's typo but still actionable (a smaller dt), so it is reported as one line with the
    step, the grain and a suggested dt; exit code 3 tells scripts it is a physics failure.
    """

    exit_code = 3

    def __init__(self, message: str, step: int, grain: int, suggested_dt: float) -> None:
        self.step = step
        self.grain = grain
        self.suggested_dt = suggested_dt
        super().__init__(message)
