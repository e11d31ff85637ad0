"""A small declarative schema for TOML inputs (scenes and studies).

Each section is a list of :class:`Key` objects: name, type, default, unit, valid range and a
one-line description. The same schema validates input (one-line errors naming the dotted key
path and the fix) and generates ``docs/scenes.md``, so documentation cannot drift from the code.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

from tmill.errors import SceneError

REQUIRED = object()  # sentinel default: the key must be given


@dataclass(frozen=True)
class Key:
    """One key of a section.

    ``kind`` is one of ``"float"``, ``"int"``, ``"bool"``, ``"str"``, ``"choice"``, ``"vec2"``
    (two floats), ``"range2"`` (two floats, min ≤ max), ``"floats"``, ``"vec2s"`` (list of pairs),
    ``"str2"`` (two strings), ``"fractions"`` (an integer or a list of floats).
    ``lo``/``hi`` bound numbers (``lo_open`` excludes lo itself), ``choices`` lists valid strings.
    """

    name: str
    kind: str
    default: Any
    unit: str = ""
    doc: str = ""
    lo: float | None = None
    hi: float | None = None
    lo_open: bool = False
    choices: tuple[str, ...] = ()

    def describe_range(self) -> str:
        if self.choices:
            return " \\| ".join(f'`"{c}"`' for c in self.choices)
        parts = []
        if self.lo is not None:
            parts.append(f"{'>' if self.lo_open else '≥'} {self.lo:g}")
        if self.hi is not None:
            parts.append(f"≤ {self.hi:g}")
        return ", ".join(parts)

    def default_text(self) -> str:
        if self.default is REQUIRED:
            return "required"
        if self.default is None:
            return "—"
        if isinstance(self.default, bool):
            return str(self.default).lower()
        if isinstance(self.default, str):
            return f'`"{self.default}"`'
        return f"`{self.default!r}`"


def _num(path: str, value: Any, integer: bool) -> float | int:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        want = "an integer" if integer else "a number"
        raise SceneError(path, f"expected {want}, got {type(value).__name__} {value!r}")
    if integer and not isinstance(value, int):
        if not float(value).is_integer():
            raise SceneError(path, f"expected an integer, got {value!r}")
        value = int(value)
    if not integer:
        value = float(value)
        if not math.isfinite(value):
            raise SceneError(path, f"must be finite, got {value!r}")
    return value


def _check_bounds(key: Key, path: str, v: float) -> None:
    if key.lo is not None and (v < key.lo or (key.lo_open and v == key.lo)):
        rel = ">" if key.lo_open else "≥"
        raise SceneError(path, f"must be {rel} {key.lo:g} {key.unit}".rstrip() + f", got {v:g}")
    if key.hi is not None and v > key.hi:
        raise SceneError(path, f"must be ≤ {key.hi:g} {key.unit}".rstrip() + f", got {v:g}")


def _list(path: str, value: Any) -> list:
    if not isinstance(value, (list, tuple)):
        raise SceneError(path, f"expected a list, got {type(value).__name__} {value!r}")
    return list(value)


def coerce(key: Key, path: str, value: Any) -> Any:
    """Check ``value`` against ``key``; return it in canonical Python form."""
    k = key.kind
    if k in ("float", "int"):
        v = _num(path, value, k == "int")
        _check_bounds(key, path, v)
        return v
    if k == "bool":
        if not isinstance(value, bool):
            raise SceneError(path, f"expected true or false, got {value!r}")
        return value
    if k in ("str", "choice"):
        if not isinstance(value, str):
            raise SceneError(path, f"expected a string, got {type(value).__name__} {value!r}")
        if k == "choice" and value not in key.choices:
            raise SceneError(
                path, f"must be one of {', '.join(map(repr, key.choices))}, got {value!r}"
            )
        return value
    if k == "str2":
        items = _list(path, value)
        if len(items) != 2 or not all(isinstance(x, str) for x in items):
            raise SceneError(path, f'expected two names ["a", "b"], got {value!r}')
        return [items[0], items[1]]
    if k in ("vec2", "range2"):
        items = _list(path, value)
        if len(items) != 2:
            raise SceneError(path, f"expected two numbers [a, b], got {value!r}")
        a, b = (_num(f"{path}[{i}]", x, False) for i, x in enumerate(items))
        if k == "range2":
            for i, x in enumerate((a, b)):
                _check_bounds(key, f"{path}[{i}]", x)
            if a > b:
                raise SceneError(path, f"min {a:g} exceeds max {b:g}; write [min, max]")
        return [a, b]
    if k == "floats":
        items = _list(path, value)
        out = [_num(f"{path}[{i}]", x, False) for i, x in enumerate(items)]
        for i, x in enumerate(out):
            _check_bounds(key, f"{path}[{i}]", x)
        return out
    if k == "fractions":  # a count k or a list of numbers (tmill.scene.breakage checks the rest)
        if isinstance(value, int) and not isinstance(value, bool):
            return value
        items = _list(path, value)
        return [_num(f"{path}[{i}]", x, False) for i, x in enumerate(items)]
    if k == "vec2s":
        items = _list(path, value)
        out = []
        for i, item in enumerate(items):
            pair = _list(f"{path}[{i}]", item)
            if len(pair) != 2:
                raise SceneError(f"{path}[{i}]", f"expected [x, y], got {item!r}")
            out.append([_num(f"{path}[{i}][{c}]", x, False) for c, x in enumerate(pair)])
        return out
    raise AssertionError(f"unknown kind {k}")


def validate_section(
    keys: Sequence[Key], raw: Any, path: str, source: str | None = None
) -> dict[str, Any]:
    """Validate one table against ``keys``: unknown keys, types, ranges; fill defaults."""
    if raw is None:
        raw = {}
    if not isinstance(raw, dict):
        raise SceneError(path, f"expected a table [{path}], got {type(raw).__name__}", source)
    known = {k.name: k for k in keys}
    for name in raw:
        if name not in known:
            hint = _closest(name, known)
            fix = f"did you mean '{hint}'?" if hint else f"valid keys: {', '.join(known)}"
            raise SceneError(f"{path}.{name}", f"unknown key; {fix}", source)
    out: dict[str, Any] = {}
    for key in keys:
        kpath = f"{path}.{key.name}"
        if key.name in raw and raw[key.name] is None and key.default is None:
            out[key.name] = None  # a resolved scene (as stored in a run file) spells "absent"
        elif key.name in raw:
            try:
                out[key.name] = coerce(key, kpath, raw[key.name])
            except SceneError as err:
                if source and not err.source:
                    raise SceneError(err.key, str(err).split(": ", 1)[1], source) from None
                raise
        elif key.default is REQUIRED:
            raise SceneError(kpath, "missing; this key is required", source)
        else:
            out[key.name] = key.default
    return out


def _closest(name: str, known: dict[str, Key]) -> str | None:
    import difflib

    best = difflib.get_close_matches(name, list(known), n=1, cutoff=0.6)
    return best[0] if best else None


def table_markdown(title: str, keys: Sequence[Key], intro: str = "") -> str:
    lines = [f"### `{title}`", ""]
    if intro:
        lines += [intro, ""]
    lines += ["| key | type | unit | default | valid | meaning |", "|---|---|---|---|---|---|"]
    for k in keys:
        lines.append(
            f"| `{k.name}` | {k.kind} | {k.unit} | {k.default_text()} | {k.describe_range()} "
            f"| {k.doc} |"
        )
    return "\n".join(lines) + "\n"


Check = Callable[[dict[str, Any]], None]
