"""The task a Dask worker runs for one run of a study: simulate, analyse, write the record.

:func:`run_task` gets a plain dict (picklable, no scene objects: the worker loads the scene from
the base file and the overrides itself) and returns a plain dict; it never raises for a failing
run. Taichi starts inside the worker on first use (:func:`tmill.runner.execute`); the analysis is
numpy and h5py only. Progress goes back to the client through Dask's event log: the step, the
fraction done and the phase, from the first kernel call on (settling and spin-up included).
"""

from __future__ import annotations

import contextlib
import io
import json
import os
import threading
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

from tmill.errors import RunFileError
from tmill.studies import regimes
from tmill.studies.files import atomic_write

__all__ = ["ANALYSIS_VERSION", "PROGRESS_TOPIC", "analyse_run", "one_line", "run_task"]

#: Bumped when the per-run analysis changes: older summaries are recomputed on the next sweep.
ANALYSIS_VERSION = 2
PROGRESS_TOPIC = "tmill-study-progress"
#: Seconds between two progress events of one run (worker side).
PROGRESS_INTERVAL = 2.0

#: One Taichi simulation per process at a time (Taichi is not thread-safe): matters only on a
#: cluster whose workers run several threads.
_TAICHI_LOCK = threading.Lock()


def one_line(exc: BaseException) -> str:
    """``"SimulationError: blow-up at step ..."``: an error as one line of text."""
    text = " ".join(str(exc).split())
    return f"{type(exc).__name__}: {text}" if text else type(exc).__name__


def analyse_run(path: str | os.PathLike) -> dict[str, Any]:
    """The per-run analysis of a study: ``{"summary": RunStatistics summary, "regime": metrics
    of tmill.studies.regimes plus "regime"}`` (JSON-ready; cgs units, angles in degrees).
    numpy/h5py only."""
    from tmill.analysis.grinding import grinding_accumulator
    from tmill.analysis.statistics import RunStatistics
    from tmill.analysis.summary import json_ready
    from tmill.io.runfile import RunFile

    summary = RunStatistics(extra=[grinding_accumulator()]).compute(path).summary()
    with RunFile(path) as rf:
        metrics = regimes.measure(rf)
        mill = rf.scene.mill
    metrics["regime"] = regimes.classify(metrics, mill.omega if mill is not None else 0.0)
    return json_ready({"summary": summary, "regime": metrics})


def _emit(run: str, fraction: float, state: str = "running", **extra: Any) -> None:
    """Tell the client (through Dask's event log) how far a run is: ``{"id", "fraction" (0..1),
    "state", and "step", "total", "phase" once running}``; silent outside a worker."""
    with contextlib.suppress(Exception):
        from distributed import get_worker

        get_worker().log_event(PROGRESS_TOPIC, {"id": run, "fraction": fraction, "state": state,
                                                **extra})


class _EventProgress:
    """The runner's :class:`~tmill.progress.RunProgress` in a worker: an event at the first
    report and then at most every PROGRESS_INTERVAL s (a run's first report carries the step it
    starts from, so a resumed run's rate on the client counts only its new steps)."""

    def __init__(self, run: str, total_steps: int,
                 emit: Callable[..., None] = _emit) -> None:
        self.run, self.total, self.emit = run, max(int(total_steps), 1), emit
        self._last: float | None = None

    def update(self, step: int, phase: str) -> None:
        now = time.monotonic()
        if self._last is None or now - self._last >= PROGRESS_INTERVAL:
            self._last = now
            self.emit(self.run, step / self.total, step=int(step), total=self.total,
                      phase=phase)

    def close(self) -> None: ...


def _resumable(h5: Path, scene: Any) -> bool:
    """``h5`` is an unfinished run of ``scene`` with a checkpoint (the rule of the sweep's
    plan, :func:`tmill.studies.dask_runner.plan_run`)."""
    from tmill.io.checkpoint import checkpoint_path
    from tmill.io.runfile import RunFile

    if not checkpoint_path(h5).exists():
        return False
    try:
        with RunFile(h5) as rf:
            return rf.status not in ("complete", "failed") and rf.scene == scene.config()
    except (RunFileError, OSError, KeyError, ValueError):
        return False


