"""What a sweep shows while it runs: a line per finished run through the ``tmill.sweep`` logger,
and, where :func:`tmill.progress.enabled` says so (stderr a terminal, or forced), tqdm bars: the
study's runs done, and one line per running run (its step, phase, rate and ETA), updated through
settling and spin-up as the workers report them (Dask's event log, :mod:`tmill.studies.worker`).
"""

from __future__ import annotations

import logging
import threading
from dataclasses import dataclass
from typing import Any, Protocol

from tmill.progress import clock, enabled, new_bar

__all__ = ["ConsoleProgress", "Live", "Quiet", "Report", "RunState"]

log = logging.getLogger("tmill.sweep")


@dataclass(frozen=True)
class RunState:
    """How far a running run is, as its worker last said: ``step`` of ``total`` steps (None
    before its first report), in ``phase`` (settle, spin-up, measure)."""

    fraction: float
    step: int | None = None
    total: int | None = None
    phase: str = ""


class Live:
    """The running tasks' progress as the workers report it. Events arrive in the client's
    event-loop thread, the driver reads in its own: the dict is guarded."""

    def __init__(self, ids: set[str]) -> None:
        self.ids = ids
        self.finished: set[str] = set()
        self._running: dict[str, RunState] = {}
        self._lock = threading.Lock()

    def on_event(self, event: Any) -> None:
        """A ``(time, message)`` event of the progress topic (see tmill.studies.worker)."""
        _, msg = event
        if isinstance(msg, dict) and msg.get("id") in self.ids:
            state = RunState(float(msg.get("fraction", 0.0)), msg.get("step"), msg.get("total"),
                             str(msg.get("phase", "")))
            with self._lock:
                if msg["id"] not in self.finished:
                    self._running[msg["id"]] = state

    def done(self, run_id: str) -> None:
        with self._lock:
            self.finished.add(run_id)
            self._running.pop(run_id, None)

    def running(self) -> dict[str, RunState]:
        with self._lock:
            return dict(self._running)


class Report(Protocol):
    """What the driver calls: free text, a finished run, the live status, the end."""

    def message(self, text: str) -> None: ...

    def finished(self, done: int, total: int, row: dict[str, Any]) -> None: ...

    def status(self, done: int, total: int, failed: int,
               running: dict[str, RunState]) -> None: ...

    def close(self) -> None: ...


def finished_line(done: int, total: int, row: dict[str, Any]) -> str:
    """``[2/3] complete  <id>  rolling  P = 0.04 W  (0m12s, run)``, or the error."""
    w = len(str(total))
    bits = [f"[{done:>{w}}/{total}] {row['status']:<9} {row['id']}"]
    if row["status"] == "complete":
        if row.get("regime"):
            bits.append(f"{row['regime']:<12}")
        p = row.get("power_draw_W")
        if p is not None:
            bits.append(f"P = {p:.3g} W")
    elif row.get("error"):
        bits.append(row["error"])
    if row.get("wall_seconds") is not None:
        bits.append(f"({clock(row['wall_seconds'])}, {row.get('action')})")
    return "  ".join(bits)


class ConsoleProgress:
    """A line per finished run (INFO on ``tmill.sweep``) and, when ``live`` (None: as
    :func:`tmill.progress.enabled` decides), a bar for the study and one per running run."""

    def __init__(self, live: bool | None = None, name: str = "study") -> None:
        self.live = enabled(live)
        self.name = name
        self._study: Any = None
        self._runs: dict[str, tuple[Any, int]] = {}  # id -> (bar, line below the study's)
        self._failed = 0

    def message(self, text: str) -> None:
        log.info("%s", text)

    def finished(self, done: int, total: int, row: dict[str, Any]) -> None:
        self._close_run(row["id"])
        log.info("%s", finished_line(done, total, row))
        if self._study is not None:
            if row["status"] != "complete":
                self._failed += 1
            if done == total:  # no status() comes after the last run
                self._study.set_postfix_str(f"{self._failed} failed", refresh=False)
            self._study.update(done - self._study.n)

    def status(self, done: int, total: int, failed: int,
               running: dict[str, RunState]) -> None:
        """Redraw the bars; ``running`` maps run ids to what their workers last reported."""
        if not self.live:
            return
        if self._study is None:
            self._study = new_bar(total, self.name, unit="run", position=0, initial=done,
                                  show=True)
        self._failed = failed
        self._study.set_postfix_str(f"{len(running)} running, {failed} failed", refresh=False)
        self._study.update(done - self._study.n)
        for rid, state in running.items():
            if state.step is None or not state.total:
                continue
            bar = self._run_bar(rid, state)
            new_phase = bar.postfix != state.phase
            bar.set_postfix_str(state.phase, refresh=False)
            if state.step > bar.n:
                bar.update(state.step - bar.n)
            elif new_phase:
                bar.refresh()

    def _run_bar(self, rid: str, state: RunState) -> Any:
        """The run's bar, on the lowest free line below the study's (made on first report,
        starting where the run stands: a resumed run's rate counts only its new steps)."""
        if rid not in self._runs:
            used = {pos for _, pos in self._runs.values()}
            pos = next(p for p in range(1, len(used) + 2) if p not in used)
            bar = new_bar(state.total, f"  {rid}", position=pos, initial=state.step,
                          leave=False, show=True)
            self._runs[rid] = (bar, pos)
        return self._runs[rid][0]

    def _close_run(self, rid: str) -> None:
        if rid in self._runs:
            self._runs.pop(rid)[0].close()

    def close(self) -> None:
        for rid in list(self._runs):
            self._close_run(rid)
        if self._study is not None:
            self._study.close()
            self._study = None


class Quiet:
    """Prints nothing (``progress=False``)."""

    def message(self, text: str) -> None: ...

    def finished(self, *a: Any) -> None: ...

    def status(self, *a: Any) -> None: ...

    def close(self) -> None: ...
