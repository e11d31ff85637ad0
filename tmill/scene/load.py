"""Loading scenes: TOML files (with ``extends`` and dotted overrides) into a typed :class:`Scene`.

Units are cgs throughout (cm, s, g, dyn = g cm s⁻²). A scene file may start with
``extends = "base.toml"`` (relative to the file) to inherit another scene's tables; tables merge
key by key and lists are replaced whole. ``load_scene(path_or_dict, overrides={"mill.omega": 2.0})``
applies dotted-key overrides after inheritance and before validation.

Every problem is reported as a :class:`~tmill.errors.SceneError` with the dotted key path and the
fix, in one line. :func:`resolve` turns a resolved dict (as a run file stores it) back into the
same :class:`SceneConfig`.
"""

from __future__ import annotations

import copy
import dataclasses
import math
import sys
from pathlib import Path
from typing import Any

from tmill.errors import SceneError
from tmill.scene.breakage import breakage_section, check_breakage
from tmill.scene.insertion import make_grains
from tmill.scene.keys import ARRAY_SECTIONS, OPTIONAL_TABLES, SECTIONS, SUB_TABLES, TOP_KEYS
from tmill.scene.lifters import check_lifter_gaps, check_lifters
from tmill.scene.liner import check_liner, check_liner_gaps
from tmill.scene.model import Scene, SceneConfig, Wall, section_from
from tmill.scene.species import (
    check_grains,
    check_listed,
    contact_mixing,
    contact_pairs,
    species_sections,
)
from tmill.scene.timescales import check_scene_dt
from tmill.schema import validate_section

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

def read_toml(path: Path, kind: str = "scene") -> tuple[dict[str, Any], str]:
    """Read a UTF-8 TOML file: (data, text). Errors are one-line SceneErrors naming the file;
    ``kind`` ("scene", "study") only words them."""
    try:
        text = path.read_bytes().decode("utf-8")
    except FileNotFoundError:
        raise SceneError("file", f"no such {kind} file; check the path", str(path)) from None
    except IsADirectoryError:
        raise SceneError("file", f"is a directory, not a {kind} file", str(path)) from None
    except UnicodeDecodeError as exc:
        raise SceneError(
            "file", f"not UTF-8 text (byte {exc.start}); save it as UTF-8", str(path)
        ) from None
    except OSError as exc:
        raise SceneError("file", f"cannot read ({exc.strerror})", str(path)) from None
    try:
        return tomllib.loads(text), text
    except tomllib.TOMLDecodeError as exc:
        raise SceneError("toml", f"invalid TOML: {exc}", str(path)) from None


def _read_toml(path: Path) -> dict[str, Any]:
    data, text = read_toml(path)
    data["__source__"] = text
    return data


def _merge(base: dict[str, Any], top: dict[str, Any]) -> dict[str, Any]:
    out = copy.deepcopy(base)
    for k, v in top.items():
        if isinstance(v, dict) and isinstance(out.get(k), dict):
            out[k] = _merge(out[k], v)
        else:
            out[k] = copy.deepcopy(v)
    return out


def _resolve_extends(data: dict[str, Any], path: Path | None, seen: tuple[Path, ...] = ()) -> dict:
    parent = data.pop("extends", None)
    if parent is None:
        return data
    where = str(path) if path else None
    if not isinstance(parent, str):
        raise SceneError("extends", "expected a file name (string)", where)
    base_dir = path.parent if path else Path.cwd()
    ppath = (base_dir / parent).resolve()
    if ppath in seen:
        raise SceneError("extends", f"circular inheritance through {ppath.name}", where)
    if not ppath.exists():
        raise SceneError("extends", f"base scene {parent!r} not found next to the file", where)
    base = _read_toml(ppath)
    base.pop("__source__", None)
    base.pop("name", None)  # a scene's name is its own
    base = _resolve_extends(base, ppath, (*seen, ppath))
    return _merge(base, data)


