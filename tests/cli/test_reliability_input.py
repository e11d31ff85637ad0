"""Bad input anywhere gives a valid scene or exit code 2 with one line naming the key path.

Hypothesis mutates the (resolved) small-mill scene and the speed study: wrong types, missing and
unknown keys, zero/negative sizes, NaN/inf, huge counts, uninsertable fills, malformed TOML and
non-UTF-8 bytes. Mostly in process (``load_scene``/``load_study`` + ``tmill.cli.main`` with capsys);
a few subprocess checks. ``analyze`` and ``render`` get truncated, corrupted, foreign and non-HDF5
files. A SIGALRM watchdog turns a hang into a failure.
"""

from __future__ import annotations

import contextlib
import json
import math
import signal
import sys
from pathlib import Path

import h5py
import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from helpers import SCENES, assert_one_line_error
from tmill import cli
from tmill.errors import SceneError
from tmill.scene import SECTIONS, load_scene
from tmill.scene.keys import ARRAY_SECTIONS

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

SMALL = SCENES / "tests" / "small-mill.toml"
STUDY = SCENES / "studies" / "speed.toml"
HANG_S = 30  # a single load or command taking longer than this counts as a hang


@contextlib.contextmanager
def watchdog(seconds: int = HANG_S):
    def fire(signum, frame):
        raise TimeoutError(f"hang: no answer within {seconds} s")

    old = signal.signal(signal.SIGALRM, fire)
    signal.alarm(seconds)
    try:
        yield
    finally:
        signal.alarm(0)
        signal.signal(signal.SIGALRM, old)


def resolved_small() -> dict:
    base = tomllib.loads((SCENES / "mill-base.toml").read_text())
    top = tomllib.loads(SMALL.read_text())
    top.pop("extends")
    for k, v in top.items():
        if isinstance(v, dict):
            base.setdefault(k, {}).update(v)
        else:
            base[k] = v
    return base


# -- a tiny TOML writer (no tomli_w here) ----------------------------------------------------------
def _key(k: str) -> str:
    return k if k and all(c.isalnum() or c in "_-" for c in k) else json.dumps(k)


