"""Running a scene end to end into a run file: the job behind ``tmill run``.

Phases (integer steps fixed by the scene): settle (drum at rest) → spin-up (rotating, not
recorded) → measure (a frame every ``frame_interval``). Operations on the Simulation do all the
I/O: the frame writer (+ optional renderer), checkpoints and the progress bar. Ctrl-C writes a
checkpoint and exits 130; ``resume=True`` continues from it bitwise identically.
"""

from __future__ import annotations

import contextlib
import dataclasses
import fcntl
import os
import signal
import threading
import time as _time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from tmill import __version__
from tmill.engine.triggers import At, Every
from tmill.errors import OutputError, RunFileError
from tmill.frame import Frame
from tmill.io.checkpoint import checkpoint_path, load_checkpoint, save_checkpoint
from tmill.io.runfile import RunMeta, RunWriter, check_writable
from tmill.progress import RunBar, RunProgress
from tmill.scene import Scene, load_scene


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


def execute(
    scene: Scene | str | Path,
    out: str | Path,
    *,
    overwrite: bool = False,
    resume: bool = False,
    progress: bool | RunProgress | None = None,
    arch: str = "cpu",
    threads: int | None = None,
    on_frame: Callable[[Frame], None] | None = None,
) -> RunReport:
    """Run a scene into ``out`` (HDF5). ``on_frame(frame)`` is called after each recorded frame
    (the renderer uses it). With ``resume=True`` the scene is read from ``out`` itself.
    ``progress``: a bar over the whole schedule (True / False; None: as
    :func:`tmill.progress.enabled` decides), or a :class:`~tmill.progress.RunProgress` to report
    the step and phase to at every kernel call."""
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
        config = rf.scene
        source = rf.meta.get("scene_source", "")
    return dataclasses.replace(load_scene(config.to_dict()), source=source)


def _execute_locked(scene, out, overwrite, resume, progress, arch, threads, on_frame):
    ckpt_path = checkpoint_path(out)
    # A resume without its checkpoint is refused before Taichi starts (seconds).
    ckpt = load_checkpoint(ckpt_path) if resume else None
    from tmill.engine.simulation import Simulation

    sim = Simulation(scene, arch=arch, threads=threads)
    if ckpt is not None:
        sim.restore(ckpt)
        writer = RunWriter.reopen(out, int(ckpt["frames"]))
    else:
        if overwrite:
            ckpt_path.unlink(missing_ok=True)
        writer = _new_writer(scene, out, overwrite, arch, threads)
    total = scene.schedule.total_steps
    bar = _progress(progress, scene, sim.step)
    bar.update(sim.step, scene.schedule.phase(sim.step))  # shown while the kernels compile
    sim.operations += _operations(sim, writer, bar, ckpt_path, on_frame)
    t0 = _time.perf_counter()
    steps0 = sim.step
    try:
        with _stop_on_signals(sim):
            sim.run_until(total)
    except BaseException as exc:
        bar.close()
        _close_after(exc, sim, writer, out, ckpt_path)
        raise
    wall = _time.perf_counter() - t0
    bar.update(total, "done")
    bar.close()
    frames = writer.frames
    writer.close("complete")
    ckpt_path.unlink(missing_ok=True)
    sim.close()
    return RunReport(path=out, steps=total - steps0, frames=frames, wall_seconds=wall, n=scene.n)


def _progress(progress: bool | RunProgress | None, scene: Scene, step: int) -> RunProgress:
    """The caller's reporter, or a bar over the schedule starting at ``step`` (a resumed run)."""
    if progress is not None and not isinstance(progress, bool):
        return progress
    return RunBar(scene.schedule.total_steps, scene.dt, scene.name, initial=step, show=progress)


def _new_writer(scene: Scene, out: Path, overwrite: bool, arch: str,
                threads: int | None) -> RunWriter:
    import taichi as ti

    meta = RunMeta(scene=scene.config(), scene_source=scene.source,
                   extra={"arch": arch, "threads": threads})
    outq = scene.output
    quantities = tuple(q for q in ("position", "velocity", "angle", "omega", "pressure")
                       if q in ("position", "pressure") or getattr(outq, q))
    static = {"radius": scene.radius, "mass": scene.mass, "inertia": scene.inertia}
    if scene.species:  # files of one material keep the datasets they always had
        static["species"] = scene.species_id
    return RunWriter(out, meta, static,
                     quantities=quantities, contacts=outq.contacts, overwrite=overwrite,
                     versions={"tmill": __version__, "taichi": ti.__version__},
                     collisions=outq.collisions, wear_bins=sim_wear_bins(scene),
                     variable=scene.breakage is not None)


