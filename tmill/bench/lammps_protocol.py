"""A scene's whole schedule in tmill and in LAMMPS side by side, measured the same way.

Both codes start from the scene's initial grains (step 0: no contact has a history yet, so the
history laws start alike) and run its schedule: settle with the drum at rest, spin up, measure.
LAMMPS (the deck of :mod:`tmill.io.lammps`, one core) runs in a thread while tmill (one thread)
runs in this process; both are sampled at the same steps, one frame every
``run.frame_interval`` of the measurement. Every frame is reduced by the same numpy code
(:func:`tmill.bench.lammps.grain_pressure`) from positions, velocities and spins, so the two
codes' statistics differ only by their dynamics. Units: cgs (dyn, erg, cm), angles in degrees.
"""

from __future__ import annotations

import concurrent.futures
import math
import os
import time
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from tmill.bench import lammps as lx
from tmill.errors import TmillError
from tmill.io import lammps as lio

if TYPE_CHECKING:
    from tmill.scene import Scene

#: Pressure levels (dyn) whose fractions of grain-frames above are reported.
LEVELS = (1000.0, 3000.0)
#: The reported statistics, in order.
QUANTITIES = ("pressure_mean", "above_1000", "above_3000", "com_angle_deg", "kinetic_energy")
#: A deck from step 0 starts LAMMPS at timestep 1 (a rotating region reads Ω = 0 at timestep 0):
#: LAMMPS timestep = tmill step + OFFSET.
OFFSET = 1


@dataclass
class Frame:
    """One measured state: ``pressure`` P_i (N,) dyn, centre of mass ``x``, ``y`` (cm), ``ke``
    kinetic energy of translation and rotation (erg)."""

    pressure: np.ndarray
    x: float
    y: float
    ke: float


@dataclass
class SideBySide:
    """Both codes' frames at ``steps`` (tmill steps) and their wall times (s)."""

    steps: list[int]
    tmill: list[Frame]
    lammps: list[Frame]
    seconds: dict[str, float]


def measure(scene: Scene, state: lio.ExportState) -> Frame:
    """The :class:`Frame` of one state of either code."""
    pressure, _, _ = lx.grain_pressure(scene, state, scene.drum_omega)
    m = np.asarray(state.mass, float)
    pos, vel, spin = (np.asarray(a, float) for a in (state.position, state.velocity, state.spin))
    ke = 0.5 * float(np.sum(m * np.sum(vel ** 2, axis=1)) + np.sum(scene.inertia * spin ** 2))
    mtot = float(np.sum(m))
    return Frame(pressure, float(np.sum(m * pos[:, 0]) / mtot),
                 float(np.sum(m * pos[:, 1]) / mtot), ke)


def frame_steps(scene: Scene) -> int:
    """Steps between frames (``run.frame_interval`` / dt)."""
    return max(1, int(round(scene.run.frame_interval / scene.dt)))


def measured_steps(scene: Scene) -> list[int]:
    """The tmill steps of the measured frames: LAMMPS dumps at its timesteps k·every, tmill
    steps k·every − :data:`OFFSET`; those after the start of the measurement."""
    every, total = frame_steps(scene), scene.schedule.total_steps
    ms = scene.schedule.measure_start
    return [k - OFFSET for k in range(every, total + OFFSET + 1, every) if k - OFFSET > ms]


def lammps_frames(scene: Scene, where: str | os.PathLike, lmp: str | None = None,
                  timeout: float = 6 * 3600) -> tuple[list[int], list[Frame], float]:
    """The scene's whole schedule in LAMMPS: (tmill steps of the frames, frames, loop seconds)."""
    where = Path(where)
    lio.write_deck(where, scene, lio.state_of_scene(scene), scene.schedule.total_steps,
                   overwrite=True, dump_every=frame_steps(scene))
    run = lx.run_lammps(where, lmp, timeout=timeout)
    steps, frames = [], []
    for step, f in lx.read_dump(where / "traj.dump"):
        k = step - OFFSET
        if k > scene.schedule.measure_start:
            steps.append(k)
            frames.append(measure(scene, lx.dump_state(f, scene.radius, scene.mass, k)))
    return steps, frames, run.seconds


def tmill_frames(scene: Scene, steps: list[int],
                 threads: int | None = 1) -> tuple[list[Frame], float]:
    """The scene in tmill, measured at ``steps``: (frames, wall seconds of the stepping)."""
    from tmill.engine.simulation import Simulation

    sim = Simulation(scene, threads=threads)
    try:
        t0 = time.perf_counter()
        frames = []
        for k in steps:
            sim.run_until(k)
            frames.append(measure(scene, lio.state_of_simulation(sim)))
        return frames, time.perf_counter() - t0
    finally:
        sim.close()


def side_by_side(scene: Scene, where: str | os.PathLike, lmp: str | None = None,
                 threads: int | None = 1) -> SideBySide:
    """Both codes through the scene's schedule at the same time (LAMMPS in a thread; its
    subprocess and tmill's kernels each hold a core). ``where``: LAMMPS' working directory;
    ``threads``: tmill's CPU threads (None: whatever Taichi already runs with)."""
    steps = measured_steps(scene)
    with concurrent.futures.ThreadPoolExecutor(1) as pool:
        job = pool.submit(lammps_frames, scene, where, lmp)
        try:
            t_frames, t_s = tmill_frames(scene, steps, threads)
        finally:
            l_steps, l_frames, l_s = job.result()
    if l_steps != steps:
        raise TmillError(f"{scene.name}: LAMMPS dumped other steps than expected "
                         f"({l_steps[:3]}... against {steps[:3]}...)")
    return SideBySide(steps, t_frames, l_frames, {"tmill": t_s, "lammps": l_s})


def block_se(x: np.ndarray, blocks: int = 10) -> float:
    """Standard error of the mean of a correlated series from ``blocks`` block means."""
    means = np.array([b.mean() for b in np.array_split(np.asarray(x, float), blocks) if len(b)])
    return float(np.std(means, ddof=1) / math.sqrt(len(means))) if len(means) > 1 else math.nan


def statistics(frames: list[Frame]) -> dict[str, tuple[float, float]]:
    """(mean, block standard error) of each of :data:`QUANTITIES` over ``frames``: ⟨P_i⟩ over
    grain-frames (dyn), the percentages of grain-frames with P_i above each of :data:`LEVELS`,
    the angle atan2(⟨x_cm⟩, −⟨y_cm⟩) of the mean centre of mass (degrees, positive towards +x;
    its error from the per-frame angles) and the mean kinetic energy (erg)."""
    if not frames:
        raise TmillError("no frames were measured (is run.measure_time > 0?)")
    p = np.array([f.pressure for f in frames])  # (F, N)
    x, y = np.array([f.x for f in frames]), np.array([f.y for f in frames])
    series = {"pressure_mean": p.mean(axis=1),
              **{f"above_{lv:.0f}": 100.0 * (p > lv).mean(axis=1) for lv in LEVELS},
              "kinetic_energy": np.array([f.ke for f in frames])}
    out = {k: (float(v.mean()), block_se(v)) for k, v in series.items()}
    angle = math.degrees(math.atan2(x.mean(), -y.mean()))
    out["com_angle_deg"] = (angle, block_se(np.degrees(np.arctan2(x, -y))))
    return {q: out[q] for q in QUANTITIES}
