"""Running a scene end to end into a run file: the job behind ``tmill run``.

Phases (integer steps fixed by the scene): settle (drum at rest) → spin-up (rotating, not
recorded) → measure (a frame every ``frame_interval``). Operations on the Simulation do all the
I/O: the frame writer (+ optional renderer), checkpoints and the progress line. Ctrl-C writes a
checkpoint and exits 130; ``resume=True`` continues from it bitwise identically.
"""

from __future__ import annotations

import contextlib
import dataclasses
import fcntl
import os
import signal
import sys
import threading
import time as _time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from tmill import __version__
from tmill.engine.triggers import At, Every
from tmill.errors import OutputError, RunFileError, SimulationError
from tmill.frame import Frame
from tmill.io.runfile import RunMeta, RunWriter, check_writable
from tmill.scene import Scene, load_scene


def checkpoint_path(out: Path) -> Path:
    return out.with_name(out.name + ".ckpt")


def stored_scene(scene: Scene) -> dict[str, Any]:
    """The resolved scene as stored in the run file (absent tables dropped)."""
    return {k: v for k, v in scene.data.items() if v is not None}


class _Lock:
    """An advisory lock beside the output (flock: released by the kernel if the process dies)."""

    def __init__(self, out: Path) -> None:
        self.path = out.with_name(out.name + ".lock")
        for _attempt in range(10):
            try:
                fd = os.open(self.path, os.O_CREAT | os.O_RDWR, 0o644)
            except OSError as exc:
                raise OutputError(f"{out}: cannot create a lock file ({exc.strerror}); "
                                  "check that the directory is writable") from None
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except OSError:
                os.close(fd)
                raise OutputError(f"{out}: another tmill run is writing this file; wait for it "
                                  "or choose another --out") from None
            # The previous holder unlinks the lock file on release: if it did so between our
            # open and flock, we hold a lock on an orphaned inode; take a fresh one.
            try:
                same = os.fstat(fd).st_ino == os.stat(self.path).st_ino
            except FileNotFoundError:
                same = False
            if same:
                self._fd = fd
                return
            os.close(fd)
        raise OutputError(f"{out}: could not take the lock file {self.path}; try again")

    def release(self) -> None:
        try:
            os.unlink(self.path)
        except OSError:
            pass
        os.close(self._fd)


class Progress:
    """One self-overwriting line on a terminal (simulated time, steps/s, ETA); silent otherwise."""

    def __init__(self, total: int, dt: float, enabled: bool | None = None) -> None:
        self.total, self.dt = total, dt
        self.enabled = sys.stderr.isatty() if enabled is None else enabled
        self._t0 = _time.perf_counter()
        self._s0: int | None = None
        self._last = 0.0

    def update(self, step: int, phase: str, force: bool = False) -> None:
        if not self.enabled:
            return
        now = _time.perf_counter()
        if self._s0 is None:
            self._s0, self._t0 = step, now
            return
        if not force and now - self._last < 0.25:
            return
        self._last = now
        rate = (step - self._s0) / max(now - self._t0, 1e-9)
        eta = (self.total - step) / rate if rate > 0 else float("inf")
        eta_s = f"{int(eta // 60)}m{int(eta % 60):02d}s" if np.isfinite(eta) else "?"
        sys.stderr.write(f"\r{phase:8s} t = {step * self.dt:8.4f} / {self.total * self.dt:.4f} s "
                         f"| {rate:9.0f} steps/s | ETA {eta_s}   ")
        sys.stderr.flush()

    def done(self) -> None:
        if self.enabled:
            sys.stderr.write("\n")


@dataclass
class RunReport:
    path: Path
    steps: int
    frames: int
    wall_seconds: float
    n: int

    @property
    def us_per_step(self) -> float:
        return 1e6 * self.wall_seconds / max(self.steps, 1)

    @property
    def particle_steps_per_second(self) -> float:
        return self.n * self.steps / max(self.wall_seconds, 1e-12)


