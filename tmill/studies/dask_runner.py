"""Running a study on Dask distributed: one task per run, results gathered into ``results.csv``.

Layout of a study's output folder ``DIR``::

    DIR/study.json          the expanded study (provenance: every run's id and overrides)
    DIR/results.csv         one row per run: status, overrides, regime, analysis summary, error
    DIR/runs/<id>.h5        the run file of each run (written by the worker)
    DIR/runs/<id>.json      its analysis summary and regime metrics (written by the worker)
    DIR/plots/*.png         power draw, angles, regime map (tmill.studies.plots)

By default the runs execute on a ``distributed.LocalCluster`` of worker *processes* (one thread
each, started with the spawn method: a process that ran Taichi must never fork); with
``scheduler=ADDRESS`` on any existing Dask cluster (``DIR`` must then be on a file system the
workers share, and tmill must be installed on them). Each task starts Taichi inside its worker on
first use (:func:`tmill.runner.execute`), writes its own run file, analyses it and returns only its
path and summary dict.

Robustness: a failing run becomes a ``failed`` row with its error and the others go on; a re-run
of the same study skips runs whose file is complete (and still matches the scene), re-analyses
complete runs without a summary, resumes interrupted runs from their checkpoint and restarts the
rest; ``results.csv`` is rewritten atomically after every result, so Ctrl-C loses no completed run.
"""

from __future__ import annotations

import contextlib
import csv
import io
import json
import logging
import math
import os
import sys
import threading
import time
import uuid
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from tmill.errors import OutputError, RunFileError, TmillError
from tmill.studies import regimes
from tmill.studies.study import RunSpec, Study, load_study

#: Bumped when the per-run analysis changes: older summaries are recomputed on the next sweep.
ANALYSIS_VERSION = 2
PROGRESS_TOPIC = "tmill-study-progress"
#: Seconds between two progress events of one run (worker side).
PROGRESS_INTERVAL = 2.0

#: Columns taken from the analysis summary (dotted paths into the summary dict).
SUMMARY_COLUMNS = (
    "frames", "time_end", "grains", "total_mass", "pressure_mean",
    "pressure_fraction_above.1000", "pressure_fraction_above.3000", "chains_per_frame",
    "chain_grain_fraction", "chain_length_mean", "chain_length_max", "chain_length_decay.L0",
    "chain_length_decay.L0_err", "com_x_mean", "com_y_mean", "com_angle_deg",
    "kinetic_energy_mean", "wall_torque_mean", "wall_torque_sem", "gravity_torque_mean",
    "torque_balance.relative_difference", "power_draw", "power_draw_W", "power_from_wall_work",
)
DERIVED_COLUMNS = ("omega", "omega_c", "omega_over_omega_c", "froude", "regime",
                   "expected_regimes")
TAIL_COLUMNS = ("power_draw_sem", "simulation_seconds", "wall_seconds", "action", "run_file",
                "error")

STATUSES = ("pending", "running", "complete", "failed", "interrupted")


# ----------------------------------------------------------------------------------------------
# Worker side
# ----------------------------------------------------------------------------------------------

#: One Taichi simulation per process at a time (Taichi is not thread-safe): matters only on a
#: cluster whose workers run several threads.
_TAICHI_LOCK = threading.Lock()


def analyse_run(path: str | os.PathLike) -> dict[str, Any]:
    """The per-run analysis of a study: ``{"summary": RunStatistics summary, "regime": metrics
    of tmill.studies.regimes plus "regime"}`` (JSON-ready). numpy/h5py only."""
    from tmill.analysis.statistics import RunStatistics, _json_ready
    from tmill.io.runfile import RunFile

    summary = RunStatistics().compute(path).summary()
    with RunFile(path) as rf:
        metrics = regimes.measure(rf)
        omega = float((rf.scene.get("mill") or {}).get("omega", 0.0))
    metrics["regime"] = regimes.classify(metrics, omega)
    return _json_ready({"summary": summary, "regime": metrics})


def _emit(run: str, fraction: float, state: str = "running") -> None:
    """Tell the client (through Dask's event log) how far a run is; silent outside a worker."""
    with contextlib.suppress(Exception):
        from distributed import get_worker

        get_worker().log_event(PROGRESS_TOPIC, {"id": run, "fraction": fraction, "state": state})


