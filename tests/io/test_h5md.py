"""The run file is H5MD 1.1: read by pyh5md and by a checker written from the specification (not
from tmill's writer), in every state a killed or failing writer can leave it in."""

from __future__ import annotations

import dataclasses
import re
import shutil
from pathlib import Path

import h5py
import numpy as np
import pytest

from helpers import SCENES
from tmill.io import RunFile, RunWriter
from tmill.io.runfile import OBSERVABLES, RunMeta

# The reserved root groups of an H5MD structure; anything else at the root is allowed.
ROOT_GROUPS = {"h5md", "particles", "observables", "connectivity", "parameters"}
# The units module's "SI" system: base and derived unit symbols, and the prefixes. Prefixes attach
# to the gram (kg = k + g), so g takes them too.
SI_SYMBOLS = {"m", "kg", "s", "A", "K", "mol", "cd", "rad", "sr", "Hz", "N", "Pa", "J", "W", "C",
              "V", "F", "ohm", "S", "Wb", "T", "H", "degC", "lm", "lx", "Bq", "Gy", "Sv", "kat",
              "g"}
SI_PREFIXES = {"E", "P", "T", "G", "M", "k", "h", "da", "d", "c", "m", "u", "n", "p", "f", "a"}
# A unit factor: a number or a symbol, with an optional non-zero signed integer power.
FACTOR = re.compile(r"(?:(?P<number>\d+(?:\.\d+)?)|(?P<symbol>[A-Za-z]+))(?P<power>[+-][1-9]\d*)?")


def si_symbol(symbol: str) -> bool:
    if symbol in SI_SYMBOLS:
        return True
    return any(symbol.startswith(p) and symbol[len(p):] in SI_SYMBOLS - {"kg"}
               for p in SI_PREFIXES)


def unit_problems(unit: str) -> list[str]:
    """What is wrong with a unit string by the units module's syntax (empty: nothing)."""
    problems, seen = [], set()
    for k, factor in enumerate(unit.split(" ")):
        m = FACTOR.fullmatch(factor)
        if m is None:
            problems.append(f"{unit!r}: factor {factor!r} is not a number or symbol[+-power]")
        elif m["number"] is not None and k > 0:
            problems.append(f"{unit!r}: a numeric factor may only come first")
        elif m["symbol"] is not None:
            if m["symbol"] in seen:
                problems.append(f"{unit!r}: {m['symbol']} occurs twice")
            if not si_symbol(m["symbol"]):
                problems.append(f"{unit!r}: {m['symbol']} is not an SI symbol")
            seen.add(m["symbol"])
    return problems


def fixed_string(obj, key: str, shape: tuple[int, ...] = ()) -> str | list[str]:
    """The value of a fixed-length string attribute of the given dataspace shape."""
    assert key in obj.attrs, f"{obj.name}: no attribute {key}"
    aid = obj.attrs.get_id(key)
    t = aid.get_type()
    assert isinstance(t, h5py.h5t.TypeStringID), f"{obj.name}@{key}: not a string"
    assert not t.is_variable_str(), f"{obj.name}@{key}: variable-length, H5MD asks fixed-length"
    assert aid.shape == shape, f"{obj.name}@{key}: dataspace {aid.shape}, expected {shape}"
    value = obj.attrs[key]
    return [v.decode() for v in value] if shape else value.decode()


def integer_attr(obj, key: str, shape: tuple[int, ...]) -> np.ndarray:
    assert key in obj.attrs, f"{obj.name}: no attribute {key}"
    value = np.asarray(obj.attrs[key])
    assert value.dtype.kind in "iu" and value.shape == shape, (obj.name, key, value)
    return value


def check_metadata(f: h5py.File) -> None:
    h5 = f["h5md"]
    assert list(integer_attr(h5, "version", (2,))) == [1, 1]
    assert fixed_string(h5["author"], "name")
    if "email" in h5["author"].attrs:
        assert "@" in fixed_string(h5["author"], "email")
    assert fixed_string(h5["creator"], "name") and fixed_string(h5["creator"], "version")
    for module in h5.get("modules", {}).values():
        integer_attr(module, "version", (2,))
    units = h5["modules/units"]
    assert list(integer_attr(units, "version", (2,))) == [1, 0]
    assert fixed_string(units, "system") == "SI"
    for name in ROOT_GROUPS & set(f):
        assert isinstance(f[name], h5py.Group), f"/{name} must be a group"


