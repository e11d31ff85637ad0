"""Scenes: TOML files describing one simulation, validated into a typed, frozen :class:`Scene`.

Units are cgs throughout (cm, s, g, dyn = g cm s⁻²). ``keys`` holds the key table (validation,
defaults, docs/scenes.md), ``model`` the typed sections and the :class:`Schedule`, ``load`` the
TOML loading, ``lifters`` the lifter bars' geometry, ``species`` the materials and the law of
each pair, ``insertion`` the grains, ``timescales`` contact times and the stable dt,
``breakage`` the ``[breakage]`` table's checks and ``fragments`` where a broken grain's pieces go.
"""

from tmill.scene.insertion import masses
from tmill.scene.keys import SECTIONS, SUB_TABLES, TOP_KEYS, schema_markdown
from tmill.scene.load import apply_overrides, load_scene, parse_override, read_toml, resolve
from tmill.scene.model import (
    BreakageSection,
    ContactPair,
    ContactSection,
    EngineSection,
    GrainsSection,
    GravitySection,
    IntegratorSection,
    LiftersSection,
    MillSection,
    OutputSection,
    RunSection,
    Scene,
    SceneConfig,
    Schedule,
    SpeciesSection,
    Wall,
)
from tmill.scene.timescales import (
    RECOMMENDED_STEPS_PER_CONTACT,
    STABILITY_LIMIT,
    contact_time,
    max_stable_dt,
    min_meff,
)

__all__ = [
    "RECOMMENDED_STEPS_PER_CONTACT", "SECTIONS", "STABILITY_LIMIT", "SUB_TABLES", "TOP_KEYS",
    "BreakageSection", "ContactPair", "ContactSection", "EngineSection", "GrainsSection",
    "GravitySection", "IntegratorSection", "LiftersSection", "MillSection", "OutputSection",
    "RunSection", "Scene", "SceneConfig", "Schedule", "SpeciesSection", "Wall", "apply_overrides",
    "contact_time", "load_scene", "masses", "max_stable_dt", "min_meff", "parse_override",
    "read_toml", "resolve", "schema_markdown",
]
