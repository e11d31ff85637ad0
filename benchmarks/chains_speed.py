"""Force-chain labelling speed against N (a benchmark, not a test).

    python benchmarks/chains_speed.py [--sizes 800 10000 100000] [--repeat 20]

Configurations: a jittered triangular lattice of polydisperse discs (radii 0.075–0.09 cm, spacing
0.15 cm), contacts where discs overlap, F_N = k·overlap and P_i = Σ F_N with k chosen so that about
half the grains exceed the 1000 dyn threshold — a dense, loaded bed like the bottom of the mill.
Times ``label_chains`` (input checks included) with and without ``fn``; prints the median and the
best of ``--repeat`` calls and the time per grain, which stays flat if the cost is linear in N.
"""

from __future__ import annotations

import argparse
import platform
import time

import numpy as np

from tmill.analysis.chains import ForceChains, label_chains
from tmill.analysis.maps import close_pairs


def dense_bed(n: int, seed: int = 0) -> tuple[np.ndarray, ...]:
    """(position (N, 2) cm, radius (N,) cm, pressure (N,) dyn, pairs (M, 2), fn (M,) dyn)."""
    rng = np.random.default_rng(seed)
    spacing = 0.15
    cols = int(np.ceil(np.sqrt(n)))
    k = np.arange(n)
    row, col = k // cols, k % cols
    x = spacing * (col + 0.5 * (row % 2))
    y = spacing * np.sqrt(3.0) / 2.0 * row
    pos = np.stack([x, y], axis=1) + rng.uniform(-0.01, 0.01, (n, 2))
    rad = rng.uniform(0.075, 0.09, n)
    i, j = close_pairs(pos, rad)
    overlap = rad[i] + rad[j] - np.hypot(*(pos[i] - pos[j]).T)
    p = np.bincount(i, overlap, n) + np.bincount(j, overlap, n)
    stiffness = 1000.0 / np.median(p)  # half the grains above 1000 dyn
    fn = stiffness * overlap
    return pos, rad, stiffness * p, np.stack([i, j], axis=1), fn


def timeit(args: tuple, kwargs: dict, repeat: int) -> tuple[float, float]:
    """Median and best wall time (s) of ``label_chains(*args, **kwargs)``."""
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        label_chains(*args, **kwargs)
        times.append(time.perf_counter() - t0)
    return float(np.median(times)), float(np.min(times))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sizes", type=int, nargs="+", default=[800, 3000, 10000, 30000, 100000])
    ap.add_argument("--repeat", type=int, default=20)
    args = ap.parse_args()
    print(f"# {platform.processor() or platform.machine()}, python {platform.python_version()}, "
          f"numpy {np.__version__}")
    print(f"{'N':>8} {'contacts':>9} {'chains':>7} {'fn: median ms':>14} {'best ms':>8} "
          f"{'µs/grain':>9} {'no fn: median ms':>17}")
    for n in args.sizes:
        pos, rad, p, pairs, fn = dense_bed(n)
        fc = ForceChains().compute(pos, rad, p, pairs, fn=fn)
        label_chains(pos, rad, p, pairs, fn=fn)  # warm-up
        repeat = max(3, args.repeat if n <= 20000 else args.repeat // 4)
        med, best = timeit((pos, rad, p, pairs), {"fn": fn}, repeat)
        med_nofn, _ = timeit((pos, rad, p, pairs), {}, repeat)
        print(f"{n:>8} {len(pairs):>9} {fc.n_chains:>7} {1e3 * med:>14.3f} {1e3 * best:>8.3f} "
              f"{1e6 * med / n:>9.3f} {1e3 * med_nofn:>17.3f}")


if __name__ == "__main__":
    main()
