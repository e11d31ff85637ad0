"""Running a study on Dask distributed: one task per run, results gathered into ``results.csv``.

Layout of a study's output folder ``DIR``::

    DIR/study.json          the expanded study (provenance: every run's id and overrides)
    DIR/results.csv         one row per run: status, overrides, regime, analysis summary, error
    DIR/runs/<id>.h5        the run file of each run (written by the worker)
    DIR/runs/<id>.json      its analysis summary and regime metrics (written by the worker)
    DIR/plots/*.png         power draw, angles, regime map (tmill.studies.plots)

By default the runs execute on a ``distributed.LocalCluster`` of worker *processes* (one thread
each, started with the spawn method: a process that ran Taichi must never fork); with
``scheduler=ADDRESS`` on any existing Dask cluster, with ``cluster=ClusterSpec("slurm", ...)`` on
batch jobs it submits through dask-jobqueue (``DIR`` must then be on a file system the workers
share, and tmill must be installed on them). Each task (:func:`tmill.studies.worker.
run_task`) starts Taichi inside its worker on first use, writes its own run file, analyses it and
returns only its path and summary dict; the rows and ``results.csv`` are
:mod:`tmill.studies.results`, the printed progress :mod:`tmill.studies.progress`.

Robustness: a failing run becomes a ``failed`` row with its error and the others go on; a re-run
of the same study skips runs whose file is complete (and still matches the scene), re-analyses
complete runs without a summary, resumes interrupted runs from their checkpoint and restarts the
rest; ``results.csv`` is rewritten atomically after every result, so Ctrl-C loses no completed run.
"""

from __future__ import annotations

import contextlib
import json
import logging
import math
import os
import re
import shutil
import threading
import time
import uuid
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from tmill.errors import OutputError, RunFileError, TmillError
from tmill.studies.files import atomic_write
from tmill.studies.progress import ConsoleProgress, Live, Quiet, Report
from tmill.studies.results import StudyResults, base_row, columns, fill_row, write_results
from tmill.studies.study import RunSpec, Study, load_study
from tmill.studies.worker import ANALYSIS_VERSION, PROGRESS_TOPIC, one_line, run_task

__all__ = ["ClusterSpec", "StudyInterrupted", "connect", "default_out", "job_cluster", "plan_run",
           "run_study"]

log = logging.getLogger("tmill.sweep")
#: Seconds between two looks at the running tasks (client side).
POLL_INTERVAL = 0.25


# ----------------------------------------------------------------------------------------------
# Planning: what each run needs, from its files
# ----------------------------------------------------------------------------------------------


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
        return "restart", None, f"unreadable run file ({one_line(exc)})"
    if spec.scene is not None and stored != spec.scene.config():
        return "restart", None, "the scene changed since this run was made"
    if status == "complete":
        rec = _read_record(runs_dir / f"{spec.id}.json", h5)
        return ("skip", rec, "") if rec is not None else ("analyse", None, "")
    if ckpt.exists() and status != "failed":
        return "resume", None, f"run file {status}, checkpoint present"
    return "restart", None, f"run file {status}"


def _task(study: Study, spec: RunSpec, runs_dir: Path, action: str, note: str,
          threads: int | None, arch: str) -> dict[str, Any]:
    """The plain dict a worker gets for ``spec`` (see :func:`tmill.studies.worker.run_task`)."""
    return {
        "id": spec.id, "action": action, "base": str(study.base), "overrides": spec.overrides,
        "run_file": str(runs_dir / f"{spec.id}.h5"),
        "summary_file": str(runs_dir / f"{spec.id}.json"), "threads": threads, "arch": arch,
        "total_steps": spec.scene.schedule.total_steps if spec.scene else 1, "note": note,
    }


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
def _scheduler_client(distributed: Any, scheduler: str) -> Iterator[tuple[Any, str]]:
    try:
        c = distributed.Client(scheduler, timeout="15s")
    except (OSError, TimeoutError, ValueError, TypeError) as exc:
        raise TmillError(f"--scheduler {scheduler}: cannot connect to a Dask scheduler "
                         f"({one_line(exc)}); check the address (tcp://HOST:PORT)") from None
    try:
        yield c, f"the Dask cluster at {scheduler}"
    finally:
        c.close()


#: dask-jobqueue's cluster class for each ``--cluster`` choice.
JOB_CLUSTERS = {"slurm": "SLURMCluster", "pbs": "PBSCluster"}
_WALLTIME = re.compile(r"^(\d+-)?\d+(:\d\d){0,2}$")


