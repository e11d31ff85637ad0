"""The three paper scenes run end to end and their beds look as the paper describes.

Shortened schedules (0.5 s settle, 0.7 s spin-up, 0.2 s recorded) keep this under a minute; the
full-length runs (`tmill paper`) give the same picture: centre-of-mass angle 21.5° / 30.4° / 38.8°
and 2.5 % / 11.5 % / 21 % of the grains in flight above the drum axis at Ω = 2 / 10 / 19 rad/s.
The paper's stress-maximum claim is judged on these runs' own analysis, as `tmill paper` judges
it (tmill.reproduce.claims).
"""

from __future__ import annotations

import numpy as np
import pytest

from helpers import SCENES
from tmill import runner
from tmill.analysis.statistics import RunStatistics
from tmill.io import RunFile
from tmill.reproduce.claims import HOLDS, evaluate_claims

SHORT = {"run.settle_time": 0.5, "run.spinup_time": 0.7, "run.measure_time": 0.2,
         "run.frame_interval": 0.02}


def bed_metrics(path) -> dict[str, float]:
    with RunFile(path) as rf:
        pos = rf.series("position")
        com = pos.mean(axis=1)
        angle = float(np.degrees(np.arctan2(com[:, 0], -com[:, 1])).mean())
        flying_high = []
        for k in range(rf.n_frames):
            c = rf.contacts(k)
            touched = np.zeros(rf.n, bool)
            touched[c.i] = True
            touched[c.j[c.j >= 0]] = True
            flying_high.append(np.mean(~touched & (pos[k][:, 1] > 0.0)))
        return {"angle": angle, "flying_high": float(np.mean(flying_high)),
                "frames": rf.n_frames, "complete": rf.status == "complete"}


@pytest.fixture(scope="module")
def beds(tmp_path_factory):
    from tmill.scene import load_scene

    out = tmp_path_factory.mktemp("paper")
    metrics = {}
    for tag in ("02", "10", "19"):
        scene = load_scene(SCENES / f"mill-omega{tag}.toml", overrides=SHORT)
        path = out / f"{tag}.h5"
        runner.execute(scene, path, progress=False)
        metrics[tag] = bed_metrics(path)
        metrics[tag]["summary"] = RunStatistics().compute(path).summary()
    return metrics


def test_all_three_run_to_completion(beds):
    for m in beds.values():
        assert m["complete"] and m["frames"] == 10


def test_rolling_at_2_is_a_flat_inclined_bed_without_flight(beds):
    assert 12.0 < beds["02"]["angle"] < 28.0
    assert beds["02"]["flying_high"] < 0.06


def test_cascading_at_10_is_steeper(beds):
    assert beds["10"]["angle"] > beds["02"]["angle"] + 4.0


def test_grains_fly_at_19(beds):
    assert beds["19"]["angle"] > beds["10"]["angle"]
    assert beds["19"]["flying_high"] > 0.1
    assert beds["19"]["flying_high"] > 1.3 * beds["10"]["flying_high"]


def test_the_stress_maximum_lies_at_the_bottom_near_the_wall(beds):
    """Figs. 4–5: the time-averaged density of grains with P_i > 3000 dyn peaks at the bottom
    of the drum, near the wall, at Ω = 2 and 10 rad/s (the claim's criterion: within 45° of the
    bottom and D/8 = 1 cm of the wall). Measured on these 10 frames: 28° and 0.02 cm at
    Ω = 2, 2° and 0.50 cm at Ω = 10 (1560 and 1573 grain-frames above 3000 dyn)."""
    claims = {c.short: c for c in evaluate_claims([m["summary"] for m in beds.values()])}
    claim = claims["stress maximum at the bottom, near the wall"]
    for tag in ("02", "10"):
        sm = beds[tag]["summary"]["stress_maximum"]
        assert sm["events"] > 100, (tag, sm)  # judged on real load-bearing grains
    assert claim.verdict == HOLDS, claim.evidence