def _save_checkpoint(path: Path, sim, frames: int) -> None:
    ckpt = sim.checkpoint()
    tmp = path.with_name(path.name + ".tmp")
    with open(tmp, "wb") as fh:
        np.savez(fh, frames=frames, **ckpt)
        fh.flush()
        os.fsync(fh.fileno())
    os.replace(tmp, path)  # atomic: a kill leaves either the old or the new checkpoint


def _load_checkpoint(path: Path) -> dict[str, Any]:
    try:
        with np.load(path, allow_pickle=False) as z:
            return {k: z[k] for k in z.files}
    except FileNotFoundError:
        raise RunFileError(f"{path}: no checkpoint to resume from (the run finished, or was "
                           "started by another version); start it again with --overwrite") from None
    except (OSError, ValueError) as exc:
        raise RunFileError(f"{path}: unreadable checkpoint ({exc})") from None


def phase_name(sim) -> str:
    sc = sim.scene
    if sim.step < sc.settle_steps:
        return "settle"
    return "spin-up" if sim.step < sim.measure_start else "measure"


def execute(
    scene: Scene | str | Path,
    out: str | Path,
    *,
    overwrite: bool = False,
    resume: bool = False,
    progress: bool | None = None,
    arch: str = "cpu",
    threads: int | None = None,
    on_frame: Callable[[Frame], None] | None = None,
) -> RunReport:
    """Run a scene into ``out`` (HDF5). ``on_frame(frame)`` is called after each recorded frame
    (the renderer uses it). With ``resume=True`` the scene is read from ``out`` itself."""
    out = Path(out)
    if resume:
        scene = _scene_from_run(out)
    elif not isinstance(scene, Scene):
        scene = load_scene(scene)
    if not resume:
        # Refused here, before Taichi starts, rather than when the writer opens the file.
        parent = out.parent if str(out.parent) else Path(".")
        if not parent.is_dir() and not out.exists():
            try:
                parent.mkdir(parents=True, exist_ok=True)
            except OSError as exc:
                raise OutputError(f"{out}: cannot create directory {parent} ({exc.strerror}); "
                                  "choose another --out") from None
        check_writable(out, overwrite)
    lock = _Lock(out)
    try:
        return _execute_locked(scene, out, overwrite, resume, progress, arch, threads, on_frame)
    finally:
        lock.release()


def _scene_from_run(out: Path) -> Scene:
    from tmill.io.runfile import RunFile

    with RunFile(out) as rf:
        if rf.status == "complete":
            raise RunFileError(f"{out}: this run is already complete; nothing to resume")
        data = rf.scene
        source = rf.meta.get("scene_source", "")
    return dataclasses.replace(load_scene(data), source=source)


