"""Run-time guards that the kernels cannot do cheaply: energy rising without input, escape.

The kernels already stop a run on a non-finite position or velocity and on an overlap beyond
``engine.guard_overlap`` × the smaller radius (checked every step, see kernels.py). The guards
here run as :class:`~tmill.engine.simulation.Operation` s between kernel calls, every
``CHECK_EVERY`` steps and at every recorded frame (so a frame is only written after the guards
passed at its step), and raise the same one-line :class:`~tmill.errors.SimulationError` naming
the step, a grain and a suggested dt.

Energy guard — the mechanical energy E = kinetic (translational + rotational) + gravitational +
elastic may only grow by the work W the drum does on the grains; dissipation can only lower
E − W. So the guard tracks the lowest value of E − W seen so far and fails when the current value
exceeds it by more than

    tol = (ENERGY_REL + ½ (ω₀Δt)²) · S + 10⁻⁹ (|E_pot| + S) + 10⁻³⁰ erg,

with S the largest kinetic plus elastic energy (the part of E that moves) seen at the checks
since that minimum, and ω₀Δt the stiffest contact's. ENERGY_REL = 0.25 means: a
quarter of the moving energy appeared from nowhere. The ½(ω₀Δt)² term covers velocity Verlet,
whose energy error is bounded but oscillates with a relative amplitude ≈ (ω₀Δt)²/4 during
contacts (about 2 % at its default-size steps, 50 % near its stability bound); Gear's is far
smaller. The 10⁻⁹ term covers round-off in E_pot, which can be much larger than the moving
energy. Tracking the running minimum (not the previous check) makes a slow, steady gain add up
until it fires, while bounded fluctuations never do. A genuine blow-up grows geometrically, so
it trips the guard within a few checks; the kernels' overlap and NaN guards usually catch fast
ones first. Undamped contacts with Gear's c0 = 3/20 gain energy slowly and trip it after many
steps; damped contacts never do (docs/reliability.md).

Escape guard — a grain whose centre lies outside the drum (or behind a straight wall) has
escaped. With any ``guard_overlap`` < 1 (the default is 0.5) the overlap guard fires first (the
centre is outside only once the overlap exceeds the radius), but ``guard_overlap`` may be set up
to 2, and a very soft wall lets a grain sink through without any step being violent.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from tmill.engine.simulation import Operation, Simulation
from tmill.engine.triggers import AnyOf, Every
from tmill.errors import SimulationError

#: Steps between guard checks when no frame falls earlier (detection within this many steps).
CHECK_EVERY = 1000
#: Allowed unexplained rise of E − W, as a fraction of the kinetic + elastic energy.
ENERGY_REL = 0.25


def stiffest_omega_dt(sim: Simulation) -> float:
    """ω₀Δt of the stiffest contact's spring, ≈ πΔt/t_c from the shortest contact time (every
    pair of materials and Hertz included; the dashpot's shortening of t_c is negligible for
    this allowance). Not the dt bound: friction or a dashpot may set that."""
    tc = sim.scene.contact_time()
    if not math.isfinite(tc) or tc <= 0.0:
        return 0.0
    return math.pi * sim.scene.dt / tc


def _suggested_dt(sim: Simulation) -> float:
    sc = sim.scene
    _bound, rec = sc.dt_bound()
    return min(0.5 * sc.dt, rec) if math.isfinite(rec) else 0.5 * sc.dt


def _fail(sim: Simulation, row: int, what: str, hint: str = "check the scene") -> None:
    """Raise the blow-up error for the grain in table row ``row`` (named by its id)."""
    grain = int(sim.grains.ids[row]) if 0 <= row < sim.n else row
    sug = _suggested_dt(sim)
    raise SimulationError(
        f"blow-up at step {sim.step} (t = {sim.time:.6g} s), grain {grain}: {what}; "
        f"reduce integrator.dt (try {sug:.3g} s) or {hint}",
        step=sim.step, grain=grain, suggested_dt=sug,
    )


@dataclass
class EnergyGuard:
    """Fails when E − W rises above its running minimum by more than the tolerance (module doc).

    Call it once at creation (it reads the baseline from ``sim``), then as an operation.
    ``rel`` is ENERGY_REL; the Verlet term is added from the scene's ω₀Δt.
    """

    sim: Simulation
    rel: float = ENERGY_REL
    lowest: float = field(init=False)
    lowest_step: int = field(init=False)
    scale: float = field(init=False)
    _ke: np.ndarray = field(init=False, repr=False)
    _changes: int = field(init=False, repr=False)

    def __post_init__(self) -> None:
        self.rel = float(self.rel) + 0.5 * stiffest_omega_dt(self.sim) ** 2
        self._start(self.sim, *self._measure(self.sim))

    def _start(self, sim: Simulation, e: dict[str, float], ke: np.ndarray) -> None:
        self.lowest = e["total"] - sim.wall_work
        self.lowest_step = sim.step
        self.scale = e["kinetic_translational"] + e["kinetic_rotational"] + e["elastic"]
        self._ke = ke
        self._changes = sim.grain_changes

    @staticmethod
    def _measure(sim: Simulation) -> tuple[dict[str, float], np.ndarray]:
        e = sim.energies()
        _x, v = sim.kinematics()
        g = sim.grains
        ke = 0.5 * g.mass * (v[:, 0] ** 2 + v[:, 1] ** 2) + 0.5 * g.inertia * v[:, 2] ** 2
        return e, ke

    def __call__(self, sim: Simulation) -> None:
        e, ke = self._measure(sim)
        if sim.grain_changes != self._changes:
            # Grains broke: fines took their energy away and the pieces' spin shares differ,
            # so the running minimum starts again from the new grains.
            self._start(sim, e, ke)
            return
        grain = int(np.argmax(ke - self._ke)) if ke.size else 0
        self._ke = ke
        moving = e["kinetic_translational"] + e["kinetic_rotational"] + e["elastic"]
        value = e["total"] - sim.wall_work
        if not (math.isfinite(value) and math.isfinite(moving)):
            bad = np.flatnonzero(~np.isfinite(ke))
            _fail(sim, int(bad[0]) if bad.size else grain,
                  "non-finite energy (an overflow in the velocities or overlaps)")
        # The scale is the largest moving energy since the running minimum was set: at a turning
        # point of a bouncing grain E_kin + E_el is ~0 (it sits in E_pot), and a scale taken
        # there alone would make any round-off look like a gain.
        self.scale = max(self.scale, moving)
        tol = self.rel * self.scale + 1e-9 * (abs(e["potential"]) + self.scale) + 1e-30
        gain = value - self.lowest
        if gain > tol:
            _fail(sim, grain,
                  f"energy rose by {gain:.3g} erg without input from the drum since step "
                  f"{self.lowest_step} (kinetic + elastic {moving:.3g} erg, tolerance {tol:.3g})",
                  "check the scene (gear_c0 < 3/16 gains energy in undamped contacts; "
                  "3 γ_T dt must stay well below 1)")
        if value < self.lowest:
            self.lowest = value
            self.lowest_step = sim.step
            self.scale = moving


@dataclass
class EscapeGuard:
    """Fails when a grain's centre is outside the drum or behind a straight wall."""

    def __call__(self, sim: Simulation) -> None:
        x, _v = sim.kinematics()
        sc = sim.scene
        pos = x[:, :2]
        if not np.isfinite(pos).all() or len(pos) == 0:
            return  # the kernels' NaN guard reports that one; no grains (all ground to fines)
        if sc.has_drum:
            big_r = sc.mill.radius
            r = np.hypot(pos[:, 0], pos[:, 1])
            out = r - big_r
            k = int(np.argmax(out))
            if out[k] > 0.0:
                _fail(sim, k, f"escaped the drum (centre {r[k]:.4g} cm from the axis, wall at "
                      f"{big_r:.4g} cm)", "stiffen contact.stiffness")
        for w, wall in enumerate(sc.walls):
            depth = (pos - np.asarray(wall.point)) @ np.asarray(wall.normal)
            k = int(np.argmin(depth))
            if depth[k] < 0.0:
                _fail(sim, k, f"escaped through wall {w} (centre {-depth[k]:.3g} cm behind it)",
                      "stiffen contact.stiffness")


def guard_operations(sim: Simulation, every: int = CHECK_EVERY, frame_every: int | None = None,
                     frame_start: int = 0, frame_stop: int | None = None,
                     energy: bool = True) -> list[Operation]:
    """The guard operations for ``sim``: checks every ``every`` steps and, if ``frame_every`` is
    given, at every frame step (``Every(frame_every, frame_start, frame_stop)``, the runner's
    frame schedule), so they run before a frame at the same step is written.

    Put them before the frame writer in ``sim.operations``.
    """
    triggers: list = [Every(max(1, int(every)), start=sim.step)]
    if frame_every is not None:
        triggers.append(Every(frame_every, start=frame_start, stop=frame_stop))
    trig = AnyOf(tuple(triggers))
    ops = [Operation(trig, EscapeGuard(), "escape-guard")]
    if energy:
        ops.append(Operation(trig, EnergyGuard(sim), "energy-guard"))
    return ops
