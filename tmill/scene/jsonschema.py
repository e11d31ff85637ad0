"""The JSON Schema (draft 2020-12) of scene files, generated from the key table in
:mod:`tmill.scene.keys`, so TOML editors that read JSON Schema (Taplo, Even Better TOML) complete
and check scene keys.

It checks what one file can be checked for on its own: known keys only, types, ranges and
choices. Nothing is required at the top level and no table needs all its keys, because a file
that ``extends`` another holds only the keys it changes; the rules that need the whole resolved
scene (``count`` with ``radius``, min ≤ max of a range, the stable time step) stay with
:func:`tmill.scene.load_scene`. Only keywords that read the same in drafts 7 and 2020-12 are used
(no ``$ref`` siblings, no ``prefixItems``), for editors whose validator predates 2020-12.
"""

from __future__ import annotations

import json
from typing import Any

from tmill.scene.keys import (
    ARRAY_SECTIONS,
    MAX_FRAGMENTS,
    MIXING,
    OPTIONAL_TABLES,
    SECTIONS,
    SUB_TABLES,
    TOP_KEYS,
)
from tmill.schema import REQUIRED, Key

DIALECT = "https://json-schema.org/draft/2020-12/schema"

#: Top-level keys that are not tables (their rules live in tmill.scene.load).
SCALAR_KEYS: dict[str, dict[str, Any]] = {
    "name": {"type": "string", "minLength": 1,
             "description": "scene name (default: the file name without .toml)"},
    "description": {"type": "string", "description": "one-line description of the scene"},
    "extends": {"type": "string", "description": "base scene file, relative to this one; tables "
                "merge key by key, lists are replaced whole"},
}
#: The table behind each array-of-tables key.
ARRAY_TABLES = ARRAY_SECTIONS

_NUMBER = {"float": "number", "int": "integer"}


def _bounds(key: Key) -> dict[str, float]:
    out: dict[str, float] = {}
    if key.lo is not None:
        out["exclusiveMinimum" if key.lo_open else "minimum"] = key.lo
    if key.hi is not None:
        out["maximum"] = key.hi
    return out


def _pair(item: dict[str, Any]) -> dict[str, Any]:
    return {"type": "array", "items": item, "minItems": 2, "maxItems": 2}


def key_schema(key: Key) -> dict[str, Any]:
    """The JSON Schema of one key's value (type, bounds, choices, description, default)."""
    k = key.kind
    number = {"type": "number", **_bounds(key)}
    if k in _NUMBER:
        out: dict[str, Any] = {"type": _NUMBER[k], **_bounds(key)}
    elif k == "bool":
        out = {"type": "boolean"}
    elif k == "str":
        out = {"type": "string"}
    elif k == "choice":
        out = {"type": "string", "enum": list(key.choices)}
    elif k == "vec2":
        out = _pair({"type": "number"})
    elif k == "str2":
        out = _pair({"type": "string"})
    elif k == "range2":
        out = _pair(number)
    elif k == "floats":
        out = {"type": "array", "items": number}
    elif k == "vec2s":
        out = {"type": "array", "items": _pair({"type": "number"})}
    elif k == "fractions":  # breakage.fragments: a count or the mass fractions (sum 1)
        out = {"anyOf": [
            {"type": "integer", "minimum": 2, "maximum": MAX_FRAGMENTS},
            {"type": "array", "items": {"type": "number", "exclusiveMinimum": 0},
             "minItems": 2, "maxItems": MAX_FRAGMENTS}]}
    else:
        raise AssertionError(f"unknown kind {k}")
    out["description"] = _describe(key)
    if key.default is not REQUIRED and key.default is not None:
        out["default"] = key.default
    return out


def _describe(key: Key) -> str:
    return key.doc + (f"; unit: {key.unit}" if key.unit else "")


def table_schema(section: str) -> dict[str, Any]:
    """The JSON Schema of one table (``[grains]``, one ``[[walls]]`` entry, ...), with the
    tables it may hold (``[mill.lifters]``)."""
    keys = SECTIONS[section]
    props = {key.name: key_schema(key) for key in keys}
    for sub, top in SUB_TABLES.items():
        if top == section:
            props[sub] = {**table_schema(sub), "description": f"[{top}.{sub}] table; optional"}
    out: dict[str, Any] = {
        "type": "object",
        "properties": props,
        "additionalProperties": False,
    }
    required = [key.name for key in keys if key.default is REQUIRED]
    if required:
        out["required"] = required
    return out


def _table_doc(section: str) -> str:
    if section == "mill":
        return "[mill] table: the drum; optional, a scene without it has no drum"
    if section in OPTIONAL_TABLES:
        return f"[{section}] table; optional, absent means no {section}"
    return f"[{section}] table"


def scene_schema() -> dict[str, Any]:
    """The JSON Schema of a scene file, as a dict (``json.dumps`` it)."""
    properties: dict[str, Any] = {}
    for name in TOP_KEYS:
        if name in SCALAR_KEYS:
            properties[name] = dict(SCALAR_KEYS[name])
        elif name == MIXING.name:
            properties[name] = key_schema(MIXING)
        elif name in ARRAY_TABLES:
            section = ARRAY_TABLES[name]
            properties[name] = {"type": "array", "items": table_schema(section),
                                "description": f"[[{name}]] entries, one table each"}
        elif name in SECTIONS:
            properties[name] = {**table_schema(name), "description": _table_doc(name)}
        else:  # a new top-level key must be described here, or the schema would reject it
            raise AssertionError(f"top-level key {name!r} has no JSON Schema")
    return {
        "$schema": DIALECT,
        "title": "tmill scene",
        "description": "A tmill scene file (TOML, cgs units): tables of typed keys; unknown "
                       "keys are errors. Generated by 'tmill schema' from tmill/scene/keys.py.",
        "type": "object",
        "properties": properties,
        "additionalProperties": False,
    }


def schema_json(indent: int = 2) -> str:
    """The scene schema as JSON text, keys in table order, ending with a newline."""
    return json.dumps(scene_schema(), indent=indent, ensure_ascii=False) + "\n"
