"""Where the shipped scenes live: the checkout (editable installs) or ./scenes."""

from __future__ import annotations

from pathlib import Path

from tmill.errors import TmillError

_CHECKOUT = Path(__file__).resolve().parents[1] / "scenes"


def scene_path(name: str) -> Path:
    """Path of a shipped scene such as ``mill-omega10.toml``."""
    for root in (_CHECKOUT, Path.cwd() / "scenes"):
        p = root / name
        if p.exists():
            return p
    raise TmillError(f"scene {name} not found in {_CHECKOUT} or ./scenes; run from the tmill "
                     "checkout (pip install -e .) or pass the scene file explicitly")