@dataclass(frozen=True)
class ClusterSpec:
    """A batch-queue cluster for a sweep (dask-jobqueue). ``kind``: slurm or pbs; per job
    ``cores`` single-threaded worker processes sharing ``memory`` (e.g. "16GB") for ``walltime``
    ("HH:MM:SS"); ``queue``: the queue (partition); ``jobs``: how many (None: enough for one
    worker per run to do). What is None comes from dask-jobqueue's configuration."""

    kind: str
    queue: str | None = None
    cores: int | None = None
    memory: str | None = None
    walltime: str | None = None
    jobs: int | None = None

    def __post_init__(self) -> None:
        if self.kind not in JOB_CLUSTERS:
            raise TmillError(f"--cluster: unknown kind {self.kind!r}; choose "
                             f"{' or '.join(JOB_CLUSTERS)}")
        for name in ("cores", "jobs"):
            value = getattr(self, name)
            if value is not None and value < 1:
                raise TmillError(f"--{name}: must be at least 1")
        if self.walltime is not None and not _WALLTIME.match(self.walltime):
            raise TmillError(f"--walltime: {self.walltime!r} is not a duration; give HH:MM:SS, "
                             "e.g. 04:00:00")
        if self.memory is not None:
            from dask.utils import parse_bytes

            try:
                parse_bytes(self.memory)
            except (ValueError, TypeError):
                raise TmillError(f"--memory: {self.memory!r} is not a size; give e.g. 16GB"
                                 ) from None

    def job_count(self, workers: int) -> int:
        """Jobs to submit for ``workers`` worker processes (``jobs`` if given)."""
        return self.jobs or max(1, math.ceil(workers / (self.cores or 1)))


def require_jobqueue(kind: str) -> Any:
    """The dask_jobqueue module, or the one-line error saying how to install it."""
    try:
        import dask_jobqueue
    except ImportError:
        raise TmillError(f"--cluster {kind}: dask-jobqueue is not installed; pip install "
                         "'tmill[cluster]' (or 'dask-jobqueue>=0.8')") from None
    return dask_jobqueue


def job_cluster(spec: ClusterSpec, name: str = "tmill") -> Any:
    """A dask-jobqueue cluster for ``spec`` with no job submitted yet (``job_script()`` shows
    the script each job runs; :func:`connect` submits them). Its scheduler runs here."""
    jq = require_jobqueue(spec.kind)
    configure_dask()
    kwargs: dict[str, Any] = {k: v for k, v in (("queue", spec.queue), ("cores", spec.cores),
                              ("memory", spec.memory), ("walltime", spec.walltime))
                              if v is not None}
    if spec.cores:
        # One single-threaded worker per core: Taichi runs one simulation per process.
        kwargs["processes"] = spec.cores
    try:
        return getattr(jq, JOB_CLUSTERS[spec.kind])(
            job_name=name, silence_logs="error", scheduler_options={"dashboard_address": None},
            **kwargs)
    except ValueError as exc:
        raise TmillError(f"--cluster {spec.kind}: {one_line(exc)}; give --cores and --memory "
                         "(or set them in dask-jobqueue's jobqueue.yaml)") from None


@contextlib.contextmanager
def _job_client(distributed: Any, spec: ClusterSpec, workers: int) -> Iterator[tuple[Any, str]]:
    """A client of a new dask-jobqueue cluster scaled to ``spec.job_count(workers)`` jobs."""
    cluster = job_cluster(spec)
    try:
        submit = cluster.job_cls.submit_command
        if not shutil.which(submit):
            raise TmillError(f"--cluster {spec.kind}: {submit} not found on this machine; run "
                             "tmill sweep on the cluster's login node (or use --scheduler)")
        jobs = spec.job_count(workers)
        cluster.scale(jobs=jobs)
        c = distributed.Client(cluster)
    except BaseException:
        cluster.close()
        raise
    queue = f" in queue {spec.queue}" if spec.queue else ""
    try:
        yield c, (f"{jobs} {spec.kind} job{'s' * (jobs != 1)}{queue} (they start as the queue "
                  "lets them)")
    finally:
        with contextlib.suppress(Exception):
            c.close(timeout=10)
        with contextlib.suppress(Exception):
            cluster.close(timeout=10)


