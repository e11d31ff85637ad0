"""What a sweep prints while it runs: one line per finished run, and on a terminal a
self-overwriting status line (runs done / running / failed, each running run's progress,
elapsed time, ETA). Durations are formatted by :func:`tmill.progress.clock`, as for ``tmill
run``'s progress line.
"""

from __future__ import annotations

import sys
from typing import Any, Protocol

from tmill.progress import clock

__all__ = ["ConsoleProgress", "Quiet", "Report"]


class Report(Protocol):
    """What the driver calls: free text, a finished run, the live status (times in s)."""

    def message(self, text: str) -> None: ...

    def finished(self, done: int, total: int, row: dict[str, Any]) -> None: ...

    def status(self, done: int, total: int, failed: int, running: dict[str, float],
               elapsed: float, eta: float) -> None: ...


class ConsoleProgress:
    """One line per finished run on ``stream`` (default stderr); on a terminal (``live``, by
    default when ``stream`` is one) also a self-overwriting status line."""

    def __init__(self, stream: Any = None, live: bool | None = None) -> None:
        self.stream = stream or sys.stderr
        self.live = bool(self.stream.isatty()) if live is None else live
        self._width = 0

    def _clear(self) -> None:
        if self._width:
            self.stream.write("\r" + " " * self._width + "\r")
            self._width = 0

    def message(self, text: str) -> None:
        self._clear()
        self.stream.write(text + "\n")
        self.stream.flush()

    def finished(self, done: int, total: int, row: dict[str, Any]) -> None:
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
        self.message("  ".join(bits))

    def status(self, done: int, total: int, failed: int, running: dict[str, float],
               elapsed: float, eta: float) -> None:
        """The live line; ``running`` maps run ids to their fraction done (0..1)."""
        if not self.live:
            return
        runs = " ".join(f"{k.rsplit('-', 1)[0]}:{100 * v:.0f}%" for k, v in running.items())
        line = (f"{done}/{total} done, {failed} failed, {len(running)} running {runs} | "
                f"{clock(elapsed)} elapsed, ETA {clock(eta)}")[:150]
        self._clear()
        self.stream.write(line)
        self.stream.flush()
        self._width = len(line)


class Quiet:
    """Prints nothing (``progress=False``)."""

    def message(self, text: str) -> None: ...

    def finished(self, *a: Any) -> None: ...

    def status(self, *a: Any) -> None: ...
