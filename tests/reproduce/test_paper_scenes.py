"""The three paper scenes run end to end and their beds look as the paper describes.

Shortened schedules (0.5 s settle, 0.7 s spin-up, 0.2 s recorded) keep this under a minute; the
full-length runs (`tmill paper`) give the same picture: centre-of-mass angle 21.5° / 30.4° / 38.8°
and 2.5 % / 11.5 % / 21 % of the grains in flight above the drum axis at Ω = 2 / 10 / 19 rad/s.
"""

from __future__ import annotations

import numpy as np
import pytest

from helpers import SCENES
from tmill import runner
from tmill.io import RunFile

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
