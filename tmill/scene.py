"""Scenes: TOML files describing one simulation, validated into a frozen :class:`Scene`.

Units are cgs throughout (cm, s, g, dyn = g cm s⁻²). A scene file may start with
``extends = "base.toml"`` (relative to the file) to inherit another scene's tables; tables merge
key by key and lists are replaced whole. ``load_scene(path_or_dict, overrides={"mill.omega": 2.0})``
applies dotted-key overrides after inheritance and before validation.

Every problem is reported as a :class:`~tmill.errors.SceneError` with the dotted key path and the
fix, in one line. All times are turned into integer step counts here, once.
"""

from __future__ import annotations

import copy
import math
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from tmill.errors import SceneError
from tmill.schema import REQUIRED, Key, table_markdown, validate_section

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

# Gear's 5th-order predictor–corrector on an undamped oscillator is stable up to ω₀Δt ≈ 0.31
# (notes §5); velocity Verlet up to 2. The bounds keep a margin for the dashpot and the wall.
STABILITY_LIMIT = {"gear5": 0.30, "verlet": 1.5}
#: Recommended resolution of the shortest contact (steps per contact time), see docs/accuracy.md.
RECOMMENDED_STEPS_PER_CONTACT = 50

SECTIONS: dict[str, list[Key]] = {
    "grains": [
        Key(
            "count",
            "int",
            None,
            "",
            "number of grains inserted at random (needs `radius`)",
            lo=1,
            hi=5_000_000,
        ),
        Key(
            "radius",
            "range2",
            None,
            "cm",
            "radii drawn uniformly from [min, max]",
            lo=0.0,
            lo_open=True,
        ),
        Key("seed", "int", 0, "", "seed of the insertion (radii and positions)", lo=0),
        Key(
            "region",
            "floats",
            None,
            "cm",
            "insertion box [xmin, ymin, xmax, ymax]; default: the drum",
        ),
        Key("positions", "vec2s", None, "cm", "explicit grain centres [[x, y], ...]"),
        Key(
            "radii", "floats", None, "cm", "explicit radii, one per position", lo=0.0, lo_open=True
        ),
        Key("velocities", "vec2s", None, "cm/s", "explicit initial velocities (default 0)"),
        Key("spins", "floats", None, "rad/s", "explicit initial angular velocities, CCW"),
        Key("density", "float", 2.5, "g/cm³", "material density", lo=0.0, lo_open=True),
        Key(
            "mass_model",
            "choice",
            "disc",
            "",
            "disc: m = ρπR², I = mR²/2 (unit thickness); sphere: m = 4/3 ρπR³, I = 2/5 mR²",
            choices=("disc", "sphere"),
        ),
        Key("allow_overlap", "bool", False, "", "accept overlapping explicit grains (hard cases)"),
    ],
    "contact": [
        Key(
            "stiffness",
            "float",
            8.0e6,
            "g/s²",
            "normal spring constant Y (force per overlap)",
            lo=0.0,
            lo_open=True,
        ),
        Key("gamma_n", "float", 800.0, "1/s", "normal damping γ_N", lo=0.0),
        Key("gamma_t", "float", 3000.0, "1/s", "tangential damping γ_T", lo=0.0),
        Key("mu", "float", 0.5, "", "Coulomb friction coefficient μ", lo=0.0),
        Key(
            "clamp_normal",
            "bool",
            False,
            "",
            "clamp F_N ≥ 0 (the paper's formula is unclamped: slightly attractive at release)",
        ),
    ],
    "mill": [
        Key("diameter", "float", 8.0, "cm", "inner diameter D of the drum", lo=0.0, lo_open=True),
        Key("omega", "float", 0.0, "rad/s", "drum angular velocity Ω, counter-clockwise positive"),
    ],
    "wall": [
        Key("point", "vec2", REQUIRED, "cm", "a point on the wall"),
        Key("normal", "vec2", REQUIRED, "", "normal pointing into the grains' side (normalised)"),
    ],
    "gravity": [
        Key("g", "float", 981.0, "cm/s²", "gravitational acceleration along −y", lo=0.0),
    ],
    "integrator": [
        Key(
            "scheme",
            "choice",
            "gear5",
            "",
            "Gear 5th-order predictor–corrector or velocity Verlet",
            choices=("gear5", "verlet"),
        ),
        Key("dt", "float", 5.0e-6, "s", "time step", lo=0.0, lo_open=True),
        Key(
            "gear_c0",
            "float",
            3.0 / 20.0,
            "",
            "Gear corrector c₀: 3/20 for velocity-dependent forces, 3/16 for position-only",
            lo=0.0,
            lo_open=True,
            hi=1.0,
        ),
        Key(
            "crossing_correction",
            "bool",
            True,
            "",
            "correct the step in which a contact starts or ends for the force's jump there "
            "(docs/model.md); false: plain sampling, first-order in dt",
        ),
    ],
    "run": [
        Key("settle_time", "float", 0.5, "s", "drum at rest, grains settle (not recorded)", lo=0.0),
        Key("spinup_time", "float", 1.0, "s", "drum rotating, not recorded", lo=0.0),
        Key("measure_time", "float", 2.0, "s", "drum rotating, frames recorded", lo=0.0),
        Key(
            "frame_interval",
            "float",
            0.01,
            "s",
            "simulated time between recorded frames",
            lo=0.0,
            lo_open=True,
        ),
    ],
    "output": [
        Key("velocity", "bool", True, "", "record grain velocities"),
        Key("angle", "bool", True, "", "record grain angles"),
        Key("omega", "bool", True, "", "record grain angular velocities"),
        Key("contacts", "bool", True, "", "record the contact list (i, j, F_N, F_T) per frame"),
        Key(
            "checkpoint_interval",
            "float",
            30.0,
            "s (wall clock)",
            "write a checkpoint at most this often (0: at every frame)",
            lo=0.0,
        ),
    ],
    "engine": [
        Key(
            "skin",
            "float",
            None,
            "cm",
            "Verlet-list skin; default 1.6 × smallest radius",
            lo=0.0,
            lo_open=True,
        ),
        Key(
            "steps_per_call", "int", 200, "", "steps fused into one kernel call", lo=1, hi=1_000_000
        ),
        Key(
            "guard_overlap",
            "float",
            0.5,
            "",
            "stop when an overlap exceeds this fraction of the smaller radius "
            "(impacts at 250 cm/s reach ~0.3)",
            lo=0.0,
            lo_open=True,
            hi=2.0,
        ),
        Key(
            "parallel",
            "choice",
            "auto",
            "",
            "the parallel step (threads, GPUs; bitwise reproducible for any thread count) or "
            "the serial one; auto: parallel on GPUs and from engine.parallel_min_n grains on",
            choices=("auto", "on", "off"),
        ),
        Key("parallel_min_n", "int", 10_000, "", "auto switches to the parallel step from here",
            lo=1),
        Key(
            "spatial_sort",
            "bool",
            True,
            "",
            "reorder grains by cell at every list build, for memory locality (results are "
            "reported in the scene's grain order either way)",
        ),
    ],
}
TOP_KEYS = (
    "name",
    "description",
    "extends",
    "grains",
    "contact",
    "mill",
    "walls",
    "gravity",
    "integrator",
    "run",
    "output",
    "engine",
)
OPTIONAL_TABLES = ("mill",)  # absent table = feature absent


