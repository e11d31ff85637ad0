"""The one place that initialises Taichi.

Called by :class:`tmill.engine.simulation.Simulation` (and the renderer) on first use, never at
import time. Positions are f64: with f32, velocities below ~0.02 cm/s vanish at |x| ≈ 4 cm.
"""

from __future__ import annotations

import os

from tmill.errors import TmillError

ARCHES = ("cpu", "cuda", "vulkan", "metal", "opengl", "gpu")
_state: dict[str, object] = {}


def init(arch: str = "cpu", threads: int | None = None, debug: bool = False) -> None:
    """Initialise Taichi once per process (f64, offline cache on). Idempotent for equal arguments.

    ``threads`` caps the CPU worker threads (``cpu_max_num_threads``); results of the serial
    small-N path do not depend on it. Raises TmillError if called again with another arch.
    """
    if arch not in ARCHES:
        raise TmillError(f"--arch: unknown arch {arch!r}; choose one of {', '.join(ARCHES)}")
    want = (arch, threads, debug)
    if _state.get("config") is not None:
        if _state["config"] != want:
            raise TmillError(f"Taichi is already initialised with {_state['config']}; start a new "
                             "process to use another arch or thread count")
        return
    import taichi as ti

    kwargs: dict[str, object] = dict(
        arch=getattr(ti, arch), default_fp=ti.f64, default_ip=ti.i32, offline_cache=True,
        debug=debug, log_level=ti.WARN,
    )
    cache = os.environ.get("TMILL_TAICHI_CACHE")
    if cache:
        kwargs["offline_cache_file_path"] = cache
    if threads is not None:
        if threads < 1:
            raise TmillError("--threads: must be at least 1")
        kwargs["cpu_max_num_threads"] = int(threads)
    ti.init(**kwargs)
    if arch != "cpu" and ti.lang.impl.current_cfg().arch == ti.cpu:
        raise TmillError(f"--arch {arch}: not available on this machine (Taichi fell back to the "
                         "CPU); use --arch cpu")
    _state["config"] = want


def initialised() -> bool:
    return _state.get("config") is not None


def config() -> tuple[str, int | None, bool] | None:
    return _state.get("config")  # type: ignore[return-value]
