"""The parallel step (tmill/engine/parallel.py) against the serial one and against itself.

The two paths sum forces in different orders, so they agree to round-off, not bitwise; the
parallel path is bitwise the same for any thread count (a subprocess per count: Taichi's thread
pool is fixed at initialisation). Both schemes are tested on the CPU: "strips" (what CPUs run)
and "pairs" (what GPUs run, forced here)."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from helpers import SCENES, assert_same_datasets
from tmill.engine.simulation import Simulation
from tmill.scene import load_scene
from tmill.validation import cases

SMALL = SCENES / "tests" / "small-mill.toml"
# Rotating from the start, so the drum does work and grains slide on the wall.
SPINNING = {"run.settle_time": 0.0, "run.spinup_time": 0.0, "mill.omega": 19.0}


@pytest.fixture(params=["strips", "pairs"])
def scheme(request, monkeypatch):
    """The parallel step's scheme for this test (make_spec patched where it is parallel)."""
    from tmill.engine import spec

    make = spec.make_spec

    def patched(*args, **kwargs):
        sp = make(*args, **kwargs)
        return dataclasses.replace(sp, parallel=request.param) if sp.parallel else sp

    monkeypatch.setattr(spec, "make_spec", patched)
    return request.param


def _run(parallel: str, steps: int):
    sim = Simulation(load_scene(SMALL, overrides={**SPINNING, "engine.parallel": parallel}),
                     track_dissipation=True)
    sim.run(steps=steps)
    return sim


def test_parallel_step_agrees_with_the_serial_one(scheme):
    a, b = _run("off", 3000), _run("on", 3000)
    assert not a.spec.parallel and b.spec.parallel == scheme
    assert a.rebuilds > 2 and b.rebuilds == a.rebuilds
    sa, sb = a.state(), b.state()
    # 1e-9 cm: the sums differ in the last bit, amplified by 3000 steps of contact dynamics.
    np.testing.assert_allclose(sa["position"], sb["position"], rtol=0, atol=1e-9)
    np.testing.assert_allclose(sa["velocity"], sb["velocity"], rtol=0, atol=1e-5)
    ca, cb = a.contacts(), b.contacts()
    assert set(zip(ca.i.tolist(), ca.j.tolist(), strict=True)) == \
        set(zip(cb.i.tolist(), cb.j.tolist(), strict=True))
    assert a.wall_work > 0
    assert b.wall_work == pytest.approx(a.wall_work, rel=1e-6)
    assert b.dissipated == pytest.approx(a.dissipated, rel=1e-6)
    assert b.frame().wall_torque == pytest.approx(a.frame().wall_torque, rel=1e-6)
    a.close()
    b.close()


def test_parallel_head_on_collision_is_exact():
    """The crossing correction is the same in both paths: e_n to the acceptance bound at an
    arbitrary phase. (The strips scheme, which shares crossing() with the serial step; the
    per-pair scheme's own copy is checked against the serial step by the agreement test.)"""
    r = cases.head_on(steps_per_contact=50.6, engine={"parallel": "on"})
    assert r.restitution == pytest.approx(r.exact.restitution(), rel=1e-4)
    assert r.momentum_error < 1e-12


def test_parallel_energy_ledger_closes():
    # The "strips" scheme (a CPU's); "pairs" sums the same ledger terms, and its agreement with
    # the serial step's wall work and dissipation is tested above.
    sc = load_scene({"name": "fast", "grains": {"count": 12, "radius": [0.05, 0.11], "seed": 7},
                     "mill": {"diameter": 3.2, "omega": 19.0},
                     "run": {"settle_time": 0.0, "spinup_time": 0.0, "measure_time": 0.0,
                             "frame_interval": 5e-6},
                     "engine": {"parallel": "on", "steps_per_call": 5000}})
    sim = Simulation(sc, track_dissipation=True)
    e0 = sim.energies()["total"]
    sim.run(time=math.pi / 19.0)  # half a revolution (a step per launch: 33 000 launches)
    dn, dt_ = sim.dissipated
    e1 = sim.energies()["total"]
    assert sim.wall_work > 0
    assert abs(sim.wall_work - (e1 - e0) - dn - dt_) < 1e-2 * (dn + dt_)
    sim.close()