def _progress_hook(run: str, total_steps: int) -> Callable[[Any], None]:
    last = [time.monotonic()]

    def hook(frame: Any) -> None:
        now = time.monotonic()
        if now - last[0] >= PROGRESS_INTERVAL:
            last[0] = now
            _emit(run, frame.step / max(total_steps, 1))

    return hook


def _one_line(exc: BaseException) -> str:
    text = " ".join(str(exc).split())
    return f"{type(exc).__name__}: {text}" if text else type(exc).__name__


def _atomic_write(path: Path, text: str) -> None:
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    with open(tmp, "w", newline="") as fh:
        fh.write(text)
        fh.flush()
        os.fsync(fh.fileno())
    os.replace(tmp, path)


def _simulate(task: dict[str, Any]) -> str:
    """Run, resume or restart the task's run file; returns what was done."""
    from tmill import runner
    from tmill.scene import load_scene

    h5 = Path(task["run_file"])
    action = task["action"]
    hook = _progress_hook(task["id"], int(task["total_steps"]))
    kwargs = dict(progress=False, arch=task.get("arch", "cpu"), threads=task.get("threads"),
                  on_frame=hook)
    if action == "resume":
        try:
            runner.execute(None, h5, resume=True, **kwargs)
            return "resume"
        except (RunFileError, OSError, KeyError, ValueError):
            action = "restart"  # unreadable file or checkpoint: start again
    scene = load_scene(task["base"], overrides=task["overrides"])
    runner.execute(scene, h5, overwrite=True, **kwargs)
    return action


def run_task(task: dict[str, Any]) -> dict[str, Any]:
    """One run of a study, inside a Dask worker: simulate (unless ``action`` is "analyse"),
    analyse, write ``<id>.json`` and return ``{id, status, action, run_file, summary, regime,
    wall_seconds, error}``. Never raises for a failing run: the error is returned as one line."""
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
        if sim_seconds is None:  # keep the simulation time of an earlier record of this file
            with contextlib.suppress(OSError, ValueError, AttributeError):
                old = json.loads(Path(task["summary_file"]).read_text())
                if (old.get("h5_size"), old.get("h5_mtime_ns")) == (stat.st_size,
                                                                   stat.st_mtime_ns):
                    sim_seconds = old.get("simulation_seconds")
        analysis = analyse_run(h5)
        result["simulation_seconds"] = sim_seconds
        record = {"id": task["id"], "analysis_version": ANALYSIS_VERSION,
                  "run_file": h5.name, "h5_size": stat.st_size, "h5_mtime_ns": stat.st_mtime_ns,
                  "simulation_seconds": sim_seconds, "wall_seconds": time.perf_counter() - t0,
                  **analysis}
        _atomic_write(Path(task["summary_file"]), json.dumps(record, indent=1,
                                                            allow_nan=False) + "\n")
        result.update(status="complete", summary=analysis["summary"], regime=analysis["regime"])
    except TmillError as exc:
        result["error"] = _one_line(exc)
    except Exception as exc:  # anything else is still one run's failure, not the study's
        result["error"] = _one_line(exc)
    result["wall_seconds"] = time.perf_counter() - t0
    return result


# ----------------------------------------------------------------------------------------------
# Client side: planning, rows, results.csv
# ----------------------------------------------------------------------------------------------


def _stored(scene: Any) -> dict[str, Any]:
    """What the runner stores as the scene (absent tables dropped), through a JSON round trip."""
    return json.loads(json.dumps({k: v for k, v in scene.data.items() if v is not None},
                                 sort_keys=True))


def _read_record(path: Path, h5: Path) -> dict[str, Any] | None:
    """A run's summary record if it is current for the run file ``h5``, else None."""
    try:
        rec = json.loads(path.read_text())
        stat = h5.stat()
    except (OSError, ValueError):
        return None
    if (not isinstance(rec, dict) or rec.get("analysis_version") != ANALYSIS_VERSION
            or rec.get("h5_size") != stat.st_size or rec.get("h5_mtime_ns") != stat.st_mtime_ns
            or not isinstance(rec.get("summary"), dict)):
        return None
    return rec


