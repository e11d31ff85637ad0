"""GGUI backend: a Taichi ``ti.ui.Window(show_window=False)`` offscreen canvas (needs Vulkan).

One window per frame size is created per process and reused by every renderer of that size:
creating a window costs tens of milliseconds to seconds and each holds a Vulkan swap chain. The draw
list of a frame is uploaded into Taichi fields that grow (never shrink) with the number of discs and
segments; unused slots are parked outside the canvas with radius 0. The frame is read back once with
``get_image_buffer_as_numpy`` (which also clears the canvas's draw list for the next frame).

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

    Uses :func:`tmill.runtime.init` (CPU, f64, offline cache) when that module exists, so the
    renderer never changes a running simulation's Taichi program.
    """
    from taichi.lang import impl

    if impl.get_runtime().prog is not None:
        return
    try:
        from tmill.runtime import init
    except ImportError:
        import taichi as ti

        ti.init(arch=ti.cpu, default_fp=ti.f64, offline_cache=True)
    else:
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


#: size -> (Taichi program the window was made under, window). Reused across renderers.
_WINDOWS: dict[int, tuple[Any, Any]] = {}


_IMGUI_INI = "imgui.ini"
_cleanup_registered = False
_ini_existed = True


def _cleanup() -> None:
    """At exit: destroy the windows, then delete the ``imgui.ini`` that Dear ImGui (inside GGUI)
    writes into the working directory when a window is destroyed, unless it was there before —
    a render must not leave stray files in the user's (or the repository's) directory."""
    for _, window in list(_WINDOWS.values()):
        with contextlib.suppress(Exception):
            window.destroy()
    _WINDOWS.clear()
    if not _ini_existed:
        with contextlib.suppress(OSError):
            os.remove(_IMGUI_INI)


def _window(size: int) -> Any:
    global _cleanup_registered, _ini_existed
    import taichi as ti
    from taichi.lang import impl

    prog = impl.get_runtime().prog
    cached = _WINDOWS.get(size)
    if cached is not None and cached[0] is prog:
        return cached[1]
    if not _cleanup_registered:
        _ini_existed = os.path.exists(_IMGUI_INI)
        # Registered after Taichi's own atexit hooks, so it runs before them (LIFO).
        atexit.register(_cleanup)
        _cleanup_registered = True
    # show_window=False: no display needed; vsync would block on a swap chain nobody presents.
    window = ti.ui.Window(f"tmill {size}", (size, size), vsync=False, show_window=False)
    _WINDOWS[size] = (prog, window)
    return window


class GGUIBackend:
    """Draws a :class:`~tmill.render.DrawList` on a GGUI offscreen canvas.

    Raises ``RuntimeError`` from the constructor when Vulkan is unavailable.
    """

    name = "ggui"

    def __init__(self, size: int) -> None:
        ensure_taichi()
        self.size = size
        with quiet_taichi():
            self._window = _window(size)
            self._canvas = self._window.get_canvas()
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
        self._fields(n_c, n_s)
        cap = self._cap_c
        centres = np.full((cap, 2), -1.0, np.float32)  # parked off-canvas
        centres[:n_c] = to_transposed(draw.centres, s)
        radii = np.zeros(cap, np.float32)
        radii[:n_c] = draw.radii / s
        colours = np.zeros((cap, 3), np.float32)
        colours[:n_c] = draw.colours / 255.0
        with quiet_taichi():
            canvas = self._canvas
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
            buf = self._window.get_image_buffer_as_numpy()  # (W, H, 4) float32, [x, y]
        return buffer_to_image(buf)

    def close(self) -> None:
        """Nothing to release: the window is cached for reuse (see module docstring)."""
