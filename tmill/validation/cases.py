"""Small simulated experiments with exact answers: head-on and oblique impacts, the incline,
and a conservative box. Each returns measured numbers; tests and ``tmill accuracy`` compare them
with :mod:`tmill.validation.exact`. cgs units.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np

from tmill.scene import SECTIONS, ContactSection, Scene, load_scene, masses
from tmill.scene.model import section_from
from tmill.schema import validate_section
from tmill.validation.exact import HeadOn

if TYPE_CHECKING:  # imports Taichi; the cases import it only when they run
    from tmill.engine.simulation import Simulation

_NO_RUN = {"settle_time": 0.0, "spinup_time": 0.0, "measure_time": 0.0}


def contact_section(contact: dict) -> ContactSection:
    """The typed ``[contact]`` section of a case's contact overrides (defaults filled in)."""
    return section_from("contact", validate_section(SECTIONS["contact"], contact, "contact"))


def _scene(grains: dict[str, Any], dt: float, scheme: str, c0: float, contact: dict[str, Any],
           walls: list[dict] | None = None, g: float = 0.0, engine: dict | None = None,
           integrator: dict | None = None) -> Scene:
    """A scene of explicit grains without a drum or a schedule (every phase 0 s), a frame each
    step; ``g`` cm/s²."""
    data: dict[str, Any] = {
        "name": "validation",
        "grains": grains,
        "contact": contact,
        "gravity": {"g": g},
        "integrator": {"scheme": scheme, "dt": dt, "gear_c0": c0, **(integrator or {})},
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
            contact: dict[str, Any] | None = None,
            integrator: dict[str, Any] | None = None,
            engine: dict[str, Any] | None = None) -> HeadOnResult:
    """Two discs approach head-on at relative speed ``v0``; the centre of mass rests.

    The contact starts between steps (the gap is not a multiple of v0·dt); its end is found by
    linear interpolation of the overlap (of the force, when clamped) between steps, and the
    restitution is read ``after`` × t_c after separation, when the higher Gear orders have relaxed.
    """
    from tmill.engine.simulation import Simulation

    contact = {"clamp_normal": clamp, "mu": 0.0, **(contact or {})}
    c = contact_section(contact)
    r1, r2 = radii
    m, _ = masses(np.array([r1, r2]), density, "disc")
    meff = m[0] * m[1] / (m[0] + m[1])
    exact = HeadOn(c.stiffness, c.gamma_n, meff, v0)
    tc = exact.contact_time(clamp)
    dt = dt if dt is not None else exact.contact_time() / steps_per_contact
    gap = 3.37 * v0 * dt
    v1, v2 = v0 * m[1] / m.sum(), -v0 * m[0] / m.sum()
    sc = _scene({"positions": [[-r1 - 0.5 * gap, 0.0], [r2 + 0.5 * gap, 0.0]], "radii": [r1, r2],
                 "velocities": [[v1, 0.0], [v2, 0.0]], "density": density},
                dt, scheme, c0, contact, integrator=integrator, engine=engine)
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
        signal.append(c.stiffness * xi - meff * c.gamma_n * (-vn) if clamp else xi)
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
            clamp: bool = True, contact: dict[str, Any] | None = None,
            integrator: dict[str, Any] | None = None) -> ObliqueResult:
    """An impact with normal speed ``g_n`` and tangential surface speed ``g_t`` (cm/s).

    ``wall=True``: one disc on the flat wall y = 0; otherwise two equal discs meeting along x.
    """
    from tmill.engine.simulation import Simulation

    contact = {"clamp_normal": clamp, **(contact or {})}
    m, inertia = masses(np.array([radius]), 2.5, "disc")
    meff = float(m[0]) if wall else 0.5 * float(m[0])
    c = contact_section(contact)
    probe = HeadOn(c.stiffness, c.gamma_n, meff, g_n)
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
    sc = _scene(grains, dt, scheme, c0, contact, walls, integrator=integrator)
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


def _velocities_after_transient(sim: Simulation, duration: float,
                                dt: float) -> tuple[np.ndarray, np.ndarray, float]:
    """Run ``duration`` s; return the velocities (N, 3) at 1/4 and at the end of it, and the
    time between them (s). The first quarter is well past the ~1/(3γ_T) start-up transient."""
    n1 = int(0.25 * duration / dt)
    n2 = int(duration / dt)
    sim.run(steps=n1)
    _x, v1 = sim.kinematics()
    sim.run(steps=n2 - n1)
    _x, v2 = sim.kinematics()
    sim.close()
    return v1, v2, (n2 - n1) * dt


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
    v1, v2, span = _velocities_after_transient(Simulation(sc), duration, dt)
    acc = float((v2[0, :2] - v1[0, :2]) @ down) / span
    spin = abs(float(v2[0, 2] - v1[0, 2])) / span
    # Contact point at −R n: its velocity is v + ω ẑ × (−R n); slip along the slope.
    t_vec = np.array([-nrm[1], nrm[0]])
    slip = float(v2[0, :2] @ t_vec - radius * v2[0, 2])
    return InclineResult(acc, spin, abs(slip))