@contextlib.contextmanager
def connect(workers: int, scheduler: str | None = None, client: Any = None,
            cluster: ClusterSpec | None = None) -> Iterator[tuple[Any, str]]:
    """Yield ``(client, description)``: the given client, a client of the scheduler at
    ``scheduler``, of a new batch-queue ``cluster`` sized for ``workers`` workers, or of a new
    LocalCluster of ``workers`` spawned processes, one thread each."""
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
        with _scheduler_client(distributed, scheduler) as pair:
            yield pair
        return
    if cluster is not None:
        with _job_client(distributed, cluster, workers) as pair:
            yield pair
        return
    local = distributed.LocalCluster(
        n_workers=workers, threads_per_worker=1, processes=True, dashboard_address=None,
        silence_logs=logging.ERROR, preload=["tmill.studies.dask_runner"])
    c = distributed.Client(local)
    try:
        yield c, f"a local Dask cluster of {workers} worker process{'es' * (workers != 1)}"
    finally:
        with contextlib.suppress(Exception):
            c.close(timeout=10)
        with contextlib.suppress(Exception):
            local.close(timeout=10)


# ----------------------------------------------------------------------------------------------
# The driver
# ----------------------------------------------------------------------------------------------


class StudyInterrupted(KeyboardInterrupt):
    """Ctrl-C during a sweep, after results.csv was written; carries the partial results."""

    def __init__(self, results: StudyResults) -> None:
        self.results = results
        n = len(results.complete)
        super().__init__(f"interrupted: {n} of {len(results.rows)} runs complete "
                         f"({results.csv}); run the same command again to continue")


def default_out(study: Study) -> Path:
    """``sweeps/<study name>``."""
    return Path("sweeps") / study.name


class _Sweep:
    """The rows of one sweep and the tasks still to run: plans them, saves ``results.csv``
    after every change, and gathers the tasks' results as they arrive."""

    def __init__(self, study: Study, out: Path, report: Report) -> None:
        self.study, self.out, self.report = study, out, report
        self.runs_dir = out / "runs"
        self.cols = columns(study)
        self.rows: dict[str, dict[str, Any]] = {}
        self.tasks: list[dict[str, Any]] = []
        self.results = StudyResults(study, out, [])

    def ordered(self) -> list[dict[str, Any]]:
        return [self.rows[s.id] for s in self.study.runs]

    def save(self) -> None:
        self.results.rows = self.ordered()
        write_results(self.results.csv, self.cols, self.results.rows)

    def plan(self, threads: int | None, arch: str) -> None:
        """A row per run; runs that are complete and analysed are filled from their record,
        the others become tasks."""
        for spec in self.study.runs:
            row = base_row(self.study, spec, self.runs_dir)
            action, rec, note = plan_run(spec, self.runs_dir)
            if action == "skip":
                fill_row(row, rec["summary"], rec["regime"])
                row.update(status="complete", action="skip", wall_seconds=rec.get("wall_seconds"),
                           simulation_seconds=rec.get("simulation_seconds"))
            else:
                self.tasks.append(_task(self.study, spec, self.runs_dir, action, note, threads,
                                        arch))
            self.rows[spec.id] = row
        self.save()

    def take(self, future: Any, task: dict[str, Any]) -> dict[str, Any]:
        """The row of a finished task, filled from its result (or its failure)."""
        row = self.rows[task["id"]]
        if future.status == "finished":
            res = future.result()
            fill_row(row, res["summary"], res["regime"])
            row.update(status=res["status"], error=res["error"] or None, action=res["action"],
                       wall_seconds=res["wall_seconds"],
                       simulation_seconds=res.get("simulation_seconds"))
        else:
            exc = future.exception() if future.status == "error" else None
            row.update(status="failed", action=task["action"],
                       error=one_line(exc) if exc else f"task {future.status}")
        return row

    def interrupted(self, pending: dict[Any, dict[str, Any]]) -> None:
        for t in pending.values():
            self.rows[t["id"]].update(
                status="interrupted", action=t["action"],
                error="interrupted (Ctrl-C); the next sweep resumes or restarts it")
        self.save()


def _submit(c: Any, tasks: list[dict[str, Any]]) -> dict[Any, dict[str, Any]]:
    """Submit every task; cheap work first: analyses, then resumed runs, then new runs (study
    order within each)."""
    token = uuid.uuid4().hex[:8]
    rank = {"analyse": 2, "resume": 1}
    for t in tasks:
        log.debug("%s: %s%s", t["id"], t["action"], f" ({t['note']})" if t["note"] else "")
    return {c.submit(run_task, t, key=f"tmill-{t['id']}-{token}", pure=False,
                     priority=rank.get(t["action"], 0)): t
            for t in sorted(tasks, key=lambda t: -rank.get(t["action"], 0))}


