"""Start-up cost: a fresh Python process up to its first recorded frame, warm and cold.

What a user waits for before ``tmill run`` starts stepping: the interpreter, ``import tmill``,
Taichi's initialisation, building the kernels (Taichi parses every kernel's Python AST in each
new process, then loads the compiled code from its offline cache — "warm" — or compiles it with
LLVM — "cold"), the start of the scheme, one step and one frame. Each measurement is a new
process (``subprocess``, never a fork of this one); "cold" points Taichi at an empty cache
directory (``TMILL_TAICHI_CACHE``), "warm" at one that the first cold run filled.
"""

from __future__ import annotations

import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from dataclasses import asdict, dataclass
from pathlib import Path

#: Run in the child: prints the times (s, from the child's first statement) of its stages.
_CHILD = r"""
import json, sys, time
t0 = time.perf_counter()
import tmill
from tmill.engine.simulation import Simulation
from tmill.scene import load_scene
t_import = time.perf_counter()
scene = load_scene(sys.argv[1])
sim = Simulation(scene)
t_init = time.perf_counter()
sim.run(steps=1)
sim.frame()
t_ready = time.perf_counter()
print(json.dumps({"import": t_import - t0, "simulation": t_init - t_import,
                  "first_frame": t_ready - t_init}))
"""


@dataclass
class StartupResult:
    kind: str  # "warm" or "cold"
    total_s: float  # median wall time of the whole process (interpreter start to exit)
    import_s: float  # medians of the stages inside the process
    simulation_s: float  # load the scene, init Taichi, build (load or compile) the kernels
    first_frame_s: float  # one step and one frame (their kernels' first use)
    repeats: int


def _once(scene: Path, cache: str) -> tuple[float, dict[str, float]]:
    env = dict(os.environ, TMILL_TAICHI_CACHE=cache)
    t = time.perf_counter()
    out = subprocess.run([sys.executable, "-c", _CHILD, str(scene)], env=env, check=True,
                         capture_output=True, text=True)
    total = time.perf_counter() - t
    return total, json.loads(out.stdout.strip().splitlines()[-1])


def measure_startup(scene: str | Path | None = None, repeats: int = 3) -> list[StartupResult]:
    """Cold and warm start-up of ``scene`` (default: the shipped default scene), ``repeats``
    processes each (median reported); every cold run gets its own empty cache."""
    from tmill.paths import scene_path

    scene = Path(scene) if scene else scene_path("mill-omega10.toml")
    runs: dict[str, list[tuple[float, dict[str, float]]]] = {"cold": [], "warm": []}
    with tempfile.TemporaryDirectory(prefix="tmill-startup-") as tmp:
        for k in range(repeats):
            runs["cold"].append(_once(scene, os.path.join(tmp, f"cold{k}")))
        warm = os.path.join(tmp, "cold0")  # filled by the first cold run
        for _ in range(repeats):
            runs["warm"].append(_once(scene, warm))
    results = []
    for kind in ("warm", "cold"):
        totals = [t for t, _ in runs[kind]]
        stage = {s: statistics.median(d[s] for _, d in runs[kind])
                 for s in ("import", "simulation", "first_frame")}
        results.append(StartupResult(kind, statistics.median(totals), stage["import"],
                                     stage["simulation"], stage["first_frame"], repeats))
    return results


def format_startup(results: list[StartupResult]) -> str:
    lines = ["start-up   process s   import s   scene+init+kernels s   first step+frame s",
             "-------   ---------   --------   --------------------   ------------------"]
    for r in results:
        lines.append(f"{r.kind:7s}   {r.total_s:9.2f}   {r.import_s:8.2f}   {r.simulation_s:20.2f}"
                     f"   {r.first_frame_s:18.2f}")
    return "\n".join(lines)


def startup_json(results: list[StartupResult]) -> list[dict]:
    return [asdict(r) for r in results]
