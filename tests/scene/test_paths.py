"""The one scene lookup (tmill.paths): a path as given, else a shipped scene by name, from any
working directory; and the packaging ships every scene file."""

from __future__ import annotations

import sys
from pathlib import Path

import pytest

from helpers import ROOT, SCENES, assert_one_line_error
from tmill.errors import SceneError
from tmill.paths import scene_path, shipped_scenes, shipped_scenes_dir

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib


@pytest.fixture
def elsewhere(tmp_path, monkeypatch):
    """A working directory with no scenes in it."""
    monkeypatch.chdir(tmp_path)
    return tmp_path


def test_shipped_folder_is_the_checkouts_scenes():
    # Editable install (or a bare checkout): the live folder, not a copy.
    assert shipped_scenes_dir().samefile(SCENES)


@pytest.mark.parametrize("name, rel", [
    ("mill-omega10", "mill-omega10.toml"),
    ("mill-omega10.toml", "mill-omega10.toml"),
    ("tests/small-mill", "tests/small-mill.toml"),
    ("scenes/mill-omega10.toml", "mill-omega10.toml"),  # the documented spelling, anywhere
    ("scenes/tests/box", "tests/box.toml"),
])
def test_shipped_scene_by_name_from_anywhere(elsewhere, name, rel):
    assert scene_path(name) == shipped_scenes_dir() / rel


def test_a_path_as_given_comes_first(elsewhere):
    (elsewhere / "mill-omega10.toml").write_text('name = "mine"\n')
    (elsewhere / "other.toml").write_text('name = "other"\n')
    assert scene_path("mill-omega10") == Path("mill-omega10.toml")
    assert scene_path("other") == Path("other.toml")
    assert scene_path(elsewhere / "other.toml") == elsewhere / "other.toml"
    (elsewhere / "sub").mkdir()
    assert scene_path("sub") == Path("sub")  # a directory is load_scene's to refuse


def test_unknown_scene_is_one_line_naming_the_shipped_ones(elsewhere):
    with pytest.raises(SceneError, match="no such scene file") as err:
        scene_path("mill-omega11")
    msg = str(err.value)
    assert msg.startswith("mill-omega11: ") and "\n" not in msg
    assert "mill-omega10" in msg and "tests/small-mill" in msg
    with pytest.raises(SceneError):
        scene_path(elsewhere / "mill-omega10.toml")  # an absolute path is only itself


def test_shipped_scenes_leave_out_studies():
    names = shipped_scenes()
    assert {"mill-base", "mill-omega02", "mill-omega10", "mill-omega19", "tests/small-mill",
            "tests/box", "tests/two-discs"} <= set(names)
    assert not [n for n in names if n.startswith("studies/")]


def test_package_data_covers_every_scene_file():
    conf = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"]
    assert conf["package-dir"]["tmill.scenes"] == "scenes"
    matched = {p for pattern in conf["package-data"]["tmill.scenes"] for p in SCENES.glob(pattern)}
    assert matched == set(SCENES.rglob("*.toml"))
    assert (SCENES / "__init__.py").is_file()  # a regular package: importlib.resources finds it


def test_cli_takes_a_scene_name(run_cli, elsewhere):
    r = run_cli("run", "tests/small-mill", "--out", "x.h5", "--quiet",
                "--set", "run.settle_time=0.01", "--set", "run.spinup_time=0.0",
                "--set", "run.measure_time=0.005", cwd=elsewhere)
    assert r.returncode == 0, r.stderr
    assert (elsewhere / "x.h5").is_file()
    r = run_cli("export", "lammps", "tests/two-discs", "--out", "deck", cwd=elsewhere)
    assert r.returncode == 0, r.stderr
    assert (elsewhere / "deck" / "in.tmill").is_file()
    assert_one_line_error(run_cli("run", "nothere", cwd=elsewhere), "nothere", "no such",
                          "mill-omega10")