# ----------------------------------------------------------------------------------------------
# Many impacts in one scene (tmill accuracy): one compiled kernel per (scheme, dt, clamp)
# ----------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class Impact:
    """One impact of a multi-impact scene (cgs).

    ``kind`` "pair": disc a (radius ``r_a``) meets disc b (``r_b``) moving along x; "wall": disc a
    falls onto the flat wall y = 0. ``g_n`` approach speed and ``g_t`` tangential surface speed at
    touch (cm/s), both positive; ``phase`` ∈ [0, 1) is where inside a step the contact starts.
    """

    kind: str
    r_a: float
    r_b: float = 0.0
    g_n: float = 10.0
    g_t: float = 0.0
    phase: float = 0.37


@dataclass
class ImpactResult:
    """Measured outcome of one :class:`Impact`: e_n, ε_t = g_t'/g_t (NaN for g_t = 0), contact
    time (s), maximal overlap (cm), Δω of disc a (rad/s) and the pair's effective mass (g)."""

    impact: Impact
    meff: float
    restitution_n: float
    restitution_t: float
    contact_time: float
    max_overlap: float
    spin_change: float


def _parabola_max(y0: float, y1: float, y2: float) -> float:
    """Vertex value of the parabola through three equally spaced samples, y1 the largest."""
    den = 2 * y1 - y0 - y2
    return y1 + 0.125 * (y0 - y2) ** 2 / den if den > 0 else y1


def _quadratic_root(s0: float, s1: float, s2: float) -> float:
    """Where the parabola through (0, s0), (1, s1), (2, s2) crosses zero between 0 and 1 (s0 > 0
    ≥ s1); falls back to linear interpolation when the parabola does not cross there."""
    a = 0.5 * (s2 - 2 * s1 + s0)
    b = s1 - s0 - a
    lin = s0 / (s0 - s1) if s0 != s1 else 0.5
    if abs(a) < 1e-14 * (abs(s0) + abs(s1)):
        return lin
    disc = b * b - 4 * a * s0
    if disc < 0:
        return lin
    roots = [(-b - math.sqrt(disc)) / (2 * a), (-b + math.sqrt(disc)) / (2 * a)]
    inside = [r for r in roots if -1e-9 <= r <= 1 + 1e-9]
    return min(inside, key=lambda r: abs(r - lin)) if inside else lin


@dataclass
class _Layout:
    """The discs of a multi-impact scene at t = 0: positions (cm), velocities (cm/s), radii
    (cm); per impact the index of disc a and of disc b (−1: the wall), m_eff (g), the head-on
    contact time (s) and the time of touch (s)."""

    pos: list[list[float]] = field(default_factory=list)
    vel: list[list[float]] = field(default_factory=list)
    rad: list[float] = field(default_factory=list)
    idx_a: list[int] = field(default_factory=list)
    idx_b: list[int] = field(default_factory=list)
    meffs: list[float] = field(default_factory=list)
    tcs: list[float] = field(default_factory=list)
    t_touch: list[float] = field(default_factory=list)

    def add_wall(self, it: Impact, tt: float, x0: float, density: float) -> float:
        """Disc a touching the wall y = 0 at x = ``x0`` at time ``tt``; returns m_eff."""
        m = masses(np.array([it.r_a]), density, "disc")[0][0]
        # At touch: centre (x0, R), velocity (−g_t, −g_n): the engine's g_t = −v_x − Rω = g_t.
        v = np.array([-it.g_t, -it.g_n])
        p = np.array([x0, it.r_a]) - v * tt
        self.idx_a.append(len(self.rad))
        self.idx_b.append(-1)
        self.pos.append(p.tolist())
        self.vel.append(v.tolist())
        self.rad.append(it.r_a)
        return float(m)

    def add_pair(self, it: Impact, tt: float, y0: float, density: float) -> float:
        """Discs a and b touching at (0, ``y0``) at time ``tt``, a on the left; returns m_eff."""
        ma, mb = masses(np.array([it.r_a, it.r_b]), density, "disc")[0]
        # Relative velocity of a to b at touch: +g_n along x (approach), −g_t along y so that
        # (v_a − v_b)·t = g_t with t = (0, −1) for the normal n = −x̂.
        w = np.array([it.g_n, -it.g_t])
        va, vb = w * mb / (ma + mb), -w * ma / (ma + mb)
        pa = np.array([-it.r_a, y0]) - va * tt
        pb = np.array([it.r_b, y0]) - vb * tt
        self.idx_a.append(len(self.rad))
        self.idx_b.append(len(self.rad) + 1)
        self.pos += [pa.tolist(), pb.tolist()]
        self.vel += [va.tolist(), vb.tolist()]
        self.rad += [it.r_a, it.r_b]
        return float(ma * mb / (ma + mb))


