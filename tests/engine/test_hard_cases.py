"""Numerical stability on hard cases.

"Stable" means, in every test: no NaN; every overlap below a stated bound (a fraction of the
smaller radius, well below the engine's guard, 0.5 by default); no grain outside the drum; the
mechanical energy never exceeds what it started with plus the work the drum did (W, erg), up to the
integration error; and, where the scene should come to rest, it does. Scenes are small so the
whole file runs in about a minute.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from tmill.engine.simulation import Simulation
from tmill.errors import SceneError
from tmill.neighbours_np import pairs_within
from tmill.scene import STABILITY_LIMIT, load_scene
from tmill.scene.timescales import DECAY_LIMIT
from tmill.validation.cases import Impact, impacts
from tmill.validation.exact import HeadOn

NO_PHASES = {"settle_time": 0.0, "spinup_time": 0.0, "measure_time": 0.0}


def scene(grains: dict, dt: float = 5e-6, **tables) -> object:
    data = {"name": "hard", "grains": grains, "integrator": {"dt": dt, **tables.pop("integ", {})},
            "run": {**NO_PHASES, "frame_interval": dt}, "engine": {"steps_per_call": 2000}}
    data.update(tables)
    return load_scene(data)


def overlaps(sim: Simulation) -> tuple[float, float]:
    """Largest grain–grain and grain–wall overlap, each / the smaller radius involved."""
    s = sim.state()
    pos, rad = s["position"], s["radius"]
    i, j, d = pairs_within(pos, rad, 0.0)
    pair = float(np.max((rad[i] + rad[j] - d) / np.minimum(rad[i], rad[j]), initial=0.0))
    wall = 0.0
    if sim.scene.has_drum:
        reach = np.hypot(pos[:, 0], pos[:, 1]) + rad - sim.scene.mill.radius
        wall = float(np.max(reach / rad))
    return pair, wall


def assert_stable(sim: Simulation, e0: float, bound: float = 0.05, rel: float = 1e-3) -> None:
    """No NaN, overlaps < ``bound`` × radius, all centres inside, E ≤ E₀ + W (+ rel·|E₀|)."""
    x, v = sim.kinematics()
    assert np.isfinite(x).all() and np.isfinite(v).all()
    pair, wall = overlaps(sim)
    assert pair < bound and wall < bound, (pair, wall)
    if sim.scene.has_drum:
        assert np.hypot(x[:, 0], x[:, 1]).max() < sim.scene.mill.radius
    e = sim.energies()["total"]
    assert e - e0 <= sim.wall_work + rel * max(abs(e0), 1e-12), (e, e0, sim.wall_work)


def test_head_on_at_100_cm_per_s():
    """Pairs and a wall impact at 100 cm/s at the default dt (22 steps per contact for the
    smallest pair): overlap 7 % of R (the guard is at 50 %), e_n and ξ_max against the exact
    values at their own speed (HeadOn), as at 10 cm/s."""
    items = [Impact("pair", 0.05, 0.05, 100.0), Impact("pair", 0.05, 0.11, 100.0),
             Impact("wall", 0.05, 0.0, 100.0), Impact("pair", 0.05, 0.05, 10.0)]
    rs = impacts(items, 5e-6)
    for r in rs:
        ex = HeadOn(8e6, 800.0, r.meff, r.impact.g_n)
        assert math.isfinite(r.restitution_n)
        # 1e-4, the acceptance bound at 50 steps, holds at 22 with the crossing correction:
        # measured 5.9e-6 here (touch phase 0.37), at most 2.1e-5 (2.2e-5 clamped) over 16
        # phases of cases.head_on(steps_per_contact=22 + φ).
        assert r.restitution_n == pytest.approx(ex.restitution(), rel=1e-4)
        # ξ_max is read from a parabola through the samples: 3.4e-3 at 22 steps.
        assert r.max_overlap == pytest.approx(ex.max_overlap, rel=5e-3)
        assert r.max_overlap < 0.1 * min(r.impact.r_a, r.impact.r_b or r.impact.r_a)
        assert r.restitution_n < 1.0  # energy only lost


def test_dense_pile_comes_to_rest_without_creep_explosion():
    """40 grains poured into a small drum at rest, 2 s under gravity: the kinetic energy decays
    by orders of magnitude and stays down (no static friction: contacts creep, slowly)."""
    sc = load_scene({"name": "pile", "grains": {"count": 40, "radius": [0.05, 0.11], "seed": 3},
                     "mill": {"diameter": 1.6, "omega": 0.0},
                     "run": {**NO_PHASES, "frame_interval": 5e-6},
                     "engine": {"steps_per_call": 5000}})
    sim = Simulation(sc)
    e0 = sim.energies()["total"]
    ke = []
    for _ in range(20):
        sim.run(time=0.1)
        e = sim.energies()
        ke.append(e["kinetic_translational"] + e["kinetic_rotational"])
    ke = np.array(ke)
    assert ke.max() > 1e3 * ke[-1]  # it came to rest
    assert ke[10:].max() < 10 * ke[10]  # and stays at rest: no creep explosion
    assert_stable(sim, e0, bound=0.01)
    assert sim.wall_work == 0.0
    sim.close()


#: Energy-ledger residual |W − ΔE − D| / D allowed over the 10 revolutions, per scheme. Gear
#: books the dashpot and friction power at the corrected velocities, to second order in dt;
#: what remains is the crossing correction's elastic work, booked nowhere (docs/model.md):
#: measured 1.8e-5. Verlet evaluates them at the half-step velocity, so its booked dissipation
#: is first order in dt: measured −2.6e-3. Each bound is about 4–10× the measurement.
LEDGER_BOUND = {"gear5": 2e-4, "verlet": 1e-2}


@pytest.mark.parametrize("scheme", ["gear5", "verlet"])
def test_19_rad_per_s_for_many_revolutions_keeps_its_energy_ledger(scheme):
    """12 grains in a 3.2 cm drum at Ω = 19 rad/s for 10 revolutions: stable, and the work of
    the wall equals ΔE + dissipation to the scheme's own order (LEDGER_BOUND)."""
    sc = load_scene({"name": "fast", "grains": {"count": 12, "radius": [0.05, 0.11], "seed": 7},
                     "mill": {"diameter": 3.2, "omega": 19.0}, "integrator": {"scheme": scheme},
                     "run": {**NO_PHASES, "frame_interval": 5e-6},
                     "engine": {"steps_per_call": 5000}})
    sim = Simulation(sc, track_dissipation=True)
    e0 = sim.energies()["total"]
    sim.run(time=10 * 2 * math.pi / 19.0)
    assert_stable(sim, e0)
    e1 = sim.energies()["total"]
    dn, dt_ = sim.dissipated
    assert sim.wall_work > 0
    residual = (sim.wall_work - (e1 - e0) - dn - dt_) / (dn + dt_)
    assert abs(residual) < LEDGER_BOUND[scheme], residual
    sim.close()


