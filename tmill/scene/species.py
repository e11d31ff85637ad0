"""Two or more materials: ``[[species]]``, ``[[contact_pairs]]`` and ``contact_mixing`` checked,
and the contact law of every pair of materials.

Materials are indexed as in :meth:`~tmill.scene.model.SceneConfig.pair_contact`: the species
0..S−1 in table order, then S for the walls' material, whose values are ``[contact]``'s. A pair
of one species takes that species' values; a pair of two materials takes the values its
``[[contact_pairs]]`` entry gives and, for the rest, the mixing rule (``series_geometric``:
stiffnesses as two half-springs in series, damping rates and μ as geometric means) or, with
``contact_mixing = "none"``, ``[contact]``'s. docs/model.md gives the reasons. Units: cgs
(g/s², 1/s).
"""

from __future__ import annotations

import math
import re
from collections.abc import Callable
from typing import Any

from tmill.errors import SceneError
from tmill.scene.keys import MATERIAL_KEYS, MIXING, SECTIONS
from tmill.scene.model import (
    ContactPair,
    ContactSection,
    GrainsSection,
    SceneConfig,
    SpeciesSection,
)
from tmill.schema import coerce, validate_section

#: The walls' material in ``[[contact_pairs]]``.
WALL = "wall"
#: Species names: they become JSON keys, CSV column names and file-name parts.
NAME = re.compile(r"[A-Za-z0-9_-]+\Z")


def series(k1: float, k2: float) -> float:
    """Two half-springs in series: 1/k = 1/(2k₁) + 1/(2k₂), i.e. k = 2k₁k₂/(k₁+k₂) (g/s²);
    k for k₁ = k₂ = k exactly, 0 if either is 0."""
    if k1 == k2:
        return float(k1)
    return 2.0 * k1 * k2 / (k1 + k2)


def geometric(x1: float, x2: float) -> float:
    """√(x₁x₂): x for x₁ = x₂ = x exactly, 0 if either is 0."""
    if x1 == x2:
        return float(x1)
    return math.sqrt(x1 * x2)


#: The ``series_geometric`` rule of each contact value.
RULE: dict[str, Callable[[float, float], float]] = {
    "stiffness": series, "stiffness_t": series, "gamma_n": geometric, "gamma_t": geometric,
    "mu": geometric,
}


def _kt(given_kt: float | None, given_k: float | None, fallback: float,
        contact: ContactSection) -> float:
    """k_t (g/s²) of a species or pair table: its own; else 2/7 of its own stiffness when it
    sets one and ``[contact]`` leaves k_t at its default (the rule ``[contact]`` follows);
    else ``fallback``."""
    if given_kt is not None:
        return float(given_kt)
    if given_k is not None and contact.stiffness_t is None:
        return given_k * 2.0 / 7.0
    return float(fallback)


def _entries(raw: Any, key: str, where: str | None) -> list:
    if raw is None:
        return []
    if not isinstance(raw, list):
        raise SceneError(key, f"expected an array of tables [[{key}]], got "
                         f"{type(raw).__name__}", where)
    return raw


def species_sections(raw: Any, grains: GrainsSection, contact: ContactSection,
                     where: str | None) -> tuple[SpeciesSection, ...]:
    """The validated ``[[species]]`` entries, every default resolved; () without any."""
    out: list[SpeciesSection] = []
    seen: dict[str, int] = {}
    for i, entry in enumerate(_entries(raw, "species", where)):
        path = f"species[{i}]"
        v = validate_section(SECTIONS["species"], entry, path, where)
        name = v["name"]
        if not NAME.match(name):
            raise SceneError(f"{path}.name", f"{name!r}: use letters, digits, _ and - only",
                             where)
        if name == WALL:
            raise SceneError(f"{path}.name", '"wall" names the walls\' material; choose another '
                             "name", where)
        if name in seen:
            raise SceneError(f"{path}.name", f"{name!r} is also the name of species"
                             f"[{seen[name]}]; names must be unique", where)
        seen[name] = i
        k = contact.stiffness if v["stiffness"] is None else v["stiffness"]
        out.append(SpeciesSection(
            name=name, count=v["count"], radius=(v["radius"][0], v["radius"][1]),
            density=grains.density if v["density"] is None else v["density"],
            mass_model=grains.mass_model if v["mass_model"] is None else v["mass_model"],
            stiffness=k, stiffness_t=_kt(v["stiffness_t"], v["stiffness"], contact.kt, contact),
            **{key: getattr(contact, key) if v[key] is None else v[key]
               for key in ("gamma_n", "gamma_t", "mu")}))
    return tuple(out)


def check_grains(grains: GrainsSection, species: tuple[SpeciesSection, ...],
                 where: str | None) -> None:
    """With species, ``[grains]`` keeps only seed, region, density and mass_model."""
    if not species:
        return
    for key in ("count", "radius", "positions", "radii", "velocities", "spins"):
        if getattr(grains, key) is not None:
            raise SceneError(f"grains.{key}", "not with [[species]]: each species gives its own "
                             "count and radius (random insertion); remove it from [grains]",
                             where)


