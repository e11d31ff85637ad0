"""Offscreen rendering of pressure-coloured frames, PNG snapshots and MP4 videos.

The picture (the paper's fig. 1): the drum outline, every grain a disc at its true radius coloured
by its pressure P_i on :data:`~tmill.render.colours.DEFAULT_SCALE`, grains with P_i > 1000 dyn
drawn bold (a dark outline), force-chain bonds as dark lines between the centres of chain members,
a caption (scene name, Ω, simulated time) in the top-left corner and the colour bar in the
bottom-right corner. Runs of several species can mark the grains of all but the most numerous one
with coloured rings (:func:`tmill.render.colours.species_rings`; the balls of a ball mill).
Drums with lifter bars or a profiled liner get them at each frame's drum angle (the wall fills
the drum's circle out to the liner's outline), and with a wear record the shell and the bar
faces can be coloured by sliding work (:mod:`tmill.render.liner`).
Frames are square, ``size`` a multiple of 16 pixels (H.264 macro blocks).

Two backends draw the same :class:`DrawList`: ``"ggui"`` (Taichi GGUI offscreen canvas, needs
Vulkan; lavapipe on a CPU-only machine) and ``"legacy"`` (``ti.GUI(show_gui=False)``, software,
no Vulkan). ``"auto"`` tries GGUI and falls back to legacy once, with one notice on stderr.

The renderer draws what it is given: force-chain bonds come from the caller, as a (B, 2) array or
a ``bonds_of(frame)`` callable (the paper's rule: ``tmill.analysis.chains.ForceChains``).

Importing this package imports neither Taichi nor Pillow; backends are loaded by :class:`Renderer`.
Every sequence of frames goes through :class:`FrameLoop` (``tmill render``, ``tmill paper``'s
snapshots through :func:`render_frames`; ``tmill run --render`` through :func:`live_renderer`)::

    chains = ForceChains()
    with FrameSink(Path("renders/x.mp4"), None, fps=30) as sink:
        render_frames(run.frames(), sink, size=800, caption=scene_name,
                      bonds_of=lambda f: chains.compute_frame(f).bonds)
"""

from __future__ import annotations

import sys
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Protocol

import numpy as np

from tmill.errors import TmillError
from tmill.frame import Frame
from tmill.render.colours import BOLD_PRESSURE, DEFAULT_SCALE, PressureScale, SpeciesRings
from tmill.render.liner import Liner, liner_of, liner_triangles
from tmill.render.video import FrameSink

__all__ = [
    "BACKENDS",
    "DEFAULT_SCALE",
    "BondsOf",
    "DrawList",
    "FrameLoop",
    "FrameSink",
    "Liner",
    "PressureScale",
    "RenderError",
    "Renderer",
    "View",
    "liner_of",
    "live_renderer",
    "make_caption",
    "render_frame",
    "render_frames",
]

#: Backend names accepted by :class:`Renderer` (and ``tmill render --backend``).
BACKENDS = ("auto", "ggui", "legacy")

#: Fraction of the frame's side taken by the drum's diameter (or the grains' bounding box). The rest
#: leaves the corners free for the caption (top left) and the colour bar (bottom right).
VIEW_FILL = 0.86

#: Colours (8-bit sRGB): the page, the drum wall, outlines of bold grains and chain bonds.
BACKGROUND = (255, 255, 255)
DRUM_COLOUR = (70, 70, 70)
INK = (0, 0, 0)

MIN_SIZE, MAX_SIZE = 64, 4096

#: A caller's rule for a frame's force-chain bonds: (B, 2) int grain indices, or None for none.
#: The renderer draws what it is given; the chain rule lives in :mod:`tmill.analysis.chains`.
BondsOf = Callable[[Frame], np.ndarray | None]


class RenderError(TmillError):
    """A rendering request that cannot be met (bad size, backend, frame range, missing Vulkan)."""


def check_size(size: int) -> int:
    """Return ``size`` if it is a valid frame side in pixels, else raise :class:`RenderError`."""
    if isinstance(size, bool) or not isinstance(size, (int, np.integer)):
        raise RenderError(f"--size {size!r}: must be an integer number of pixels")
    size = int(size)
    if size % 16 or not MIN_SIZE <= size <= MAX_SIZE:
        raise RenderError(
            f"--size {size}: frames are square with a side that is a multiple of 16 "
            f"between {MIN_SIZE} and {MAX_SIZE} pixels (H.264 needs whole macro blocks); try 800"
        )
    return size


def check_backend(backend: str) -> str:
    """Return ``backend`` if it is one of :data:`BACKENDS`, else raise :class:`RenderError`."""
    if backend not in BACKENDS:
        raise RenderError(f"--backend {backend!r}: choose one of {', '.join(BACKENDS)}")
    return backend


