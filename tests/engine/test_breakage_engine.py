"""Grains that break while the drum turns: conservation per event, bitwise determinism and
resume, the capacity's one-line error. Small drums of the paper's grains, a deterministic
threshold criterion (so events are many and reproducible), seconds of simulated time."""

from __future__ import annotations

import numpy as np
import pytest
import tomllib

from helpers import SCENES
from tmill.errors import SimulationError
from tmill.scene import load_scene

SCENE = """
name = "breaking-drum"
[grains]
count = 150
radius = [0.05, 0.11]
seed = 7
density = 2.5
[contact]
model = "{model}"
stiffness = 8.0e6
gamma_n = 800.0
gamma_t = {gamma_t}
mu = 0.5
[mill]
diameter = 4.0
omega = 10.0
[integrator]
dt = 5.0e-6
[run]
settle_time = 0.15
spinup_time = 0.0
measure_time = 0.2
frame_interval = 0.05
[breakage]
model = "threshold"
pressure = {pressure}
fragments = {fragments}
min_radius = 0.03
check_interval = 0.005
{extra}
"""


def scene(model="haff_werner", pressure=2500.0, fragments="2", extra="", gamma_t=3000.0):
    return load_scene(tomllib.loads(SCENE.format(model=model, pressure=pressure,
                                                 fragments=fragments, extra=extra,
                                                 gamma_t=gamma_t)))


def impact_scene(e_inf=150.0):
    """The drum with static friction, breaking by impact (weak: e_inf erg/g), with damage:
    the engine records contact events. One compiled engine for the tests that use it."""
    d = scene(model="hooke_history", gamma_t=400.0).to_dict()
    d["breakage"] = {"model": "energy", "e_inf": e_inf, "damage": True, "fragments": 2,
                     "min_radius": 0.03, "check_interval": 0.005}
    return d


def momenta(s):
    """Linear momentum (2,) g cm/s and angular momentum about the origin, g cm²/s."""
    m, x, v = s["mass"], s["position"], s["velocity"]
    p = (m[:, None] * v).sum(axis=0)
    l_orb = float(np.sum(m * (x[:, 0] * v[:, 1] - x[:, 1] * v[:, 0])))
    return p, l_orb + float(np.sum(s["inertia"] * s["omega"]))


@pytest.fixture(scope="module")
def broken_run():
    """A run with breakage, each event's state before and after, and the run's breakages."""
    from tmill.engine.simulation import Simulation

    sim = Simulation(scene(fragments="[0.5, 0.3, 0.2]"))
    check = sim.breaker.check
    seen = []

    def watched(s):
        before = s.state()
        ids = s.grains.ids.copy()
        fines = s.breaker.fines_mass
        check(s)
        if s.n != len(ids) or not np.array_equal(ids, s.grains.ids):
            seen.append((before, ids, s.state(), s.grains.ids.copy(), fines,
                         s.breaker.fines_mass))

    sim.operations[0].action = watched
    total = float(sim.state()["mass"].sum())
    sim.run(time=0.35)
    out = (sim, seen, total, sim.breaker.take())
    yield out
    sim.close()


def test_breakage_happens_and_mass_is_conserved_to_round_off(broken_run):
    sim, seen, total, events = broken_run
    assert len(seen) >= 3 and len(events) >= 5
    # Grains + fines: the pieces' masses sum to the parent's to the last bit but one or two
    # (the last piece is M − Σ others), so only round-off of the sums remains.
    now = float(sim.state()["mass"].sum()) + sim.breaker.fines_mass
    assert now == pytest.approx(total, rel=1e-13)
    assert events.parent_mass.sum() == pytest.approx(events.piece_mass.sum(), rel=1e-13)


def test_each_event_keeps_linear_and_angular_momentum_to_round_off(broken_run):
    _sim, seen, _total, _events = broken_run
    for before, ids0, after, ids1, fines0, fines1 in seen:
        gone = ~np.isin(ids0, ids1)
        born = ~np.isin(ids1, ids0)
        sub0 = {k: v[gone] for k, v in before.items()}
        sub1 = {k: v[born] for k, v in after.items()}
        p0, l0 = momenta(sub0)
        p1, l1 = momenta(sub1)
        if fines1 == fines0:  # fines carry momentum away; events without them are exact
            scale = float(np.sum(sub0["mass"] * np.abs(sub0["velocity"]).sum(axis=1))) + 1e-30
            assert np.abs(p1 - p0).max() <= 1e-13 * scale
            lscale = float(np.sum(sub0["mass"] * np.abs(sub0["position"]).sum(axis=1)
                                  * np.abs(sub0["velocity"]).sum(axis=1))
                           + np.sum(sub0["inertia"] * np.abs(sub0["omega"]))) + 1e-30
            assert abs(l1 - l0) <= 1e-12 * lscale
        # The survivors are untouched by the event.
        keep0, keep1 = ~gone, ~born
        assert np.array_equal(before["position"][keep0], after["position"][keep1])


def test_the_pieces_kinetic_energy_changes_only_by_the_spin_redistribution(broken_run):
    """Each piece moves with the parent's rigid-body velocity at its centre and one spin ω'
    keeps the angular momentum, so the translational kinetic energy about the parent's
    centre of mass is the parent's rigid rotation and only the rotational part changes:
    ΔE = ½ω²[A + (I − A)²/B − I] (A = Σ m_k d_k², B = Σ I_k), bounded here by (K − 1) ½Iω²
    (A ≥ 0, B = I Σ f_k² ≥ I/K). Checked per event against the parent's ½Iω²."""
    _sim, seen, _total, events = broken_run
    spin_energy = []
    for before, ids0, _after, ids1, _f0, _f1 in seen:
        gone = ~np.isin(ids0, ids1)
        spin_energy += list(0.5 * before["inertia"][gone] * before["omega"][gone] ** 2)
    assert len(spin_energy) == len(events)
    assert np.all(np.abs(events.energy) <= 2.0 * np.array(spin_energy) + 1e-12)