def check_element(g: h5py.Group, dimension: int | None = None) -> int:
    """A time-dependent element with explicit step and time; returns its number of samples."""
    step, value = g["step"], g["value"]
    assert step.ndim == 1 and step.dtype.kind in "iu", f"{g.name}/step: Integer[variable]"
    n = step.shape[0]
    assert value.shape[0] == n, f"{g.name}: value has {value.shape[0]} rows, step {n}"
    assert np.all(np.diff(step[...]) > 0), f"{g.name}/step: not increasing"
    if "time" in g:
        time = g["time"]
        assert time.ndim == 1 and time.dtype.kind in "fiu", f"{g.name}/time"
        assert time.shape[0] == n, f"{g.name}: time has {time.shape[0]} rows, step {n}"
        assert np.all(np.diff(time[...]) > 0), f"{g.name}/time: not increasing"
        fixed_string(time, "unit")
    if dimension is not None and g.name.split("/")[-1] in ("position", "velocity", "force"):
        assert value.ndim == 3 and value.shape[2] == dimension, f"{g.name}: [variable][N][D]"
    return n


def check_particles(f: h5py.File) -> int:
    lengths = []
    for group in f["particles"].values():
        box = group["box"]
        dimension = int(integer_attr(box, "dimension", ()))
        boundary = fixed_string(box, "boundary", (dimension,))
        assert set(boundary) <= {"periodic", "none"}, boundary
        assert "edges" in box or set(boundary) == {"none"}, "edges may only be left out if none"
        for item in group.values():
            if isinstance(item, h5py.Group) and "value" in item:
                lengths.append(check_element(item, dimension))
    assert lengths and len(set(lengths)) == 1, f"particle elements of unequal lengths {lengths}"
    return lengths[0]


def check_units(f: h5py.File) -> None:
    """Every unit attribute in the file is a scalar fixed-length ASCII string of valid syntax,
    and every Float dataset of the particles and observables carries one."""
    problems: list[str] = []

    def visit(name: str, obj) -> None:
        if "unit" in obj.attrs:
            unit = fixed_string(obj, "unit")
            assert obj.attrs.get_id("unit").get_type().get_cset() == h5py.h5t.CSET_ASCII, name
            problems.extend(unit_problems(unit))
        elif (isinstance(obj, h5py.Dataset) and obj.dtype.kind == "f"
              and name.startswith(("particles/", "observables/"))):
            problems.append(f"{name}: Float dataset without a unit")

    f.visititems(visit)
    assert not problems, problems


def check_h5md(path: Path) -> int:
    """Check the file against H5MD 1.1 (with the units module); returns its number of frames,
    the same for every time-dependent element."""
    with h5py.File(path, "r", locking=False) as f:
        check_metadata(f)
        check_units(f)
        frames = check_particles(f)
        for name, obs in f["observables"].items():
            assert check_element(obs) == frames, f"/observables/{name}: not {frames} samples"
    return frames


@pytest.mark.parametrize("unit, ok", [
    ("cm", True), ("cm s-1", True), ("g cm+2", True), ("g cm s-2", True), ("10+3 m", True),
    ("60 s", True), ("g cm2", False), ("dyn", False), ("erg", False), ("cm s-1 cm", False),
    ("s 60", False), ("cm  s-1", False), ("cm s+0", False),
])
def test_the_unit_checker_follows_the_syntax(unit, ok):
    assert (not unit_problems(unit)) == ok, unit_problems(unit)


@pytest.fixture(scope="module")
def run(tmp_path_factory) -> Path:
    from tmill import runner

    out = tmp_path_factory.mktemp("h5md") / "small.h5"
    runner.execute(SCENES / "tests" / "small-mill.toml", out, progress=False)
    return out


def test_a_run_conforms_to_h5md(run):
    with RunFile(run) as rf:
        assert check_h5md(run) == rf.n_frames >= 3
        assert rf.status == "complete"


def test_pyh5md_reads_the_last_frame_as_runfile_does(run):
    pyh5md = pytest.importorskip("pyh5md", reason="pyh5md is not installed (pip install pyh5md)")
    with RunFile(run) as rf:
        last = rf.frame(-1)
    with pyh5md.File(str(run), "r", locking=False) as f:
        grains = f.particles_group("grains")
        for name in ("position", "velocity", "pressure"):
            element = pyh5md.element(grains, name)
            assert element.element_type == "TimeElement"
            assert int(element.step[-1]) == last.step
            assert float(element.time[-1]) == last.time
            np.testing.assert_array_equal(element.value[-1], getattr(last, name))
        torque = pyh5md.element(f["observables"], "wall_torque")
        assert float(torque.value[-1]) == last.wall_torque


