"""Runs whose grains break, end to end: the run file conserves mass frame by frame, a run
interrupted (Ctrl-C, SIGKILL) after breakage events resumes to the same file bit for bit, two
runs of the scene are identical, and the grinding summary reads the file.

scenes/tests/breaking-mill.toml: 150 grains, hooke_history (springs carried past each event),
Tavares–King impacts with damage, about 200 events in 0.2 s recorded (20 frames).
"""

from __future__ import annotations

import json
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

from helpers import SCENES, assert_same_datasets
from tmill import runner
from tmill.io import RunFile

BREAKING = SCENES / "tests" / "breaking-mill.toml"


@pytest.fixture(scope="module")
def breaking_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("breaking") / "full.h5"
    runner.execute(BREAKING, out, progress=False)
    return out


def test_grains_break_and_mass_is_conserved_in_every_frame(breaking_run):
    with RunFile(breaking_run) as rf:
        assert rf.variable
        counts = rf.series("n_grains")
        fines = rf.series("fines_mass")
        events = rf.breakages()
        assert len(events) >= 20 and counts[-1] < counts[0] and fines[-1] > 0.0
        assert np.any(np.isin(events.parent, events.piece_id))  # pieces break again
        initial = float(rf.mass[:150].sum())
        for k in range(len(rf)):
            f = rf.frame(k)
            # Grains + fines: sums of the same masses in another order, round-off only.
            assert f.mass.sum() + f.fines_mass == pytest.approx(initial, rel=1e-13)


def test_a_run_interrupted_after_breakage_resumes_bitwise(breaking_run, tmp_path):
    out = tmp_path / "cut.h5"
    seen = []

    def stop(frame):
        seen.append(frame.n)
        if len(seen) == 8:
            assert frame.n < 150  # grains have broken by now
            raise KeyboardInterrupt

    with pytest.raises(runner.Interrupted):
        runner.execute(BREAKING, out, progress=False, on_frame=stop)
    runner.execute(None, out, resume=True, progress=False)
    assert_same_datasets(breaking_run, out)


@pytest.mark.slow  # the Ctrl-C resume above is in the default suite; this adds SIGKILL
@pytest.mark.cli
def test_sigkill_after_breakage_then_resume_is_bitwise(breaking_run, tmp_path):
    """Killed (SIGKILL) once frames with broken grains are on disk, with a checkpoint at
    every frame: the resumed file is the uninterrupted run's."""
    out = tmp_path / "kill.h5"
    p = subprocess.Popen([sys.executable, "-m", "tmill", "run", str(BREAKING), "--out",
                          str(out), "--quiet", "--set", "output.checkpoint_interval=0"],
                         stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    t0 = time.monotonic()
    while p.poll() is None and _frames(out) < 6:
        assert time.monotonic() - t0 < 300, "the run never wrote 6 frames"
        time.sleep(0.01)
    if p.poll() is not None:
        pytest.skip("the run finished before it could be killed")
    p.send_signal(signal.SIGKILL)
    p.communicate()
    r = subprocess.run([sys.executable, "-m", "tmill", "run", "--resume", str(out), "--quiet"],
                       capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    assert_same_datasets(breaking_run, out)


def _frames(path) -> int:
    try:
        with RunFile(path) as rf:
            return len(rf)
    except Exception:  # not there yet, or being created
        return 0


@pytest.mark.cli
def test_the_summary_reports_the_breakage_rates(breaking_run, tmp_path):
    js = tmp_path / "summary.json"
    r = subprocess.run([sys.executable, "-m", "tmill", "analyze", str(breaking_run),
                        "--summary", str(js), "--quiet"], capture_output=True, text=True,
                       timeout=300)
    assert r.returncode == 0, r.stderr
    g = json.loads(js.read_text())["grinding"]
    with RunFile(breaking_run) as rf:
        assert g["events"] == len(rf.breakages())
    assert np.nansum(np.asarray(g["rate"], dtype=float)) > 0.0