@dataclass(frozen=True)
class Wall:
    """A straight wall: grains live on the side ``normal`` points to. cm."""

    point: tuple[float, float]
    normal: tuple[float, float]


@dataclass(frozen=True)
class Scene:
    """A validated scene. Sections are plain dicts of validated values (see ``SECTIONS``);
    grain arrays and derived numbers are computed once here.

    Arrays (numpy, float64): ``position`` (N, 2) cm, ``velocity`` (N, 2) cm/s, ``spin`` (N,) rad/s,
    ``radius`` (N,) cm, ``mass`` (N,) g, ``inertia`` (N,) g cm².
    """

    name: str
    data: dict[str, Any]  # the resolved scene: every table, every default filled in
    source: str  # the TOML text as given (provenance), "" for dict scenes
    position: np.ndarray
    velocity: np.ndarray
    spin: np.ndarray
    radius: np.ndarray
    mass: np.ndarray
    inertia: np.ndarray
    walls: tuple[Wall, ...]

    # -- convenience views ---------------------------------------------------------------------
    @property
    def n(self) -> int:
        return int(self.radius.shape[0])

    @property
    def contact(self) -> dict[str, Any]:
        return self.data["contact"]

    @property
    def integrator(self) -> dict[str, Any]:
        return self.data["integrator"]

    @property
    def dt(self) -> float:
        return float(self.data["integrator"]["dt"])

    @property
    def has_drum(self) -> bool:
        return self.data.get("mill") is not None

    @property
    def drum_diameter(self) -> float | None:
        return float(self.data["mill"]["diameter"]) if self.has_drum else None

    @property
    def drum_omega(self) -> float:
        return float(self.data["mill"]["omega"]) if self.has_drum else 0.0

    @property
    def gravity(self) -> float:
        return float(self.data["gravity"]["g"])

    @property
    def seed(self) -> int:
        return int(self.data["grains"]["seed"])

    @property
    def skin(self) -> float:
        s = self.data["engine"]["skin"]
        # 1.6 R_min: a build every 103 steps instead of 53 at N = 800 (0.98 of the time), 47
        # instead of 24 at 12 800 (0.97) and 17 instead of 9 at 10⁵ (0.94); docs/model.md.
        return float(s) if s is not None else 1.6 * float(self.radius.min())

    @property
    def uses_rotation(self) -> bool:
        """Rotation matters only if some tangential force can act."""
        c = self.contact
        return c["mu"] > 0.0 and c["gamma_t"] > 0.0

    # -- time → steps, once ---------------------------------------------------------------------
    def steps(self, time: float) -> int:
        return int(round(time / self.dt))

    @property
    def settle_steps(self) -> int:
        return self.steps(self.data["run"]["settle_time"])

    @property
    def spinup_steps(self) -> int:
        return self.steps(self.data["run"]["spinup_time"])

    @property
    def measure_steps(self) -> int:
        return self.steps(self.data["run"]["measure_time"])

    @property
    def frame_every(self) -> int:
        return max(1, self.steps(self.data["run"]["frame_interval"]))

    @property
    def n_frames(self) -> int:
        return self.measure_steps // self.frame_every

    @property
    def total_steps(self) -> int:
        return self.settle_steps + self.spinup_steps + self.n_frames * self.frame_every

    def contact_time(self) -> float:
        """Shortest contact duration t_c (s) over grain pairs and grain–wall pairs (notes §2)."""
        return contact_time(
            self.data["contact"], _min_meff(self.mass, self.has_drum or bool(self.walls))
        )