def parse_override(text: str) -> tuple[str, Any]:
    """Parse ``key=value`` from the command line; the value is read as TOML (bare strings ok)."""
    if "=" not in text:
        raise SceneError(text, "overrides are written key=value, e.g. mill.omega=2.0")
    key, value = text.split("=", 1)
    key = key.strip()
    try:
        parsed = tomllib.loads(f"v = {value}")["v"]
    except tomllib.TOMLDecodeError:
        parsed = value.strip()
    return key, parsed


def apply_overrides(data: dict[str, Any], overrides: dict[str, Any]) -> dict[str, Any]:
    data = copy.deepcopy(data)
    for dotted, value in overrides.items():
        parts = dotted.split(".")
        if not all(parts):
            raise SceneError(dotted, "empty part in dotted key")
        if parts[0] not in TOP_KEYS:
            raise SceneError(dotted, f"unknown table '{parts[0]}'; valid: {', '.join(TOP_KEYS)}")
        node = data
        for p in parts[:-1]:
            nxt = node.get(p)
            if nxt is None:
                nxt = node[p] = {}
            if not isinstance(nxt, dict):
                raise SceneError(dotted, f"'{p}' is not a table")
            node = nxt
        node[parts[-1]] = value
    return data


def load_scene(
    scene: str | Path | dict[str, Any], overrides: dict[str, Any] | None = None
) -> Scene:
    """Load and validate a scene from a TOML path or a dict (same structure as the TOML)."""
    if isinstance(scene, (str, Path)):
        path: Path | None = Path(scene)
        raw = _read_toml(path)
    elif isinstance(scene, dict):
        path = None
        raw = copy.deepcopy(scene)
    else:
        raise SceneError("scene", f"expected a path or a dict, got {type(scene).__name__}")
    source = raw.pop("__source__", "")
    where = str(path) if path else None
    raw = _resolve_extends(raw, path)
    if overrides:
        try:
            raw = apply_overrides(raw, overrides)
        except SceneError as err:
            raise SceneError(err.key, str(err).split(": ", 1)[1], where) from None
    default_name = path.stem if path else "scene"
    return _build(raw, source, default_name, where)


def _build(raw: dict[str, Any], source: str, default_name: str, where: str | None) -> Scene:
    config = resolve(raw, default_name, where)
    if config.mill is not None and (config.mill.lifters or config.mill.liner) is not None:
        # Before the grains are placed: bars or folds too close for them cannot be filled.
        rmin, rmax = _radius_range(config)
        skin = config.engine.skin if config.engine.skin is not None else 1.6 * rmin
        if config.mill.lifters is not None:
            check_lifter_gaps(config.mill, 2.0 * rmax + skin, where)
        if config.mill.liner is not None:
            check_liner_gaps(config.mill, 2.0 * rmax, where)
    scene = Scene(**{f.name: getattr(config, f.name) for f in dataclasses.fields(SceneConfig)},
                  source=source, **make_grains(config, where))
    _check_run(scene, where)
    return scene


