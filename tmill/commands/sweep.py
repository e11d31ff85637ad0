"""``tmill sweep STUDY.toml``: run a parameter study on Dask distributed.

    tmill sweep STUDY.toml [--out DIR] [--workers N | --scheduler ADDRESS |
                           --cluster slurm|pbs [--queue Q] [--cores C] [--memory M]
                           [--walltime HH:MM:SS] [--jobs J]] [--threads T] [--no-plots]
                           [--dry-run] [-q | -v] [--progress | --no-progress]
"""

from __future__ import annotations

import argparse
import logging

log = logging.getLogger("tmill.sweep")
#: The batch-queue options, all of which need --cluster.
CLUSTER_OPTIONS = ("queue", "cores", "memory", "walltime", "jobs")


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "sweep", help="run a parameter study (a study file) on Dask distributed",
        description="Expand a study file into runs of its base scene, run them on a local Dask "
        "cluster (or an existing one with --scheduler), analyse and classify each run, and "
        "write DIR/results.csv, DIR/runs/<id>.h5 and DIR/plots/. Re-running the same command "
        "skips complete runs and resumes or restarts the others.",
    )
    p.add_argument("study", metavar="STUDY.toml", help="study file (docs/studies.md)")
    p.add_argument("--out", metavar="DIR", help="output folder (default: sweeps/<study name>)")
    p.add_argument("--workers", type=int, default=None, metavar="N",
                   help="worker processes of the local cluster (default: one per run to do, at "
                   "most the number of CPUs)")
    p.add_argument("--scheduler", metavar="ADDRESS",
                   help="use the existing Dask cluster at ADDRESS (e.g. tcp://10.0.0.5:8786) "
                   "instead of a local one; DIR must be on a file system its workers share")
    p.add_argument("--threads", type=int, default=1, metavar="T",
                   help="Taichi CPU threads per run (default 1)")
    p.add_argument("--no-plots", action="store_true", help="do not draw DIR/plots/")
    p.add_argument("--dry-run", action="store_true",
                   help="list the runs and what a sweep would do with each, run nothing")
    _cluster_options(p)
    p.set_defaults(func=main)


def _cluster_options(p: argparse.ArgumentParser) -> None:
    g = p.add_argument_group(
        "batch-queue clusters", "start the workers as jobs of SLURM or PBS through dask-jobqueue "
        "(pip install 'tmill[cluster]'); run on the login node, with DIR on a file system the "
        "nodes share. Options not given come from dask-jobqueue's jobqueue.yaml.")
    g.add_argument("--cluster", choices=("slurm", "pbs"),
                   help="submit the workers as jobs of this batch system")
    g.add_argument("--queue", metavar="Q", help="queue (SLURM partition) of the jobs")
    g.add_argument("--cores", type=int, metavar="C",
                   help="cores per job: as many single-threaded worker processes")
    g.add_argument("--memory", metavar="SIZE", help="memory per job, e.g. 16GB")
    g.add_argument("--walltime", metavar="HH:MM:SS", help="time limit per job")
    g.add_argument("--jobs", type=int, metavar="J",
                   help="jobs to submit (default: one worker per run to do)")


def _cluster_spec(args: argparse.Namespace):
    """The --cluster options as a ClusterSpec (None without --cluster); misuse is one line."""
    from tmill.errors import TmillError
    from tmill.studies.dask_runner import ClusterSpec, require_jobqueue

    given = [o for o in CLUSTER_OPTIONS if getattr(args, o) is not None]
    if not args.cluster:
        if given:
            raise TmillError(f"--{given[0]}: sizes a batch-queue cluster; add --cluster slurm "
                             "or --cluster pbs")
        return None
    if args.scheduler or args.workers is not None:
        raise TmillError("--cluster starts its own workers; drop --scheduler and --workers "
                         "(size it with --jobs and --cores)")
    require_jobqueue(args.cluster)  # before the options: reading --memory needs dask
    return ClusterSpec(args.cluster, **{o: getattr(args, o) for o in CLUSTER_OPTIONS})


def main(args: argparse.Namespace) -> int:
    from pathlib import Path

    from tmill.errors import TmillError
    from tmill.studies import dask_runner
    from tmill.studies.study import load_study

    if args.workers is not None and args.workers < 1:
        raise TmillError("--workers: must be at least 1")
    if args.threads is not None and args.threads < 1:
        raise TmillError("--threads: must be at least 1")
    if args.workers is not None and args.scheduler:
        raise TmillError("--workers sizes the local cluster; drop it with --scheduler")
    cluster = _cluster_spec(args)
    study = load_study(args.study)
    out = Path(args.out) if args.out else dask_runner.default_out(study)
    if args.dry_run:
        runs_dir = out / "runs"
        for spec in study.runs:
            action, _, note = dask_runner.plan_run(spec, runs_dir)
            varied = ", ".join(f"{k}={v}" for k, v in spec.varied.items())
            print(f"{spec.id}  {action:<8} {varied}" + (f"  ({note})" if note else ""))
        print(f"{len(study.runs)} runs → {out}")
        return 0
    try:
        results = dask_runner.run_study(study, out=out, workers=args.workers,
                                        scheduler=args.scheduler, threads=args.threads,
                                        plots=not args.no_plots, progress=None, cluster=cluster)
    except dask_runner.StudyInterrupted as exc:
        log.warning("%s", exc)
        return 130
    if results.failed:
        log.info("%d of %d runs failed; their errors are in %s", len(results.failed),
                 len(results.rows), results.csv)
        return 1
    return 0