def sim_wear_bins(scene: Scene) -> int:
    """Bins of the run's wear record (0: none): shell sectors, then each bar's edges."""
    if not scene.output.wear or scene.mill is None:
        return 0
    from tmill.scene.lifters import lifter_outline

    bars = scene.mill.lifters
    return scene.output.wear_sectors + (bars.count * len(lifter_outline(scene.mill))
                                        if bars is not None else 0)


def _operations(sim, writer: RunWriter, bar: RunProgress, ckpt_path: Path,
                on_frame: Callable[[Frame], None] | None) -> list:
    """The run's operations in their order at a step: guards, the torque reset, the frame
    writer (with checkpoints: :class:`_CheckpointClock`), progress."""
    from tmill.engine.guards import guard_operations

    schedule = sim.scene.schedule
    total, start, every = schedule.total_steps, schedule.measure_start, schedule.frame_every
    due = _CheckpointClock(sim.scene.output.checkpoint_interval)

    def maybe_checkpoint() -> None:
        if due():
            save_checkpoint(ckpt_path, sim.checkpoint(), writer.frames)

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
        bar.update(s.step, schedule.phase(s.step))
        if s.step < start:
            maybe_checkpoint()

    return [
        # Energy rising without input and grains escaping, every 1000 steps and at each frame
        # step, before the frame is written.
        *guard_operations(sim, frame_every=every, frame_start=start, frame_stop=total),
        # The first frame's torque average and collisions cover its own interval only.
        _op(At(start), _start_measuring, "torque-reset"),
        _op(Every(every, start=start, stop=total), write_frame, "writer"),
        _op(Every(sim.steps_per_call), tick, "progress"),
    ]


#: Wall time (s) of stepping after which the first checkpoint is written, whatever
#: ``output.checkpoint_interval`` says: a run killed before its first checkpoint cannot be
#: resumed at all, so this bounds what an early kill loses. A checkpoint of the paper's 800
#: grains is 0.15 MB and ~12 ms, mostly its fsync (docs/reliability.md).
FIRST_CHECKPOINT = 2.0


class _CheckpointClock:
    """When to write a checkpoint: asked at every frame and, before the first frame, at every
    kernel call. The clock starts at the first question (stepping has begun: compiling is not
    work a checkpoint saves); the first is due after :data:`FIRST_CHECKPOINT` s, and each gap
    after that doubles up to ``interval`` (s): 2, 4, 8, 16, 30, 30, ... s by default. A kill
    then loses at most about half the wall time run so far and never more than ``interval``,
    for log₂(interval/2) more checkpoints than a fixed interval. ``interval`` = 0: every time
    it is asked."""

    def __init__(self, interval: float) -> None:
        self.interval = interval
        self.gap = min(FIRST_CHECKPOINT, interval)
        self.last: float | None = None

    def __call__(self) -> bool:
        now = _time.perf_counter()
        if self.last is None:
            self.last = now
        if self.interval != 0.0 and now - self.last < self.gap:
            return False
        self.last = now
        self.gap = min(2.0 * self.gap, self.interval)
        return True


def _close_after(exc: BaseException, sim, writer: RunWriter, out: Path, ckpt_path: Path) -> None:
    """Leave the run file readable and, where the state is sound, a checkpoint to resume from;
    raise the error the user sees."""
    if isinstance(exc, KeyboardInterrupt):
        save_checkpoint(ckpt_path, sim.checkpoint(), writer.frames)
        writer.close("interrupted")
        sim.close()
        raise Interrupted(out, sim.step) from None
    if isinstance(exc, OutputError):
        # Out of space (or another write error): keep what is on disk, leave a checkpoint if
        # it fits, and say how to go on.
        frames = writer.frames
        writer.abandon("failed")
        saved = False
        with contextlib.suppress(OSError):
            save_checkpoint(ckpt_path, sim.checkpoint(), frames)
            saved = True
        sim.close()
        hint = f"; free space, then 'tmill run --resume {out}'" if saved else ""
        raise OutputError(f"{exc}{hint}") from None
    writer.close("failed")
    sim.close()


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


def _start_measuring(sim) -> None:
    sim.reset_torque_average()
    if sim.scene.output.wear:
        sim.reset_wear()  # wear is recorded over the measurement
    if sim.scene.output.collisions:
        sim.take_collisions()  # those of the settling and the spin-up are not recorded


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