def _layout(items: list[Impact], dt: float, density: float, stiffness: float,
            gamma_n: float, durations: list[float] | None = None) -> _Layout:
    """Every impact touching at t = (3 + phase) dt: pairs 2 cm apart (above the wall discs if
    any), wall discs 3 cm apart along the wall."""
    lay = _Layout()
    walls_needed = any(it.kind == "wall" for it in items)
    n_wall = 0
    n_pair = 0
    for it in items:
        tt = (3.0 + it.phase) * dt
        if it.kind == "wall":
            meff = lay.add_wall(it, tt, 3.0 * n_wall, density)
            n_wall += 1
        elif it.kind == "pair":
            meff = lay.add_pair(it, tt, (5.0 if walls_needed else 0.0) + 2.0 * n_pair, density)
            n_pair += 1
        else:
            raise ValueError(f"unknown impact kind {it.kind!r}")
        lay.meffs.append(meff)
        lay.tcs.append(durations[len(lay.tcs)] if durations else
                       HeadOn(stiffness, gamma_n, meff, it.g_n).contact_time())
        lay.t_touch.append(tt)
    return lay


@dataclass(frozen=True)
class _Histories:
    """Per step (S,) and impact (K,): the contact signal (overlap, or F_N in dyn when clamped),
    the overlap ξ (cm) and the vector d = r_a − r_b (or r_a − wall foot) in cm, (S, K, 2)."""

    signal: np.ndarray
    overlap: np.ndarray
    d: np.ndarray


def _record(sim: Simulation, items: list[Impact], lay: _Layout, n_total: int, clamp: bool,
            stiffness: float, gamma_n: float) -> _Histories:
    """Step ``sim`` ``n_total`` times, sampling every impact after each step."""
    ia = np.array(lay.idx_a)
    ib = np.array(lay.idx_b)
    pair = ib >= 0
    ibp = np.where(pair, ib, 0)
    meff_a = np.array(lay.meffs)
    ra = np.array([it.r_a for it in items])
    rb = np.array([it.r_b if it.kind == "pair" else 0.0 for it in items])
    sig_hist = np.empty((n_total, len(items)))
    xi_hist = np.empty((n_total, len(items)))
    d_hist = np.empty((n_total, len(items), 2))
    for k in range(n_total):
        sim.run(steps=1)
        x, v = sim.kinematics()
        d = x[ia, :2] - np.where(pair[:, None], x[ibp, :2], 0.0)
        dist = np.hypot(d[:, 0], d[:, 1])
        nrm = np.where(pair[:, None], d / dist[:, None], np.array([[0.0, 1.0]]))
        xi = np.where(pair, ra + rb - dist, ra - x[ia, 1])
        dv = v[ia, :2] - np.where(pair[:, None], v[ibp, :2], 0.0)
        vn = np.sum(dv * nrm, axis=1)
        xi_hist[k] = xi
        d_hist[k] = d
        sig_hist[k] = stiffness * xi - meff_a * gamma_n * vn if clamp else xi
    return _Histories(sig_hist, xi_hist, d_hist)


def _release(ov: np.ndarray, sig: np.ndarray, d: np.ndarray, t: np.ndarray,
             dt: float) -> tuple[float, float, np.ndarray]:
    """From one impact's histories (S,), (S,), (S, 2) at times ``t`` (S,): the maximal overlap
    (cm), the time of release (s, NaN if the contact never ended) and d at release (cm)."""
    n_total = len(ov)
    km = int(np.argmax(ov))
    xmax = _parabola_max(ov[km - 1], ov[km], ov[km + 1]) if 0 < km < n_total - 1 else ov[km]
    ends = np.flatnonzero((sig[km:-2] > 0) & (sig[km + 1:-1] <= 0))
    if not ends.size:
        return xmax, float("nan"), d[-1]
    e = km + int(ends[0])
    frac = _quadratic_root(sig[e], sig[e + 1], sig[e + 2])
    # The normal at release: a pair with tangential speed keeps turning in free flight, and
    # projecting the final velocities on a later normal would mix g_n into g_t.
    return xmax, t[e] + dt * frac, d[e] + frac * (d[e + 1] - d[e])


