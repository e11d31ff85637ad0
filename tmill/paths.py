"""Where scenes are found: the path as given, else the scenes shipped with tmill.

The shipped scenes are the checkout's top-level ``scenes/`` folder, installed as the package
``tmill.scenes`` (setup.py and pyproject.toml map it), so this one lookup serves a checkout, an
editable install (which maps ``tmill.scenes`` to that very folder) and a wheel.
"""

from __future__ import annotations

import importlib.resources
import os
from pathlib import Path

from tmill.errors import SceneError

SUFFIX = ".toml"
#: Study files live among the scenes but are not scenes (``tmill sweep`` reads them).
STUDIES = "studies"
#: The checkout's folder, for a source tree used without installing it (PYTHONPATH=.).
_CHECKOUT = Path(__file__).resolve().parents[1] / "scenes"


def shipped_scenes_dir() -> Path:
    """The folder of the scenes shipped with tmill, on disk."""
    try:
        root = importlib.resources.files("tmill.scenes")
    except ModuleNotFoundError:
        return _CHECKOUT
    # A real directory for installed wheels and editable installs; a zipped install has none,
    # and a scene's ``extends`` needs real files beside it.
    return root if isinstance(root, Path) and root.is_dir() else _CHECKOUT


def shipped_scenes() -> list[str]:
    """Names of the shipped scenes as :func:`scene_path` takes them, e.g. ``mill-omega10``,
    ``tests/small-mill`` (study files left out)."""
    root = shipped_scenes_dir()
    if not root.is_dir():
        return []
    names = (p.relative_to(root).with_suffix("").as_posix() for p in root.rglob(f"*{SUFFIX}"))
    return sorted(n for n in names if n.split("/")[0] != STUDIES)


def _spellings(name: Path) -> list[Path]:
    """``name`` and, without the .toml suffix, ``name``.toml."""
    return [name] if name.suffix == SUFFIX else [name, name.with_name(name.name + SUFFIX)]


def scene_path(name: str | os.PathLike) -> Path:
    """The scene file that ``name`` names.

    First ``name`` as a path (relative to the working directory), also with ``.toml`` added;
    else a shipped scene by file name or bare name: ``mill-omega10.toml``, ``mill-omega10``,
    ``tests/small-mill``. A leading ``scenes/`` may stay, so the documented
    ``scenes/mill-omega10.toml`` works from any directory. Otherwise a one-line SceneError names
    ``name`` and the shipped scenes.
    """
    given = Path(name)
    first, *more = _spellings(given)
    if first.exists():  # also a directory: load_scene then says what is wrong with it
        return first
    for p in more:
        if p.is_file():
            return p
    if not given.is_absolute():
        parts = given.parts[1:] if given.parts[:1] == ("scenes",) else given.parts
        root = shipped_scenes_dir()
        for p in _spellings(Path(*parts)) if parts else []:
            if (root / p).is_file():
                return root / p
    shipped = ", ".join(shipped_scenes()) or "none found"
    raise SceneError("file", f"no such scene file, and no shipped scene of that name (shipped: "
                     f"{shipped}); check the path or give one of those names", str(name))
