"""The one place that initialises Taichi.

Called by :class:`tmill.engine.simulation.Simulation` (and the renderer) on first use, never at
import time. Positions are f64: with f32, velocities below ~0.02 cm/s vanish at |x| ≈ 4 cm.
"""

from __future__ import annotations

import os
import warnings

from tmill.errors import TmillError

ARCHES = ("cpu", "cuda", "vulkan", "metal", "opengl", "gpu")
_state: dict[str, object] = {}


def init(arch: str = "cpu", threads: int | None = None, debug: bool = False) -> None:
    """Initialise Taichi once per process (f64, offline cache on). Idempotent for equal arguments.

    ``threads`` caps the CPU worker threads (``cpu_max_num_threads``); results do not depend on
    it (the serial step uses one thread, the parallel step sums in a fixed order). Raises
    TmillError if called again with another arch; a second call with another thread count
    keeps the first (Taichi sizes its thread pool once per process) and warns.
    """
    if arch not in ARCHES:
        raise TmillError(f"--arch: unknown arch {arch!r}; choose one of {', '.join(ARCHES)}")
    want = (arch, threads, debug)
    if _state.get("config") is not None:
        # Only the speed of the parallel step depends on the thread count, so another count
        # keeps the pool Taichi has; another arch cannot be had without a new process.
        first = _state["config"]
        if first[0] != arch:
            raise TmillError(f"Taichi is already initialised for {first[0]}; start a "
                             f"new process to use --arch {arch}")
        if threads is not None and threads != first[1]:
            warnings.warn(f"Taichi already runs with threads={first[1]}; threads={threads} "
                          "needs a new process (results do not depend on it)", stacklevel=3)
        return
    # Before Taichi's first import: no banner on stdout, and no Python print buffer (Taichi turns
    # it on when stdout is not a terminal and then syncs it after every kernel call).
    os.environ.setdefault("ENABLE_TAICHI_HEADER_PRINT", "0")
    os.environ.setdefault("TI_ENABLE_PYBUF", "0")
    os.environ.setdefault("TI_LOG_LEVEL", "warn")
    import taichi as ti

    if not debug:  # in debug mode Taichi shows the snippets as assertion messages
        _short_source_info(ti)

    if ti.lang.impl.get_runtime().prog is not None:
        # Initialised by someone else in this process (a notebook, another library): a second
        # ti.init would destroy their fields, so adopt it if it is usable, else refuse.
        cfg = ti.lang.impl.current_cfg()
        if cfg.default_fp != ti.f64:
            raise TmillError("Taichi was initialised elsewhere without default_fp=ti.f64; tmill "
                             "needs f64 (call ti.init(default_fp=ti.f64) or let tmill do it)")
        _state["config"] = want
        return
    kwargs: dict[str, object] = dict(
        arch=getattr(ti, arch), default_fp=ti.f64, default_ip=ti.i32, offline_cache=True,
        fast_math=False,
        debug=debug,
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


def _short_source_info(ti) -> None:
    """Make Taichi 1.7's per-AST-node source snippets cheap (file and line only).

    Taichi builds every kernel from its Python AST on first use in a process, even when the
    compiled kernel then comes from its offline cache, and for every statement and expression
    it formats a caret-underlined copy of the source line with ``textwrap`` — for error messages
    that are almost never shown: a large part of tmill's warm start-up (docs/model.md). The
    snippet keeps the file, line and function; set ``TMILL_TAICHI_SOURCE_INFO=full`` to get
    Taichi's full snippets back (when editing kernels). Only for the pinned Taichi version.
    """
    if os.environ.get("TMILL_TAICHI_SOURCE_INFO") == "full" or ti.__version__ != (1, 7, 4):
        return
    from taichi.lang.ast import ast_transformer_utils as utils

    def pos_info(ctx, node) -> str:
        return (f'File "{ctx.file}", line {node.lineno + ctx.lineno_offset}, '
                f"in {ctx.func.func.__name__}:\n")

    utils.ASTTransformerContext.get_pos_info = pos_info


def initialised() -> bool:
    return _state.get("config") is not None


def config() -> tuple[str, int | None, bool] | None:
    return _state.get("config")  # type: ignore[return-value]