def test_grain_squeezed_between_the_wall_and_a_heavy_grain():
    """A 0.05 cm grain under a 0.5 cm grain (100× its mass) at the bottom of the drum: it
    settles to the static overlaps (m_big g / Y against the big grain, (m + m_big) g / Y against
    the wall) and stays inside. The paper's dashpot scales with m_eff ≈ m_small, so the heavy
    grain's bounce on the light one would decay at only ~2 /s; γ_N = 8000 /s settles it in the
    0.5 s of the test (damping ratio 0.2 for the stiffest contact)."""
    rs, rb = 0.05, 0.5
    ys = -2.0 + rs
    yb = ys + rs + rb
    sc = scene({"positions": [[0.0, ys], [0.0, yb]], "radii": [rs, rb]},
               mill={"diameter": 4.0, "omega": 0.0}, contact={"gamma_n": 8000.0})
    sim = Simulation(sc)
    e0 = sim.energies()["total"]
    sim.run(time=0.5)
    assert_stable(sim, e0, bound=0.02)
    x, _v = sim.kinematics()
    ms, mb = sc.mass
    g, y = 981.0, 8e6
    wall = rs + math.hypot(*x[0, :2]) - 2.0
    pair = rs + rb - math.hypot(*(x[1, :2] - x[0, :2]))
    assert wall == pytest.approx((ms + mb) * g / y, rel=1e-3)
    assert pair == pytest.approx(mb * g / y, rel=1e-3)
    sim.close()


def test_extreme_size_ratio_in_a_rotating_drum():
    """Grains of 0.05 and 0.5 cm together (mass ratio 100): stable, and every touching pair is
    in the contact list (the cell grid is sized by the largest grain)."""
    rng = np.random.default_rng(1)
    big = [[-0.8, -1.0], [0.8, -1.0], [0.0, -0.2]]
    small = [[x, y] for x in np.linspace(-1.6, 1.6, 9) for y in (0.6, 0.8, 1.0)]
    pos = np.array(big + small) + rng.normal(0, 1e-3, (len(big) + len(small), 2))
    rad = [0.5] * len(big) + [0.05] * len(small)
    sc = scene({"positions": pos.tolist(), "radii": rad}, mill={"diameter": 4.0, "omega": 10.0})
    sim = Simulation(sc)
    e0 = sim.energies()["total"]
    sim.run(time=0.3)
    assert_stable(sim, e0, bound=0.05)
    s = sim.state()
    i, j, d = pairs_within(s["position"], s["radius"], 0.0)
    touching = {(min(a, b), max(a, b)) for a, b, dd in zip(i, j, d, strict=True)
                if dd < s["radius"][a] + s["radius"][b]}
    c = sim.contacts()
    listed = {(int(a), int(b)) for a, b in zip(c.i, c.j, strict=True) if b >= 0}
    assert touching and touching <= listed
    sim.close()


