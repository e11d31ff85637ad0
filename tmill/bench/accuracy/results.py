"""The study's results as frozen records, and their results.json form.

Field names are the keys of results.json and field order its key order, so ``to_json`` writes
exactly what the report can be rebuilt from (``Results.from_json``). Mappings are keyed by
:func:`~tmill.bench.accuracy.plan.dt_key` (dt), scheme key and
:func:`~tmill.bench.accuracy.plan.clamp_key`. Floats that were not measured are NaN in memory and
null in the file. cgs units; costs in µs per step and wall seconds per simulated second.
"""

from __future__ import annotations

import json
import math
from dataclasses import asdict, dataclass, field, fields
from pathlib import Path
from typing import Any

import numpy as np

from tmill.bench.accuracy.plan import Plan, dt_key


def _build(cls: type, d: dict[str, Any]) -> Any:
    return cls(**{f.name: d[f.name] for f in fields(cls) if f.name in d})


@dataclass(frozen=True)
class Meta:
    """Provenance of one study: the command, code and machine; ``tc`` the unit of S (s)."""

    command: str
    quick: bool
    commit: str
    date: str
    tmill_cpu: str
    cores: int | None
    python: str
    taichi: str
    tc: float
    elapsed_s: float = 0.0  # wall time of the study so far, s


@dataclass(frozen=True)
class TimedCost:
    """Cost of the drum at one (scheme, dt) from dedicated timing runs: fastest and median µs
    per step over ``repeats`` segments of ``steps`` steps, CPU µs per step, wall s per
    simulated s, steps per Verlet-list rebuild."""

    us_per_step: float
    us_per_step_median: float
    cpu_us_per_step: float
    s_per_sim_s: float
    steps: int
    repeats: int
    steps_per_rebuild: float

    def to_json(self) -> dict[str, Any]:
        return asdict(self)


@dataclass(frozen=True)
class RunCost:
    """Cost at one (scheme, dt) read off a drum run (median µs per frame segment's step)."""

    us_per_step: float
    s_per_sim_s: float
    source: str = "drum run"

    def to_json(self) -> dict[str, Any]:
        return {"us_per_step": self.us_per_step, "s_per_sim_s": self.s_per_sim_s,
                "from": self.source}


Cost = TimedCost | RunCost


def cost_from_json(d: dict[str, Any]) -> Cost:
    if "from" in d:
        return RunCost(d["us_per_step"], d["s_per_sim_s"], d["from"])
    return _build(TimedCost, d)


@dataclass(frozen=True)
class ImpactErrors:
    """Errors of all impacts at one (scheme, dt, clamp): head-on e_n, t_c, ξ_max relative to
    the exact values (worst |·|, mean, rms), the spread of e_n over impact speeds, ε_t minus
    the RK4 reference over the oblique impacts (absolute), and the engine's ε_t of every
    oblique and limit impact, in plan order (n_oblique + n_limits,)."""

    en_max: float
    en_mean: float
    en_rms: float
    tc_max: float
    tc_mean: float
    xi_max: float
    xi_mean: float
    speed_spread: float
    et_max: float | None
    et_rms: float | None
    et: tuple[float | None, ...]
    en_by_geometry: dict[str, float]  # "pair 0.05/0.11" → worst |e_n error|

    def to_json(self) -> dict[str, Any]:
        return asdict(self)


@dataclass(frozen=True)
class Reference:
    """The RK4 reference for the oblique and limit impacts (n_oblique + n_limits,) each; its
    uncertainty is the largest change of ε_t when its step is doubled."""

    restitution_t: tuple[float | None, ...]
    restitution_n: tuple[float | None, ...]
    uncertainty: float
    steps_per_contact: int | None = None  # None: no impacts to refer to

    def to_json(self) -> dict[str, Any]:
        d = asdict(self)
        if self.steps_per_contact is None:
            del d["steps_per_contact"]
        return d


@dataclass(frozen=True)
class HistoryErrors:
    """A history law at one (scheme, dt): head-on e_n and t_c relative to the exact values
    (worst |·| over radii and touch phases), oblique ε_t minus the RK4 reference (absolute:
    worst |·|, rms, and the bias, the worst |mean over the touch phases| of an impact);
    ``refused``: the scene check's message where it refuses dt (the errors are then NaN)."""

    en_max: float
    tc_max: float
    et_max: float
    et_rms: float
    et_bias: float
    refused: str = ""

    def to_json(self) -> dict[str, Any]:
        return asdict(self)


