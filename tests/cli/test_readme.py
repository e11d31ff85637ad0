"""The README's (and docs/tour.md's) code blocks cannot rot.

* The quick start is exactly two ```bash blocks: ``pip install -e . && tmill run SCENE ...``
  and ``pip install -e ".[test]" && python -m pytest``; the ``tmill run`` part is run for real
  in a fresh directory, with the scene swapped for the 120-grain test drum and the run shortened.
* Every ``tmill ...`` command in a ```bash block is a valid sub-command with valid options (parsed
  by the real CLI parser, nothing run), and every scene/study file it names exists.
* The ```python blocks run, with the scene swapped for the test drum.
"""

from __future__ import annotations

import os
import re
import shlex
import subprocess
import sys
from pathlib import Path

import pytest

from helpers import ROOT
from tmill.cli import build_parser
from tmill.scene import load_scene, parse_override

DOCS = [ROOT / "README.md", ROOT / "docs" / "tour.md"]
SMALL = "scenes/tests/small-mill.toml"
SHORT = ["--set", "run.settle_time=0.01", "--set", "run.spinup_time=0.005",
         "--set", "run.measure_time=0.01", "--set", "run.frame_interval=0.005"]


def blocks(text: str, lang: str) -> list[str]:
    return re.findall(rf"^```{lang}\n(.*?)^```", text, flags=re.S | re.M)


def section(text: str, title: str) -> str:
    m = re.search(rf"^## {re.escape(title)}\n(.*?)(?=^## |\Z)", text, flags=re.S | re.M)
    assert m, f"README has no '## {title}' section"
    return m.group(1)


def commands(block: str) -> list[str]:
    """Shell commands of a block: comments dropped, ``&&`` chains split."""
    out = []
    for line in block.splitlines():
        line = line.split(" #", 1)[0].strip() if not line.lstrip().startswith("#") else ""
        out += [c.strip() for c in line.split("&&") if c.strip()]
    return out


def tmill_commands() -> list[tuple[Path, str]]:
    found = []
    for doc in DOCS:
        if not doc.exists():
            continue
        for block in blocks(doc.read_text(), "bash"):
            found += [(doc, c) for c in commands(block) if c.startswith("tmill")]
    return found


def quick_start() -> list[str]:
    return blocks(section((ROOT / "README.md").read_text(), "Quick start"), "bash")


def test_quick_start_is_the_two_documented_commands():
    qs = quick_start()
    assert len(qs) == 2, qs
    first, second = (commands(b) for b in qs)
    assert len(first) == 2 and first[0] == "pip install -e ." and first[1].startswith("tmill run ")
    assert second == ['pip install -e ".[test]"', "python -m pytest"]


def test_quick_start_run_works_in_a_fresh_directory(tmp_path):
    argv = shlex.split(commands(quick_start()[0])[1])
    scene = next(a for a in argv[2:] if a.endswith(".toml"))
    assert (ROOT / scene).is_file(), scene
    # The same command line, on the 120-grain drum and shortened, from a directory holding only
    # the scenes: what a newcomer's fresh clone has.
    (tmp_path / "scenes").symlink_to(ROOT / "scenes")
    argv = [SMALL if a == scene else a for a in argv] + SHORT + ["--quiet"]
    r = subprocess.run([sys.executable, "-m", "tmill", *argv[1:]], cwd=tmp_path,
                       capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    out = argv[argv.index("--out") + 1] if "--out" in argv else "runs/small-mill.h5"
    assert (tmp_path / out).is_file()


def test_every_tmill_command_parses():
    found = tmill_commands()
    assert len(found) >= 5, found
    parser = build_parser()
    for doc, cmd in found:
        argv = shlex.split(cmd)[1:]
        try:
            args = parser.parse_args(argv)
        except SystemExit as exc:
            pytest.fail(f"{doc.name}: '{cmd}' is not a valid tmill command (exit {exc.code})")
        assert getattr(args, "func", None), f"{doc.name}: '{cmd}' names no sub-command"
        for a in argv:
            if a.endswith(".toml"):
                assert (ROOT / a).is_file(), f"{doc.name}: '{cmd}' names a missing file {a}"
        scene = getattr(args, "scene", None)
        if getattr(args, "overrides", None) and scene:
            # --set keys and values are valid for the scene (schema-checked, nothing run).
            load_scene(ROOT / scene, overrides=dict(parse_override(o) for o in args.overrides))


def test_python_blocks_run(tmp_path):
    codes = [b for doc in DOCS if doc.exists() for b in blocks(doc.read_text(), "python")]
    assert codes
    (tmp_path / "scenes").symlink_to(ROOT / "scenes")
    for code in codes:
        code = re.sub(r"scenes/mill-[\w-]+\.toml", SMALL, code)
        code = re.sub(r"time=[0-9.e-]+", "time=0.002", code)
        r = subprocess.run([sys.executable, "-c", code], cwd=tmp_path, capture_output=True,
                           text=True, timeout=120, env={**os.environ, "MPLBACKEND": "Agg"})
        assert r.returncode == 0, code + "\n" + r.stderr


def test_relative_links_point_at_files():
    missing = []
    for doc in DOCS:
        if not doc.exists():
            continue
        for target in re.findall(r"\]\(([^)#\s]+)(?:#[^)]*)?\)", doc.read_text()):
            if re.match(r"[a-z]+:", target):
                continue  # http(s), mailto
            if not (doc.parent / target).exists():
                missing.append(f"{doc.relative_to(ROOT)} → {target}")
    assert not missing, "missing link targets: " + ", ".join(missing)
