"""Grains that break under the parallel step (CPU strips): the run does not depend on the
thread count, resumes bitwise, keeps mass, and its list is the serial build's after every
breakage. Not bitwise the serial step's run: the strips sum the forces in another order."""

from __future__ import annotations

import numpy as np
import pytest

from helpers import SCENES, assert_same_datasets
from tmill.scene import load_scene

BREAKING = SCENES / "tests" / "breaking-mill.toml"
# 600 grains in a 7.2 cm drum (28 strips of cell columns for the threads to share out),
# the deterministic threshold criterion, the parallel step forced on.
SETS = {"grains.count": 600, "mill.diameter": 7.2, "breakage.model": "threshold",
        "breakage.pressure": 2500.0, "engine.parallel": "on", "run.measure_time": 0.1}


@pytest.mark.slow  # two subprocess runs; the thread-count test of test_parallel.py is default
def test_a_parallel_breaking_run_is_the_same_for_any_thread_count(run_cli, tmp_path):
    outs = []
    for threads in (1, 2):
        out = tmp_path / f"t{threads}.h5"
        sets = [a for k, v in SETS.items() for a in ("--set", f"{k}={v}")]
        r = run_cli("run", BREAKING, "--out", out, "--threads", threads, "--quiet", *sets)
        assert r.returncode == 0, r.stderr
        outs.append(out)
    assert_same_datasets(*outs)
    from tmill.io import RunFile

    with RunFile(outs[0]) as rf:
        assert len(rf.breakages()) > 10


def test_a_parallel_breaking_run_resumes_bitwise_keeps_mass_and_lists_as_the_serial_build():
    from tmill.engine.simulation import Simulation

    sc = load_scene(BREAKING, SETS)
    a = Simulation(sc)
    assert a.spec.parallel == "strips"
    total = float(a.state()["mass"].sum())
    a.run(time=0.24)
    ckpt = a.checkpoint()
    assert a.grain_changes > 0
    a.run(time=0.06)
    sa = a.state()
    # Restored into the same engine (a fresh one compiles the parallel kernels again; the
    # serial step's fresh-engine resume is test_breakage_engine.py's).
    a.restore(ckpt)
    a.run(time=0.06)
    sb = a.state()
    for k in sa:
        assert np.array_equal(sa[k], sb[k]), k
    assert float(sb["mass"].sum()) + a.breaker.fines_mass == pytest.approx(total, rel=1e-13)
    # The list the parallel build holds now is the brute-force list of these positions.
    from tmill.neighbours_np import pairs_within

    i, j, _ = pairs_within(a.list_positions(), a.grains.radius, a.scene.skin)
    listed = {tuple(p) for p in a.neighbour_pairs().tolist()}
    assert listed == {(min(p, q), max(p, q)) for p, q in zip(i.tolist(), j.tolist(),
                                                               strict=True)}
    a.close()
