"""Analysis of recorded runs: force chains, statistics, maps, figures (numpy, h5py, matplotlib).

Importable without Taichi: nothing here imports it, so runs can be analysed on any machine.
Units are cgs throughout (cm, s, g, dyn, erg).

The names below load on first use, so that ``tmill.analysis.rule`` (the chain rule's numbers,
which the command line shows in ``--help``) imports without numpy.
"""

from __future__ import annotations

import importlib
from typing import Any

#: Public name → the submodule that defines it.
_EXPORTS = {
    "CRITERIA": "rule", "LINKINGS": "rule", "PAPER_RULE": "rule", "ChainRule": "rule",
    "grain_pressure": "pressure",
    "ForceChains": "chains", "connected_components": "chains", "label_chains": "chains",
    "RunStatistics": "statistics",
}

__all__ = sorted(_EXPORTS)


def __getattr__(name: str) -> Any:
    if name not in _EXPORTS:
        raise AttributeError(f"module 'tmill.analysis' has no attribute {name!r}")
    return getattr(importlib.import_module(f"tmill.analysis.{_EXPORTS[name]}"), name)


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(_EXPORTS))
