"""``[breakage]``: its typed section and the checks that need the whole scene.

``fragments`` takes an integer k (k equal pieces) or a list of mass fractions; it is validated
here (the generic validator of :mod:`tmill.schema` knows one type per key) and stored as a
tuple of fractions that sum to exactly 1 (:func:`tmill.scene.fragments.normalised`). The other
keys are ordinary (:data:`tmill.scene.keys.BREAKAGE_KEYS`).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from tmill.errors import SceneError
from tmill.scene.fragments import equal_fractions, normalised, placement_factor
from tmill.scene.keys import MAX_FRAGMENTS, SECTIONS
from tmill.scene.model import BreakageSection, SceneConfig, section_from
from tmill.schema import validate_section

__all__ = ["MIN_PLACEMENT", "breakage_section", "check_breakage", "fragments_value"]

#: The smallest factor on the pieces' radii at which they may be placed inside their parent.
MIN_PLACEMENT = 0.5
#: How far from 1 the sum of the given mass fractions may be.
SUM_TOLERANCE = 1e-9

_PATH = "breakage.fragments"
_WANT = (f"give an integer k (2 … {MAX_FRAGMENTS} equal pieces) or a list of mass fractions, "
         "e.g. [0.5, 0.3, 0.2]")


def fragments_value(value: Any, where: str | None = None) -> tuple[float, ...]:
    """The mass fractions of ``breakage.fragments`` (an int k or a list of numbers), each > 0
    and summing to 1 within 1e-9, normalised to sum to exactly 1."""
    if isinstance(value, int) and not isinstance(value, bool):
        if not 2 <= value <= MAX_FRAGMENTS:
            raise SceneError(_PATH, f"k = {value}; {_WANT}", where)
        return equal_fractions(value)
    if not isinstance(value, (list, tuple)):
        raise SceneError(_PATH, f"got {type(value).__name__} {value!r}; {_WANT}", where)
    if not 2 <= len(value) <= MAX_FRAGMENTS:
        raise SceneError(_PATH, f"{len(value)} fractions; {_WANT}", where)
    for i, x in enumerate(value):
        if isinstance(x, bool) or not isinstance(x, (int, float)):
            raise SceneError(f"{_PATH}[{i}]", f"expected a number, got {type(x).__name__} "
                             f"{x!r}", where)
        if not (math.isfinite(x) and x > 0.0):
            raise SceneError(f"{_PATH}[{i}]", f"must be > 0 (a mass fraction), got {x!r}",
                             where)
    total = math.fsum(float(x) for x in value)
    if abs(total - 1.0) > SUM_TOLERANCE:
        raise SceneError(_PATH, f"the mass fractions sum to {total:.12g}, not 1; make them sum "
                         "to 1", where)
    return normalised(value)


def breakage_section(table: Any, where: str | None = None) -> BreakageSection:
    """The typed ``[breakage]`` of its raw table (a dict; defaults filled in)."""
    keys = SECTIONS["breakage"]
    if not isinstance(table, dict):
        raise SceneError("breakage", f"expected a table [breakage], got "
                         f"{type(table).__name__}", where)
    table = dict(table)
    default = next(k.default for k in keys if k.name == "fragments")
    raw = table.pop("fragments", default)
    values = validate_section(keys, table, "breakage", where)  # (fragments: the default)
    values["fragments"] = fragments_value(raw, where)
    return section_from("breakage", values)


def _largest_radius(config: SceneConfig) -> float:
    """The largest radius (cm) a grain that may break can have."""
    b = config.breakage
    assert b is not None
    if config.species:
        return max(s.radius[1] for s in config.species if b.species in (None, s.name))
    g = config.grains
    if g.radii:
        return max(g.radii)
    return g.radius[1] if g.radius is not None else math.inf


def check_breakage(config: SceneConfig, where: str | None = None) -> None:
    """What ``[breakage]`` needs of the rest of the scene: a known ``species``, a
    ``min_radius`` below the largest grain that may break, and pieces that fit inside their
    parent at no less than half their size (:func:`tmill.scene.fragments.placement_factor`)."""
    b = config.breakage
    if b is None:
        return
    if b.species is not None:
        names = [s.name for s in config.species]
        if not names:
            raise SceneError("breakage.species", f"{b.species!r}, but the scene has no "
                             "[[species]]; remove the key (every grain may break)", where)
        if b.species not in names:
            raise SceneError("breakage.species", f"unknown species {b.species!r}; valid: "
                             f"{', '.join(names)}", where)
    rmax = _largest_radius(config)
    if b.min_radius >= rmax:
        raise SceneError("breakage.min_radius", f"{b.min_radius:g} cm is not below the largest "
                         f"grain radius ({rmax:g} cm): every piece would be a fine; make it "
                         "smaller", where)
    _check_piece_dt(config, where)
    s = placement_factor(b.fragments)
    if s < MIN_PLACEMENT:
        raise SceneError(_PATH, f"{len(b.fragments)} pieces fit inside their parent only at "
                         f"{s:.3f} of their size (at least {MIN_PLACEMENT:g}); use fewer pieces "
                         "or less unequal fractions", where)


def _check_piece_dt(config: SceneConfig, where: str | None) -> None:
    """The time step must also hold for the lightest piece: one of radius ``min_radius`` at
    the breaking material's density (pieces are never lighter: a piece keeps its share of
    the parent's mass at a radius reduced by the placement, so its density only rises)."""
    from tmill.scene.insertion import masses
    from tmill.scene.timescales import check_dt

    b = config.breakage
    label = f" of pieces of breakage.min_radius = {b.min_radius:g} cm"
    if not config.species:
        g = config.grains
        m, _ = masses(np.array([b.min_radius]), g.density, g.mass_model)
        check_dt(config.contact, config.integrator, m, config.has_boundary, where, b.min_radius,
                 g.mass_model, label)
        return
    for k, sp in enumerate(config.species):
        if b.species in (None, sp.name):
            m, _ = masses(np.array([b.min_radius]), sp.density, sp.mass_model)
            check_dt(config.pair_contact(k, k), config.integrator, m, config.has_boundary,
                     where, b.min_radius, sp.mass_model, label)