def plan_run(spec: RunSpec, runs_dir: Path) -> tuple[str, dict[str, Any] | None, str]:
    """What a sweep must do for ``spec``: ``(action, record, note)`` with action one of
    ``skip`` (complete and analysed: ``record`` holds the summary), ``analyse``, ``resume``,
    ``restart`` (an incomplete, stale or unreadable file) or ``run`` (no file yet)."""
    from tmill.io.runfile import RunFile

    h5 = runs_dir / f"{spec.id}.h5"
    ckpt = h5.with_name(h5.name + ".ckpt")
    if not h5.exists():
        return "run", None, ""
    try:
        with RunFile(h5) as rf:
            status, stored = rf.status, rf.scene
    except (RunFileError, OSError, KeyError, ValueError) as exc:
        return "restart", None, f"unreadable run file ({_one_line(exc)})"
    if spec.scene is not None and stored != _stored(spec.scene):
        return "restart", None, "the scene changed since this run was made"
    if status == "complete":
        rec = _read_record(runs_dir / f"{spec.id}.json", h5)
        return ("skip", rec, "") if rec is not None else ("analyse", None, "")
    if ckpt.exists() and status != "failed":
        return "resume", None, f"run file {status}, checkpoint present"
    return "restart", None, f"run file {status}"


def _get(d: dict[str, Any] | None, dotted: str) -> Any:
    node: Any = d
    for part in dotted.split("."):
        if not isinstance(node, dict) or part not in node:
            return None
        node = node[part]
    return node


def columns(study: Study) -> list[str]:
    """The columns of ``results.csv`` for ``study``."""
    return ["id", "status", *study.override_keys, *DERIVED_COLUMNS, *regimes.METRICS,
            *SUMMARY_COLUMNS, *TAIL_COLUMNS]


def base_row(study: Study, spec: RunSpec, runs_dir: Path) -> dict[str, Any]:
    """A row with the run's overrides and drum numbers, before any result."""
    row: dict[str, Any] = dict.fromkeys(columns(study))
    row.update(id=spec.id, status="pending")
    for k in study.override_keys:
        row[k] = spec.overrides.get(k)
    sc = spec.scene
    if sc is not None and sc.has_drum:
        omega, d, g = sc.drum_omega, float(sc.drum_diameter), sc.gravity
        oc = regimes.critical_omega(d, g)
        fr = regimes.froude(omega, d, g)
        row.update(omega=omega, omega_c=oc, omega_over_omega_c=omega / oc if oc else None,
                   froude=fr, expected_regimes="/".join(regimes.expected_regimes(fr)))
    row["run_file"] = str(Path(runs_dir.name) / f"{spec.id}.h5")
    return row


def fill_row(row: dict[str, Any], summary: dict[str, Any] | None,
             regime: dict[str, Any] | None) -> dict[str, Any]:
    for k in SUMMARY_COLUMNS:
        row[k] = _get(summary, k)
    for k in regimes.METRICS:
        row[k] = (regime or {}).get(k)
    row["regime"] = (regime or {}).get("regime")
    sem, omega = _get(summary, "wall_torque_sem"), row.get("omega")
    row["power_draw_sem"] = abs(omega) * sem if sem is not None and omega is not None else None
    return row


def _cell(v: Any) -> str:
    if v is None:
        return ""
    if isinstance(v, bool):
        return str(v).lower()
    if isinstance(v, float):
        return repr(v) if math.isfinite(v) else ""
    if isinstance(v, (list, dict)):
        return json.dumps(v, separators=(",", ":"))
    return str(v)


def write_results(path: Path, cols: list[str], rows: Iterable[dict[str, Any]]) -> None:
    """Write ``results.csv`` atomically (a kill leaves the old or the new file, never half)."""
    buf = io.StringIO()
    w = csv.writer(buf)
    w.writerow(cols)
    for row in rows:
        w.writerow([_cell(row.get(c)) for c in cols])
    try:
        _atomic_write(path, buf.getvalue())
    except OSError as exc:
        raise OutputError(f"{path}: cannot write ({exc.strerror or exc}); "
                          "check the folder") from None


def read_results(path: str | os.PathLike) -> list[dict[str, Any]]:
    """Rows of a ``results.csv``: numbers as float (empty cells None), other cells as text."""

    def conv(v: str) -> Any:
        if v == "":
            return None
        try:
            return float(v)
        except ValueError:
            return v

    try:
        with open(path, newline="") as fh:
            return [{k: conv(v) for k, v in r.items()} for r in csv.DictReader(fh)]
    except OSError as exc:
        raise OutputError(f"{path}: cannot read ({exc.strerror or exc})") from None


