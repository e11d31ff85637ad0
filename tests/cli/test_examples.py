"""The scripts in examples/ run as documented (each in a fresh process, into a temporary
directory) and write what they promise."""

from __future__ import annotations

import csv
import subprocess
import sys

from helpers import ROOT


def run_example(name: str, *args: str):
    r = subprocess.run([sys.executable, str(ROOT / "examples" / name), *map(str, args)],
                       cwd=ROOT, capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stdout + r.stderr
    assert "Traceback" not in r.stderr
    return r


def test_custom_study(tmp_path):
    r = run_example("custom_study.py", tmp_path / "study")
    rows = list(csv.DictReader(open(tmp_path / "study" / "results.csv")))
    assert [float(x["omega"]) for x in rows] == [2.0, 10.0, 19.0]
    assert all(int(x["frames"]) > 0 for x in rows)
    for omega in ("2", "10", "19"):
        assert (tmp_path / "study" / f"omega-{omega}.h5").is_file()
    # Faster drums carry the charge further up the side: the centre of mass angle grows.
    angles = [float(x["com_angle_deg"]) for x in rows]
    assert angles == sorted(angles), angles
    assert "results.csv" in r.stdout


def test_custom_analysis(tmp_path):
    run_example("custom_analysis.py", tmp_path)
    lines = (tmp_path / "chain_load.csv").read_text().splitlines()
    assert lines[0].startswith("time_s,chains,chain_grains,load_share")
    share = [float(ln.split(",")[3]) for ln in lines[1:]]
    assert share and all(0.0 <= s <= 1.0 for s in share)
    assert (tmp_path / "chain_load.png").stat().st_size > 1000
