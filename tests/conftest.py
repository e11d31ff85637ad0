"""Shared fixtures. Taichi is initialised lazily by the first Simulation (CPU backend)."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest


@pytest.fixture
def run_cli(tmp_path):
    """Run ``python -m tmill ARGS`` in a subprocess (a fresh Taichi per call)."""

    def run(*args: str, cwd: Path | None = None, timeout: float = 600, env=None):
        full_env = {**os.environ, **(env or {})}
        return subprocess.run(
            [sys.executable, "-m", "tmill", *map(str, args)],
            cwd=cwd or tmp_path,
            capture_output=True,
            text=True,
            timeout=timeout,
            env=full_env,
        )

    return run