@dataclass(frozen=True)
class HistoryReference:
    """A history law's references: e_n and t_c (s) of the head-on impacts (Hooke: the closed
    form; Hertz: RK4), ε_t of the oblique ones (RK4), in plan order; ``uncertainty`` the
    largest change of a restitution or relative t_c when the RK4 step is doubled."""

    restitution_n: tuple[float, ...]
    contact_time: tuple[float, ...]
    restitution_t: tuple[float, ...]
    uncertainty: float
    steps_per_contact: int

    def to_json(self) -> dict[str, Any]:
        return asdict(self)


@dataclass(frozen=True)
class InclineErrors:
    """Relative errors of the two incline regimes and their worst |·| (``max``)."""

    roll_acceleration: float
    creep_speed: float
    slide_acceleration: float
    slide_spin_acceleration: float
    max: float

    def to_json(self) -> dict[str, Any]:
        return asdict(self)


@dataclass(frozen=True)
class GasDrift:
    """Energy of the conservative gas: signed drift of ΔE/E₀ per 10⁵ steps, max |ΔE|/E₀."""

    drift_per_1e5: float
    max_error: float
    steps: int

    def to_json(self) -> dict[str, Any]:
        return asdict(self)


@dataclass(frozen=True)
class Ledger:
    """Energy ledger between two instants t0, t1 (s), erg: W = ΔE_kin + ΔE_pot + ΔE_el + D_n +
    D_t + residual; ``relative_residual`` is residual / max(W, D), ``max_frame_residual_rel``
    the worst frame interval's residual against the mean per interval (None: nothing turned)."""

    t0: float
    t1: float
    wall_work: float
    delta_kinetic: float
    delta_potential: float
    delta_elastic: float
    dissipated_normal: float
    dissipated_tangential: float
    residual: float
    relative_residual: float | None
    max_frame_residual_rel: float | None


@dataclass(frozen=True)
class DrumLedger(Ledger):
    """The first revolution's ledger, with the worst revolution's relative residuals, and every
    revolution's ledger."""

    revolutions: tuple[Ledger, ...] = ()

    @classmethod
    def from_json(cls, d: dict[str, Any]) -> DrumLedger:
        revs = tuple(_build(Ledger, g) for g in d["revolutions"])
        return _build(cls, {**d, "revolutions": revs})


@dataclass(frozen=True)
class DrumRun:
    """One run of the drum at (scheme, dt, seed): its paper statistics (pressures in dyn, L0
    and L0_err in grains, angle in °, energy in erg, power in erg/s), cost and energy ledger."""

    scheme: str
    dt: float
    seed: int
    steps: int
    sim_time: float
    wall_s: float
    us_per_step_run: float
    pressure_mean: float | None
    frac1000: float | None
    frac3000: float | None
    L0: float | None
    L0_err: float | None
    com_angle_deg: float | None
    kinetic_energy_mean: float | None
    power_draw: float | None
    chains_per_frame: float | None
    ledger: DrumLedger

    def stat(self, key: str) -> float | None:
        """The statistic ``key`` of :data:`~tmill.bench.accuracy.plan.DRUM_STATS`."""
        return getattr(self, key)

    def to_json(self) -> dict[str, Any]:
        return asdict(self)

    @classmethod
    def from_json(cls, d: dict[str, Any]) -> DrumRun:
        return _build(cls, {**d, "ledger": DrumLedger.from_json(d["ledger"])})


@dataclass(frozen=True)
class DrumResults:
    """Every drum run in the order they ran, and the wall time of the preparation (s)."""

    runs: tuple[DrumRun, ...] = ()
    prep_seconds: float | None = None

    def to_json(self) -> dict[str, Any]:
        d: dict[str, Any] = {"runs": [r.to_json() for r in self.runs]}
        if self.prep_seconds is not None:
            d["prep_seconds"] = self.prep_seconds
        return d


Table = dict[str, dict[str, Any]]  # scheme key → dt key → record