def _restitution(it: Impact, a: int, b: int, v: np.ndarray,
                 d_end: np.ndarray) -> tuple[float, float]:
    """(e_n, ε_t) of impact ``it`` of disc a (and b ≥ 0, else the wall) from the final
    velocities ``v`` (N, 3) and d at release (cm)."""
    if b >= 0:
        nrm = d_end / np.hypot(*d_end)
        tang = np.array([-nrm[1], nrm[0]])
        dv = v[a, :2] - v[b, :2]
        gt_after = float(dv @ tang - (it.r_a * v[a, 2] + it.r_b * v[b, 2]))
        en = float(dv @ nrm) / it.g_n
    else:
        gt_after = float(-v[a, 0] - it.r_a * v[a, 2])
        en = float(v[a, 1]) / it.g_n
    return en, gt_after / it.g_t if it.g_t != 0.0 else float("nan")


def impacts(items: list[Impact], dt: float, scheme: str = "gear5", c0: float = 0.15,
            clamp: bool = False, contact: dict[str, Any] | None = None, density: float = 2.5,
            after_steps: int = 60, durations: list[float] | None = None) -> list[ImpactResult]:
    """Run all ``items`` at once in one scene (no gravity) and measure each impact; ``dt`` s.

    Every disc is placed so that, moving freely, it touches its partner (or the wall) exactly at
    t = (3 + phase) dt with the contact normal along x (pairs) or y (wall) and the prescribed
    relative velocity, so the impact geometry does not depend on dt. Pairs sit 2 cm apart and
    wall discs 3 cm apart, far beyond any reach. The run ends ``after_steps`` steps (at least one
    longest contact time) after the last contact ended, when Gear's higher orders have relaxed
    (docs/model.md). The contact time is read from a quadratic through the samples around the
    sign change of the overlap (of F_N when clamped), the maximal overlap from a parabola.
    ``durations``: each impact's contact time (s) for the run's length, where it is not the
    linear law's (Hertz).
    """
    from tmill.engine.simulation import Simulation

    contact = {"clamp_normal": clamp, **(contact or {})}
    c = contact_section(contact)
    stiffness, gamma_n = c.stiffness, c.gamma_n
    lay = _layout(items, dt, density, stiffness, gamma_n, durations)
    walls = [{"point": [0.0, 0.0], "normal": [0.0, 1.0]}] if any(
        it.kind == "wall" for it in items) else None
    sc = _scene({"positions": lay.pos, "radii": lay.rad, "velocities": lay.vel,
                 "density": density}, dt, scheme, c0, contact, walls)
    sim = Simulation(sc)
    tcs = lay.tcs
    n_total = int((max(lay.t_touch) + 1.2 * max(tcs)) / dt) + max(after_steps,
                                                                  int(max(tcs) / dt)) + 2
    hist = _record(sim, items, lay, n_total, clamp, stiffness, gamma_n)
    _x, v = sim.kinematics()
    sim.close()
    t = dt * (1 + np.arange(n_total))
    out = []
    for q, it in enumerate(items):
        xmax, t_end, d_end = _release(hist.overlap[:, q], hist.signal[:, q], hist.d[:, q], t, dt)
        a = lay.idx_a[q]
        en, et = _restitution(it, a, lay.idx_b[q], v, d_end)
        out.append(ImpactResult(it, float(lay.meffs[q]), en, et, t_end - lay.t_touch[q],
                                float(xmax), float(v[a, 2])))
    return out


@dataclass
class InclinePairResult:
    """Disc rolling (``roll``) and disc sliding (``slide``) on two inclines of one scene."""

    roll: InclineResult
    slide: InclineResult


