"""In-process A/B of two versions of tmill: the step's speed of this checkout against another.

    python benchmarks/ab_versions.py --base /path/to/other/checkout --sizes 800,100000

The other checkout's ``tmill`` package is copied into a temporary folder as ``tmill_base``
(imports rewritten), so both versions run in one process on one Taichi runtime. Each size's
bench drum (``tmill bench``'s steady state, prepared once and cached) is restored into one
Simulation per version; rounds alternate the two (and which goes first), each timing ``--steps``
steps, and the report is the median over rounds of the ratio base time / this time (≥ 1: this
checkout is faster). A shared, noisy machine moves both alike within a round.
"""

from __future__ import annotations

import argparse
import importlib
import re
import shutil
import statistics
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent


def load_base(checkout: Path, where: Path):
    """The other checkout's tmill, importable as ``tmill_base``."""
    dst = where / "tmill_base"
    shutil.copytree(checkout / "tmill", dst)
    for path in dst.rglob("*.py"):
        text = path.read_text()
        text = re.sub(r"^(\s*)(from|import) tmill\b", r"\1\2 tmill_base", text, flags=re.M)
        text = text.replace('"tmill.', '"tmill_base.')  # importlib names
        path.write_text(text)
    # Its shipped scenes, where a checkout's tmill looks for them (beside the package).
    (where / "scenes").symlink_to(checkout / "scenes", target_is_directory=True)
    sys.path.insert(0, str(where))
    return importlib.import_module("tmill_base")


def time_steps(sim, steps: int) -> float:
    t = time.perf_counter()
    sim.run(steps=steps)
    return time.perf_counter() - t


def ab(n: int, steps: int, rounds: int, base_pkg: str, threads: int | None) -> list[float]:
    ours = importlib.import_module("tmill.bench.speed")
    theirs = importlib.import_module(f"{base_pkg}.bench.speed")
    sim_a, _ = ours.prepared(n, threads=threads, log=print)
    sim_b, _ = theirs.prepared(n, threads=threads, log=print)
    for sim in (sim_a, sim_b):
        sim.steps_per_call = steps
        sim.run(steps=steps)  # compile and warm the caches
    ratios = []
    for r in range(rounds):
        if r % 2 == 0:
            ta, tb = time_steps(sim_a, steps), time_steps(sim_b, steps)
        else:
            tb, ta = time_steps(sim_b, steps), time_steps(sim_a, steps)
        ratios.append(tb / ta)
        print(f"  N = {n} round {r + 1}: this {1e6 * ta / steps:9.1f} µs/step, base "
              f"{1e6 * tb / steps:9.1f} µs/step, base/this {tb / ta:.3f}", flush=True)
    sim_a.close()
    sim_b.close()
    return ratios


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--base", type=Path, required=True, help="the other checkout's root")
    parser.add_argument("--sizes", default="800", help="comma-separated grain counts")
    parser.add_argument("--steps", type=int, default=4000, help="steps per timing")
    parser.add_argument("--rounds", type=int, default=11)
    parser.add_argument("--threads", type=int, default=None,
                        help="CPU threads (default: all; 1 keeps other tenants from skewing "
                        "one build's parallel step more than the other's)")
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        load_base(args.base.resolve(), Path(tmp))
        for n in (int(s) for s in args.sizes.split(",")):
            steps = args.steps if n <= 20_000 else max(50, args.steps // 40)
            ratios = ab(n, steps, args.rounds, "tmill_base", args.threads)
            print(f"N = {n}: median base/this {statistics.median(ratios):.3f} over "
                  f"{len(ratios)} rounds (min {min(ratios):.3f}, max {max(ratios):.3f})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