def contact_pairs(raw: Any, species: tuple[SpeciesSection, ...],
                  where: str | None) -> tuple[ContactPair, ...]:
    """The validated ``[[contact_pairs]]`` entries (values left out stay None)."""
    entries = _entries(raw, "contact_pairs", where)
    if entries and not species:
        raise SceneError("contact_pairs", "needs [[species]]: a scene of one material has one "
                         "contact law, [contact]", where)
    names = [s.name for s in species]
    out: list[ContactPair] = []
    seen: dict[frozenset[str], int] = {}
    for i, entry in enumerate(entries):
        path = f"contact_pairs[{i}]"
        v = validate_section(SECTIONS["contact_pair"], entry, path, where)
        a, b = v["between"]
        for x in (a, b):
            if x not in names and x != WALL:
                raise SceneError(f"{path}.between", f"unknown material {x!r}; valid: "
                                 f"{', '.join([*names, WALL])}", where)
        if a == b:
            fix = ("walls do not touch each other" if a == WALL else
                   f"a pair of one species takes its own values; set them in {a!r}'s "
                   "[[species]] table")
            raise SceneError(f"{path}.between", f"[{a!r}, {b!r}]: {fix}", where)
        key = frozenset((a, b))
        if key in seen:
            raise SceneError(f"{path}.between", f"{a}–{b} is listed twice (also in "
                             f"contact_pairs[{seen[key]}]); keep one entry", where)
        seen[key] = i
        out.append(ContactPair(between=(a, b), **{k: v[k] for k in MATERIAL_KEYS}))
    return tuple(out)


def contact_mixing(raw: Any, species: tuple[SpeciesSection, ...], where: str | None) -> str:
    """The validated top-level ``contact_mixing`` (its default where absent)."""
    if raw is None:
        return MIXING.default
    if not species:
        raise SceneError(MIXING.name, "only with [[species]]: a scene of one material has one "
                         "contact law, [contact]; remove it", where)
    try:
        return coerce(MIXING, MIXING.name, raw)
    except SceneError as err:
        raise SceneError(err.key, str(err).split(": ", 1)[1], where) from None


def check_listed(config: SceneConfig, where: str | None) -> None:
    """``contact_mixing = "none"``: every pair of two different materials that can touch (with
    a wall only if the scene has one) must be in ``[[contact_pairs]]``."""
    if not config.species or config.contact_mixing != "none":
        return
    listed = {frozenset(p.between) for p in config.contact_pairs}
    names = [s.name for s in config.species] + ([WALL] if config.has_boundary else [])
    missing = [(a, b) for i, a in enumerate(names) for b in names[i + 1:]
               if frozenset((a, b)) not in listed]
    if missing:
        a, b = missing[0]
        more = f" (missing: {', '.join(f'{x}–{y}' for x, y in missing)})" if len(missing) > 1 \
            else ""
        raise SceneError("contact_pairs", f'contact_mixing = "none" needs every pair of two '
                         f"materials listed: no entry for {a}–{b}; add [[contact_pairs]] "
                         f'between = ["{a}", "{b}"]{more}', where)


def _values(config: SceneConfig, k: int) -> dict[str, float]:
    """The five contact values of material ``k`` (the walls: ``[contact]``'s, k_t resolved)."""
    if k < len(config.species):
        s = config.species[k]
        return {key: float(getattr(s, key)) for key in MATERIAL_KEYS}
    c = config.contact
    return {"stiffness": c.stiffness, "stiffness_t": c.kt, "gamma_n": c.gamma_n,
            "gamma_t": c.gamma_t, "mu": c.mu}


def _law(config: SceneConfig, values: dict[str, float]) -> ContactSection:
    c = config.contact
    return ContactSection(stiffness=values["stiffness"], gamma_n=values["gamma_n"],
                          gamma_t=values["gamma_t"], mu=values["mu"],
                          clamp_normal=c.clamp_normal, model=c.model,
                          stiffness_t=values["stiffness_t"])


def _pair_values(config: SceneConfig, a: int, b: int,
                 listed: ContactPair | None) -> dict[str, float]:
    """The contact values of materials a ≠ b: listed, else mixed (or ``[contact]``'s)."""
    va, vb = _values(config, a), _values(config, b)
    c = config.contact
    none = config.contact_mixing == "none"
    out: dict[str, float] = {}
    for key in ("stiffness", "gamma_n", "gamma_t", "mu"):
        given = None if listed is None else getattr(listed, key)
        if given is not None:
            out[key] = float(given)
        else:
            out[key] = float(getattr(c, key) if none else RULE[key](va[key], vb[key]))
    fallback = c.kt if none else series(va["stiffness_t"], vb["stiffness_t"])
    out["stiffness_t"] = _kt(None if listed is None else listed.stiffness_t,
                             None if listed is None else listed.stiffness, fallback, c)
    return out


def pair_laws(config: SceneConfig) -> dict[tuple[int, int], ContactSection]:
    """The law of every pair (a, b), a ≤ b, of a scene with species (wall–wall included, as the
    walls' material with itself)."""
    names = [s.name for s in config.species] + [WALL]
    listed = {frozenset(p.between): p for p in config.contact_pairs}
    wall = len(config.species)
    out: dict[tuple[int, int], ContactSection] = {}
    for a in range(wall + 1):
        for b in range(a, wall + 1):
            if a == b:
                out[a, b] = _law(config, _values(config, a))
            else:
                pair = listed.get(frozenset((names[a], names[b])))
                out[a, b] = _law(config, _pair_values(config, a, b, pair))
    return out