@dataclass(frozen=True)
class Results:
    """Everything the study measured; ``impacts`` and ``reference`` keyed by clamp first."""

    meta: Meta
    plan: Plan
    cost: dict[str, dict[str, Cost]] = field(default_factory=dict)
    impacts: dict[str, dict[str, dict[str, ImpactErrors]]] = field(default_factory=dict)
    reference: dict[str, Reference] = field(default_factory=dict)
    incline: dict[str, dict[str, InclineErrors]] = field(default_factory=dict)
    drift: dict[str, dict[str, GasDrift]] = field(default_factory=dict)
    drum: DrumResults = field(default_factory=DrumResults)
    # The history laws: law → scheme key → dt key, their references by law, and where that
    # part was measured when it was run on its own (``tmill accuracy --only history``).
    history: dict[str, Table] = field(default_factory=dict)
    history_reference: dict[str, HistoryReference] = field(default_factory=dict)
    history_meta: Meta | None = None

    def history_at(self, law: str, key: str, dt: float) -> HistoryErrors | None:
        return self.history.get(law, {}).get(key, {}).get(dt_key(dt))

    def cost_at(self, key: str, dt: float) -> Cost | None:
        return self.cost.get(key, {}).get(dt_key(dt))

    def impact_at(self, clamp: str, key: str, dt: float) -> ImpactErrors | None:
        return self.impacts.get(clamp, {}).get(key, {}).get(dt_key(dt))

    def incline_at(self, key: str, dt: float) -> InclineErrors | None:
        return self.incline.get(key, {}).get(dt_key(dt))

    def drift_at(self, key: str, dt: float) -> GasDrift | None:
        return self.drift.get(key, {}).get(dt_key(dt))

    def to_json(self) -> dict[str, Any]:
        """The results.json content (before NaN → null)."""
        return {
            "meta": asdict(self.meta), "plan": self.plan.to_json(),
            "cost": _table_json(self.cost),
            "impacts": {ck: _table_json(t) for ck, t in self.impacts.items()},
            "reference": {ck: r.to_json() for ck, r in self.reference.items()},
            "incline": _table_json(self.incline), "drift": _table_json(self.drift),
            "drum": self.drum.to_json(),
            **self._history_json(),
        }

    def _history_json(self) -> dict[str, Any]:
        """The history laws' keys, left out where that part was not run (results.json from
        before it keeps its bytes)."""
        if not (self.history or self.history_reference or self.history_meta):
            return {}
        return {"history": {law: _table_json(t) for law, t in self.history.items()},
                "history_reference": {law: r.to_json()
                                      for law, r in self.history_reference.items()},
                "history_meta": asdict(self.history_meta) if self.history_meta else None}

    @classmethod
    def from_json(cls, d: dict[str, Any]) -> Results:
        """Results from the content of results.json (KeyError/TypeError if it is not one)."""
        drum = d["drum"]
        return cls(
            meta=_build(Meta, d["meta"]), plan=Plan.from_json(d["plan"]),
            cost=_table(d["cost"], cost_from_json),
            impacts={ck: _table(t, lambda x: _build(ImpactErrors, x))
                     for ck, t in d["impacts"].items()},
            reference={ck: _build(Reference, r) for ck, r in d["reference"].items()},
            incline=_table(d["incline"], lambda x: _build(InclineErrors, x)),
            drift=_table(d["drift"], lambda x: _build(GasDrift, x)),
            drum=DrumResults(tuple(DrumRun.from_json(r) for r in drum["runs"]),
                             drum.get("prep_seconds")),
            history={law: _table(t, lambda x: _build(HistoryErrors, _nan(x)))
                     for law, t in d.get("history", {}).items()},
            history_reference={law: _build(HistoryReference, r)
                               for law, r in d.get("history_reference", {}).items()},
            history_meta=_build(Meta, d["history_meta"]) if d.get("history_meta") else None,
        )


def _nan(d: dict[str, Any]) -> dict[str, Any]:
    """null (a NaN written by :func:`clean`) back to NaN."""
    return {k: float("nan") if v is None else v for k, v in d.items()}


def _table_json(t: Table) -> dict[str, Any]:
    return {key: {k: rec.to_json() for k, rec in per.items()} for key, per in t.items()}


def _table(d: dict[str, Any], build: Any) -> Table:
    return {key: {k: build(x) for k, x in per.items()} for key, per in d.items()}


def clean(v: Any) -> Any:
    """JSON-ready: NaN/inf → None, numpy scalars → Python, tuples → lists."""
    if isinstance(v, dict):
        return {str(k): clean(x) for k, x in v.items()}
    if isinstance(v, (list, tuple)):
        return [clean(x) for x in v]
    if isinstance(v, (np.floating, float)):
        f = float(v)
        return f if math.isfinite(f) else None
    if isinstance(v, np.integer):
        return int(v)
    if isinstance(v, np.bool_):
        return bool(v)
    return v


def write_results(out: Path, results: Results) -> Path:
    """Write ``out``/results.json (indent 1, as the committed docs/accuracy/results.json)."""
    path = out / "results.json"
    path.write_text(json.dumps(clean(results.to_json()), indent=1))
    return path