# ----------------------------------------------------------------------------------------------
# Loading
# ----------------------------------------------------------------------------------------------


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
    for k in raw:
        if k not in TOP_KEYS:
            raise SceneError(k, f"unknown table or key; valid: {', '.join(TOP_KEYS)}", where)
    name = raw.get("name", default_name)
    if not isinstance(name, str) or not name:
        raise SceneError("name", "expected a non-empty string", where)
    description = raw.get("description", "")
    if not isinstance(description, str):
        raise SceneError("description", "expected a string", where)
    data: dict[str, Any] = {"name": name, "description": description}
    for section, keys in SECTIONS.items():
        if section == "wall":
            continue
        if section in OPTIONAL_TABLES and section not in raw:
            data[section] = None
            continue
        data[section] = validate_section(keys, raw.get(section), section, where)
    walls_raw = raw.get("walls", [])
    if not isinstance(walls_raw, list):
        raise SceneError("walls", "expected an array of tables [[walls]]", where)
    data["walls"] = [
        validate_section(SECTIONS["wall"], w, f"walls[{i}]", where) for i, w in enumerate(walls_raw)
    ]
    walls = []
    for i, w in enumerate(data["walls"]):
        nx, ny = w["normal"]
        norm = math.hypot(nx, ny)
        if norm == 0.0:
            raise SceneError(f"walls[{i}].normal", "must not be the zero vector", where)
        w["normal"] = [nx / norm, ny / norm]
        walls.append(Wall(tuple(w["point"]), tuple(w["normal"])))

    grains = _grains(data, where)
    scene = Scene(name=name, data=data, source=source, walls=tuple(walls), **grains)
    _check_run(scene, where)
    return scene


# ----------------------------------------------------------------------------------------------
# Grains
# ----------------------------------------------------------------------------------------------


