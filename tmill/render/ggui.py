"""GGUI backend: a Taichi ``ti.ui.Window(show_window=False)`` offscreen canvas (needs Vulkan).

One window is alive per process, created at the first frame and reused by every renderer of its
size: creating a window costs 0.05–0.5 s. A renderer of another size destroys it and makes its own.
Never two at once: with two GGUI windows alive, Taichi 1.7.4 segfaults at interpreter exit (and
destroying the second of two segfaults at once) — measured here, so do not "fix" it by caching one
window per size. The draw list of a frame is uploaded into Taichi fields that grow (never shrink)
with the number of discs and segments; unused slots are parked outside the canvas with radius 0.
The frame is read back once with ``get_image_buffer_as_numpy`` (which also clears the canvas's
draw list for the next frame).

GGUI coordinates: positions are fractions of the canvas ([0, 1]², y up), circle radii and line
widths fractions of the canvas height. GGUI does not antialias, so edges are hard.
"""

from __future__ import annotations

import atexit
import contextlib
import os
from collections.abc import Iterator
from typing import Any

import numpy as np

from tmill.render import DrawList, buffer_to_image, to_transposed

_LEVELS = ("trace", "debug", "info", "warn", "error", "critical")


def ensure_taichi() -> None:
    """Initialise Taichi unless someone (the engine, a test) already has.

    Uses :func:`tmill.runtime.init` (CPU, f64, offline cache), so the renderer never changes a
    running simulation's Taichi program.
    """
    from taichi.lang import impl

    if impl.get_runtime().prog is not None:
        return
    from tmill.runtime import init

    init(arch="cpu")


@contextlib.contextmanager
def quiet_taichi() -> Iterator[None]:
    """Raise Taichi's log level to ``error`` for the duration, then restore it.

    GGUI's own staging kernels write f64 literals into f32 buffers and warn "Assign may lose
    precision" each time they compile under ``default_fp=f64``: noise the user can do nothing about.
    """
    from taichi import _logging

    previous = next((lv for lv in _LEVELS if _logging.is_logging_effective(lv)), "info")
    _logging.set_logging_level("error")
    try:
        yield
    finally:
        _logging.set_logging_level(previous)


#: The one live window: (Taichi program it was made under, size, window, canvas), or None.
_CURRENT: tuple[Any, int, Any, Any] | None = None
_IMGUI_INI = "imgui.ini"
_cleanup_registered = False
_ini_existed = True


def _destroy_current() -> None:
    global _CURRENT
    if _CURRENT is not None:
        with contextlib.suppress(Exception):
            _CURRENT[2].destroy()
        _CURRENT = None


def _cleanup() -> None:
    """At exit: destroy the window, then delete the ``imgui.ini`` that Dear ImGui (inside GGUI)
    writes into the working directory when a window is destroyed, unless it was there before — a
    render must not leave stray files in the user's (or the repository's) directory."""
    _destroy_current()
    if not _ini_existed:
        with contextlib.suppress(OSError):
            os.remove(_IMGUI_INI)


def window_and_canvas(size: int) -> tuple[Any, Any]:
    """The live ``size`` × ``size`` offscreen window and its canvas (created or swapped in)."""
    global _CURRENT, _cleanup_registered, _ini_existed
    import taichi as ti
    from taichi.lang import impl

    prog = impl.get_runtime().prog
    if _CURRENT is not None and _CURRENT[0] is prog and _CURRENT[1] == size:
        return _CURRENT[2], _CURRENT[3]
    if not _cleanup_registered:
        _ini_existed = os.path.exists(_IMGUI_INI)
        # Registered after Taichi's own atexit hooks, so it runs before them (LIFO).
        atexit.register(_cleanup)
        _cleanup_registered = True
    _destroy_current()
    # show_window=False: no display needed; vsync would block on a swap chain nobody presents.
    with quiet_taichi():
        window = ti.ui.Window(f"tmill {size}", (size, size), vsync=False, show_window=False)
        canvas = window.get_canvas()
    _CURRENT = (prog, size, window, canvas)
    return window, canvas


class GGUIBackend:
    """Draws a :class:`~tmill.render.DrawList` on a GGUI offscreen canvas.

    Raises ``RuntimeError`` from the constructor when Vulkan is unavailable.
    """

    name = "ggui"

    def __init__(self, size: int) -> None:
        ensure_taichi()
        self.size = size
        window_and_canvas(size)  # fail here (no Vulkan) rather than at the first frame
        self._cap_c = 0
        self._cap_s = 0
        self._fields_prog: Any = None

    def _fields(self, n_circles: int, n_segments: int) -> None:
        """(Re)allocate the upload fields so they hold at least the requested counts."""
        import taichi as ti
        from taichi.lang import impl

        prog = impl.get_runtime().prog
        if prog is not self._fields_prog:
            self._cap_c = self._cap_s = 0
            self._fields_prog = prog
        if n_circles > self._cap_c:
            # Powers of two: a run whose bold count fluctuates reallocates a handful of times.
            cap = 1 << max(6, (n_circles - 1).bit_length())
            self._centres = ti.Vector.field(2, ti.f32, cap)
            self._radii = ti.field(ti.f32, cap)
            self._colours = ti.Vector.field(3, ti.f32, cap)
            self._cap_c = cap
        if n_segments > self._cap_s:
            cap = 1 << max(6, (n_segments - 1).bit_length())
            self._vertices = ti.Vector.field(2, ti.f32, 2 * cap)
            self._cap_s = cap

    def draw(self, draw: DrawList) -> np.ndarray:
        """Render ``draw``: (size, size, 3) uint8, row 0 at the top."""
        s = float(self.size)
        n_c, n_s = len(draw.radii), len(draw.seg_a)
        self._fields(max(n_c, 1), n_s)
        cap = self._cap_c
        centres = np.full((cap, 2), -1.0, np.float32)  # parked off-canvas
        centres[:n_c] = to_transposed(draw.centres, s)
        radii = np.zeros(cap, np.float32)
        radii[:n_c] = draw.radii / s
        colours = np.zeros((cap, 3), np.float32)
        colours[:n_c] = draw.colours / 255.0
        window, canvas = window_and_canvas(self.size)
        with quiet_taichi():
            canvas.set_background_color(tuple(c / 255.0 for c in draw.background))
            self._centres.from_numpy(centres)
            self._radii.from_numpy(radii)
            self._colours.from_numpy(colours)
            canvas.circles(
                self._centres, radius=0.0, per_vertex_color=self._colours,
                per_vertex_radius=self._radii,
            )
            if n_s:
                verts = np.full((2 * self._cap_s, 2), -1.0, np.float32)
                verts[0 : 2 * n_s : 2] = to_transposed(draw.seg_a, s)
                verts[1 : 2 * n_s : 2] = to_transposed(draw.seg_b, s)
                self._vertices.from_numpy(verts)
                canvas.lines(
                    self._vertices, width=draw.seg_width / s,
                    color=tuple(c / 255.0 for c in draw.seg_colour),
                )
            buf = window.get_image_buffer_as_numpy()  # (W, H, 4) float32, [x, y]
        return buffer_to_image(buf)

    def close(self) -> None:
        """Nothing to release: the window stays alive for the next renderer (module docstring)."""
