"""Small simulated experiments with exact answers: head-on and oblique impacts, the incline,
and a conservative box. Each returns measured numbers; tests and ``tmill accuracy`` compare them
with :mod:`tmill.validation.exact`. cgs units.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from tmill.scene import SECTIONS, load_scene, masses
from tmill.schema import validate_section
from tmill.validation.exact import HeadOn

_NO_RUN = {"settle_time": 0.0, "spinup_time": 0.0, "measure_time": 0.0}


def _scene(grains: dict[str, Any], dt: float, scheme: str, c0: float, contact: dict[str, Any],
           walls: list[dict] | None = None, g: float = 0.0, engine: dict | None = None):
    data: dict[str, Any] = {
        "name": "validation",
        "grains": grains,
        "contact": contact,
        "gravity": {"g": g},
        "integrator": {"scheme": scheme, "dt": dt, "gear_c0": c0},
        "run": {**_NO_RUN, "frame_interval": dt},
        "engine": {"steps_per_call": 1, **(engine or {})},
    }
    if walls:
        data["walls"] = walls
    return load_scene(data)


@dataclass
class HeadOnResult:
    exact: HeadOn
    restitution: float
    contact_time: float
    max_overlap: float
    momentum_error: float  # |Σ m v| / (m_eff v0)
    steps: int


def head_on(radii: tuple[float, float] = (0.05, 0.05), v0: float = 10.0, dt: float | None = None,
            steps_per_contact: float = 50.0, scheme: str = "gear5", c0: float = 0.15,
            clamp: bool = False, density: float = 2.5, after: float = 0.5,
            contact: dict[str, Any] | None = None) -> HeadOnResult:
    """Two discs approach head-on at relative speed ``v0``; the centre of mass rests.

    The contact starts between steps (the gap is not a multiple of v0·dt); its end is found by
    linear interpolation of the overlap (of the force, when clamped) between steps, and the
    restitution is read ``after`` × t_c after separation, when the higher Gear orders have relaxed.
    """
    from tmill.engine.simulation import Simulation

    contact = {"clamp_normal": clamp, "mu": 0.0, **(contact or {})}
    c = validate_section(SECTIONS["contact"], contact, "contact")
    r1, r2 = radii
    m, _ = masses(np.array([r1, r2]), density, "disc")
    meff = m[0] * m[1] / (m[0] + m[1])
    exact = HeadOn(c["stiffness"], c["gamma_n"], meff, v0)
    tc = exact.contact_time(clamp)
    dt = dt if dt is not None else exact.contact_time() / steps_per_contact
    gap = 3.37 * v0 * dt
    v1, v2 = v0 * m[1] / m.sum(), -v0 * m[0] / m.sum()
    sc = _scene({"positions": [[-r1 - 0.5 * gap, 0.0], [r2 + 0.5 * gap, 0.0]], "radii": [r1, r2],
                 "velocities": [[v1, 0.0], [v2, 0.0]], "density": density},
                dt, scheme, c0, contact)
    sim = Simulation(sc)
    t_touch = gap / v0
    n_total = int((t_touch + tc * (2.0 + after)) / dt) + 2
    overlaps, signal = [], []
    for _ in range(n_total):
        sim.run(steps=1)
        x, v = sim.kinematics()
        xi = r1 + r2 - (x[1, 0] - x[0, 0])
        vn = v[0, 0] - v[1, 0]  # (v_i − v_j)·n with n from 2 to 1 = −x̂ … sign folded below
        overlaps.append(xi)
        # Force expression Yξ − m_eff γ_N v_n with v_n = −dξ/dt: approaching means v_n < 0.
        signal.append(c["stiffness"] * xi - meff * c["gamma_n"] * (-vn) if clamp else xi)
    ov = np.array(overlaps)
    sig = np.array(signal)
    t = dt * (1 + np.arange(n_total))
    k_max = int(np.argmax(ov))
    y0, y1, y2 = ov[k_max - 1], ov[k_max], ov[k_max + 1]
    max_overlap = y1 + 0.125 * (y0 - y2) ** 2 / (2 * y1 - y0 - y2)  # vertex of the parabola
    ends = np.flatnonzero((sig[k_max:-1] > 0) & (sig[k_max + 1:] <= 0))
    k = k_max + int(ends[0])
    t_end = t[k] + dt * sig[k] / (sig[k] - sig[k + 1])
    x, v = sim.kinematics()
    p = m[0] * v[0, :2] + m[1] * v[1, :2]
    sim.close()
    return HeadOnResult(exact, (v[1, 0] - v[0, 0]) / v0, t_end - t_touch, float(max_overlap),
                        float(np.hypot(*p)) / (meff * v0), n_total)


@dataclass
class ObliqueResult:
    g_n: float
    g_t: float
    restitution_n: float
    restitution_t: float  # ε_t = g_t' / g_t
    spin_change: float  # Δω of the (first) disc, rad/s


def oblique(g_n: float, g_t: float, wall: bool, radius: float = 0.08, dt: float | None = None,
            steps_per_contact: float = 50.0, scheme: str = "gear5", c0: float = 0.15,
            clamp: bool = True, contact: dict[str, Any] | None = None) -> ObliqueResult:
    """An impact with normal speed ``g_n`` and tangential surface speed ``g_t`` (cm/s).

    ``wall=True``: one disc on the flat wall y = 0; otherwise two equal discs meeting along x.
    """
    from tmill.engine.simulation import Simulation

    contact = {"clamp_normal": clamp, **(contact or {})}
    m, inertia = masses(np.array([radius]), 2.5, "disc")
    meff = float(m[0]) if wall else 0.5 * float(m[0])
    probe = HeadOn(8e6 if "stiffness" not in contact else contact["stiffness"],
                   contact.get("gamma_n", 800.0), meff, g_n)
    dt = dt if dt is not None else probe.contact_time() / steps_per_contact
    gap = 3.37 * g_n * dt
    if wall:
        grains = {"positions": [[0.0, radius + gap]], "radii": [radius],
                  "velocities": [[g_t, -g_n]]}
        walls = [{"point": [0.0, 0.0], "normal": [0.0, 1.0]}]
    else:
        grains = {"positions": [[-radius - 0.5 * gap, 0.0], [radius + 0.5 * gap, 0.0]],
                  "radii": [radius, radius],
                  "velocities": [[0.5 * g_n, -0.5 * g_t], [-0.5 * g_n, 0.5 * g_t]]}
        walls = None
    sc = _scene(grains, dt, scheme, c0, contact, walls)
    sim = Simulation(sc)
    n_steps = int((gap / g_n + 3.0 * probe.contact_time()) / dt) + 2
    sim.run(steps=n_steps)
    x, v = sim.kinematics()
    sim.close()
    if wall:
        # Contact point at the bottom: its velocity is v + ω ẑ × (−R ŷ) = v + ωR x̂.
        gt_after = v[0, 0] + v[0, 2] * radius
        en = v[0, 1] / g_n
        return ObliqueResult(g_n, g_t, en, gt_after / g_t, v[0, 2])
    # Grain 0 is i, grain 1 is j: n = (r_0 − r_1)/|·| starts as −x̂, so t = (0, −1) and the
    # initial (v_0 − v_1)·t is +g_t.
    d = x[0, :2] - x[1, :2]
    nrm = d / np.hypot(*d)
    tang = np.array([-nrm[1], nrm[0]])
    dv = v[0, :2] - v[1, :2]
    gt_after = float(dv @ tang - radius * (v[0, 2] + v[1, 2]))
    en = float(dv @ nrm) / g_n
    return ObliqueResult(g_n, g_t, en, gt_after / g_t, v[0, 2])


@dataclass
class InclineResult:
    acceleration: float  # down-slope acceleration of the centre, cm/s²
    spin_acceleration: float  # |dω/dt|, rad/s²
    slip_speed: float  # |g_t| at the end, cm/s


def incline(theta_deg: float, mu: float, radius: float = 0.1, g: float = 981.0,
            duration: float = 0.02, dt: float = 2e-6, scheme: str = "gear5",
            c0: float = 0.15) -> InclineResult:
    """A disc released from rest (at its equilibrium overlap) on a wall inclined by θ."""
    from tmill.engine.simulation import Simulation

    th = math.radians(theta_deg)
    nrm = np.array([-math.sin(th), math.cos(th)])
    down = np.array([-math.cos(th), -math.sin(th)])
    m, _ = masses(np.array([radius]), 2.5, "disc")
    xi_eq = float(m[0]) * g * math.cos(th) / 8e6
    pos = (radius - xi_eq) * nrm
    sc = _scene({"positions": [pos.tolist()], "radii": [radius], "allow_overlap": True},
                dt, scheme, c0, {"mu": mu}, [{"point": [0.0, 0.0], "normal": nrm.tolist()}], g=g,
                engine={"steps_per_call": 1000})
    sim = Simulation(sc)
    n1 = int(0.25 * duration / dt)  # well past the ~1/(3γ_T) transient
    n2 = int(duration / dt)
    sim.run(steps=n1)
    _x, v1 = sim.kinematics()
    sim.run(steps=n2 - n1)
    _x, v2 = sim.kinematics()
    sim.close()
    span = (n2 - n1) * dt
    acc = float((v2[0, :2] - v1[0, :2]) @ down) / span
    spin = abs(float(v2[0, 2] - v1[0, 2])) / span
    # Contact point at −R n: its velocity is v + ω ẑ × (−R n); slip along the slope.
    t_vec = np.array([-nrm[1], nrm[0]])
    slip = float(v2[0, :2] @ t_vec - radius * v2[0, 2])
    return InclineResult(acc, spin, abs(slip))