# A long validation (-m slow): the serial step's chunking test (tests/runner/test_determinism.py)
# and the thread-count test below are in the default suite.
@pytest.mark.slow
def test_parallel_trajectory_does_not_depend_on_the_steps_per_call():
    """The strips step runs the steps up to the next list build in one launch; a call's end
    (every 7 steps here, against 3000) must cut that run without changing a bit."""
    states = []
    for per_call in (7, 3000):
        sim = Simulation(load_scene(SMALL, overrides={**SPINNING, "engine.parallel": "on",
                                                      "engine.steps_per_call": per_call}))
        sim.run(steps=3000)
        assert sim.spec.parallel == "strips" and sim.rebuilds > 2
        states.append(sim.state())
        sim.close()
    for key in states[0]:
        np.testing.assert_array_equal(states[0][key], states[1][key], err_msg=key)


def test_parallel_run_is_bitwise_identical_for_any_thread_count(run_cli, tmp_path):
    # 600 grains in a 7.2 cm drum: 28 strips of cell columns, which the two threads share out.
    # (The "pairs" scheme's loops would need > 2 × 512 iterations for Taichi to split them
    # between two CPU threads (parallel.CHUNK); its independence of the thread count rests on
    # its fixed summation order, not on a test.)
    outs = []
    for threads in (1, 2):
        out = tmp_path / f"t{threads}.h5"
        r = run_cli("run", SMALL, "--out", out, "--threads", threads, "--set",
                    "engine.parallel=on", "--set", "grains.count=600", "--set",
                    "mill.diameter=7.2", "--set", "run.settle_time=0.02")
        assert r.returncode == 0, r.stderr
        outs.append(out)
    assert_same_datasets(*outs)


@pytest.mark.parametrize(("sort", "scratch"), [
    (True, 8), pytest.param(False, 8, marks=pytest.mark.slow), (True, 1)])
def test_parallel_build_is_the_serial_build_slot_for_slot(sort, scratch, monkeypatch):
    """Grid, slot order, list and list order from the parallel build equal the serial one's,
    and the list still equals brute force after the grains have moved. ``scratch`` = 1: nearly
    every grain has more partners than the build keeps from its first search, so the second
    search is what builds the list."""
    from test_neighbours import check

    from tmill.engine.parallel import build as parallel_build

    monkeypatch.setattr(parallel_build, "SCRATCH", scratch)
    sims = []
    for parallel in ("off", "on"):
        sc = load_scene({"grains": {"count": 300, "radius": [0.05, 0.11], "seed": 11},
                         "mill": {"diameter": 4.0},
                         "engine": {"skin": 0.03, "parallel": parallel, "spatial_sort": sort}})
        sims.append(Simulation(sc))
    a, b = (s._st for s in sims)
    for name in ("ident", "nb_start", "nb_list", "cell_start", "cell_grains", "x_ref"):
        assert np.array_equal(getattr(a, name).to_numpy(), getattr(b, name).to_numpy()), name
    sims[1].run(steps=3000)
    assert sims[1].rebuilds > 2
    check(sims[1])
    for s in sims:
        s.close()


def test_parallel_blow_up_names_what_the_serial_step_names(scheme):
    """Many grains overlap past the guard in the same steps: the parallel step's threads meet
    them in no fixed order, yet the error (step, grain, overlap) is the serial step's."""
    from tmill.errors import SimulationError

    k = 300  # equal pairs, head-on at 2000 cm/s: all pass the guard in the same step
    radii = np.full((k, 2), 0.08)
    cx = np.arange(k) % 20 * 1.0
    cy = np.arange(k) // 20 * 1.0
    gap = 0.004
    left = np.c_[cx - radii[:, 0] - gap / 2, cy]
    right = np.c_[cx + radii[:, 1] + gap / 2, cy]
    grains = {"positions": np.r_[left, right].tolist(),
              "radii": np.r_[radii[:, 0], radii[:, 1]].tolist(),
              "velocities": [[1000.0, 0.0]] * k + [[-1000.0, 0.0]] * k}
    messages = []
    for parallel in ("off", "on"):
        sc = load_scene({"grains": grains, "gravity": {"g": 0.0},
                         "contact": {"mu": 0.0, "gamma_t": 0.0},
                         "engine": {"parallel": parallel}})
        sim = Simulation(sc)
        with pytest.raises(SimulationError) as err:
            sim.run(steps=200)
        messages.append((str(err.value), err.value.step, err.value.grain, sim.step))
        sim.close()
    assert "overlap" in messages[0][0]
    assert messages[1] == messages[0], messages