# ----------------------------------------------------------------------------------------------
# Progress display
# ----------------------------------------------------------------------------------------------


def _clock(seconds: float) -> str:
    if not math.isfinite(seconds):
        return "?"
    s = int(round(seconds))
    return f"{s // 3600}h{s % 3600 // 60:02d}m" if s >= 3600 else f"{s // 60}m{s % 60:02d}s"


class ConsoleProgress:
    """One line per finished run on ``stream``; on a terminal also a self-overwriting status
    line (runs done / running / failed, per-run progress of the running ones, elapsed, ETA)."""

    def __init__(self, stream: Any = None, live: bool | None = None) -> None:
        self.stream = stream or sys.stderr
        self.live = bool(self.stream.isatty()) if live is None else live
        self._width = 0

    def _clear(self) -> None:
        if self._width:
            self.stream.write("\r" + " " * self._width + "\r")
            self._width = 0

    def message(self, text: str) -> None:
        self._clear()
        self.stream.write(text + "\n")
        self.stream.flush()

    def finished(self, done: int, total: int, row: dict[str, Any]) -> None:
        w = len(str(total))
        bits = [f"[{done:>{w}}/{total}] {row['status']:<9} {row['id']}"]
        if row["status"] == "complete":
            if row.get("regime"):
                bits.append(f"{row['regime']:<12}")
            p = row.get("power_draw_W")
            if p is not None:
                bits.append(f"P = {p:.3g} W")
        elif row.get("error"):
            bits.append(row["error"])
        if row.get("wall_seconds") is not None:
            bits.append(f"({_clock(row['wall_seconds'])}, {row.get('action')})")
        self.message("  ".join(bits))

    def status(self, done: int, total: int, failed: int, running: dict[str, float],
               elapsed: float, eta: float) -> None:
        if not self.live:
            return
        runs = " ".join(f"{k.rsplit('-', 1)[0]}:{100 * v:.0f}%" for k, v in running.items())
        line = (f"{done}/{total} done, {failed} failed, {len(running)} running {runs} | "
                f"{_clock(elapsed)} elapsed, ETA {_clock(eta)}")[:150]
        self._clear()
        self.stream.write(line)
        self.stream.flush()
        self._width = len(line)


class _Quiet:
    def message(self, text: str) -> None: ...
    def finished(self, *a: Any) -> None: ...
    def status(self, *a: Any) -> None: ...


# ----------------------------------------------------------------------------------------------
# Clusters
# ----------------------------------------------------------------------------------------------


def dask_setup(worker: Any = None) -> None:
    """Preload of the local cluster's workers: Ctrl-C at the terminal reaches the whole process
    group, but only the client should act on it (it writes results.csv, then closes the cluster,
    which ends the workers); a worker that also took it would print tracebacks and, worse, keep
    its running task alive until it finished."""
    import signal

    if threading.current_thread() is threading.main_thread():
        signal.signal(signal.SIGINT, signal.SIG_IGN)


def configure_dask() -> None:
    """Spawned worker processes (a process that ran Taichi hangs if it forks)."""
    import dask

    dask.config.set({"distributed.worker.multiprocessing-method": "spawn"})


@contextlib.contextmanager
def connect(workers: int, scheduler: str | None = None, client: Any = None):
    """Yield ``(client, description)``: the given client, a client of the scheduler at
    ``scheduler``, or a new LocalCluster of ``workers`` spawned processes, one thread each."""
    if client is not None:
        yield client, "the given Dask client"
        return
    try:
        import distributed
    except ImportError:
        raise TmillError("Dask distributed is not installed; pip install 'tmill[studies]' "
                         "(or 'distributed>=2024.1')") from None
    configure_dask()
    if scheduler:
        try:
            c = distributed.Client(scheduler, timeout="15s")
        except (OSError, TimeoutError, ValueError, TypeError) as exc:
            raise TmillError(f"--scheduler {scheduler}: cannot connect to a Dask scheduler "
                             f"({_one_line(exc)}); check the address (tcp://HOST:PORT)") from None
        try:
            yield c, f"the Dask cluster at {scheduler}"
        finally:
            c.close()
        return
    cluster = distributed.LocalCluster(
        n_workers=workers, threads_per_worker=1, processes=True, dashboard_address=None,
        silence_logs=logging.ERROR, preload=["tmill.studies.dask_runner"])
    c = distributed.Client(cluster)
    try:
        yield c, f"a local Dask cluster of {workers} worker process{'es' * (workers != 1)}"
    finally:
        with contextlib.suppress(Exception):
            c.close(timeout=10)
        with contextlib.suppress(Exception):
            cluster.close(timeout=10)


