"""tmill: a Taichi DEM simulator of granular matter in ball mills (cgs units throughout).

Importing tmill never imports or initialises Taichi; the engine names below are loaded on first
use, and Taichi is initialised by :func:`tmill.runtime.init` (called by :class:`Simulation`).
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

__version__ = "0.1.0"

__all__ = ["__version__", "load_scene", "Scene", "Simulation", "RunFile", "TmillError"]

if TYPE_CHECKING:  # pragma: no cover
    from tmill.engine.simulation import Simulation
    from tmill.errors import TmillError
    from tmill.io.runfile import RunFile
    from tmill.scene import Scene, load_scene

_LAZY = {
    "load_scene": "tmill.scene",
    "Scene": "tmill.scene",
    "Simulation": "tmill.engine.simulation",
    "RunFile": "tmill.io.runfile",
    "TmillError": "tmill.errors",
}


def __getattr__(name: str) -> Any:
    if name in _LAZY:
        import importlib

        return getattr(importlib.import_module(_LAZY[name]), name)
    raise AttributeError(f"module 'tmill' has no attribute {name!r}")