# The run file's interrupt-and-resume with breakage (tests/runner/test_breakage_runs.py) is in
# the default suite; this engine-level twin is a long validation (-m slow).
@pytest.mark.slow
def test_a_resumed_run_is_bitwise_identical():
    """Checkpoint after grains broke, go on, restore into a fresh engine, go on: the same
    grains, states, springs and pending events. (Two whole runs agreeing, and resuming a run
    file after Ctrl-C, are tests/runner/test_breakage_runs.py's.)"""
    from tmill.engine.simulation import Simulation

    sc = load_scene(impact_scene())
    a = Simulation(sc)
    a.run(time=0.26)
    ckpt = a.checkpoint()
    assert a.n != sc.n  # grains broke before the checkpoint
    a.run(time=0.09)
    b = Simulation(sc)
    b.restore(ckpt)
    b.run(time=0.09)
    sa, sb = a.state(), b.state()
    for k in sa:
        assert np.array_equal(sa[k], sb[k]), k
    assert np.array_equal(a.grains.ids, b.grains.ids)
    assert np.array_equal(a.grains.strength, b.grains.strength, equal_nan=True)
    pa, wa = a.springs()
    pb, wb = b.springs()
    assert pa.keys() == pb.keys() and all(np.array_equal(pa[k], pb[k]) for k in pa)
    assert np.array_equal(wa, wb)
    for s in (a, b):
        s.close()


def test_outgrowing_the_capacity_is_one_line(broken_run):
    """More grains than slots: refused in one line naming the key, the simulation untouched."""
    import dataclasses

    from tmill.engine.regrain import capture

    sim = broken_run[0]
    state = capture(sim)
    too_many = dataclasses.replace(state, grains=state.grains.take(np.zeros(sim.spec.n + 1,
                                                                            dtype=int)))
    n = sim.n
    with pytest.raises(SimulationError, match="breakage.capacity") as err:
        sim.replace_grains(too_many)
    assert "\n" not in str(err.value) and sim.n == n


def test_open_contacts_of_broken_grains_end_as_events_and_the_ledger_closes():
    """The events of a window add up to the ledger's dissipation over it, plus what the contacts
    open at its start had dissipated, minus those open at its end — also when grains break:
    their open contacts end with them, at the check, as events (by stable id)."""
    from tmill.engine.simulation import Simulation

    sc = impact_scene()
    sc["output"]["collisions"] = True  # the engine records them anyway; the frames keep them
    sim = Simulation(load_scene(sc))
    sim.run(steps=sim.scene.schedule.measure_start)
    sim.take_collisions()
    d0, o0 = sum(sim.dissipated), sum(sim._events.open_energy())
    sim.run(time=0.2)
    events = sim.take_collisions()
    d1, o1 = sum(sim.dissipated), sum(sim._events.open_energy())
    assert sim.n != sim.scene.n  # grains broke inside the window
    ids = set(sim.grains.ids.tolist()) | set(range(sim.breaker.next_id))
    assert set(events.i.tolist()) <= ids
    total = float(np.sum(events.e_n + events.e_t))
    # Sums of the same step terms in another order: round-off of ~1e5 terms.
    assert total == pytest.approx(d1 - d0 + o0 - o1, rel=1e-9)
    sim.close()


def test_breakage_with_species_breaks_only_the_ore_and_keeps_energies_by_material():
    """[[species]] + breakage.species: balls never break, and the energy bookkeeping takes each
    row's material from the grain table (rows shift as grains break)."""
    from tmill.engine.simulation import Simulation

    sc = load_scene(SCENES / "mill-balls-ore.toml",
              {"run.settle_time": 0.2, "run.spinup_time": 0.05, "run.measure_time": 0.15,
               "mill.diameter": 8.0}).to_dict()
    sc["breakage"] = {"model": "threshold", "pressure": 800.0, "species": "ore",
                      "fragments": 2, "min_radius": 0.03, "check_interval": 0.005}
    sim = Simulation(load_scene(sc))
    balls = int(np.sum(sim.grains.species == 0))
    sim.run_until(sim.scene.schedule.total_steps)
    g = sim.grains
    events = sim.breaker.take()
    assert len(events) > 10 and np.all(events.parent >= balls)  # the balls come first
    assert int(np.sum(g.species == 0)) == balls
    assert np.array_equal(g.ids[g.species == 0], np.arange(balls))  # the balls' ids stay
    e = sim.energies()
    assert np.isfinite(e["elastic"]) and e["elastic"] > 0.0
    sim.close()


def test_the_energy_guard_still_watches_runs_that_break_by_impact():
    """The impact criterion updates the grains' strengths at every kernel call; only a change
    of grains restarts the energy guard's running minimum."""
    from tmill.engine.guards import EnergyGuard
    from tmill.engine.simulation import Simulation

    sim = Simulation(load_scene(impact_scene(e_inf=1.0e9)))  # strong: nothing breaks
    sim.run(steps=sim.scene.schedule.measure_start + 2000)
    guard = EnergyGuard(sim)
    lowest = guard.lowest
    sim.run(steps=2000)
    guard(sim)
    assert sim.grain_changes == 0 and guard.lowest <= lowest  # checked, not restarted
    sim.close()
