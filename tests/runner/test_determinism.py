"""Same scene + seed → bitwise-identical run files, whatever the chunking, and across resume."""

from __future__ import annotations

import numpy as np
import pytest

from helpers import SCENES, assert_same_datasets
from tmill import runner
from tmill.engine.simulation import Simulation
from tmill.io import RunFile
from tmill.io.checkpoint import checkpoint_path
from tmill.scene import load_scene

SMALL = SCENES / "tests" / "small-mill.toml"


@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    out = tmp_path_factory.mktemp("ref") / "ref.h5"
    runner.execute(SMALL, out, progress=False)
    return out


def test_two_runs_are_bitwise_identical(reference, tmp_path):
    again = tmp_path / "again.h5"
    runner.execute(SMALL, again, progress=False)
    assert_same_datasets(reference, again)
    with RunFile(again) as rf:
        assert rf.status == "complete" and rf.n_frames == load_scene(SMALL).schedule.n_frames


def test_chunking_does_not_change_the_trajectory():
    scene = load_scene(SMALL)
    a = Simulation(scene)
    a.run(steps=3000)
    qa = a.checkpoint()["q"]
    a.close()
    b = Simulation(scene)
    b.steps_per_call = 7
    for _ in range(10):
        b.run(steps=300)
    qb = b.checkpoint()["q"]
    b.close()
    assert qa.tobytes() == qb.tobytes()


def test_resume_after_interrupt_is_bitwise_identical(reference, tmp_path):
    out = tmp_path / "cut.h5"
    seen = []

    def stop_after_two(frame):
        seen.append(frame.step)
        if len(seen) == 2:
            raise KeyboardInterrupt

    with pytest.raises(runner.Interrupted):
        runner.execute(SMALL, out, progress=False, on_frame=stop_after_two)
    with RunFile(out) as rf:
        assert rf.status == "interrupted" and rf.n_frames == 2 and rf.truncated
    assert checkpoint_path(out).exists()
    runner.execute(None, out, resume=True, progress=False)
    assert not checkpoint_path(out).exists()
    assert_same_datasets(reference, out)


def test_resume_from_a_checkpoint_before_the_measurement(reference, tmp_path):
    """A checkpoint taken while settling (every call: checkpoint_interval = 0)."""
    out = tmp_path / "early.h5"
    scene = load_scene(SMALL, overrides={"output.checkpoint_interval": 0.0})
    ref2 = tmp_path / "ref2.h5"
    runner.execute(scene, ref2, progress=False)

    class Stop(Exception):
        pass

    original = Simulation.run_until
    calls = {"n": 0}

    def interrupted_run_until(self, target):
        def stop(sim):
            calls["n"] += 1
            if calls["n"] == 3:
                sim.stop_requested = True

        from tmill.engine.simulation import Operation
        from tmill.engine.triggers import Every

        self.operations.append(Operation(Every(self.steps_per_call), stop, "test-stop"))
        return original(self, target)

    Simulation.run_until = interrupted_run_until
    try:
        with pytest.raises(runner.Interrupted) as info:
            runner.execute(scene, out, progress=False)
    finally:
        Simulation.run_until = original
    assert info.value.step < scene.schedule.settle_steps
    with RunFile(out) as rf:
        assert rf.n_frames == 0
    runner.execute(None, out, resume=True, progress=False)
    assert_same_datasets(ref2, out)


def test_spatial_sort_reports_in_scene_order():
    """The sort only permutes storage: with and without it the same grains end up in the same
    places (to round-off: the force summation order differs), with the same contacts."""
    runs = {}
    for sort in (True, False):
        sim = Simulation(load_scene(SMALL, overrides={"engine.spatial_sort": sort}))
        sim.run(steps=4000)  # grains settle: several list builds, each a re-sort
        assert sim.rebuilds > 2
        c = sim.contacts()
        runs[sort] = (sim.state(), set(zip(c.i.tolist(), c.j.tolist(), strict=True)), sim)
    (a, ca, sa), (b, cb, sb) = runs[True], runs[False]
    assert not np.array_equal(sa._slots(), np.arange(sa.scene.n))  # it did permute
    # 1e-9 cm: round-off (1e-16 relative) amplified by 4000 steps of contact dynamics.
    np.testing.assert_allclose(a["position"], b["position"], rtol=0, atol=1e-9)
    np.testing.assert_allclose(a["pressure"], b["pressure"], rtol=1e-6, atol=1e-6)
    assert ca == cb
    np.testing.assert_array_equal(a["radius"], b["radius"])
    sa.close()
    sb.close()