def _simulate(task: dict[str, Any]) -> str:
    """Run, resume or restart the task's run file; returns what was done."""
    from tmill import runner
    from tmill.scene import load_scene

    h5 = Path(task["run_file"])
    action = task["action"]
    kwargs = dict(progress=_EventProgress(task["id"], int(task["total_steps"])),
                  arch=task.get("arch", "cpu"), threads=task.get("threads"))
    scene = None
    if action != "resume":
        scene = load_scene(task["base"], overrides=task["overrides"])
        # Dask runs a task again when its worker dies: the attempt that died left this run's
        # checkpoint (the plan saw none, or it would have asked for a resume).
        if _resumable(h5, scene):
            action = "resume"
    if action == "resume":
        try:
            runner.execute(None, h5, resume=True, **kwargs)
            return "resume"
        except (RunFileError, OSError, KeyError, ValueError):
            action = "restart"  # unreadable file or checkpoint: start again
    if scene is None:
        scene = load_scene(task["base"], overrides=task["overrides"])
    runner.execute(scene, h5, overwrite=True, **kwargs)
    return action


def _earlier_simulation_seconds(summary_file: Path, stat: os.stat_result) -> float | None:
    """The simulation time of an earlier record of the same run file (an analysis-only task
    keeps it), or None."""
    with contextlib.suppress(OSError, ValueError, AttributeError):
        old = json.loads(summary_file.read_text())
        if (old.get("h5_size"), old.get("h5_mtime_ns")) == (stat.st_size, stat.st_mtime_ns):
            return old.get("simulation_seconds")
    return None


def run_task(task: dict[str, Any]) -> dict[str, Any]:
    """One run of a study, inside a Dask worker: simulate (unless ``action`` is "analyse"),
    analyse, write ``<id>.json`` and return ``{id, status, action, run_file, summary, regime,
    simulation_seconds, wall_seconds (s), error, worker_pid}``. Never raises for a failing run:
    the error is returned as one line."""
    # Before Taichi is imported: no banner, and no Python print buffer (Taichi enables it when
    # sys.stdout is not the console's, and then pays for it on every kernel call).
    os.environ.setdefault("ENABLE_TAICHI_HEADER_PRINT", "0")
    os.environ.setdefault("TI_ENABLE_PYBUF", "0")
    t0 = time.perf_counter()
    _emit(task["id"], 0.0, "started")
    h5 = Path(task["run_file"])
    result: dict[str, Any] = {"id": task["id"], "status": "failed", "action": task["action"],
                              "run_file": str(h5), "summary": None, "regime": None,
                              "wall_seconds": None, "error": "", "worker_pid": os.getpid()}
    try:
        sim_seconds = None
        if task["action"] != "analyse":
            with _TAICHI_LOCK, contextlib.redirect_stdout(io.StringIO()):
                result["action"] = _simulate(task)
            sim_seconds = time.perf_counter() - t0
        stat = h5.stat()
        if sim_seconds is None:
            sim_seconds = _earlier_simulation_seconds(Path(task["summary_file"]), stat)
        analysis = analyse_run(h5)
        result["simulation_seconds"] = sim_seconds
        record = {"id": task["id"], "analysis_version": ANALYSIS_VERSION,
                  "run_file": h5.name, "h5_size": stat.st_size, "h5_mtime_ns": stat.st_mtime_ns,
                  "simulation_seconds": sim_seconds, "wall_seconds": time.perf_counter() - t0,
                  **analysis}
        atomic_write(Path(task["summary_file"]), json.dumps(record, indent=1,
                                                           allow_nan=False) + "\n")
        result.update(status="complete", summary=analysis["summary"], regime=analysis["regime"])
    except Exception as exc:  # a TmillError or anything else: one run's failure, not the study's
        result["error"] = one_line(exc)
    result["wall_seconds"] = time.perf_counter() - t0
    return result