@dataclass(frozen=True)
class View:
    """The map from scene coordinates (cm, y up) to pixels of a ``size`` × ``size`` frame.

    ``centre`` (cm) lands in the middle of the frame; ``px_per_cm`` is the magnification.
    """

    centre: tuple[float, float]
    px_per_cm: float
    size: int

    def to_canvas(self, xy: np.ndarray) -> np.ndarray:
        """(..., 2) cm → (..., 2) pixels from the bottom-left corner, y up (backend coordinates)."""
        c = np.asarray(self.centre)
        return 0.5 * self.size + (np.asarray(xy, dtype=np.float64) - c) * self.px_per_cm

    def to_image(self, xy: np.ndarray) -> np.ndarray:
        """(..., 2) cm → (..., 2) ``(row, col)`` indices of the pixel containing each point in the
        rendered image (row 0 at the top)."""
        p = self.to_canvas(xy)
        col = np.floor(p[..., 0])
        row = np.floor(self.size - p[..., 1])
        return np.clip(np.stack([row, col], axis=-1), 0, self.size - 1).astype(np.int64)

    @staticmethod
    def fit(frame: Frame, size: int) -> View:
        """The drum centred and filling :data:`VIEW_FILL` of the frame; without a drum, the grains'
        bounding box (including radii) centred and fitted the same way."""
        if frame.drum_diameter:
            return View((0.0, 0.0), VIEW_FILL * size / float(frame.drum_diameter), size)
        if frame.n == 0:
            return View((0.0, 0.0), VIEW_FILL * size / 1.0, size)
        lo = (frame.position - frame.radius[:, None]).min(axis=0)
        hi = (frame.position + frame.radius[:, None]).max(axis=0)
        extent = float(max(hi[0] - lo[0], hi[1] - lo[1], 1e-6))
        centre = 0.5 * (lo + hi)
        return View((float(centre[0]), float(centre[1])), VIEW_FILL * size / extent, size)


@dataclass(frozen=True)
class DrawList:
    """Everything a backend draws for one frame, in pixels (origin bottom-left, y up), in order.

    ``centres`` (L, 2), ``radii`` (L,), ``colours`` (L, 3) uint8: filled discs, painted in order
    (drum ring, drum interior (in the wall colour under a profiled liner), species rings, dark
    discs under bold grains, grain fills).
    ``seg_a``, ``seg_b`` (B, 2): line segments painted after all discs, ``seg_width`` pixels wide
    in ``seg_colour``. ``triangles`` (T, 3, 2) with ``tri_colours`` (T, 3) uint8: filled
    triangles (a profiled liner's inside, the lifter bars, the liner's wear colours), painted
    in order after the first ``under`` discs (the drum's) and before the others, so grains lie
    on top of them.
    """

    size: int
    background: tuple[int, int, int]
    centres: np.ndarray
    radii: np.ndarray
    colours: np.ndarray
    seg_a: np.ndarray
    seg_b: np.ndarray
    seg_width: float
    seg_colour: tuple[int, int, int]
    triangles: np.ndarray = field(default_factory=lambda: np.zeros((0, 3, 2)))
    tri_colours: np.ndarray = field(default_factory=lambda: np.zeros((0, 3), np.uint8))
    under: int = 0


def outline_width(r_px: np.ndarray) -> np.ndarray:
    """Width (pixels) of a bold grain's dark outline for grain radii ``r_px`` (pixels): a quarter of
    the radius, at least 2 px so it shows without antialiasing, at most half the radius so the
    pressure colour stays visible."""
    r = np.asarray(r_px, dtype=np.float64)
    return np.minimum(np.maximum(0.25 * r, 2.0), 0.5 * r)


def _rings_of(frame: Frame, rings: SpeciesRings) -> tuple[np.ndarray, np.ndarray]:
    """(N,) bool and (N, 3) uint8: the rings of the frame's grains. With breakage the rings are
    per grain id and the frame's ids pick its own; an id beyond them (a piece, when the rings
    came from the scene's initial grains, as in a live render) gets none."""
    mask, colours = np.asarray(rings.mask), np.asarray(rings.colours)
    if frame.ids is None:
        return mask, colours
    ids = np.asarray(frame.ids, dtype=np.int64)
    known = ids < mask.shape[0]
    ringed = np.zeros(ids.shape[0], dtype=bool)
    ringed[known] = mask[ids[known]]
    out = np.zeros((ids.shape[0], 3), dtype=np.uint8)
    out[known] = colours[ids[known]]
    return ringed, out