# ----------------------------------------------------------------------------------------------
# The driver
# ----------------------------------------------------------------------------------------------


@dataclass
class StudyResults:
    """What :func:`run_study` returns: the study, its folder, one row per run (study order)."""

    study: Study
    out: Path
    rows: list[dict[str, Any]]
    plots: list[Path] = field(default_factory=list)

    @property
    def csv(self) -> Path:
        return self.out / "results.csv"

    @property
    def complete(self) -> list[dict[str, Any]]:
        return [r for r in self.rows if r["status"] == "complete"]

    @property
    def failed(self) -> list[dict[str, Any]]:
        return [r for r in self.rows if r["status"] == "failed"]

    def row(self, run_id: str) -> dict[str, Any]:
        for r in self.rows:
            if r["id"] == run_id:
                return r
        raise KeyError(run_id)

    def summary(self, run_id: str) -> dict[str, Any]:
        """The full analysis record of a run (``runs/<id>.json``)."""
        return json.loads((self.out / "runs" / f"{run_id}.json").read_text())

    def to_pandas(self):  # pragma: no cover - pandas is optional
        import pandas as pd

        return pd.DataFrame(self.rows, columns=columns(self.study))


class StudyInterrupted(KeyboardInterrupt):
    """Ctrl-C during a sweep, after results.csv was written; carries the partial results."""

    def __init__(self, results: StudyResults) -> None:
        self.results = results
        n = len(results.complete)
        super().__init__(f"interrupted: {n} of {len(results.rows)} runs complete "
                         f"({results.csv}); run the same command again to continue")


def default_out(study: Study) -> Path:
    return Path("sweeps") / study.name


def run_study(
    study: str | os.PathLike | dict[str, Any] | Study,
    out: str | os.PathLike | None = None,
    workers: int | None = None,
    scheduler: str | None = None,
    *,
    client: Any = None,
    threads: int | None = 1,
    arch: str = "cpu",
    plots: bool = True,
    progress: bool | ConsoleProgress = True,
) -> StudyResults:
    """Run a study (a study file, a dict or a :class:`Study`) into ``out`` (default
    ``sweeps/<name>``) and return its :class:`StudyResults`.

    ``workers``: processes of the local cluster (default: as many as there are runs to do, at most
    the CPU count); ``scheduler``: the address of an existing Dask scheduler instead; ``client``:
    an existing ``distributed.Client`` instead of either. ``threads``: Taichi CPU threads per run
    (default 1, one core per worker). ``progress``: print a line per run on stderr (a
    :class:`ConsoleProgress` to choose the stream). Ctrl-C raises :class:`StudyInterrupted` after
    writing results.csv.
    """
    if workers is not None and workers < 1:
        raise TmillError("--workers: must be at least 1")
    if not isinstance(study, Study):
        study = load_study(study)
    out = Path(out) if out is not None else default_out(study)
    runs_dir = out / "runs"
    try:
        runs_dir.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise OutputError(f"{out}: cannot create the study folder "
                          f"({exc.strerror or exc})") from None
    out = out.resolve()
    runs_dir = out / "runs"
    report = progress if isinstance(progress, ConsoleProgress) else (
        ConsoleProgress() if progress else _Quiet())
    cols = columns(study)
    _atomic_write(out / "study.json", json.dumps(study.describe(), indent=1, default=str) + "\n")

    rows: dict[str, dict[str, Any]] = {}
    tasks: list[dict[str, Any]] = []
    for spec in study.runs:
        row = base_row(study, spec, runs_dir)
        action, rec, note = plan_run(spec, runs_dir)
        if action == "skip":
            fill_row(row, rec["summary"], rec["regime"])
            row.update(status="complete", action="skip", wall_seconds=rec.get("wall_seconds"),
                       simulation_seconds=rec.get("simulation_seconds"))
        else:
            tasks.append({
                "id": spec.id, "action": action, "base": str(study.base),
                "overrides": spec.overrides, "run_file": str(runs_dir / f"{spec.id}.h5"),
                "summary_file": str(runs_dir / f"{spec.id}.json"), "threads": threads,
                "arch": arch, "total_steps": spec.scene.total_steps if spec.scene else 1,
                "note": note,
            })
        rows[spec.id] = row
    ordered = lambda: [rows[s.id] for s in study.runs]  # noqa: E731
    csv_path = out / "results.csv"
    write_results(csv_path, cols, ordered())
    total = len(study.runs)
    skipped = total - len(tasks)
    report.message(f"study {study.name}: {total} runs, {skipped} complete, {len(tasks)} to do "
                   f"→ {out}")
    results = StudyResults(study, out, ordered())
    if tasks:
        n = min(workers or os.cpu_count() or 1, len(tasks))
        _execute(tasks, rows, n, scheduler, client, report, skipped, total,
                 lambda: write_results(csv_path, cols, ordered()), results, ordered)
    results.rows = ordered()
    if plots and results.complete:
        from tmill.studies.plots import draw_study_plots

        try:
            results.plots = draw_study_plots(results.rows, out / "plots", title=study.name)
        except Exception as exc:  # plots never cost the results
            report.message(f"plots not drawn: {_one_line(exc)}")
    nf = len(results.failed)
    report.message(f"study {study.name}: {len(results.complete)} complete, {nf} failed → "
                   f"{csv_path}")
    return results