def _val(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        if math.isnan(v):
            return "nan"
        if math.isinf(v):
            return "inf" if v > 0 else "-inf"
        return repr(v)
    if isinstance(v, str):
        return json.dumps(v)
    if isinstance(v, list):
        return "[" + ", ".join(_val(x) for x in v) + "]"
    if isinstance(v, dict):
        return "{" + ", ".join(f"{_key(k)} = {_val(x)}" for k, x in v.items()) + "}"
    raise TypeError(type(v))


def to_toml(data: dict) -> str:
    lines = [f"{_key(k)} = {_val(v)}" for k, v in data.items() if not isinstance(v, dict)]
    for k, v in data.items():
        if isinstance(v, dict):
            lines.append(f"[{_key(k)}]")
            lines += [f"{_key(kk)} = {_val(vv)}" for kk, vv in v.items()]
    return "\n".join(lines) + "\n"


def test_toml_writer_round_trips():
    data = resolved_small()
    assert tomllib.loads(to_toml(data)) == data
    assert load_scene(data).n == 120


# -- mutations -------------------------------------------------------------------------------------
BAD_VALUES = st.one_of(
    st.sampled_from([0, -1, -0.5, 0.0, -1e300, 1e300, 10**9, 5_000_001, 2**62, float("nan"),
                     float("inf"), float("-inf"), "", "abc", "1.0", True, False, [], [1],
                     [0.1, "x"], [-1.0, 1.0], [0.2, 0.1], [float("nan"), 1.0], {}, {"a": 1},
                     [[0.0, 0.0]], 1e-300]),
    st.integers(min_value=-10**6, max_value=10**6),
    st.floats(allow_nan=True, allow_infinity=True),
    st.text(max_size=8),
)
TOP_PATHS = [(t, k) for t, tbl in resolved_small().items() if isinstance(tbl, dict) for k in tbl]
SCHEMA_PATHS = [(t, k.name) for t, keys in SECTIONS.items() if t not in ARRAY_SECTIONS.values()
                for k in keys]


@st.composite
def mutated_scene(draw):
    data = resolved_small()
    ops = []
    for _ in range(draw(st.integers(1, 3))):
        kind = draw(st.sampled_from(["set", "set", "set", "delete", "unknown", "table"]))
        if kind == "set":
            t, k = draw(st.sampled_from(TOP_PATHS + SCHEMA_PATHS))
            if not isinstance(data.get(t), dict):
                data[t] = {}
            data[t][k] = draw(BAD_VALUES)
            ops.append(f"{t}.{k}")
        elif kind == "delete":
            t, k = draw(st.sampled_from(TOP_PATHS))
            if isinstance(data.get(t), dict):
                data[t].pop(k, None)
            ops.append(f"{t}.{k}")
        elif kind == "unknown":
            t = draw(st.sampled_from([None, *sorted({t for t, _ in TOP_PATHS})]))
            name = draw(st.sampled_from(["colour", "omgea", "count2", "Radius", "x y"]))
            if t is None:
                data[name] = 1
                ops.append(name)
            elif isinstance(data.get(t), dict):
                data[t][name] = 1
                ops.append(f"{t}.{name}")
        else:
            t = draw(st.sampled_from(sorted({t for t, _ in TOP_PATHS}) + ["walls", "name"]))
            data[t] = draw(st.sampled_from([1, "x", [1, 2], [{"point": [0, 0]}], {}]))
            ops.append(t)
    return data, ops


def check_scene_file(path: Path, out: Path, capsys) -> str | None:
    """load_scene succeeds, or the CLI exits 2 with one line naming the error's key; returns the
    error key (None when valid)."""
    with watchdog():
        try:
            scene = load_scene(path)
        except SceneError as err:
            key = err.key
        else:
            assert scene.n >= 1
            return None
    capsys.readouterr()
    with watchdog():
        rc = cli.main(["run", str(path), "--out", str(out), "--quiet"])
    cap = capsys.readouterr()
    lines = [ln for ln in cap.err.strip().splitlines() if not ln.startswith("[Taichi]")]
    assert rc == 2, (rc, cap.err)
    assert len(lines) == 1 and "Traceback" not in cap.err, cap.err
    assert key in lines[0] and lines[0].startswith("tmill run: error: "), (key, lines[0])
    assert not out.exists()
    return key


FAST = settings(max_examples=120, deadline=None,
                suppress_health_check=[HealthCheck.function_scoped_fixture,
                                       HealthCheck.too_slow])


@FAST
@given(mutated_scene())
def test_mutated_scene_is_valid_or_one_line_error(tmp_path, capsys, case):
    data, ops = case
    path = tmp_path / "mut.toml"
    path.write_text(to_toml(data))
    key = check_scene_file(path, tmp_path / "out.h5", capsys)
    if key is not None:
        # The named key is the mutated one, its table, or one of the cross-checks.
        cross = {"grains", "grains.count", "grains.radius", "integrator.dt", "run",
                 "run.frame_interval", "run.measure_time", "toml", "breakage.model",
                 "breakage.min_radius"}
        assert (key in cross or any(key == o or o.startswith(key + ".") or key.startswith(o)
                                    for o in ops)), (key, ops)


@FAST
@given(st.binary(max_size=200), st.integers(0, 2000), st.sampled_from(["insert", "replace", "cut"]))
def test_byte_mangled_scene_is_valid_or_one_line_error(tmp_path, capsys, junk, at, how):
    text = to_toml(resolved_small()).encode()
    at = min(at, len(text))
    if how == "insert":
        raw = text[:at] + junk + text[at:]
    elif how == "replace":
        raw = text[:at] + junk + text[at + len(junk):]
    else:
        raw = text[:at]
    path = tmp_path / "bytes.toml"
    path.write_bytes(raw)
    check_scene_file(path, tmp_path / "out.h5", capsys)


@pytest.mark.parametrize("text, key", [
    (b"\xff\xfe[grains]\ncount = 3\n", "file"),
    ("[grains]\ncount = \"ten\"\n".encode("utf-16"), "file"),
    (b"[grains\ncount = 3\n", "toml"),
    (b"extends = \"nowhere.toml\"\n", "extends"),
    (b"extends = \"mut.toml\"\n", "extends"),  # itself: circular
    (b"extends = 3\n", "extends"),
])
def test_unreadable_scene_files(tmp_path, capsys, text, key):
    path = tmp_path / "mut.toml"
    path.write_bytes(text)
    assert check_scene_file(path, tmp_path / "o.h5", capsys) == key


@pytest.mark.parametrize("overrides, key", [
    ({"grains.count": 100_000}, "grains.count"),              # cannot be inserted (fill)
    ({"grains.radius": [0.5, 0.6]}, "grains.count"),
    ({"grains.count": 10**9}, "grains.count"),                 # above the schema bound
    ({"mill.diameter": 0.0}, "mill.diameter"),
    ({"integrator.dt": float("nan")}, "integrator.dt"),
    ({"run.frame_interval": -1.0}, "run.frame_interval"),
    ({"engine.steps_per_call": 0}, "engine.steps_per_call"),
])
def test_named_bad_values(tmp_path, capsys, overrides, key):
    data = resolved_small()
    for dotted, v in overrides.items():
        t, k = dotted.split(".")
        data.setdefault(t, {})[k] = v
    path = tmp_path / "s.toml"
    path.write_text(to_toml(data))
    assert check_scene_file(path, tmp_path / "o.h5", capsys) == key


def test_huge_count_of_tiny_grains_answers_promptly():
    data = resolved_small()
    data["grains"]["count"], data["grains"]["radius"] = 500_000, [1e-4, 1e-4]
    with watchdog(20), pytest.raises(SceneError, match="integrator.dt"):
        load_scene(data)


@pytest.mark.parametrize("args, needle", [
    (["run"], "give a scene file"),
    (["run", "SMALL", "--set", "mill.omega"], "key=value"),
    (["run", "SMALL", "--set", "nosuch.key=1"], "nosuch.key"),
    (["run", "SMALL", "--set", "grains.count=abc"], "grains.count"),
    (["run", "SMALL", "--threads", "x"], "--threads"),
    (["run", "SMALL", "--arch", "tpu"], "--arch"),
    (["run", "--resume", "NOFILE", "SMALL"], "--resume"),
    (["run", "--resume", "NOFILE"], "no such file"),
    (["analyze"], "RUN.h5"),
    (["analyze", "NOFILE"], "no such file"),
    (["render", "NOFILE", "--fps", "fast"], "--fps"),
    (["nosuchcommand"], "nosuchcommand"),
])
def test_bad_cli_arguments(tmp_path, capsys, args, needle):
    args = [str(SMALL) if a == "SMALL" else str(tmp_path / "none.h5") if a == "NOFILE" else a
            for a in args]
    with watchdog():
        try:
            rc = cli.main(args + ["--quiet"] if args[0] in ("run", "analyze") and len(args) > 1
                          else args)
        except SystemExit as exc:  # argparse errors
            rc = exc.code
    cap = capsys.readouterr()
    lines = [ln for ln in cap.err.strip().splitlines() if not ln.startswith("[Taichi]")]
    assert rc == 2 and len(lines) == 1 and "Traceback" not in cap.err, (rc, cap.err)
    assert needle in lines[0], (needle, lines[0])


# -- study files -----------------------------------------------------------------------------------
studies = pytest.importorskip("tmill.studies.study")


def study_data() -> dict:
    return tomllib.loads(STUDY.read_text())


@settings(max_examples=60, deadline=None,
          suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow])