def resolve(raw: dict[str, Any], default_name: str = "scene",
            where: str | None = None) -> SceneConfig:
    """Validate a scene dict (after inheritance and overrides) into its typed sections:
    unknown keys, types and ranges checked, defaults filled in, wall normals normalised."""
    for k in raw:
        if k not in TOP_KEYS:
            raise SceneError(k, f"unknown table or key; valid: {', '.join(TOP_KEYS)}", where)
    name = raw.get("name", default_name)
    if not isinstance(name, str) or not name:
        raise SceneError("name", "expected a non-empty string", where)
    description = raw.get("description", "")
    if not isinstance(description, str):
        raise SceneError("description", "expected a string", where)
    sections: dict[str, Any] = {}
    for section, keys in SECTIONS.items():
        if section in ARRAY_SECTIONS.values() or section in SUB_TABLES:
            continue
        if section in OPTIONAL_TABLES and raw.get(section) is None:
            sections[section] = None
            continue
        if section == "breakage":  # its fragments key takes a count or a list
            sections[section] = breakage_section(raw[section], where)
            continue
        table = raw.get(section)
        subs = {}
        if isinstance(table, dict):
            table = dict(table)
            subs = {sub: table.pop(sub) for sub, top in SUB_TABLES.items()
                    if top == section and table.get(sub) is not None}
            for sub in SUB_TABLES:
                table.pop(sub, None)  # a resolved scene spells an absent sub-table null
        sections[section] = section_from(section, validate_section(keys, table, section, where))
        for sub, values in subs.items():
            path = f"{section}.{sub}"
            typed = section_from(sub, validate_section(SECTIONS[sub], values, path, where))
            if getattr(typed, "count", 1) == 0:
                continue  # no lifter bars: a smooth drum, as without the table
            sections[section] = dataclasses.replace(sections[section], **{sub: typed})
    if sections["mill"] is not None and sections["mill"].lifters is not None:
        check_lifters(sections["mill"], where)
    if sections["mill"] is not None and sections["mill"].liner is not None:
        check_liner(sections["mill"], where)
    species = species_sections(raw.get("species"), sections["grains"], sections["contact"],
                               where)
    check_grains(sections["grains"], species, where)
    config = SceneConfig(name=name, description=description, walls=_walls(raw, where),
                         species=species, contact_pairs=contact_pairs(
                             raw.get("contact_pairs"), species, where),
                         contact_mixing=contact_mixing(raw.get("contact_mixing"), species, where),
                         **sections)
    check_listed(config, where)
    check_breakage(config, where)
    return config


def _walls(raw: dict[str, Any], where: str | None) -> tuple[Wall, ...]:
    walls_raw = raw.get("walls", [])
    if not isinstance(walls_raw, list):
        raise SceneError("walls", "expected an array of tables [[walls]]", where)
    walls = []
    for i, w in enumerate(walls_raw):
        values = validate_section(SECTIONS["wall"], w, f"walls[{i}]", where)
        nx, ny = values["normal"]
        norm = math.hypot(nx, ny)
        if norm == 0.0:
            raise SceneError(f"walls[{i}].normal", "must not be the zero vector", where)
        walls.append(Wall(tuple(values["point"]), (nx / norm, ny / norm)))
    return tuple(walls)


def _radius_range(config: SceneConfig) -> tuple[float, float]:
    """The smallest and largest grain radius (cm) the scene can hold, before its grains are
    made (random, explicit or by species)."""
    g = config.grains
    if config.species:
        return (min(s.radius[0] for s in config.species),
                max(s.radius[1] for s in config.species))
    if g.radii:
        return min(g.radii), max(g.radii)
    return tuple(g.radius) if g.radius is not None else (1.0, 1.0)


def _check_run(scene: Scene, where: str | None) -> None:
    dt = scene.dt
    check_scene_dt(scene, scene.mass, scene.radius, scene.species_id, where)
    run, sched = scene.run, scene.schedule
    fi = run.frame_interval
    if fi < dt * 0.5:
        raise SceneError(
            "run.frame_interval",
            f"{fi:g} s is shorter than dt = {dt:g} s; make it at least one step",
            where,
        )
    every = sched.frame_every
    if abs(every * dt - fi) > 1e-6 * fi:
        raise SceneError(
            "run.frame_interval",
            f"{fi:g} s is not a whole number of steps of dt = {dt:g} s; use {every * dt:g}",
            where,
        )
    if run.measure_time > 0 and sched.n_frames == 0:
        raise SceneError(
            "run.measure_time",
            f"{run.measure_time:g} s is shorter than one "
            f"frame_interval ({fi:g} s); lengthen it or shorten frame_interval",
            where,
        )
    if sched.total_steps > 2**62:
        raise SceneError("run", "too many steps; shorten the run times or enlarge dt", where)
