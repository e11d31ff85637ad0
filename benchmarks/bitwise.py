"""Bitwise regression check: record run files of a fixed set of scenes, compare two sets.

A change meant to keep results must leave every HDF5 dataset of these runs byte-for-byte equal:

    python benchmarks/bitwise.py record OUT_BEFORE      # at the old commit
    python benchmarks/bitwise.py record OUT_AFTER       # at the new one
    python benchmarks/bitwise.py compare OUT_BEFORE OUT_AFTER

The set: the three paper scenes, the small test mill with the serial and the parallel step, the
normal force clamped and unclamped, and the Verlet integrator, and a box of straight walls.
``--only small`` records the small-mill variants alone (a minute), ``--jobs`` runs that many
``tmill run`` processes at once; ``compare --data-only`` judges the datasets alone (a change of
the file's metadata, e.g. its H5MD groups, is then counted but not fatal).
Attributes that depend on the machine or the code version (creator, package versions, author)
are not compared; the scene JSON and every dataset are.
"""

from __future__ import annotations

import argparse
import subprocess
import sys
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import h5py
import numpy as np

ROOT = Path(__file__).resolve().parent.parent
SMALL = "scenes/tests/small-mill.toml"
BOX = "scenes/tests/box.toml"
RUNS: dict[str, tuple[str, list[str]]] = {
    "omega02": ("scenes/mill-omega02.toml", []),
    "omega10": ("scenes/mill-omega10.toml", []),
    "omega19": ("scenes/mill-omega19.toml", []),
    "small-serial": (SMALL, ["engine.parallel=off", "mill.omega=19.0"]),
    "small-parallel": (SMALL, ["engine.parallel=on", "mill.omega=19.0"]),
    "small-clamp-serial": (SMALL, ["engine.parallel=off", "contact.clamp_normal=true"]),
    "small-clamp-parallel": (SMALL, ["engine.parallel=on", "contact.clamp_normal=true"]),
    "small-verlet": (SMALL, ["integrator.scheme=verlet", "integrator.dt=2e-6"]),
    "box-serial": (BOX, ["engine.parallel=off"]),
    "box-parallel": (BOX, ["engine.parallel=on"]),
    "box-clamp-serial": (BOX, ["engine.parallel=off", "contact.clamp_normal=true"]),
}
#: Attributes that legitimately differ between two builds of the same physics.
IGNORED_ATTRS = {"version", "name", "tmill_version", "taichi_version", "numpy_version",
                 "h5py_version", "python_version", "status", "extra_json"}


def record(out: Path, only: str | None, jobs: int) -> int:
    out.mkdir(parents=True, exist_ok=True)
    names = [n for n in RUNS if only is None or n.startswith(only)]

    def one(name: str) -> tuple[str, int, str]:
        scene, sets = RUNS[name]
        cmd = [sys.executable, "-m", "tmill", "run", scene, "--out", str(out / f"{name}.h5"),
               "--overwrite", "--quiet", "--threads", "2" if "parallel" in name else "1"]
        for s in sets:
            cmd += ["--set", s]
        proc = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True)
        return name, proc.returncode, proc.stderr.strip()

    failed = 0
    with ThreadPoolExecutor(max_workers=jobs) as pool:
        for name, rc, err in pool.map(one, names):
            print(f"{name}: rc {rc} {err}")
            failed += rc != 0
    return 1 if failed else 0


def _items(h5: h5py.File) -> dict[str, object]:
    found: dict[str, object] = {}

    def visit(path: str, obj: object) -> None:
        found[path] = obj

    h5.visititems(visit)
    return found


def _compare_file(a: Path, b: Path) -> list[str]:
    problems: list[str] = []
    with h5py.File(a, "r") as fa, h5py.File(b, "r") as fb:
        ia, ib = _items(fa), _items(fb)
        for path in sorted(set(ia) ^ set(ib)):
            problems.append(f"{path}: only in {'first' if path in ia else 'second'}")
        for path in sorted(set(ia) & set(ib)):
            oa, ob = ia[path], ib[path]
            if isinstance(oa, h5py.Dataset):
                xa, xb = oa[()], ob[()]
                if (np.asarray(xa).dtype != np.asarray(xb).dtype or np.shape(xa) != np.shape(xb)
                        or np.asarray(xa).tobytes() != np.asarray(xb).tobytes()):
                    problems.append(f"{path}: data differ")
            for key in set(oa.attrs) | set(ob.attrs):
                if key in IGNORED_ATTRS:
                    continue
                va, vb = oa.attrs.get(key), ob.attrs.get(key)
                if np.asarray(va).tobytes() != np.asarray(vb).tobytes():
                    problems.append(f"{path}@{key}: attribute differs")
    return problems


def compare(a: Path, b: Path, data_only: bool = False) -> int:
    """Compare the runs of two folders; 1 if any dataset differs (or, unless ``data_only``, any
    group or attribute)."""
    bad = 0
    files = sorted(p.name for p in a.glob("*.h5"))
    if not files:
        print(f"{a}: no run files")
        return 1
    for name in files:
        if not (b / name).exists():
            print(f"{name}: missing in {b}")
            bad += 1
            continue
        problems = _compare_file(a / name, b / name)
        data = [p for p in problems if p.endswith("data differ")]
        meta = [p for p in problems if p not in data]
        verdict = "datasets identical" if not data else f"{len(data)} datasets DIFFER"
        print(f"{name}: {verdict}; {len(meta)} metadata differences")
        for p in (data + ([] if data_only else meta))[:20]:
            print(f"    {p}")
        bad += bool(data) or (bool(meta) and not data_only)
    return 1 if bad else 0


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="what", required=True)
    rec = sub.add_parser("record", help="run the set into a folder")
    rec.add_argument("out", type=Path)
    rec.add_argument("--only", help="record only the runs whose name starts with this")
    rec.add_argument("--jobs", type=int, default=1)
    cmp = sub.add_parser("compare", help="compare two recorded folders dataset by dataset")
    cmp.add_argument("a", type=Path)
    cmp.add_argument("b", type=Path)
    cmp.add_argument("--data-only", action="store_true",
                     help="judge the datasets alone (metadata differences are counted, not fatal)")
    args = parser.parse_args()
    if args.what == "record":
        return record(args.out, args.only, args.jobs)
    return compare(args.a, args.b, args.data_only)


if __name__ == "__main__":
    sys.exit(main())