@pytest.mark.parametrize("mu", [0.0, 10.0])
def test_friction_zero_and_ten(mu):
    """μ = 0: no tangential force at all, so spins stay 0 and the smooth wall does no work;
    μ = 10: friction never exceeds 10 |F_N| and the run stays stable."""
    sc = load_scene({"name": f"mu{mu}", "grains": {"count": 15, "radius": [0.05, 0.11],
                                                    "seed": 2},
                     "contact": {"mu": mu}, "mill": {"diameter": 2.0, "omega": 10.0},
                     "run": {**NO_PHASES, "frame_interval": 5e-6},
                     "engine": {"steps_per_call": 5000}})
    sim = Simulation(sc)
    e0 = sim.energies()["total"]
    sim.run(time=0.3)
    assert_stable(sim, e0)
    _x, v = sim.kinematics()
    c = sim.contacts()
    if mu == 0.0:
        assert np.all(v[:, 2] == 0.0) and sim.wall_work == 0.0
        assert np.all(c.ft == 0.0)
    else:
        assert np.any(v[:, 2] != 0.0) and sim.wall_work > 0.0
        assert np.all(np.abs(c.ft) <= 10.0 * np.abs(c.fn) + 1e-9)
    sim.close()


def test_coincident_centres_separate_along_the_fixed_normal():
    """Two equal grains at the same point (overlap 2R, guard relaxed to 2): the engine's fixed
    normal (1, 0) pushes grain 0 to +x and grain 1 to −x; no NaN, momentum stays zero, and the
    kinetic energy never exceeds the elastic energy it started with."""
    r = 0.05
    sc = scene({"positions": [[0.0, 0.0], [0.0, 0.0]], "radii": [r, r], "allow_overlap": True},
               gravity={"g": 0.0}, engine={"guard_overlap": 2.0, "steps_per_call": 200})
    sim = Simulation(sc)
    e0 = sim.energies()
    assert e0["elastic"] == pytest.approx(0.5 * 8e6 * (2 * r) ** 2)
    sim.run(steps=2000)
    x, v = sim.kinematics()
    assert np.isfinite(x).all() and np.isfinite(v).all()
    assert x[0, 0] > 0 > x[1, 0] and x[0, 0] - x[1, 0] > 2 * r
    assert x[0, 1] == 0.0 and x[1, 1] == 0.0
    m = sc.mass
    assert abs(m[0] * v[0, 0] + m[1] * v[1, 0]) < 1e-9 * m[0] * abs(v[0, 0])
    e1 = sim.energies()
    assert e1["elastic"] == 0.0 and 0 < e1["total"] < e0["total"]
    sim.close()


def test_a_single_grain_in_a_drum_and_in_free_flight():
    sc = scene({"positions": [[0.5, 0.0]], "radii": [0.1]},
               mill={"diameter": 2.0, "omega": 10.0})
    sim = Simulation(sc)
    e0 = sim.energies()["total"]
    sim.run(time=0.5)
    assert_stable(sim, e0, bound=0.01)
    sim.close()
    # Without any wall (no contact can ever form, no stability bound): a parabola, which the
    # predictor–corrector integrates exactly, to round-off, at any dt.
    sc = scene({"positions": [[0.0, 0.0]], "radii": [0.1], "velocities": [[3.0, 40.0]],
                "spins": [2.0]}, dt=1e-4)
    sim = Simulation(sc)
    sim.run(steps=1000)
    x, v = sim.kinematics()
    t = 0.1
    assert x[0, 0] == pytest.approx(3.0 * t, rel=1e-12)
    assert x[0, 1] == pytest.approx(40.0 * t - 0.5 * 981.0 * t * t, rel=1e-12)
    assert x[0, 2] == pytest.approx(2.0 * t, rel=1e-12)
    assert v[0, 1] == pytest.approx(40.0 - 981.0 * t, rel=1e-12)
    sim.close()


