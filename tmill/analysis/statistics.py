"""Statistics over a run's recorded frames, as in the paper (figs. 2–6) plus mill-level checks.

numpy + h5py only. ``RunStatistics().compute(run)`` reads every analysed frame once, labels its
force chains and feeds the per-quantity accumulators of :mod:`tmill.analysis.accumulators`:

- chain-length statistics (fig. 2 left, fig. 3): chains per frame, frequency of length L per frame,
  mean over chains of the maximal pressure vs L (fig. 2 right), mean number of grains per chain with
  P_i > P vs L for several P (fig. 3), and the exponential decay length L₀ of the frequency;
- the ratio P_i / P_i^(av) of chain members to the mean pressure of the non-chain grains within
  4 R̄ (R̄: mean radius);
- lab-frame maps (figs. 4–6, :class:`tmill.analysis.maps.PressureMaps`) and where the stress
  maximum sits;
- mill observables: centre of mass, kinetic energy, wall torque, power draw, and the steady-state
  torque balance ⟨τ_wall⟩ = M g ⟨x_cm⟩;
- the charge shape (:mod:`tmill.analysis.charge`): toe, shoulder, angle of repose, bed
  expansion, airborne grains and where the grains in flight land.

Units: cm, s, g, dyn, erg (power in erg/s). Frames are equally spaced in time, so frame averages are
time averages. :meth:`RunStatistics.summary` returns a JSON-ready dict (NaN → None); the fits live
in :mod:`tmill.analysis.fits`, text, JSON and CSV writing in :mod:`tmill.analysis.summary`.
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from tmill.analysis.accumulators import (
    AnalysedFrame,
    ChainRecords,
    FrameGrains,
    HighPressureEvents,
    MillObservables,
    PressureLevels,
    PressureRatios,
    level_key,
    ratio_summary,
)
from tmill.analysis.chains import PAPER_RULE, ChainRule, ForceChains
from tmill.analysis.charge import ChargeRecords
from tmill.analysis.fits import block_sem, exponential_fit, linear_fit, spearman
from tmill.analysis.maps import PressureMaps, stress_summary
from tmill.analysis.pressure import grain_pressure
from tmill.analysis.rule import Criterion, Linking
from tmill.analysis.species import SpeciesSplit
from tmill.analysis.summary import CSV_NAMES, format_summary, json_ready, write_json, write_tables
from tmill.errors import RunFileError
from tmill.frame import Frame
from tmill.io.runfile import RunFile

#: Thresholds P (dyn) of fig. 3: mean number of grains per chain with P_i > P.
LEVELS = (2000.0, 3000.0, 5000.0, 10000.0)
#: Thresholds (dyn) for the fraction of grain-frames above (summary ``pressure_fraction_above``).
FRACTION_LEVELS = (1000.0, 2000.0, 3000.0, 5000.0)
#: Log-spaced bin edges of the P_i / P_i^(av) histogram (dimensionless).
RATIO_EDGES = np.logspace(-1, 5, 61)
#: The run's recorded scalar series that the mill observables use.
RECORDED = ("drum_omega", "wall_torque", "wall_work", "kinetic_energy")

# The fits and the writers are re-exported: they were defined here, and callers import them here.
__all__ = [
    "FRACTION_LEVELS", "LEVELS", "RATIO_EDGES", "RunStatistics", "block_sem", "exponential_fit",
    "format_summary", "linear_fit", "open_run", "spearman", "write_json",
]


def open_run(path: str | os.PathLike) -> RunFile:
    """Open a run file; anything unreadable becomes a one-line :class:`RunFileError`."""
    try:
        return RunFile(path)
    except RunFileError:
        raise
    except (OSError, KeyError, ValueError, TypeError, IndexError) as exc:
        raise RunFileError(
            f"{path}: not a readable tmill run file ({type(exc).__name__}: {exc}); "
            "check the path or re-run the scene"
        ) from None


class RunStatistics:
    """Paper statistics of one run (compute-object style: configure, compute, read results).

    Settings: force-chain rule (``threshold`` dyn, ``alignment``, ``criterion``, ``linking``;
    defaults :data:`tmill.analysis.chains.PAPER_RULE`); ``pressure_walls``: P_i with the wall
    contacts (as recorded, default) or without them (:func:`tmill.analysis.pressure.
    grain_pressure`), in everything here; ``levels`` (dyn) the thresholds P of fig. 3;
    ``high`` (dyn) the threshold of the high-pressure maps (the paper: 3000); ``bins`` map cells
    per side; ``neighbourhood`` the radius of the P^(av) neighbourhood in mean radii (the paper:
    4); ``start``, ``stop``, ``stride`` select frames; ``min_fit_count`` the smallest chain count
    per length used in the L₀ fit; ``min_chains`` the smallest number of chains of a length used
    in the max-pressure trend; ``by_species``: the same split by species (:attr:`species`);
    ``extra``: more accumulators fed the same frames (``begin(run, frames, half_width)``, ``add``,
    ``finish``, ``summary()`` merged into the summary; e.g. ``comminution.Comminution``).
    """

    def __init__(
        self,
        threshold: float = PAPER_RULE.threshold,
        alignment: float = PAPER_RULE.alignment,
        criterion: Criterion = PAPER_RULE.criterion,
        levels: tuple[float, ...] = LEVELS,
        high: float = 3000.0,
        bins: int = 40,
        neighbourhood: float = 4.0,
        start: int = 0,
        stop: int | None = None,
        stride: int = 1,
        min_fit_count: int = 3,
        min_chains: int = 5,
        by_species: bool = False,
        linking: Linking = PAPER_RULE.linking,
        pressure_walls: bool = True,
        extra: Sequence[Any] = (),
    ) -> None:
        self.chains = ForceChains(threshold, alignment, criterion, linking)
        self.pressure_walls = bool(pressure_walls)
        self.levels = tuple(float(x) for x in levels)
        self.high = float(high)
        self.bins = int(bins)
        self.neighbourhood = float(neighbourhood)
        self.start, self.stop, self.stride = int(start), stop, max(1, int(stride))
        self.min_fit_count = int(min_fit_count)
        self.min_chains = int(min_chains)
        self.by_species = bool(by_species)
        self.species: SpeciesSplit | None = None
        self.extra = tuple(extra)
        self.notes: list[str] = []
        self._done = False

    @property
    def rule(self) -> ChainRule:
        """The force-chain rule in use."""
        return self.chains.rule

    # -- computing ---------------------------------------------------------------------------
    def compute(self, run: RunFile | str | os.PathLike) -> RunStatistics:
        """Analyse the selected frames of ``run`` (a :class:`RunFile` or a path); returns self."""
        own = not isinstance(run, RunFile)
        rf = open_run(run) if own else run
        try:
            self._compute(rf)
        except (OSError, KeyError) as exc:
            raise RunFileError(
                f"{rf.path}: damaged or incomplete run file ({type(exc).__name__}: {exc}); "
                "re-run the scene"
            ) from None
        finally:
            if own:
                rf.close()
        self._done = True
        return self

    def _compute(self, rf: RunFile) -> None:
        frames = self._select(rf)
        sl = slice(int(frames[0]), int(frames[-1]) + 1, self.stride)
        position = rf.series("position")[sl]
        pressure = rf.series("pressure")[sl]
        velocity = rf.series("velocity")[sl] if "velocity" in rf.quantities else None
        omega = rf.series("omega")[sl] if "omega" in rf.quantities else None
        recorded = {k: np.asarray(rf.series(k)[sl], dtype=np.float64) for k in RECORDED}
        self.frame_index = frames
        self.step = np.asarray(rf.step[sl])
        self.time = np.asarray(rf.time[sl])
        # With breakage the series are padded (F, W): each frame's own grains are picked out.
        grains = FrameGrains(np.asarray(rf.series("id")[sl], dtype=np.int64) if rf.variable
                             else None, rf.radius, rf.mass, rf.inertia)
        self._describe(rf, grains)
        half = self._half_width(position)
        nf = int(frames.shape[0])
        self.maps = PressureMaps(half, self.bins, self.high)
        self._pressure = PressureLevels(self.fraction_levels, nf)
        self._chains = ChainRecords(self.levels, nf)
        self._ratios = PressureRatios(self.neighbourhood * self.mean_radius)
        self._events = HighPressureEvents(self.high, half)
        self._mill = MillObservables(rf.mass, rf.inertia, recorded)
        self.charge = ChargeRecords.of(rf.scene, rf.has_contacts)
        feed = [self._pressure, self._chains, self._ratios, self._events, self._mill]
        if self.by_species:  # a run of one material is one species, "grains"
            self.species = SpeciesSplit(rf.species_id, rf.species_names or ("grains",),
                                        self.fraction_levels, half, self.bins, self.high)
            feed.append(self.species)
        for acc in self.extra:
            acc.begin(rf, frames, half)
        for t, k in enumerate(frames):
            rows, ids, radius, mass, inertia = grains.at(t)
            pos = np.asarray(position[t][rows], dtype=np.float64)
            c = rf.contacts(int(k))
            p = grain_pressure(pressure[t][rows], c, self.pressure_walls)
            fc = self.chains.compute(pos, radius, p, c.grain_pairs(),
                                     fn=np.asarray(c.fn)[c.j >= 0])
            fr = AnalysedFrame(t, pos, p, fc, None if velocity is None else velocity[t][rows],
                               None if omega is None else omega[t][rows], radius, mass,
                               inertia, ids)
            for acc in (*feed, *self.extra):
                acc.add(fr)
            self.maps.add(fr.position, fr.pressure, fr.in_chain)
            self.charge.add(Frame(int(self.step[t]), float(self.time[t]), pos, radius, p, c,
                                  velocity=fr.velocity))
        for acc in (self._chains, self._ratios, self._events, self._mill, *self.extra):
            acc.finish()
        self.n_frames = nf
        if velocity is not None and omega is None:
            self.notes.append("no omega recorded: kinetic energy is translational only")

    def _select(self, rf: RunFile) -> np.ndarray:
        """Check that ``rf`` can be analysed; the indices (F,) of the frames to analyse."""
        path = rf.path
        self.path = str(path)
        self.truncated = bool(rf.truncated)
        self.frames_in_file = int(rf.n_frames)
        self.notes = []
        if rf.n_frames == 0:
            raise RunFileError(f"{path}: holds no committed frames; nothing to analyse")
        if not rf.has_contacts:
            raise RunFileError(
                f"{path}: this run did not record contacts; force chains need them "
                "(re-run with output.contacts = true)"
            )
        frames = np.arange(rf.n_frames)[self.start : self.stop : self.stride]
        if frames.shape[0] == 0:
            raise RunFileError(
                f"{path}: frame selection start={self.start} stop={self.stop} is empty "
                f"(the file has {rf.n_frames} frames)"
            )
        if self.truncated:
            self.notes.append(
                f"truncated run (status '{rf.status}'): analysed the {rf.n_frames} committed frames"
            )
        return frames

    def _describe(self, rf: RunFile, grains: FrameGrains) -> None:
        """The run's scene and grains as the results need them. With breakage: the grains and
        mass of the first analysed frame, the mean radius over the analysed grain-frames."""
        scene = rf.scene
        self.scene = scene
        self.scene_name = str(rf.meta.get("scene_name", ""))
        self.n_grains = rf.n if grains.ids is None else int(grains.count[0])
        self.total_mass = grains.first_mass()
        self.mean_radius = grains.mean_radius()
        #: (F,) int64 grains in each analysed frame with breakage (None for a fixed N).
        self.grains_series = None if grains.ids is None else grains.count
        #: (F,) g the mass left as fines by each analysed frame (None without breakage).
        self.fines_mass_series = None
        self._variable: dict[str, Any] = {}
        if grains.ids is not None:
            self.fines_mass_series = np.asarray(rf.series("fines_mass"))[self.frame_index]
            self._variable = _variable_summary(rf, self.frame_index, self.grains_series)
            self.notes.append(
                f"grains break: {self.grains_series[0]} grains in the first analysed frame, "
                f"{self.grains_series[-1]} in the last; per-frame quantities use each frame's "
                "own grains")
        self.drum_diameter = None if scene.mill is None else scene.mill.diameter
        self.drum_omega_scene = 0.0 if scene.mill is None else float(scene.mill.omega)
        self.g = float(scene.gravity.g)
        if scene.walls:
            self.notes.append("scene has straight walls: the torque balance ignores their torque")
        self.fraction_levels = tuple(sorted(set(FRACTION_LEVELS) | {self.chains.threshold,
                                                                    self.high}))

    def _half_width(self, position: np.ndarray) -> float:
        """Half the side (cm) of the maps: the drum radius, else the grains' extent (F, N, 2)."""
        if self.drum_diameter:
            return 0.5 * float(self.drum_diameter)
        self.notes.append("no drum: maps cover the grains' extent; no wall distance")
        return 1.02 * float(np.nanmax(np.abs(position))) or 1.0

    # -- per-frame and per-chain results ---------------------------------------------------------
    def _need(self) -> None:
        if not self._done:
            raise AttributeError("RunStatistics: call compute(run) first")

    @property
    def chains_per_frame_series(self) -> np.ndarray:
        """(F,) int64 chains in each analysed frame."""
        return self._chains.chains_per_frame

    @property
    def chain_grains_series(self) -> np.ndarray:
        """(F,) int64 grains in a chain in each analysed frame."""
        return self._chains.chain_grains

    @property
    def pressure_mean_series(self) -> np.ndarray:
        """(F,) mean P_i (dyn) of each analysed frame."""
        return self._pressure.mean_series

    @property
    def pressure_mean(self) -> float:
        """Mean P_i (dyn) over all analysed grain-frames."""
        return self._pressure.mean

    @property
    def pressure_fraction_above(self) -> dict[str, float]:
        """Fraction of grain-frames with P_i above each of ``fraction_levels`` (keys "1000"...)."""
        return self._pressure.fraction_above

    @property
    def chain_frame(self) -> np.ndarray:
        """(C,) int64 analysed-frame index of every chain (all frames, in order)."""
        return self._chains.frame

    @property
    def chain_length(self) -> np.ndarray:
        """(C,) int64 grains per chain."""
        return self._chains.length

    @property
    def chain_max_pressure(self) -> np.ndarray:
        """(C,) largest member pressure of each chain (dyn)."""
        return self._chains.max_pressure

    @property
    def chain_mean_pressure(self) -> np.ndarray:
        """(C,) mean member pressure of each chain (dyn)."""
        return self._chains.mean_pressure

    @property
    def chain_above(self) -> np.ndarray:
        """(C, len(levels)) members of each chain with P_i above each level."""
        return self._chains.above

    @property
    def pressure_ratio(self) -> np.ndarray:
        """(K,) P_i / P_i^(av) of chain-member grain-frames (dimensionless)."""
        return self._ratios.values

    @property
    def event_angle(self) -> np.ndarray:
        """(K,) angle from the bottom (rad) of every grain-frame with P_i > high."""
        return self._events.angle

    @property
    def event_wall_distance(self) -> np.ndarray:
        """(K,) distance from the wall (cm) of every grain-frame with P_i > high."""
        return self._events.wall_distance

    @property
    def com(self) -> np.ndarray:
        """(F, 2) centre of mass (cm), drum axis at the origin."""
        return self._mill.com

    @property
    def kinetic_energy_series(self) -> np.ndarray:
        """(F,) kinetic energy (erg), from the grains where velocities were recorded."""
        return self._mill.kinetic_energy

    @property
    def kinetic_energy_source(self) -> str:
        """What :attr:`kinetic_energy_series` was computed from."""
        return self._mill.kinetic_energy_source

    @property
    def kinetic_energy_recorded(self) -> np.ndarray:
        """(F,) the run's recorded kinetic energy observable (erg)."""
        return self._mill.kinetic_energy_recorded

    @property
    def wall_torque_series(self) -> np.ndarray:
        """(F,) recorded wall torque (dyn cm)."""
        return self._mill.wall_torque

    @property
    def drum_omega_series(self) -> np.ndarray:
        """(F,) recorded drum angular velocity (rad/s)."""
        return self._mill.drum_omega

    @property
    def wall_work_series(self) -> np.ndarray:
        """(F,) recorded cumulative wall work (erg)."""
        return self._mill.wall_work

    # -- derived results -----------------------------------------------------------------------
    @property
    def length_table(self) -> dict[str, np.ndarray]:
        """Per chain length L = 2..L_max (K,): ``L``, ``chains`` (total count), ``per_frame``
        (frequency per frame), ``max_pressure_mean`` / ``_std`` / ``_sem`` (dyn), and
        ``above_<P>`` the mean number of members with P_i > P, for each level."""
        self._need()
        return self._chains.length_table()

    @property
    def chain_length_decay(self) -> dict[str, Any]:
        """Exponential fit of the length frequency (:func:`exponential_fit`) plus
        ``L0_err_jackknife``: delete-one-block jackknife over 10 contiguous blocks of frames
        (NaN with fewer than 20 frames), which respects the frame-to-frame correlation."""
        self._need()
        return self._chains.decay(self.min_fit_count)

    @property
    def max_pressure_trend(self) -> dict[str, Any]:
        """Does the mean maximal pressure grow with L? Over lengths with ≥ ``min_chains`` chains:
        weighted linear slope (dyn per grain, weights 1/sem²), its error, Spearman ρ, and the ratio
        of the mean max pressure at the longest such L to that at L = 2."""
        self._need()
        return self._chains.max_pressure_trend(self.min_chains)

    @property
    def pressure_ratio_summary(self) -> dict[str, float]:
        """P_i / P_i^(av) over chain-member grain-frames: n, mean, median, 90th/99th pct, max."""
        self._need()
        return ratio_summary(self.pressure_ratio)

    @property
    def stress_max(self) -> dict[str, Any]:
        """Where the stress maximum sits (:func:`tmill.analysis.maps.stress_summary`: the peak of
        the smoothed map of grains with P_i > high per frame, angle from the bottom in degrees
        and distance from the wall in cm, and the same of all P_i > high grain-frames)."""
        self._need()
        return stress_summary(self.maps, self.event_angle, self.event_wall_distance,
                              bool(self.drum_diameter))

    @property
    def com_mean(self) -> tuple[float, float]:
        """Time-averaged centre of mass (x, y) in cm, drum axis at the origin."""
        self._need()
        return float(self.com[:, 0].mean()), float(self.com[:, 1].mean())

    @property
    def com_angle_deg(self) -> float:
        """atan2(⟨x_cm⟩, −⟨y_cm⟩) in degrees: 0 with the charge straight below the axis, positive
        towards +x (the rising side when Ω > 0, counter-clockwise)."""
        x, y = self.com_mean
        return float(np.degrees(np.arctan2(x, -y)))

    @property
    def torque_balance(self) -> dict[str, float]:
        """Steady state: ⟨τ_wall⟩ = M g ⟨x_cm⟩ (dyn cm; gravity's torque about the axis is
        −M g x_cm, grain–grain torques cancel). Means with block standard errors."""
        self._need()
        return self._mill.torque_balance(self.g)

    @property
    def power(self) -> dict[str, float]:
        """Power draw Ω⟨τ_wall⟩ in erg/s (mean of Ω·τ over frames), and the same from the wall
        work, (W_last − W_first)/(t_last − t_first)."""
        self._need()
        return self._mill.power(self.time)

    # -- summary and export -------------------------------------------------------------------
    def summary(self) -> dict[str, Any]:
        """JSON-ready summary (units: cm, s, g, dyn, erg, erg/s; angles in degrees)."""
        self._need()
        tb = self.torque_balance
        pw = self.power
        ke = self.kinetic_energy_series
        ker = self.kinetic_energy_recorded
        length = self.chain_length
        x, y = self.com_mean
        out = {
            "file": self.path, "scene_name": self.scene_name, "frames": self.n_frames,
            "frames_in_file": self.frames_in_file, "truncated": self.truncated,
            "time_start": float(self.time[0]), "time_end": float(self.time[-1]),
            "grains": self.n_grains, "total_mass": self.total_mass,
            "drum_diameter": self.drum_diameter, "drum_omega": self.drum_omega_scene,
            "chain_rule": self.rule.as_dict(), "pressure_walls": self.pressure_walls,
            "pressure_mean": self.pressure_mean,
            "pressure_fraction_above": self.pressure_fraction_above,
            "com_x_mean": x, "com_y_mean": y, "com_angle_deg": self.com_angle_deg,
            "kinetic_energy_mean": float(np.nanmean(ke)) if np.isfinite(ke).any() else None,
            "kinetic_energy_source": self.kinetic_energy_source,
            "kinetic_energy_recorded_mean": (
                float(np.nanmean(ker)) if np.isfinite(ker).any() else None),
            "chains_per_frame": float(self.chains_per_frame_series.mean()),
            "chain_grain_fraction": (
                float(self.chain_grains_series.mean() / self.n_grains)
                if self.grains_series is None
                else float(np.mean(self.chain_grains_series / self.grains_series))),
            "chain_length_mean": float(length.mean()) if length.size else None,
            "chain_length_max": int(length.max()) if length.size else 0,
            "chain_length_decay": self.chain_length_decay,
            "max_pressure_vs_length": self.max_pressure_trend,
            "pressure_ratio": self.pressure_ratio_summary,
            "stress_maximum": self.stress_max,
            "wall_torque_mean": tb["wall_torque_mean"],
            "wall_torque_sem": tb["wall_torque_sem"],
            "gravity_torque_mean": tb["gravity_torque_mean"],
            "torque_balance": tb,
            "power_draw": pw["power_draw"],
            "power_draw_W": pw["power_draw"] * 1e-7,
            "power_from_wall_work": pw["power_from_wall_work"],
            "charge": self.charge.summary(),
            "notes": list(self.notes),
        }
        if self.species is not None:
            out["species"] = self.species.summary()
        if self._variable:
            out["variable_grains"] = self._variable
        for acc in self.extra:
            out.update(acc.summary())
        return json_ready(out)

    def tables(self) -> dict[str, dict[str, np.ndarray]]:
        """The CSV tables, ``{file name: {column: (K,) array}}`` in :data:`CSV_NAMES` order:
        per frame, per chain length, per chain, the P_i/P_i^(av) histogram and the maps."""
        self._need()
        per_frame = {
            "frame": self.frame_index, "step": self.step, "time_s": self.time,
            "chains": self.chains_per_frame_series, "chain_grains": self.chain_grains_series,
            "pressure_mean_dyn": self.pressure_mean_series, "x_com_cm": self.com[:, 0],
            "y_com_cm": self.com[:, 1], "kinetic_energy_erg": self.kinetic_energy_series,
            "wall_torque_dyn_cm": self.wall_torque_series,
            "drum_omega_rad_s": self.drum_omega_series, "wall_work_erg": self.wall_work_series,
            **self.charge.per_frame(),
        }
        if self.grains_series is not None:  # with breakage only: the columns stay as they were
            per_frame.update(grains=self.grains_series, fines_mass_g=self.fines_mass_series)
        t = self.length_table
        lengths = {"L": t["L"], "chains": t["chains"], "per_frame": t["per_frame"],
                   "max_pressure_mean_dyn": t["max_pressure_mean"],
                   "max_pressure_std_dyn": t["max_pressure_std"],
                   "max_pressure_sem_dyn": t["max_pressure_sem"]}
        for lev in self.levels:
            lengths[f"above_{level_key(lev)}_dyn"] = t[f"above_{level_key(lev)}"]
        cf = self.chain_frame
        chains = {"frame": self.frame_index[cf] if cf.size else cf,
                  "length": self.chain_length, "max_pressure_dyn": self.chain_max_pressure,
                  "mean_pressure_dyn": self.chain_mean_pressure}
        for q, lev in enumerate(self.levels):
            chains[f"above_{level_key(lev)}_dyn"] = self.chain_above[:, q]
        hist, edges = np.histogram(self.pressure_ratio, bins=RATIO_EDGES)
        ratio = {"ratio_lo": edges[:-1], "ratio_hi": edges[1:], "count": hist}
        tables = (per_frame, lengths, chains, ratio, self.maps.table())
        species = self.species.tables() if self.species is not None else {}
        return {**dict(zip(CSV_NAMES, tables, strict=True)), **species}

    def write_csv(self, directory: str | os.PathLike, overwrite: bool = False) -> list[Path]:
        """Write per_frame.csv, chain_lengths.csv, chains.csv, pressure_ratio.csv and maps.csv
        into ``directory`` (created if missing). Returns the paths written."""
        self._need()
        return write_tables(directory, self.tables(), overwrite=overwrite)


def _variable_summary(rf: RunFile, frames: np.ndarray, grains: np.ndarray) -> dict[str, Any]:
    """A run with breakage: the grains of the first and last analysed frame, the ids issued,
    the fines' mass (g) by the last analysed frame and the events between the first and the
    last (those after the first, by the last)."""
    a, b = int(frames[0]), int(frames[-1])
    events = rf.breakages(a + 1, b + 1)
    return {"grains_first_frame": int(grains[0]), "grains_last_frame": int(grains[-1]),
            "ids_issued": rf.n, "fines_mass": float(rf.series("fines_mass")[b]),
            "breakage_events": len(events), "pieces": int(np.sum(events.piece_id >= 0)),
            "fines_pieces": int(np.sum(events.piece_id < 0))}
