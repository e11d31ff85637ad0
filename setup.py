"""Packages: tmill's own, plus the top-level scenes/ folder shipped as ``tmill.scenes``.

pyproject.toml cannot list found packages and a mapped one together, hence this file; the
mapping and the data files themselves are in pyproject.toml.
"""

from setuptools import find_namespace_packages, find_packages, setup

# scenes/ and each of its subfolders, so that the wheel and the editable install carry them all.
SCENES = ["tmill.scenes", *(f"tmill.scenes.{p}" for p in find_namespace_packages(where="scenes"))]

setup(packages=[*find_packages(include=["tmill", "tmill.*"]), *SCENES])
