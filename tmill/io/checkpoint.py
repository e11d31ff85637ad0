"""Checkpoints: the engine state of a running simulation beside its run file (``RUN.h5.ckpt``).

An ``.npz`` of the Simulation's checkpoint arrays plus the number of frames written, replaced
atomically, so a kill leaves either the old or the new one. Needs numpy only.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

import numpy as np

from tmill.errors import RunFileError


def checkpoint_path(out: Path) -> Path:
    """Where the checkpoint of run file ``out`` lives."""
    return out.with_name(out.name + ".ckpt")


def save_checkpoint(path: Path, state: dict[str, np.ndarray], frames: int) -> None:
    """Write ``state`` (a Simulation's checkpoint arrays) and the frame count atomically."""
    ckpt = state
    tmp = path.with_name(path.name + ".tmp")
    with open(tmp, "wb") as fh:
        np.savez(fh, frames=frames, **ckpt)
        fh.flush()
        os.fsync(fh.fileno())
    os.replace(tmp, path)  # atomic: a kill leaves either the old or the new checkpoint


def load_checkpoint(path: Path) -> dict[str, Any]:
    try:
        with np.load(path, allow_pickle=False) as z:
            return {k: z[k] for k in z.files}
    except FileNotFoundError:
        raise RunFileError(f"{path}: no checkpoint to resume from (the run finished, or was "
                           "started by another version); start it again with --overwrite") from None
    except (OSError, ValueError) as exc:
        raise RunFileError(f"{path}: unreadable checkpoint ({exc})") from None