def masses(radius: np.ndarray, density: float, model: str) -> tuple[np.ndarray, np.ndarray]:
    """Mass (g) and moment of inertia (g cm²) of each grain for the given mass model."""
    if model == "disc":
        m = density * np.pi * radius**2
        return m, 0.5 * m * radius**2
    m = density * 4.0 / 3.0 * np.pi * radius**3
    return m, 0.4 * m * radius**2


def _grains(data: dict[str, Any], where: str | None) -> dict[str, np.ndarray]:
    g = data["grains"]
    explicit = g["positions"] is not None or g["radii"] is not None
    random = g["count"] is not None or g["radius"] is not None
    if explicit and random:
        raise SceneError("grains", "give either count+radius (random) or positions+radii", where)
    if not explicit and not random:
        raise SceneError(
            "grains", "no grains: give count and radius, or positions and radii", where
        )
    mill = data["mill"]
    if explicit:
        if g["positions"] is None or g["radii"] is None:
            missing = "positions" if g["positions"] is None else "radii"
            raise SceneError(f"grains.{missing}", "missing; explicit grains need both", where)
        pos = np.array(g["positions"], dtype=np.float64).reshape(-1, 2)
        rad = np.array(g["radii"], dtype=np.float64)
        n = len(rad)
        if len(pos) != n:
            raise SceneError("grains.positions", f"has {len(pos)} entries but radii has {n}", where)
        if n == 0:
            raise SceneError("grains.positions", "no grains given", where)
        vel = np.zeros((n, 2))
        if g["velocities"] is not None:
            vel = np.array(g["velocities"], dtype=np.float64).reshape(-1, 2)
            if len(vel) != n:
                raise SceneError("grains.velocities", f"needs {n} entries, has {len(vel)}", where)
        spin = np.zeros(n)
        if g["spins"] is not None:
            spin = np.array(g["spins"], dtype=np.float64)
            if len(spin) != n:
                raise SceneError("grains.spins", f"needs {n} entries, has {len(spin)}", where)
        if mill is not None:
            reach = np.hypot(pos[:, 0], pos[:, 1]) + rad
            bad = np.flatnonzero(reach > 0.5 * mill["diameter"])
            if bad.size:
                k = int(bad[0])
                raise SceneError(
                    f"grains.positions[{k}]",
                    f"grain reaches {reach[k]:.4g} cm from the axis, outside the drum "
                    f"(radius {0.5 * mill['diameter']:g} cm); move it inside",
                    where,
                )
        if not g["allow_overlap"]:
            pair = _first_overlap(pos, rad)
            if pair is not None:
                a, b = pair
                raise SceneError(
                    f"grains.positions[{b}]",
                    f"grain {b} overlaps grain {a}; move it or set grains.allow_overlap = true",
                    where,
                )
    else:
        if g["count"] is None or g["radius"] is None:
            missing = "count" if g["count"] is None else "radius"
            raise SceneError(
                f"grains.{missing}", "missing; random insertion needs count and radius", where
            )
        for k in ("velocities", "spins"):
            if g[k] is not None:
                raise SceneError(
                    f"grains.{k}", "only for explicit grains (positions + radii)", where
                )
        rng = np.random.default_rng(g["seed"])
        rmin, rmax = g["radius"]
        rad = rng.uniform(rmin, rmax, size=g["count"]) if rmax > rmin else np.full(g["count"], rmin)
        # The time step depends on the radii only: refuse a bad dt before a long insertion.
        m, _ = masses(rad, g["density"], g["mass_model"])
        _check_dt(data, m, mill is not None or bool(data["walls"]), where)
        pos = _insert(rng, rad, mill, g["region"], where)
        n = len(rad)
        vel = np.zeros((n, 2))
        spin = np.zeros(n)
    m, inertia = masses(rad, g["density"], g["mass_model"])
    return {
        "position": pos,
        "velocity": vel,
        "spin": spin,
        "radius": rad,
        "mass": m,
        "inertia": inertia,
    }