def inclines(theta_roll: float = 10.0, theta_slide: float = 30.0, mu: float = 0.1,
             radius: float = 0.1, g: float = 981.0, duration: float = 0.02, dt: float = 2e-6,
             scheme: str = "gear5", c0: float = 0.15) -> InclinePairResult:
    """Both incline regimes in one scene: tan θ_roll < 3μ < tan θ_slide (θ in degrees).

    Two walls, each with its disc released from rest at the equilibrium overlap; the second wall
    and disc are placed ~5 cm away along the direction that keeps each disc on the inner side of
    the other disc's wall, so neither disc ever touches the other wall.
    """
    from tmill.engine.simulation import Simulation

    if not math.tan(math.radians(theta_roll)) < 3 * mu < math.tan(math.radians(theta_slide)):
        raise ValueError("need tan θ_roll < 3μ < tan θ_slide")
    m, _ = masses(np.array([radius]), 2.5, "disc")
    walls, pos, frames = [], [], []
    ths = [math.radians(theta_roll), math.radians(theta_slide)]
    nr = [np.array([-math.sin(th), math.cos(th)]) for th in ths]
    # Foot of the second wall: along n_roll − n_slide, where it is above wall 1 and wall 1's disc
    # is above wall 2, both by ≥ 5 cm.
    u = nr[0] - nr[1]
    s = 5.0 / float(u @ nr[0])
    feet = [np.zeros(2), s * u]
    for th, nrm, foot in zip(ths, nr, feet, strict=True):
        xi_eq = float(m[0]) * g * math.cos(th) / 8e6
        pos.append((foot + (radius - xi_eq) * nrm).tolist())
        walls.append({"point": foot.tolist(), "normal": nrm.tolist()})
        frames.append((nrm, np.array([-math.cos(th), -math.sin(th)])))
    sc = _scene({"positions": pos, "radii": [radius, radius], "allow_overlap": True},
                dt, scheme, c0, {"mu": mu}, walls, g=g, engine={"steps_per_call": 5000})
    v1, v2, span = _velocities_after_transient(Simulation(sc), duration, dt)
    res = []
    for q, (nrm, down) in enumerate(frames):
        acc = float((v2[q, :2] - v1[q, :2]) @ down) / span
        spin = abs(float(v2[q, 2] - v1[q, 2])) / span
        t_vec = np.array([-nrm[1], nrm[0]])
        slip = float(v2[q, :2] @ t_vec - radius * v2[q, 2])
        res.append(InclineResult(acc, spin, abs(slip)))
    return InclinePairResult(res[0], res[1])


BOX = [{"point": [-1.0, 0.0], "normal": [1.0, 0.0]}, {"point": [1.0, 0.0], "normal": [-1.0, 0.0]},
       {"point": [0.0, -1.0], "normal": [0.0, 1.0]}, {"point": [0.0, 1.0], "normal": [0.0, -1.0]}]


@dataclass
class DriftResult:
    """Energy of a conservative gas: ``energy`` (S,) erg sampled at ``steps`` (S,); ``drift``
    the least-squares slope of (E − E₀)/E₀ per 10⁵ steps; ``max_error`` max |E − E₀|/E₀."""

    steps: np.ndarray
    energy: np.ndarray
    drift: float
    max_error: float


def conservative_gas(dt: float, scheme: str = "gear5", c0: float = 0.15, n: int = 40,
                     steps: int = 100_000, samples: int = 50,
                     radius: tuple[float, float] = (0.05, 0.11),
                     speed: float = 10.0, seed: int = 5) -> DriftResult:
    """``n`` discs in a 2 cm box, μ = 0, no damping (energy is conserved exactly by the law):
    total energy (kinetic + elastic) sampled ``samples`` times over ``steps`` steps."""
    from tmill.engine.simulation import Simulation

    ins = load_scene({"grains": {"count": n, "radius": list(radius), "seed": seed,
                                 "region": [-1, -1, 1, 1]}})
    vel = np.random.default_rng(seed).normal(0.0, speed, (n, 2))
    data = {"name": "conservative-gas",
            "grains": {"positions": ins.position.tolist(), "radii": ins.radius.tolist(),
                       "velocities": vel.tolist()},
            "contact": {"gamma_n": 0.0, "gamma_t": 0.0, "mu": 0.0}, "gravity": {"g": 0.0},
            "walls": BOX, "integrator": {"dt": dt, "scheme": scheme, "gear_c0": c0},
            "run": {**_NO_RUN, "frame_interval": dt}, "engine": {"steps_per_call": 5000}}
    sim = Simulation(load_scene(data))
    at = np.linspace(0, steps, samples + 1).astype(int)
    e = [sim.energies()["total"]]
    for a, b in zip(at[:-1], at[1:], strict=True):
        sim.run(steps=int(b - a))
        e.append(sim.energies()["total"])
    sim.close()
    energy = np.array(e)
    rel = (energy - energy[0]) / energy[0]
    slope = float(np.polyfit(at.astype(float), rel, 1)[0]) * 1e5
    return DriftResult(at, energy, slope, float(np.abs(rel).max()))