@pytest.mark.parametrize("scheme", ["gear5", "verlet"])
def test_dt_near_the_stability_bound(scheme):
    """At 0.98 × the scene's bound (ω₀Δt = 0.29 for Gear, 1.47 for Verlet) the stiffest
    head-on impact and a pile tumbling in a drum are stable (Verlet's e_n is then off by ~8 %:
    two steps per contact); just above the bound the scene is refused with the dt to use."""
    pile = {"count": 30, "radius": [0.05, 0.11], "seed": 4}
    base = {"name": "bound", "grains": pile, "mill": {"diameter": 1.6, "omega": 10.0},
            "integrator": {"scheme": scheme}, "engine": {"steps_per_call": 5000},
            "run": {"settle_time": 0.0, "spinup_time": 0.0, "measure_time": 0.0,
                    "frame_interval": 1.0e-6}}
    # The stiffest impact, two 0.05 cm grains, at 0.98 × its own bound.
    m = 2.5 * math.pi * 0.05**2
    w0 = math.sqrt(8e6 / (0.5 * m))
    (r,) = impacts([Impact("pair", 0.05, 0.05, 10.0)], 0.98 * STABILITY_LIMIT[scheme] / w0, scheme)
    ex = HeadOn(8e6, 800.0, r.meff, 10.0)
    # Stable is not accurate: at ω₀Δt = 1.47 Verlet resolves a contact with two steps (the
    # crossing correction is off there: ω₀Δt > 0.6, docs/model.md).
    tol = {"gear5": 2e-2, "verlet": 0.15}[scheme]
    assert 0.0 < r.restitution_n < 1.0
    assert r.restitution_n == pytest.approx(ex.restitution(), rel=tol)
    assert r.max_overlap == pytest.approx(ex.max_overlap, rel=tol)
    probe = load_scene({**base, "integrator": {"scheme": scheme, "dt": 1e-6}})
    bound, _rec = probe.dt_bound()
    dt = 0.98 * bound
    base["run"]["frame_interval"] = dt
    # A pile poured in and tumbled at this dt.
    sc = load_scene({**base, "integrator": {"scheme": scheme, "dt": dt}})
    sim = Simulation(sc)
    e0 = sim.energies()["total"]
    sim.run(time=0.4)
    assert_stable(sim, e0, bound=0.05)
    sim.close()
    with pytest.raises(SceneError, match="stability bound.*use dt ="):
        load_scene({**base, "integrator": {"scheme": scheme, "dt": 1.02 * bound}})


@pytest.mark.parametrize("scheme, rate_dt", [("gear5", 0.135), ("gear5", 0.225),
                                             ("verlet", 1.9)])
def test_stiff_friction_limits_gear_but_not_verlet(scheme, rate_dt):
    """A disc creeping down a 10° incline (sticking, notes §4) at dt = 5 µs. Sticking friction
    is a velocity-proportional force with rate λ = 3γ_T; Gear's predictor–corrector is stable
    for such a force only while λΔt < 90/551 = 0.163, Verlet (half-step velocity) up to
    λΔt = 2 (DECAY_LIMIT). Beyond Gear's limit the friction chatters against the Coulomb cap:
    the creep speed is wrong and the dissipation the engine books no longer matches the energy
    lost. Nothing blows up, so no guard would fire: the scene check refuses such a dt, and the
    test goes past it to show why."""
    th = math.radians(10.0)
    r, g, dt = 0.1, 981.0, 5e-6
    gamma_t = rate_dt / (3.0 * dt)
    m = 2.5 * math.pi * r * r
    nrm = np.array([-math.sin(th), math.cos(th)])
    xi = m * g * math.cos(th) / 8e6
    grains = {"positions": [((r - xi) * nrm).tolist()], "radii": [r], "allow_overlap": True}
    walls = [{"point": [0.0, 0.0], "normal": nrm.tolist()}]
    exact_creep = rate_dt < DECAY_LIMIT[scheme]
    if exact_creep:
        sc = scene(grains, dt, integ={"scheme": scheme}, contact={"gamma_t": gamma_t},
                   walls=walls)
    else:
        with pytest.raises(SceneError, match=r"friction rate λ = 3γ_T .*use dt ≤ 3\.62e-06 s"):
            scene(grains, dt, integ={"scheme": scheme}, contact={"gamma_t": gamma_t},
                  walls=walls)
        ok = scene(grains, dt, integ={"scheme": scheme}, walls=walls)
        sc = dataclasses.replace(ok, contact=dataclasses.replace(ok.contact, gamma_t=gamma_t))
    sim = Simulation(sc, track_dissipation=True)
    e0 = sim.energies()["total"]
    sim.run(steps=4000)
    _x, v = sim.kinematics()
    slip = abs(v[0, :2] @ np.array([-nrm[1], nrm[0]]) - r * v[0, 2])
    lost = e0 - sim.energies()["total"]
    booked = sum(sim.dissipated)
    creep = g * math.sin(th) / (3.0 * gamma_t)
    if exact_creep:
        assert slip == pytest.approx(creep, rel=1e-6)
        assert lost == pytest.approx(booked, rel=1e-3)
    else:
        assert abs(slip / creep - 1) > 0.5
        assert abs(lost - booked) > 0.5 * booked
    sim.close()
