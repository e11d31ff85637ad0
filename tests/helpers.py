"""Helpers shared by the tests (imported as ``from helpers import ...``)."""

from __future__ import annotations

from pathlib import Path

import h5py
import numpy as np

ROOT = Path(__file__).resolve().parents[1]
SCENES = ROOT / "scenes"


def assert_one_line_error(result, *needles: str, code: int = 2) -> None:
    """Exit code ``code``, exactly one line on stderr, no traceback, containing every needle."""
    err = result.stderr.strip()
    assert result.returncode == code, (result.returncode, result.stdout, result.stderr)
    assert "Traceback" not in result.stderr, result.stderr
    lines = [ln for ln in err.splitlines() if not ln.startswith("[Taichi]")]
    assert len(lines) == 1, lines
    for needle in needles:
        assert needle in lines[0], (needle, lines[0])


def datasets(path) -> dict[str, np.ndarray]:
    """Every dataset of an HDF5 file by path (read without HDF5's file lock)."""
    out: dict[str, np.ndarray] = {}
    with h5py.File(path, "r", locking=False) as f:
        f.visititems(lambda name, obj: out.__setitem__(name, obj[...])
                     if isinstance(obj, h5py.Dataset) else None)
    return out


def assert_same_datasets(a, b) -> None:
    """Two run files hold the same datasets, bit for bit."""
    da, db = datasets(a), datasets(b)
    assert da.keys() == db.keys()
    for k in da:
        assert da[k].dtype == db[k].dtype and da[k].shape == db[k].shape, k
        assert da[k].tobytes() == db[k].tobytes(), f"dataset {k} differs"