def layout(
    frame: Frame, bonds: np.ndarray | None, size: int, scale: PressureScale = DEFAULT_SCALE,
    rings: SpeciesRings | None = None, liner: Liner | None = None,
) -> tuple[DrawList, View]:
    """Build the draw list of ``frame`` at ``size`` pixels; ``bonds`` (B, 2) grain indices;
    ``rings``: grains to mark by species with a coloured ring outside their bold outline (by
    grain id when the frame has ``ids``: a run with breakage);
    ``liner``: the drum's lifter bars, profiled liner and wear colours (None: a smooth drum,
    as always)."""
    view = View.fit(frame, size)
    k = view.px_per_cm
    pos = view.to_canvas(frame.position).reshape(-1, 2)
    r = np.asarray(frame.radius, dtype=np.float64) * k
    pressure = np.asarray(frame.pressure, dtype=np.float64)
    bold = pressure > BOLD_PRESSURE
    fill = scale.rgb8(pressure).reshape(-1, 3)

    centres = []
    radii = []
    colours = []
    triangles, tri_colours = np.zeros((0, 3, 2)), np.zeros((0, 3), np.uint8)
    if frame.drum_diameter:
        # The wall is drawn as a ring just outside R = D/2 (a dark disc under a background one)
        # so grains touching the wall are not painted over and the ring has no polygon joints.
        ring = max(2.0, size / 266.0)
        rd = 0.5 * float(frame.drum_diameter) * k
        c0 = view.to_canvas(np.zeros(2))[None, :]
        # A profiled liner: the whole circle is wall, the liner's inside is painted back over it.
        interior = DRUM_COLOUR if liner is not None and liner.profiled else BACKGROUND
        centres += [c0, c0]
        radii += [np.array([rd + ring]), np.array([rd])]
        colours += [np.array([DRUM_COLOUR], np.uint8), np.array([interior], np.uint8)]
        if liner is not None:
            triangles, tri_colours = liner_triangles(
                liner, frame.step, frame.wear, view.to_canvas, size, rd + ring, DRUM_COLOUR,
                BACKGROUND)
    width = outline_width(r)
    ringed = np.zeros(r.shape, dtype=bool)
    if rings is not None:
        ringed, ring_colours = _rings_of(frame, rings)
    if ringed.any():
        centres.append(pos[ringed])
        radii.append(r[ringed])
        colours.append(ring_colours[ringed])
    r_in = np.where(ringed, r - width, r)  # the bold outline and the fill sit inside the ring
    if bold.any():
        centres.append(pos[bold])
        radii.append(r_in[bold])
        colours.append(np.broadcast_to(np.array(INK, np.uint8), (int(bold.sum()), 3)))
    inner = np.where(bold, r_in - width, r_in)
    centres.append(pos)
    radii.append(inner)
    colours.append(fill)

    if bonds is None or len(bonds) == 0:
        seg = np.zeros((0, 2, 2))
    else:
        b = np.asarray(bonds, dtype=np.int64).reshape(-1, 2)
        if b.min() < 0 or b.max() >= frame.n:
            raise RenderError(f"bond indices must be grain indices 0..{frame.n - 1}")
        seg = pos[b]
    rmed = float(np.median(r)) if r.size else 4.0
    draw = DrawList(
        size=size,
        background=BACKGROUND,
        centres=np.concatenate(centres).astype(np.float64),
        radii=np.concatenate(radii).astype(np.float64),
        colours=np.ascontiguousarray(np.concatenate(colours), dtype=np.uint8),
        seg_a=seg[:, 0, :],
        seg_b=seg[:, 1, :],
        # Chain lines: visible (≥ 1.5 px) but thinner than a grain so its colour still shows.
        seg_width=float(min(max(0.4 * rmed, 1.5), 5.0)),
        seg_colour=INK,
        triangles=triangles,
        tri_colours=tri_colours,
        under=2 if len(triangles) else 0,
    )
    return draw, view


def to_transposed(xy: np.ndarray, size: float) -> np.ndarray:
    """Pixels (x right, y up) → normalised canvas coordinates of the *transposed* picture.

    Both Taichi canvases return their buffer indexed ``[x, y]`` with y up. Drawing the picture at
    canvas point (1 - y/S, x/S) makes ``buffer[i, j]`` the pixel at image row i, column j, so the
    buffer is already in image order and needs no transposed copy (~5 ms at 800², a fifth of a
    frame's budget). Discs and lines are symmetric, so nothing else changes.
    """
    p = np.asarray(xy, dtype=np.float64) / size
    return np.stack([1.0 - p[..., 1], p[..., 0]], axis=-1)


