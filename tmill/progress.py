"""Progress of a long job on a terminal: one self-overwriting line; silent when not a terminal."""

from __future__ import annotations

import math
import sys
import time as _time


def clock(seconds: float) -> str:
    """A duration for a progress line: ``"4m07s"``, from an hour on ``"1h02m"``; ``"?"`` when
    unknown (not finite)."""
    if not math.isfinite(seconds):
        return "?"
    s = int(round(seconds))
    return f"{s // 3600}h{s % 3600 // 60:02d}m" if s >= 3600 else f"{s // 60}m{s % 60:02d}s"


class Progress:
    """One self-overwriting line on a terminal (simulated time, steps/s, ETA); silent otherwise."""

    def __init__(self, total: int, dt: float, enabled: bool | None = None) -> None:
        self.total, self.dt = total, dt
        self.enabled = sys.stderr.isatty() if enabled is None else enabled
        self._t0 = _time.perf_counter()
        self._s0: int | None = None
        self._last = 0.0

    def update(self, step: int, phase: str, force: bool = False) -> None:
        if not self.enabled:
            return
        now = _time.perf_counter()
        if self._s0 is None:
            self._s0, self._t0 = step, now
            return
        if not force and now - self._last < 0.25:
            return
        self._last = now
        rate = (step - self._s0) / max(now - self._t0, 1e-9)
        eta = (self.total - step) / rate if rate > 0 else float("inf")
        sys.stderr.write(f"\r{phase:8s} t = {step * self.dt:8.4f} / {self.total * self.dt:.4f} s "
                         f"| {rate:9.0f} steps/s | ETA {clock(eta)}   ")
        sys.stderr.flush()

    def done(self) -> None:
        if self.enabled:
            sys.stderr.write("\n")