@given(st.sampled_from(["name", "base", "description", "set", "grid", "set.run.settle_time",
                        "grid.mill.omega", "zip", "replicas", "nosuch", "set.mill.nosuch",
                        "grid.grains.count"]),
       st.one_of(BAD_VALUES, st.none()))
def test_mutated_study_is_valid_or_one_line_error(tmp_path, capsys, where, value):
    data = study_data()
    data["base"] = str((STUDY.parent / data["base"]).resolve())
    parts = where.split(".", 1)
    if value is None:  # delete
        if len(parts) == 1:
            data.pop(where, None)
        else:
            data.get(parts[0], {}).pop(parts[1], None)
    elif len(parts) == 1:
        data[where] = value
    else:
        tbl = data.get(parts[0])
        if not isinstance(tbl, dict):
            tbl = data[parts[0]] = {}
        tbl[parts[1]] = value
    path = tmp_path / "study.toml"
    path.write_text(to_toml(data))
    with watchdog():
        try:
            studies.load_study(path, load_scenes=False)
        except SceneError as err:
            key = err.key
        else:
            return
    with watchdog():
        rc = cli.main(["sweep", str(path), "--out", str(tmp_path / "sw"), "--dry-run", "--quiet"])
    cap = capsys.readouterr()
    lines = [ln for ln in cap.err.strip().splitlines() if not ln.startswith("[Taichi]")]
    assert rc == 2 and len(lines) == 1 and "Traceback" not in cap.err, (rc, cap.err)
    assert key in lines[0], (key, lines[0])