def _first_overlap(pos: np.ndarray, rad: np.ndarray) -> tuple[int, int] | None:
    """First overlapping pair (a < b) by a cell search, or None. Touching is allowed."""
    from tmill.neighbours_np import pairs_within

    i, j, d = pairs_within(pos, rad, 0.0)
    bad = d < (rad[i] + rad[j]) * (1.0 - 1e-12)
    if not bad.any():
        return None
    k = int(np.flatnonzero(bad)[np.lexsort((i[bad], j[bad]))[0]])
    return int(min(i[k], j[k])), int(max(i[k], j[k]))


def _insert(
    rng: np.random.Generator,
    rad: np.ndarray,
    mill: dict | None,
    region: list | None,
    where: str | None,
) -> np.ndarray:
    """Seeded random sequential insertion without overlap, largest grains first.

    Inside the drum by default, or inside ``region`` = [xmin, ymin, xmax, ymax]. Candidates are
    drawn in batches and tested against a cell grid, so 10⁵ grains insert in seconds.
    """
    n = len(rad)
    gap = 1e-3 * float(rad.min())  # a small clearance: inserted grains start out of contact
    if region is not None:
        if len(region) != 4 or region[2] <= region[0] or region[3] <= region[1]:
            raise SceneError(
                "grains.region", "expected [xmin, ymin, xmax, ymax] with min < max", where
            )
        x0, y0, x1, y1 = region
        area = (x1 - x0) * (y1 - y0)
        key = "grains.region"
    elif mill is not None:
        big_r = 0.5 * mill["diameter"]
        area = math.pi * big_r**2
        key = "grains.count"
    else:
        raise SceneError(
            "grains.region",
            "random insertion without a drum needs a region [xmin, ymin, xmax, ymax]",
            where,
        )
    fill = float(np.sum(np.pi * rad**2)) / area
    # Random sequential addition of discs jams near a covered fraction of 0.55; stay well below.
    if fill > 0.5:
        raise SceneError(
            key,
            f"cannot insert: the grains would cover {fill:.0%} of the space "
            "(random insertion works up to ~50%); use fewer or smaller grains",
            where,
        )
    order = np.argsort(-rad, kind="stable")
    cell = 2.0 * float(rad.max()) + gap
    if region is not None:
        lo = np.array([x0, y0])
        shape = (int((x1 - x0) / cell) + 1, int((y1 - y0) / cell) + 1)
    else:
        lo = np.array([-big_r, -big_r])
        shape = (int(2 * big_r / cell) + 1,) * 2
    grid: dict[tuple[int, int], list[int]] = {}
    pos = np.zeros((n, 2))
    batch = 64
    for idx in order:
        r = rad[idx]
        placed = False
        for _attempt in range(200):
            if region is not None:
                cand = rng.uniform([x0 + r, y0 + r], [x1 - r, y1 - r], size=(batch, 2))
            else:
                rr = (big_r - r - gap) * np.sqrt(rng.uniform(0.0, 1.0, batch))
                th = rng.uniform(0.0, 2 * np.pi, batch)
                cand = np.stack([rr * np.cos(th), rr * np.sin(th)], axis=1)
            cells = ((cand - lo) / cell).astype(np.int64)
            for c in range(batch):
                cx, cy = int(cells[c, 0]), int(cells[c, 1])
                near = [
                    k
                    for dx in (-1, 0, 1)
                    for dy in (-1, 0, 1)
                    for k in grid.get((cx + dx, cy + dy), ())
                ]
                if near:
                    d = np.hypot(*(pos[near] - cand[c]).T)
                    if np.any(d < rad[near] + r + gap):
                        continue
                pos[idx] = cand[c]
                grid.setdefault((cx, cy), []).append(int(idx))
                placed = True
                break
            if placed:
                break
        if not placed:
            raise SceneError(
                key,
                f"cannot insert grain {int(idx)} of {n} without overlap after "
                f"{200 * batch} tries; use fewer or smaller grains",
                where,
            )
    del shape
    return pos


# ----------------------------------------------------------------------------------------------
# Derived numbers and run checks
# ----------------------------------------------------------------------------------------------


def _min_meff(mass: np.ndarray, has_wall: bool) -> float:
    if len(mass) >= 2:
        m = np.partition(mass, 1)[:2]
        meff = m[0] * m[1] / (m[0] + m[1])
    else:
        meff = float("inf")
    if has_wall:
        meff = min(meff, float(mass.min()))  # grain–wall: m_eff = m_i
    return float(meff)