def _execute(tasks, rows, n, scheduler, client, report, skipped, total, save, results, ordered):
    running: dict[str, float] = {}
    lock = threading.Lock()

    ids = {t["id"] for t in tasks}

    def on_event(event: Any) -> None:  # runs in the client's event-loop thread
        _, msg = event
        if isinstance(msg, dict) and msg.get("id") in ids and msg["id"] not in finished_ids:
            with lock:
                running[msg["id"]] = float(msg.get("fraction", 0.0))

    t0 = time.perf_counter()
    done = skipped
    durations: list[float] = []
    finished_ids: set[str] = set()
    with connect(n, scheduler, client) as (c, where):
        report.message(f"running {len(tasks)} run{'s' * (len(tasks) != 1)} on {where}")
        with contextlib.suppress(Exception):
            c.subscribe_topic(PROGRESS_TOPIC, on_event)
        token = uuid.uuid4().hex[:8]
        # Cheap work first: analyses, then resumed runs, then new runs (study order within each).
        rank = {"analyse": 2, "resume": 1}
        futures = {c.submit(run_task, t, key=f"tmill-{t['id']}-{token}", pure=False,
                            priority=rank.get(t["action"], 0)): t
                   for t in sorted(tasks, key=lambda t: -rank.get(t["action"], 0))}
        for t in tasks:
            rows[t["id"]]["status"] = "pending"
        pending = dict(futures)
        try:
            while pending:
                finished = [f for f in pending if f.done()]
                for f in finished:
                    t = pending.pop(f)
                    row = rows[t["id"]]
                    with lock:
                        finished_ids.add(t["id"])
                        running.pop(t["id"], None)
                    if f.status == "finished":
                        res = f.result()
                        fill_row(row, res["summary"], res["regime"])
                        row.update(status=res["status"], error=res["error"] or None,
                                   action=res["action"], wall_seconds=res["wall_seconds"],
                                   simulation_seconds=res.get("simulation_seconds"))
                        if res["status"] == "complete":
                            durations.append(res["wall_seconds"])
                    else:
                        exc = f.exception() if f.status == "error" else None
                        row.update(status="failed", action=t["action"],
                                   error=_one_line(exc) if exc else f"task {f.status}")
                    f.release()
                    done += 1
                    save()
                    report.finished(done, total, row)
                if not pending:
                    break
                with lock:
                    live = dict(running)
                for rid in live:
                    rows[rid]["status"] = "running"
                elapsed = time.perf_counter() - t0
                mean = sum(durations) / len(durations) if durations else math.nan
                eta = mean * len(pending) / n if durations else math.inf
                report.status(done, total, len(results.failed), live, elapsed, eta)
                time.sleep(0.25)
        except KeyboardInterrupt:
            for t in pending.values():
                row = rows[t["id"]]
                row.update(status="interrupted", action=t["action"],
                           error="interrupted (Ctrl-C); the next sweep resumes or restarts it")
            save()
            with contextlib.suppress(Exception):
                c.cancel(list(pending), force=True)
            results.rows = ordered()
            raise StudyInterrupted(results) from None