@pytest.mark.parametrize("raw", [b"\xff\xfe\x00name", b"name = \n", b"[grid\n", b""])
def test_unreadable_study_files(tmp_path, capsys, raw):
    path = tmp_path / "study.toml"
    path.write_bytes(raw)
    with watchdog():
        rc = cli.main(["sweep", str(path), "--out", str(tmp_path / "sw"), "--dry-run", "--quiet"])
    cap = capsys.readouterr()
    lines = [ln for ln in cap.err.strip().splitlines() if not ln.startswith("[Taichi]")]
    assert rc == 2 and len(lines) == 1 and "Traceback" not in cap.err, (rc, cap.err)


# -- analyze / render on damaged and foreign files ----------------------------------------------
@pytest.fixture(scope="module")
def good_run(tmp_path_factory):
    from tmill import runner

    out = tmp_path_factory.mktemp("good") / "good.h5"
    runner.execute(SMALL, out, progress=False)
    return out


def damaged_files(good: Path, d: Path) -> dict[str, Path]:
    raw = good.read_bytes()
    rng = np.random.default_rng(8)
    files = {}
    for frac in (0.0, 0.01, 0.3, 0.6, 0.9, 0.999):
        p = d / f"trunc{frac}.h5"
        p.write_bytes(raw[: int(frac * len(raw))])
        files[f"truncated to {frac:.1%}"] = p
    for trial in range(6):
        buf = bytearray(raw)
        for _ in range(8):
            at = int(rng.integers(0, len(buf) - 64))
            buf[at:at + 64] = rng.bytes(64)
        p = d / f"corrupt{trial}.h5"
        p.write_bytes(bytes(buf))
        files[f"corrupted #{trial}"] = p
    p = d / "foreign.h5"
    with h5py.File(p, "w") as f:
        f["x"] = np.arange(10)
        f.create_group("parameters").attrs["format"] = "something-else"
    files["foreign HDF5"] = p
    p = d / "fake.h5"
    with h5py.File(p, "w") as f:  # claims to be a tmill run but lacks everything else
        f.create_group("parameters").attrs["format"] = "tmill-run"
        f["parameters"].attrs["scene_json"] = "{}"
    files["tmill tag, no datasets"] = p
    p = d / "text.h5"
    p.write_text("this is not HDF5\n")
    files["text file"] = p
    (d / "dir.h5").mkdir()
    files["directory"] = d / "dir.h5"
    return files


@pytest.mark.parametrize("command", ["analyze", "render"])
def test_damaged_run_files(good_run, tmp_path, capsys, command):
    failures = []
    for label, path in damaged_files(good_run, tmp_path).items():
        args = ([command, str(path), "--quiet"] if command == "analyze" else
                [command, str(path), "--snapshot", "0", "--out",
                 str(tmp_path / f"{path.stem}.png")])
        with watchdog():
            try:
                rc = cli.main(args)
                cap = capsys.readouterr()
            except Exception as exc:  # a traceback for the user
                capsys.readouterr()
                failures.append(f"{label}: {type(exc).__name__}: {exc}")
                continue
        lines = [ln for ln in cap.err.strip().splitlines() if not ln.startswith("[Taichi]")]
        if rc == 0:
            continue  # damage in raw data the reader cannot detect: a (garbled) result
        if rc != 2 or len(lines) != 1:
            failures.append(f"{label}: rc {rc}, stderr {cap.err!r}")
    assert not failures, "\n".join(failures)


def test_damaged_run_file_in_a_subprocess(good_run, tmp_path, run_cli):
    raw = good_run.read_bytes()
    p = tmp_path / "half.h5"
    p.write_bytes(raw[: len(raw) // 2])
    assert_one_line_error(run_cli("analyze", p, "--quiet", timeout=120), str(p))
    t = tmp_path / "t.h5"
    t.write_text("x")
    assert_one_line_error(run_cli("render", t, "--snapshot", "0", "--out", tmp_path / "a.png",
                                  timeout=120), "not an HDF5 file")
