"""Small simulated experiments for the history laws (and the paper's law beside them): a disc
squeezed between two walls under gravity, a disc on an incline, impacts under a law with a
tangential spring. Each returns measured numbers that tests and ``tmill accuracy`` compare with
:mod:`tmill.validation.history_exact` and :mod:`tmill.validation.history_reference`. cgs units.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from tmill.scene import masses
from tmill.validation.cases import (
    Impact,
    ImpactResult,
    _scene,
    _velocities_after_transient,
    contact_section,
    impacts,
)
from tmill.validation.exact import HeadOn
from tmill.validation.history_exact import hertz_contact_time
from tmill.validation.history_reference import HistoryLaw


@dataclass
class SqueezeResult:
    """The squeezed discs' trajectories, one column per disc: times ``t`` (S,) s, height
    changes ``y`` (S, K) cm, vertical velocities ``v`` (S, K) cm/s, spins ``omega`` (S, K)
    rad/s; per disc its mass (K,) g and the normal force on each wall (K,) dyn."""

    t: np.ndarray
    y: np.ndarray
    v: np.ndarray
    omega: np.ndarray
    mass: np.ndarray
    normal: np.ndarray


def squeeze(contact: dict[str, Any], overlaps: tuple[float, ...], gap: float = 0.1,
            g: float = 981.0, duration: float = 0.01, dt: float = 2e-6, samples: int = 200,
            scheme: str = "gear5", c0: float = 0.15,
            integrator: dict[str, Any] | None = None) -> SqueezeResult:
    """Discs at rest between two vertical walls x = ±``gap`` (cm), 1 cm apart along them,
    disc k of radius gap + δ_k overlapping each wall by δ_k = ``overlaps[k]`` (cm), so that each
    wall pushes it with N = Y δ_k (Hooke's law: ``contact`` must be a Hooke law); gravity ``g``
    (cm/s²) pulls them along the walls. Sampled ``samples`` times over ``duration`` s;
    ``integrator``: further ``[integrator]`` keys."""
    from tmill.engine.simulation import Simulation

    walls = [{"point": [-gap, 0.0], "normal": [1.0, 0.0]},
             {"point": [gap, 0.0], "normal": [-1.0, 0.0]}]
    radii = gap + np.asarray(overlaps, dtype=np.float64)
    m = masses(radii, 2.5, "disc")[0]
    every = max(1, int(round(duration / dt / samples)))
    start = [[0.0, float(k)] for k in range(len(radii))]
    sc = _scene({"positions": start, "radii": radii.tolist(), "allow_overlap": True},
                dt, scheme, c0, contact, walls, g=g, engine={"steps_per_call": every},
                integrator=integrator)
    sim = Simulation(sc)
    rows = [np.zeros((len(radii), 3))]
    for _ in range(samples):
        sim.run(steps=every)
        x, vel = sim.kinematics()
        rows.append(np.stack([x[:, 1] - np.arange(len(radii)), vel[:, 1], vel[:, 2]], axis=1))
    sim.close()
    h = np.array(rows)
    normal = contact_section(contact).stiffness * np.asarray(overlaps, dtype=np.float64)
    return SqueezeResult(every * dt * np.arange(samples + 1), h[:, :, 0], h[:, :, 1],
                         h[:, :, 2], m, normal)


@dataclass
class InclineMotion:
    """A disc on an incline after its start-up transient: down-slope acceleration of the centre
    (cm/s²), and at the end the contact point's slip speed g_t = v − R ω and the centre's speed
    v (cm/s, + down the slope)."""

    acceleration: float
    slip: float
    speed: float


def incline(contact: dict[str, Any], theta_deg: float, radius: float = 0.1, g: float = 981.0,
            duration: float = 0.02, dt: float = 2e-6, scheme: str = "gear5",
            c0: float = 0.15) -> InclineMotion:
    """A disc of ``radius`` (cm) released from rest at the equilibrium overlap of a Hooke
    law, m g cos θ/Y, on a wall inclined by θ = ``theta_deg`` (degrees), under the law
    ``contact``; g in cm/s², measured as :func:`tmill.validation.cases.incline`."""
    from tmill.engine.simulation import Simulation

    th = math.radians(theta_deg)
    nrm = np.array([-math.sin(th), math.cos(th)])
    down = np.array([-math.cos(th), -math.sin(th)])  # = t, the wall's tangent
    m = float(masses(np.array([radius]), 2.5, "disc")[0][0])
    xi_eq = m * g * math.cos(th) / contact_section(contact).stiffness
    sc = _scene({"positions": [((radius - xi_eq) * nrm).tolist()], "radii": [radius],
                 "allow_overlap": True}, dt, scheme, c0, contact,
                [{"point": [0.0, 0.0], "normal": nrm.tolist()}], g=g,
                engine={"steps_per_call": 1000})
    v1, v2, span = _velocities_after_transient(Simulation(sc), duration, dt)
    acc = float((v2[0, :2] - v1[0, :2]) @ down) / span
    speed = float(v2[0, :2] @ down)
    return InclineMotion(acc, speed - radius * float(v2[0, 2]), speed)


def law_of(contact: dict[str, Any], clamp: bool) -> HistoryLaw:
    """The reference's :class:`HistoryLaw` of a case's ``[contact]`` overrides."""
    c = contact_section({**contact, "clamp_normal": clamp})
    return HistoryLaw(c.stiffness, c.kt, c.gamma_n, c.gamma_t, c.mu, hertz=c.hertz,
                      clamp=clamp)


def history_impacts(items: list[Impact], dt: float, contact: dict[str, Any], clamp: bool,
                    scheme: str = "gear5", c0: float = 0.15) -> list[ImpactResult]:
    """:func:`tmill.validation.cases.impacts` under a history law: the same scene of many
    impacts, run for each impact's own contact time (Hertz's is not the linear law's; its
    elastic one at the impact speed sizes the run)."""
    law = law_of(contact, clamp)
    durations = []
    for it in items:
        m = masses(np.array([it.r_a, it.r_b or it.r_a]), 2.5, "disc")[0]
        meff = m[0] if it.kind == "wall" else m[0] * m[1] / (m[0] + m[1])
        reff = it.r_a if it.kind == "wall" else it.r_a * it.r_b / (it.r_a + it.r_b)
        durations.append(hertz_contact_time(law.stiffness, meff, reff, it.g_n) if law.hertz
                         else HeadOn(law.stiffness, law.gamma_n, meff, it.g_n).contact_time())
    return impacts(items, dt, scheme, c0, clamp=clamp, contact=contact,
                   after_steps=int(1.5 * max(durations) / dt) + 60, durations=durations)
