"""Progress and status output of long jobs: tqdm bars, and the ``tmill`` logger.

One place decides whether bars are drawn (:func:`enabled`): an explicit choice of the caller,
else the command line's (``--progress`` / ``--no-progress`` / ``-q``, set by :func:`configure`),
else the environment variable ``TMILL_PROGRESS`` (1/0), else whether stderr is a terminal — so
CI logs and pipes stay free of bar characters. Status messages go through the ``tmill`` logger;
:func:`configure` routes them through ``tqdm.write`` so that they never tear a bar.
"""

from __future__ import annotations

import logging
import math
import os
import sys
from typing import Any, Protocol

__all__ = ["ENV", "RunBar", "RunProgress", "clock", "configure", "enabled", "logger", "new_bar"]

#: Environment variable forcing bars on (1, yes, true) or off (0, no, false).
ENV = "TMILL_PROGRESS"
#: The parent of every tmill logger (``tmill.paper``, ``tmill.sweep``, ...).
logger = logging.getLogger("tmill")
#: The command line's choice (None: not given).
_forced: dict[str, bool | None] = {"progress": None}


def clock(seconds: float) -> str:
    """A duration for a status line: ``"4m07s"``, from an hour on ``"1h02m"``; ``"?"`` when
    unknown (not finite)."""
    if not math.isfinite(seconds):
        return "?"
    s = int(round(seconds))
    return f"{s // 3600}h{s % 3600 // 60:02d}m" if s >= 3600 else f"{s // 60}m{s % 60:02d}s"


def _env_choice() -> bool | None:
    value = os.environ.get(ENV, "").strip().lower()
    if value in ("1", "yes", "true", "on"):
        return True
    if value in ("0", "no", "false", "off"):
        return False
    return None


def enabled(force: bool | None = None) -> bool:
    """Whether to draw progress bars: ``force`` if given, else the command line's choice, else
    ``TMILL_PROGRESS``, else whether stderr is a terminal."""
    for choice in (force, _forced["progress"], _env_choice()):
        if choice is not None:
            return choice
    stream = sys.stderr
    return bool(getattr(stream, "isatty", lambda: False)())


class _TqdmHandler(logging.Handler):
    """Writes records to the current ``sys.stderr`` through ``tqdm.write`` (bars are cleared
    and redrawn around the line)."""

    def emit(self, record: logging.LogRecord) -> None:
        from tqdm import tqdm

        try:
            tqdm.write(self.format(record), file=sys.stderr)
        except Exception:  # a closed stream must not turn a status line into a crash
            self.handleError(record)


def configure(command: str, verbosity: int = 0, progress: bool | None = None) -> None:
    """Set up the command line's output: ``tmill COMMAND: message`` lines on stderr for the
    ``tmill`` logger at INFO (``verbosity`` 1: DEBUG, -1: WARNING and no bars), and the bar
    choice (``progress``; None: decided by :func:`enabled`). Idempotent: replaces its handler."""
    _forced["progress"] = False if verbosity < 0 else progress
    for h in [h for h in logger.handlers if isinstance(h, _TqdmHandler)]:
        logger.removeHandler(h)
    handler = _TqdmHandler()
    handler.setFormatter(logging.Formatter(f"tmill {command}: %(message)s"))
    logger.addHandler(handler)
    logger.setLevel(logging.WARNING if verbosity < 0 else logging.INFO if verbosity == 0
                    else logging.DEBUG)
    logger.propagate = False


def new_bar(total: float, desc: str, *, unit: str = "step", position: int | None = None,
            initial: float = 0, leave: bool = True, show: bool | None = None) -> Any:
    """A tqdm bar on stderr with tmill's look (rate and ETA; steps scaled as 12.3k, other
    units counted as they are); ``show``: as :func:`enabled`. A disabled bar accepts every
    call and prints nothing."""
    from tqdm import tqdm

    return tqdm(total=total, desc=desc, unit=unit, unit_scale=unit == "step", position=position,
                initial=initial, leave=leave, file=sys.stderr, disable=not enabled(show),
                dynamic_ncols=True, mininterval=0.25, smoothing=0.1)


class RunProgress(Protocol):
    """What :func:`tmill.runner.execute` reports to: the step reached and its phase (settle,
    spin-up, measure), every kernel call; ``close`` once at the end."""

    def update(self, step: int, phase: str) -> None: ...

    def close(self) -> None: ...


class RunBar:
    """A run's bar over its whole schedule: ``total`` steps of ``dt`` s, the phase and the
    simulated time in the postfix; starts at ``initial`` (a resumed run). A ``waiting`` bar
    (a run queued behind others) starts its clock at its first update, so that its rate and
    ETA count from when the run started. Bars of runs that end in any order should not
    ``leave`` (tqdm then misplaces the lines of the others)."""

    def __init__(self, total: int, dt: float, desc: str = "run", *, initial: int = 0,
                 position: int | None = None, show: bool | None = None,
                 waiting: bool = False, leave: bool = True) -> None:
        self.total, self.dt = int(total), float(dt)
        self.bar = new_bar(self.total, desc, position=position, initial=initial, show=show,
                           leave=leave)
        self.phase = ""
        self.waiting = waiting and not self.bar.disable
        if self.waiting:
            self.bar.set_postfix_str("waiting")

    @property
    def shown(self) -> bool:
        return not self.bar.disable

    def update(self, step: int, phase: str) -> None:
        """Advance to ``step`` (absolute, of ``total``) in ``phase``."""
        if self.bar.disable:
            return
        if self.waiting:
            self.waiting = False
            self.bar.reset()
            self.bar.initial = self.bar.n = self.bar.last_print_n = step
        new_phase, self.phase = phase != self.phase, phase
        self.bar.set_postfix_str(f"{phase}, t = {step * self.dt:.3f}/{self.total * self.dt:.3f}"
                                 " s", refresh=False)
        if step > self.bar.n:
            self.bar.update(step - self.bar.n)
        elif new_phase:  # the phase is news even when no step was made (before the first call)
            self.bar.refresh()

    def close(self) -> None:
        self.bar.close()