def _execute(sweep: _Sweep, n: int, scheduler: str | None, client: Any,
             cluster: ClusterSpec | None = None) -> None:
    """Run the sweep's tasks on ``n`` workers (or the given cluster) until all are done;
    Ctrl-C marks the unfinished ones interrupted and raises :class:`StudyInterrupted`."""
    report, total = sweep.report, len(sweep.study.runs)
    done = total - len(sweep.tasks)
    live = Live({t["id"] for t in sweep.tasks})
    with connect(n, scheduler, client, cluster) as (c, where):
        report.message(f"running {len(sweep.tasks)} run{'s' * (len(sweep.tasks) != 1)} on "
                       f"{where}")
        with contextlib.suppress(Exception):
            c.subscribe_topic(PROGRESS_TOPIC, live.on_event)
        pending = _submit(c, sweep.tasks)
        try:
            while pending:
                for f in [f for f in pending if f.done()]:
                    t = pending.pop(f)
                    live.done(t["id"])
                    row = sweep.take(f, t)
                    f.release()
                    done += 1
                    sweep.save()
                    report.finished(done, total, row)
                if not pending:
                    break
                running = live.running()
                for rid in running:
                    sweep.rows[rid]["status"] = "running"
                report.status(done, total, len(sweep.results.failed), running)
                time.sleep(POLL_INTERVAL)
        except KeyboardInterrupt:
            report.close()
            sweep.interrupted(pending)
            with contextlib.suppress(Exception):
                c.cancel(list(pending), force=True)
            raise StudyInterrupted(sweep.results) from None
        finally:
            report.close()


def _prepare_out(study: Study, out: str | os.PathLike | None) -> Path:
    """The study folder (created, with ``runs/``), resolved; writes ``study.json``."""
    out = Path(out) if out is not None else default_out(study)
    try:
        (out / "runs").mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise OutputError(f"{out}: cannot create the study folder "
                          f"({exc.strerror or exc})") from None
    out = out.resolve()
    atomic_write(out / "study.json", json.dumps(study.describe(), indent=1, default=str) + "\n")
    return out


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
    progress: bool | None | ConsoleProgress = None,
    cluster: ClusterSpec | None = None,
) -> StudyResults:
    """Run a study (a study file, a dict or a :class:`Study`) into ``out`` (default
    ``sweeps/<name>``) and return its :class:`StudyResults`.

    ``workers``: processes of the local cluster (default: as many as there are runs to do, at most
    the CPU count); ``scheduler``: the address of an existing Dask scheduler instead; ``cluster``:
    a batch-queue cluster (SLURM, PBS) started for this sweep instead; ``client``: an existing
    ``distributed.Client`` instead of any. ``threads``: Taichi CPU threads per run (default 1,
    one core per worker). ``progress``: a line per finished run (the ``tmill.sweep`` logger,
    INFO) and bars per running run where :func:`tmill.progress.enabled` says so (None: decided
    there; False: nothing; a :class:`ConsoleProgress` of one's own). Ctrl-C raises
    :class:`StudyInterrupted` after writing results.csv.
    """
    if workers is not None and workers < 1:
        raise TmillError("--workers: must be at least 1")
    if cluster is not None and (scheduler or workers is not None):
        raise TmillError("--cluster starts its own workers; drop --scheduler and --workers "
                         "(size it with --jobs and --cores)")
    if not isinstance(study, Study):
        study = load_study(study)
    out = _prepare_out(study, out)
    report: Report = progress if isinstance(progress, ConsoleProgress) else (
        Quiet() if progress is False else ConsoleProgress(name=study.name))
    sweep = _Sweep(study, out, report)
    sweep.plan(threads, arch)
    total, todo = len(study.runs), len(sweep.tasks)
    report.message(f"study {study.name}: {total} runs, {total - todo} complete, {todo} to do "
                   f"→ {out}")
    if sweep.tasks:
        n = todo if cluster is not None else min(workers or os.cpu_count() or 1, todo)
        _execute(sweep, n, scheduler, client, cluster)
    results = sweep.results
    results.rows = sweep.ordered()
    if plots and results.complete:
        from tmill.studies.plots import draw_study_plots

        try:
            results.plots = draw_study_plots(results.rows, out / "plots", title=study.name)
        except Exception as exc:  # plots never cost the results
            report.message(f"plots not drawn: {one_line(exc)}")
    report.message(f"study {study.name}: {len(results.complete)} complete, "
                   f"{len(results.failed)} failed → {results.csv}")
    return results