def copy_writer_inputs(run: Path) -> tuple[RunMeta, dict, list, list]:
    with RunFile(run) as rf:
        static = {"radius": rf.radius, "mass": rf.mass, "inertia": rf.inertia}
        series = {k: rf.series(k) for k in OBSERVABLES}
        obs = [{k: float(v[i]) for k, v in series.items()} for i in range(rf.n_frames)]
        return RunMeta(scene=rf.scene), static, list(rf.frames()), obs


def test_a_kill_between_a_frames_writes_leaves_equal_lengths(run, tmp_path, monkeypatch):
    """A SIGKILL leaves on disk exactly the bytes written so far: a copy of the file taken after
    each dataset write or resize of a frame is what a kill at that moment leaves."""
    meta, static, frames, obs = copy_writer_inputs(run)
    path = tmp_path / "w.h5"
    w = RunWriter(path, meta, static)
    for k in range(2):
        w.append(frames[k], obs[k])
    snapshots: list[Path] = []

    def snapshot(real):
        def wrapped(self, *args, **kw):
            out = real(self, *args, **kw)
            snapshots.append(tmp_path / f"kill{len(snapshots)}.h5")
            shutil.copyfile(path, snapshots[-1])
            return out
        return wrapped

    monkeypatch.setattr(h5py.Dataset, "__setitem__", snapshot(h5py.Dataset.__setitem__))
    monkeypatch.setattr(h5py.Dataset, "resize", snapshot(h5py.Dataset.resize))
    w.append(frames[2], obs[2])
    monkeypatch.undo()
    w.close()
    assert len(snapshots) > 10
    for s in snapshots:
        assert check_h5md(s) == 2, s
        with RunFile(s) as rf:
            assert rf.n_frames == 2
    assert check_h5md(path) == 3


def test_a_frame_failing_part_way_is_cut_off(run, tmp_path):
    """A frame that raises half-way (here: a velocity of the wrong shape) and the close that
    follows leave the committed frames only, and the writer goes on from there."""
    meta, static, frames, obs = copy_writer_inputs(run)
    path = tmp_path / "fail.h5"
    with RunWriter(path, meta, static) as w:
        w.append(frames[0], obs[0])
        bad = dataclasses.replace(frames[1], velocity=np.zeros(3))
        with pytest.raises((TypeError, ValueError)):
            w.append(bad, obs[1])
        assert w.frames == 1
        w.close("interrupted")
    assert check_h5md(path) == 1
    w = RunWriter.reopen(path, 1)
    w.append(frames[1], obs[1])
    w.close()
    assert check_h5md(path) == 2
    with RunFile(path) as rf:
        np.testing.assert_array_equal(rf.frame(-1).velocity, frames[1].velocity)


def test_rows_past_the_commit_are_ignored_then_cut_on_resume(run, tmp_path):
    """Rows past the last committed step (an earlier version's half-written frame, or a kill
    inside a flush): RunFile ignores them and reopening to resume cuts them off."""
    path = tmp_path / "rows.h5"
    shutil.copyfile(run, path)
    with RunFile(run) as rf:
        n = rf.n_frames
    with h5py.File(path, "a") as f:
        f["particles/grains/position/value"].resize(n + 1, axis=0)
        f["frames/step"].resize(n + 1, axis=0)  # fill value -1: not committed
    with RunFile(path) as rf:
        assert rf.n_frames == n
    with pytest.raises(AssertionError):
        check_h5md(path)
    RunWriter.reopen(path, n).close()
    assert check_h5md(path) == n


def test_a_file_of_the_earlier_layout_reads_the_same_and_conforms_after_resume(run, tmp_path):
    """The earlier layout: no box, no units module, variable-length strings, cgs unit names."""
    path = tmp_path / "old.h5"
    shutil.copyfile(run, path)
    with h5py.File(path, "a") as f:
        del f["h5md/modules"], f["particles/grains/box"]
        for g, key in ((f["h5md/author"], "name"), (f["h5md/creator"], "name"),
                       (f["h5md/creator"], "version")):
            g.attrs[key] = g.attrs[key].decode()
        f["particles/grains/pressure/value"].attrs["unit"] = "dyn"
        f["particles/grains/inertia"].attrs["unit"] = "g cm2"
    with pytest.raises(AssertionError):
        check_h5md(path)
    with RunFile(run) as new, RunFile(path) as old:
        assert old.n_frames == new.n_frames
        a, b = new.frame(-1), old.frame(-1)
        for name in ("position", "velocity", "pressure", "omega"):
            np.testing.assert_array_equal(getattr(a, name), getattr(b, name))
        n = old.n_frames
    RunWriter.reopen(path, n).close("interrupted")
    assert check_h5md(path) == n
