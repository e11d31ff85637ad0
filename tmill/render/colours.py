"""The pressure colour scale: one definition shared by every backend, the colour bar and the tests.

The scale maps a grain's pressure P_i (dyn; the sum of the normal forces on it, see
:class:`tmill.frame.Frame`) to a colour on a **logarithmic** axis from ``p_min = 10`` dyn to
``p_max = 10⁴`` dyn, through the *viridis* colour map (dark purple → green → yellow). Pressures
at or below ``p_min`` (including grains without contacts, P_i = 0) get the bottom colour;
pressures above ``p_max`` get the top colour. The same scale is used for every regime so that
pictures of different runs can be compared by eye.

Why these numbers: a disc grain of radius 0.05–0.11 cm and density 2.5 g/cm³ weighs 20–95 dyn, so a
grain resting on others sits around 10²; the paper's "hard stressed" threshold of 1000 dyn is the
upper third of the axis; the deepest grains of an 800-grain bed and impacts reach a few 10³–10⁴.
Viridis keeps the high-pressure end bright, so the dark outlines of bold grains (P_i > 1000 dyn)
and the dark chain lines stay visible on top of it; it reads in grey scale and for colour-blind
eyes.

The colour map is stored here as 33 sRGB stops sampled from matplotlib's viridis and interpolated
linearly (within 3/255 of matplotlib's own table), so rendering needs numpy only. The canonical
colour of a pressure is :meth:`PressureScale.rgb8` (8 bits per channel): both backends draw exactly
these bytes, and the pixel tests compare against them. The rings that mark grains by species
(:func:`species_rings`) are defined here too.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

#: viridis sampled at 33 evenly spaced points (matplotlib 3.x), sRGB hex.
VIRIDIS_STOPS: tuple[str, ...] = tuple(
    (
        "440154 470d60 48186a 482374 472d7b 453781 424086 3e4989 3b528b 375b8d 33638d 2f6b8e "
        "2c728e 297a8e 26828e 23898e 21918c 1f988b 1fa088 22a785 28ae80 32b67a 3fbc73 4ec36b "
        "5ec962 70cf57 84d44b 98d83e addc30 c2df23 d8e219 ece51b fde725"
    ).split()
)

#: Pressure above which a grain is "hard stressed" and drawn bold (the paper's 1000 dyn).
BOLD_PRESSURE = 1000.0


def _hex_to_rgb(stops: tuple[str, ...]) -> np.ndarray:
    """(K, 3) float64 in [0, 1] from ``RRGGBB`` strings."""
    return np.array([[int(s[k : k + 2], 16) / 255.0 for k in (0, 2, 4)] for s in stops])


@dataclass(frozen=True)
class PressureScale:
    """A logarithmic pressure → colour map.

    ``p_min``, ``p_max``: ends of the axis in dyn (``0 < p_min < p_max``); ``stops``: colour-map
    stops as ``RRGGBB`` strings, evenly spaced on the log axis; ``label``: the colour bar's title.
    """

    p_min: float = 10.0
    p_max: float = 1.0e4
    stops: tuple[str, ...] = VIRIDIS_STOPS
    label: str = "P (dyn)"

    def __post_init__(self) -> None:
        if not (0.0 < self.p_min < self.p_max and np.isfinite(self.p_max)):
            raise ValueError(f"need 0 < p_min < p_max, got {self.p_min}, {self.p_max}")
        if len(self.stops) < 2:
            raise ValueError("a colour scale needs at least two stops")

    def normalise(self, pressure: np.ndarray | float) -> np.ndarray:
        """Position on the axis in [0, 1] for pressures in dyn (any shape; NaN and P ≤ 0 → 0)."""
        p = np.asarray(pressure, dtype=np.float64)
        # Clip before the log: P = 0 (no contacts) and slightly negative P (the unclamped dashpot)
        # are legitimate and must map to the bottom colour, not to -inf/NaN.
        with np.errstate(invalid="ignore"):
            p = np.where(np.isfinite(p), np.clip(p, self.p_min, self.p_max), self.p_min)
        return np.log(p / self.p_min) / np.log(self.p_max / self.p_min)

    def rgb(self, pressure: np.ndarray | float) -> np.ndarray:
        """Colours (..., 3) float64 in [0, 1] for pressures (...) in dyn, before 8-bit rounding."""
        s = self.normalise(pressure)
        table = _hex_to_rgb(self.stops)
        x = np.linspace(0.0, 1.0, len(table))
        return np.stack([np.interp(s, x, table[:, c]) for c in range(3)], axis=-1)

    def rgb8(self, pressure: np.ndarray | float) -> np.ndarray:
        """The canonical colours (..., 3) uint8 that every backend draws for pressures in dyn."""
        return np.rint(self.rgb(pressure) * 255.0).astype(np.uint8)

    def hex(self, pressure: np.ndarray | float) -> np.ndarray:
        """Colours as 0xRRGGBB integers (...) uint32, the form ``ti.GUI`` takes."""
        c = self.rgb8(pressure).astype(np.uint32)
        return (c[..., 0] << 16) | (c[..., 1] << 8) | c[..., 2]

    def decades(self) -> list[float]:
        """Powers of ten within [p_min, p_max] (dyn): the colour bar's ticks."""
        lo = int(np.ceil(np.log10(self.p_min) - 1e-9))
        hi = int(np.floor(np.log10(self.p_max) + 1e-9))
        return [10.0**k for k in range(lo, hi + 1)]

    def bar(self, length: int, thickness: int) -> np.ndarray:
        """A horizontal colour bar, (thickness, length, 3) uint8, low pressure on the left."""
        s = np.linspace(0.0, 1.0, max(length, 2))[:length]
        p = self.p_min * (self.p_max / self.p_min) ** s
        row = self.rgb8(p)
        return np.broadcast_to(row[None, :, :], (thickness, length, 3)).copy()