def contact_time(contact: dict[str, Any], meff: float) -> float:
    """Duration of a head-on contact (s) for effective mass ``meff`` (notes §2)."""
    w0sq = contact["stiffness"] / meff
    beta = 0.5 * contact["gamma_n"]
    if w0sq <= beta * beta:
        return float("inf")  # overdamped: the dashpot, not the spring, sets the time scale
    return math.pi / math.sqrt(w0sq - beta * beta)


def max_stable_dt(
    scene_data: dict[str, Any], mass: np.ndarray, has_wall: bool
) -> tuple[float, float]:
    """(bound on dt, recommended dt) from the stiffest contact, in s."""
    meff = _min_meff(mass, has_wall)
    if not math.isfinite(meff):
        return float("inf"), float("inf")
    w0 = math.sqrt(scene_data["contact"]["stiffness"] / meff)
    limit = STABILITY_LIMIT[scene_data["integrator"]["scheme"]]
    tc = contact_time(scene_data["contact"], meff)
    recommended = tc / RECOMMENDED_STEPS_PER_CONTACT if math.isfinite(tc) else limit / w0 / 5
    return limit / w0, recommended


def _check_dt(data: dict[str, Any], mass: np.ndarray, has_wall: bool, where: str | None) -> None:
    bound, rec = max_stable_dt(data, mass, has_wall)
    dt = float(data["integrator"]["dt"])
    if dt > bound:
        scheme = data["integrator"]["scheme"]
        tc = contact_time(data["contact"], _min_meff(mass, has_wall))
        raise SceneError(
            "integrator.dt",
            f"{dt:g} s exceeds the {scheme} stability bound "
            f"{bound:.3g} s (ω₀Δt ≤ {STABILITY_LIMIT[scheme]} for the stiffest contact, "
            f"t_c = {tc:.3g} s); use dt = {rec:.2g} s",
            where,
        )


def _check_run(scene: Scene, where: str | None) -> None:
    data = scene.data
    dt = scene.dt
    _check_dt(data, scene.mass, scene.has_drum or bool(scene.walls), where)
    run = data["run"]
    fi = run["frame_interval"]
    if fi < dt * 0.5:
        raise SceneError(
            "run.frame_interval",
            f"{fi:g} s is shorter than dt = {dt:g} s; make it at least one step",
            where,
        )
    every = scene.frame_every
    if abs(every * dt - fi) > 1e-6 * fi:
        raise SceneError(
            "run.frame_interval",
            f"{fi:g} s is not a whole number of steps of dt = {dt:g} s; use {every * dt:g}",
            where,
        )
    if run["measure_time"] > 0 and scene.n_frames == 0:
        raise SceneError(
            "run.measure_time",
            f"{run['measure_time']:g} s is shorter than one "
            f"frame_interval ({fi:g} s); lengthen it or shorten frame_interval",
            where,
        )
    if scene.total_steps > 2**62:
        raise SceneError("run", "too many steps; shorten the run times or enlarge dt", where)


def schema_markdown() -> str:
    """docs/scenes.md, generated from SECTIONS (a test checks that the file is current)."""
    intro = {
        "grains": "Either random insertion (`count`, `radius`, `seed`, optional `region`) or "
        "explicit grains (`positions`, `radii`, optional `velocities`, `spins`).",
        "mill": "Optional: a scene without `[mill]` has no drum.",
        "wall": "Each `[[walls]]` entry is a straight, static wall with the same contact law "
        "(m_eff = m_i).",
        "run": "Times are converted once to integer step counts (rounded to the nearest step).",
    }
    parts = [
        "# Scene reference\n",
        "Generated from `tmill/scene.py` (`python -m tmill.scene > docs/scenes.md`); a test keeps "
        "it current. Units are cgs. Top-level keys: `name` (string, default the file name), "
        "`description`, `extends` (a base scene file, relative to this one; tables merge key by "
        "key), and the tables below. Unknown keys are errors.\n",
    ]
    for section, keys in SECTIONS.items():
        title = "[[walls]]" if section == "wall" else f"[{section}]"
        parts.append(table_markdown(title, keys, intro.get(section, "")))
    return "\n".join(parts)


if __name__ == "__main__":  # pragma: no cover
    sys.stdout.write(schema_markdown())