def _execute_locked(scene, out, overwrite, resume, progress, arch, threads, on_frame):
    import taichi as ti

    from tmill.engine.simulation import Simulation

    ckpt_path = checkpoint_path(out)
    sim = Simulation(scene, arch=arch, threads=threads)
    if resume:
        ckpt = _load_checkpoint(ckpt_path)
        sim.restore(ckpt)
        writer = RunWriter.reopen(out, int(ckpt["frames"]))
    else:
        if overwrite:
            ckpt_path.unlink(missing_ok=True)
        meta = RunMeta(scene=stored_scene(scene), scene_name=scene.name,
                       scene_source=scene.source, seed=scene.seed, dt=scene.dt,
                       extra={"arch": arch, "threads": threads})
        outq = scene.data["output"]
        quantities = tuple(q for q in ("position", "velocity", "angle", "omega", "pressure")
                           if q in ("position", "pressure") or outq.get(q, True))
        writer = RunWriter(out, meta, {"radius": scene.radius, "mass": scene.mass,
                                       "inertia": scene.inertia},
                           quantities=quantities, contacts=outq["contacts"], overwrite=overwrite,
                           versions={"tmill": __version__, "taichi": ti.__version__})
    total = scene.total_steps
    start = sim.measure_start
    interval = float(scene.data["output"]["checkpoint_interval"])
    bar = Progress(total, scene.dt, progress)
    last_ckpt = [_time.perf_counter()]

    def maybe_checkpoint(force: bool = False) -> None:
        now = _time.perf_counter()
        if force or interval == 0.0 or now - last_ckpt[0] >= interval:
            _save_checkpoint(ckpt_path, sim, writer.frames)
            last_ckpt[0] = now

    def write_frame(s) -> None:
        frame = s.frame()
        writer.append(frame, {
            "drum_omega": frame.drum_omega, "wall_torque": frame.wall_torque,
            "wall_work": s.wall_work, "kinetic_energy": _kinetic(frame),
        })
        s.reset_torque_average()
        if on_frame is not None:
            on_frame(frame)
        maybe_checkpoint()

    def tick(s) -> None:
        bar.update(s.step, phase_name(s))
        if s.step < start:
            maybe_checkpoint()

    from tmill.engine.guards import guard_operations

    sim.operations += [
        # Run-time guards (issue 5, tmill/engine/guards.py): energy rising without input and
        # grains escaping, every 1000 steps and at each frame step, before the frame is written.
        *guard_operations(sim, frame_every=scene.frame_every, frame_start=start, frame_stop=total),
        # The first frame's torque average covers its own interval only.
        _op(At(start), lambda s: s.reset_torque_average(), "torque-reset"),
        _op(Every(scene.frame_every, start=start, stop=total), write_frame, "writer"),
        _op(Every(sim.steps_per_call), tick, "progress"),
    ]
    t0 = _time.perf_counter()
    steps0 = sim.step
    try:
        with _stop_on_signals(sim):
            sim.run_until(total)
    except KeyboardInterrupt:
        bar.done()
        _save_checkpoint(ckpt_path, sim, writer.frames)
        writer.close("interrupted")
        sim.close()
        raise Interrupted(out, sim.step) from None
    except SimulationError:
        bar.done()
        writer.close("failed")
        sim.close()
        raise
    except OutputError as exc:
        # Out of space (or another write error): keep what is on disk, leave a checkpoint if
        # it fits, and say how to go on.
        bar.done()
        frames = writer.frames
        writer.abandon("failed")
        saved = False
        with contextlib.suppress(OSError):
            _save_checkpoint(ckpt_path, sim, frames)
            saved = True
        sim.close()
        hint = f"; free space, then 'tmill run --resume {out}'" if saved else ""
        raise OutputError(f"{exc}{hint}") from None
    wall = _time.perf_counter() - t0
    bar.done()
    frames = writer.frames
    writer.close("complete")
    ckpt_path.unlink(missing_ok=True)
    n = scene.n
    sim.close()
    return RunReport(path=out, steps=total - steps0, frames=frames, wall_seconds=wall, n=n)


@contextlib.contextmanager
def _stop_on_signals(sim):
    """SIGINT/SIGTERM ask the run loop to stop at the next kernel-call boundary (main thread
    only; elsewhere, e.g. in a Dask worker, the default handlers stay)."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return

    def handler(signum, frame):
        sim.stop_requested = True

    old = {s: signal.signal(s, handler) for s in (signal.SIGINT, signal.SIGTERM)}
    try:
        yield
    finally:
        for s, h in old.items():
            signal.signal(s, h)


def _kinetic(frame: Frame) -> float:
    ke = 0.5 * float(np.sum(frame.mass * np.sum(frame.velocity**2, axis=1)))
    return ke + 0.5 * float(np.sum(frame.inertia * frame.omega**2))


def _op(trigger, action, name):
    from tmill.engine.simulation import Operation

    return Operation(trigger, action, name)


class Interrupted(KeyboardInterrupt):
    """Ctrl-C after the checkpoint was written; carries the resume hint for the CLI."""

    def __init__(self, out: Path, step: int) -> None:
        super().__init__(f"interrupted at step {step}; checkpoint written; continue with "
                         f"'tmill run --resume {out}'")
        self.out = out
        self.step = step

