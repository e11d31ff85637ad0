"""Integer step triggers for operations (writers, renderers, checkpoints, guards).

Schedules are integer step counts computed once from the scene, never accumulated float time.
"""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class Every:
    """Fires at ``start + k·period`` for k = 1, 2, … while the step is ≤ ``stop`` (if given)."""

    period: int
    start: int = 0
    stop: int | None = None

    def __post_init__(self) -> None:
        if self.period < 1:
            raise ValueError("period must be ≥ 1")

    def fires(self, step: int) -> bool:
        if step <= self.start or (self.stop is not None and step > self.stop):
            return False
        return (step - self.start) % self.period == 0

    def next_after(self, step: int) -> int | None:
        """The first firing step strictly after ``step`` (None if there is none)."""
        if step < self.start:
            nxt = self.start + self.period
        else:
            nxt = self.start + ((step - self.start) // self.period + 1) * self.period
        if self.stop is not None and nxt > self.stop:
            return None
        return nxt


@dataclass(frozen=True)
class At:
    """Fires once, at ``step``."""

    step: int

    def fires(self, step: int) -> bool:
        return step == self.step

    def next_after(self, step: int) -> int | None:
        return self.step if step < self.step else None


@dataclass(frozen=True)
class AnyOf:
    """A trigger that fires when any of ``triggers`` fires."""

    triggers: tuple

    def fires(self, step: int) -> bool:
        return any(t.fires(step) for t in self.triggers)

    def next_after(self, step: int) -> int | None:
        nxt = [n for n in (t.next_after(step) for t in self.triggers) if n is not None]
        return min(nxt) if nxt else None