#: The scale used unless a caller asks otherwise: log 10 … 10⁴ dyn, viridis.
DEFAULT_SCALE = PressureScale()


def tick_label(p: float) -> str:
    """A short label for a decade tick: ``10``, ``100``, ``1000``, ``10⁴`` (dyn)."""
    k = int(round(np.log10(p)))
    if 0 <= k <= 3:
        return f"{10**k:d}"
    sup = str.maketrans("-0123456789", "⁻⁰¹²³⁴⁵⁶⁷⁸⁹")
    return "10" + str(k).translate(sup)


#: Ring colours (8-bit sRGB) with the names the caption gives them, for the grains of every
#: species but the most numerous one. Warm colours: they stand out against viridis fills and the
#: black outlines of bold grains.
SPECIES_RINGS: tuple[tuple[str, tuple[int, int, int]], ...] = (
    ("red", (214, 39, 40)), ("orange", (255, 127, 14)), ("pink", (247, 129, 191)),
    ("brown", (140, 86, 75)),
)


@dataclass(frozen=True)
class SpeciesRings:
    """Rings that mark grains by species: ``mask`` (N,) bool, the grains with a ring;
    ``colours`` (N, 3) uint8, each ringed grain's ring colour (rows of the others unused);
    ``legend``: the caption's line naming them (``"red rings: ball"``)."""

    mask: np.ndarray
    colours: np.ndarray
    legend: str


def species_rings(species_id: np.ndarray, names: tuple[str, ...]) -> SpeciesRings | None:
    """The rings of a run of several species (``species_id`` (N,) indices into ``names``): every
    species but the most numerous gets a ring colour of :data:`SPECIES_RINGS`, so in a ball
    mill the balls are ringed and the ore looks as grains of one material do. None for fewer
    than two species: runs of one material are drawn as they always were."""
    if len(names) < 2:
        return None
    sid = np.asarray(species_id, dtype=np.int64)
    # −1: a grain id whose row a run with breakage never wrote (no grain to draw).
    plain = int(np.argmax(np.bincount(sid[sid >= 0], minlength=len(names))))
    colours = np.zeros((sid.shape[0], 3), dtype=np.uint8)
    legend = []
    marked = [k for k in range(len(names)) if k != plain]
    for j, k in enumerate(marked):
        colour_name, rgb = SPECIES_RINGS[j % len(SPECIES_RINGS)]
        colours[sid == k] = rgb
        legend.append(f"{colour_name} rings: {names[k]}")
    return SpeciesRings(np.isin(sid, marked), colours, ", ".join(legend))