def buffer_to_image(buf: np.ndarray) -> np.ndarray:
    """(S, S, 4) float buffer in [0, 1], drawn with :func:`to_transposed` → (S, S, 3) uint8.

    The GGUI buffer holds exact multiples of 1/255 (an 8-bit UNORM swap chain), so rounding
    recovers the drawn bytes; ``ti.GUI``'s antialiased edges round to the nearest byte.
    """
    # float32 throughout and +0.5 then truncation: ~2x faster than float64 np.rint (~5 ms at 800²).
    tmp = buf[..., :3] * np.float32(255.0)
    tmp += np.float32(0.5)
    return tmp.astype(np.uint8)


class Backend(Protocol):
    """What :class:`Renderer` needs from a backend."""

    name: str

    def draw(self, draw: DrawList) -> np.ndarray:
        """(size, size, 3) uint8 image, row 0 at the top."""
        ...

    def close(self) -> None: ...


_fallback_noticed = False


def _notice_fallback(reason: str) -> None:
    """Say once per process that GGUI is unavailable and the legacy backend is used."""
    global _fallback_noticed
    if not _fallback_noticed:
        _fallback_noticed = True
        print(
            f"tmill render: note: GGUI unavailable ({reason}); using the legacy ti.GUI renderer "
            "(same picture; install mesa-vulkan-drivers for GGUI)",
            file=sys.stderr,
        )


def open_backend(size: int, backend: str = "auto") -> Backend:
    """Create the backend named ``backend`` for ``size`` × ``size`` frames."""
    if check_backend(backend) in ("auto", "ggui"):
        from tmill.render import ggui

        try:
            return ggui.GGUIBackend(size)
        except RuntimeError as exc:
            # Taichi raises RuntimeError("Vulkan must be available for GGUI") when no Vulkan
            # loader, driver or device can be had; legacy draws the same picture, so fall back.
            if backend == "ggui":
                raise RenderError(
                    f"GGUI backend unavailable ({exc}); install a Vulkan driver (Debian: "
                    "mesa-vulkan-drivers) or pass --backend legacy"
                ) from None
            _notice_fallback(str(exc))
    from tmill.render import legacy

    return legacy.LegacyBackend(size)


class Renderer:
    """Renders :class:`~tmill.frame.Frame` objects to square RGB images.

    ``size``: frame side in pixels (a multiple of 16, 64–4096); ``backend``: ``"auto"``, ``"ggui"``
    or ``"legacy"``; ``scale``: the pressure colour scale. :attr:`backend` names the active backend.
    The backend (for GGUI: one offscreen window) is created once and reused for every frame.
    """

    def __init__(
        self, size: int = 800, backend: str = "auto", scale: PressureScale = DEFAULT_SCALE
    ) -> None:
        self.size = check_size(size)
        self.scale = scale
        self._backend = open_backend(self.size, backend)
        self.backend: str = self._backend.name

    def view(self, frame: Frame) -> View:
        """The scene → pixel map used for ``frame``."""
        return View.fit(frame, self.size)

    def render(
        self, frame: Frame, bonds: np.ndarray | None = None, caption: str = "",
        rings: SpeciesRings | None = None, liner: Liner | None = None,
    ) -> np.ndarray:
        """Draw ``frame``: (size, size, 3) uint8, row 0 at the top, scene y pointing up.

        ``bonds``: (B, 2) int grain indices of force-chain bonds to draw as dark lines (None: none);
        ``caption``: text (lines separated by ``\\n``) for the top-left corner ("" for none);
        ``rings``: grains marked by species (None: none); ``liner``: the drum's lifter bars and,
        if ``liner.wear`` is set, the liner's wear colours from ``frame.wear`` with their colour
        bar in the bottom-left corner (None: a smooth drum).
        """
        from tmill.render.caption import annotate

        wear = None if liner is None else liner.wear
        if wear is not None:
            got = None if frame.wear is None else np.shape(frame.wear)
            if got != (liner.bins,):
                raise RenderError(
                    f"frame {frame.step}: the liner's wear colours need the frame's wear record "
                    f"({liner.bins} bins, got {got}); record it with output.wear = true"
                )
        draw, _ = layout(frame, bonds, self.size, self.scale, rings, liner)
        image = self._backend.draw(draw)
        return annotate(image, caption, self.scale, second=wear)

    def close(self) -> None:
        """Release the backend (the GGUI window stays cached for the next renderer of this size)."""
        self._backend.close()

    def __enter__(self) -> Renderer:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


# The frame loop builds on Renderer above: imported last, as it imports from this package.
from tmill.render.loop import (  # noqa: E402
    FrameLoop,
    live_renderer,
    make_caption,
    render_frame,
    render_frames,
)
