"""The results table of a study: one row per run, written as ``results.csv`` and read back.

A row holds the run's id and status, its overrides, the drum numbers of its scene (Ω, Ω_c, Froude
number, the regimes expected there), the regime metrics, chosen columns of the analysis summary
and how the run went (action, times in s, error). Units are those of the summary: cm, s, g, dyn,
erg, W (``power_draw_W``), degrees.
"""

from __future__ import annotations

import csv
import io
import json
import math
import os
from collections.abc import Iterable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from tmill.errors import OutputError
from tmill.studies import regimes
from tmill.studies.files import atomic_write
from tmill.studies.study import RunSpec, Study

__all__ = [
    "DERIVED_COLUMNS", "STATUSES", "SUMMARY_COLUMNS", "TAIL_COLUMNS", "StudyResults",
    "base_row", "columns", "fill_row", "read_results", "write_results",
]

#: Columns taken from the analysis summary (dotted paths into the summary dict).
SUMMARY_COLUMNS = (
    "frames", "time_end", "grains", "total_mass", "pressure_mean",
    "pressure_fraction_above.1000", "pressure_fraction_above.3000", "chains_per_frame",
    "chain_grain_fraction", "chain_length_mean", "chain_length_max", "chain_length_decay.L0",
    "chain_length_decay.L0_err", "com_x_mean", "com_y_mean", "com_angle_deg",
    "kinetic_energy_mean", "wall_torque_mean", "wall_torque_sem", "gravity_torque_mean",
    "torque_balance.relative_difference", "power_draw", "power_draw_W", "power_from_wall_work",
    "charge.toe_angle_deg", "charge.shoulder_angle_deg", "charge.repose_angle_deg",
    "charge.bed_expansion", "charge.flight_fraction",
    "charge.impact_angle_deg", "charge.impact_on_shell_fraction",
    # Runs whose grains break (docs/comminution.md, "The grinding curve"); empty otherwise.
    "grinding.events", "grinding.events_per_revolution", "grinding.rate_top",
    "grinding.rate_top_err", "grinding.median_radius_first", "grinding.median_radius_last",
    "grinding.fines_fraction_last",
)
DERIVED_COLUMNS = ("omega", "omega_c", "omega_over_omega_c", "froude", "regime",
                   "expected_regimes")
TAIL_COLUMNS = ("power_draw_sem", "simulation_seconds", "wall_seconds", "action", "run_file",
                "error")

STATUSES = ("pending", "running", "complete", "failed", "interrupted")


def columns(study: Study) -> list[str]:
    """The columns of ``results.csv`` for ``study``."""
    return ["id", "status", *study.override_keys, *DERIVED_COLUMNS, *regimes.METRICS,
            *SUMMARY_COLUMNS, *TAIL_COLUMNS]


def _get(d: dict[str, Any] | None, dotted: str) -> Any:
    node: Any = d
    for part in dotted.split("."):
        if not isinstance(node, dict) or part not in node:
            return None
        node = node[part]
    return node


def base_row(study: Study, spec: RunSpec, runs_dir: Path) -> dict[str, Any]:
    """A row with the run's overrides and drum numbers (Ω and Ω_c in rad/s), before any
    result."""
    row: dict[str, Any] = dict.fromkeys(columns(study))
    row.update(id=spec.id, status="pending")
    for k in study.override_keys:
        row[k] = spec.overrides.get(k)
    mill = spec.scene.mill if spec.scene is not None else None
    if mill is not None:
        omega, d, g = mill.omega, float(mill.diameter), spec.scene.gravity.g
        oc = regimes.critical_omega(d, g)
        fr = regimes.froude(omega, d, g)
        row.update(omega=omega, omega_c=oc, omega_over_omega_c=omega / oc if oc else None,
                   froude=fr, expected_regimes="/".join(regimes.expected_regimes(fr)))
    row["run_file"] = str(Path(runs_dir.name) / f"{spec.id}.h5")
    return row


def fill_row(row: dict[str, Any], summary: dict[str, Any] | None,
             regime: dict[str, Any] | None) -> dict[str, Any]:
    """Fill ``row`` from a run's analysis summary and regime metrics (None: leave empty)."""
    for k in SUMMARY_COLUMNS:
        row[k] = _get(summary, k)
    for k in regimes.METRICS:
        row[k] = (regime or {}).get(k)
    row["regime"] = (regime or {}).get("regime")
    sem, omega = _get(summary, "wall_torque_sem"), row.get("omega")
    # Ω is fixed in a run, so the power draw Ω⟨τ⟩ has Ω times the torque's error (erg/s).
    row["power_draw_sem"] = abs(omega) * sem if sem is not None and omega is not None else None
    return row


def _cell(v: Any) -> str:
    if v is None:
        return ""
    if isinstance(v, bool):
        return str(v).lower()
    if isinstance(v, float):
        return repr(v) if math.isfinite(v) else ""
    if isinstance(v, (list, dict)):
        return json.dumps(v, separators=(",", ":"))
    return str(v)


def write_results(path: Path, cols: list[str], rows: Iterable[dict[str, Any]]) -> None:
    """Write ``results.csv`` atomically (a kill leaves the old or the new file, never half)."""
    buf = io.StringIO()
    w = csv.writer(buf)
    w.writerow(cols)
    for row in rows:
        w.writerow([_cell(row.get(c)) for c in cols])
    try:
        atomic_write(path, buf.getvalue())
    except OSError as exc:
        raise OutputError(f"{path}: cannot write ({exc.strerror or exc}); "
                          "check the folder") from None


def read_results(path: str | os.PathLike) -> list[dict[str, Any]]:
    """Rows of a ``results.csv``: numbers as float (empty cells None), other cells as text."""

    def conv(v: str) -> Any:
        if v == "":
            return None
        try:
            return float(v)
        except ValueError:
            return v

    try:
        with open(path, newline="") as fh:
            return [{k: conv(v) for k, v in r.items()} for r in csv.DictReader(fh)]
    except OSError as exc:
        raise OutputError(f"{path}: cannot read ({exc.strerror or exc})") from None


@dataclass
class StudyResults:
    """What :func:`tmill.studies.run_study` returns: the study, its folder, one row per run
    (study order), the plots drawn."""

    study: Study
    out: Path
    rows: list[dict[str, Any]]
    plots: list[Path] = field(default_factory=list)

    @property
    def csv(self) -> Path:
        return self.out / "results.csv"

    @property
    def complete(self) -> list[dict[str, Any]]:
        return [r for r in self.rows if r["status"] == "complete"]

    @property
    def failed(self) -> list[dict[str, Any]]:
        return [r for r in self.rows if r["status"] == "failed"]

    def row(self, run_id: str) -> dict[str, Any]:
        for r in self.rows:
            if r["id"] == run_id:
                return r
        raise KeyError(run_id)

    def summary(self, run_id: str) -> dict[str, Any]:
        """The full analysis record of a run (``runs/<id>.json``)."""
        return json.loads((self.out / "runs" / f"{run_id}.json").read_text())

    def to_pandas(self):  # pragma: no cover - pandas is optional
        import pandas as pd

        return pd.DataFrame(self.rows, columns=columns(self.study))
