"""Legacy backend: ``ti.GUI(show_gui=False)``, Taichi's software canvas. Works without Vulkan.

It draws the same :class:`~tmill.render.DrawList` as the GGUI backend. Differences that the pixel
tests allow for: ``ti.GUI`` antialiases disc and line edges (GGUI does not). It takes circle radii
in pixels and a line "radius" that is half the line's width.
"""

from __future__ import annotations

import numpy as np

from tmill.render import DrawList, buffer_to_image, to_transposed


def _hex(rgb: np.ndarray) -> np.ndarray:
    """(..., 3) uint8 → (...) uint32 0xRRGGBB."""
    c = np.asarray(rgb, dtype=np.uint32)
    return (c[..., 0] << 16) | (c[..., 1] << 8) | c[..., 2]


class LegacyBackend:
    """Draws a :class:`~tmill.render.DrawList` with ``ti.GUI`` in memory (no window shown)."""

    name = "legacy"

    def __init__(self, size: int) -> None:
        import taichi as ti

        self.size = size
        # ti.GUI draws into a CPU buffer of its own; it needs no ti.init and no Vulkan.
        self._gui = ti.GUI(f"tmill {size}", res=size, background_color=0xFFFFFF, show_gui=False)

    def draw(self, draw: DrawList) -> np.ndarray:
        """Render ``draw``: (size, size, 3) uint8, row 0 at the top."""
        s = float(self.size)
        gui = self._gui
        gui.clear(int(_hex(np.array(draw.background))))
        if len(draw.radii):
            gui.circles(
                np.ascontiguousarray(to_transposed(draw.centres, s), dtype=np.float32),
                radius=np.ascontiguousarray(draw.radii, dtype=np.float32),
                color=_hex(draw.colours),
            )
        if len(draw.seg_a):
            gui.lines(
                np.ascontiguousarray(to_transposed(draw.seg_a, s), dtype=np.float32),
                np.ascontiguousarray(to_transposed(draw.seg_b, s), dtype=np.float32),
                radius=0.5 * draw.seg_width,
                color=int(_hex(np.array(draw.seg_colour))),
            )
        # (W, H, 4) float32 indexed [x, y]; drawn transposed, so already in image order.
        return buffer_to_image(gui.get_image())

    def close(self) -> None:
        """Drop the GUI (``ti.GUI.close`` releases its C++ canvas)."""
        if self._gui is not None:
            self._gui.close()
            self._gui = None  # type: ignore[assignment]
