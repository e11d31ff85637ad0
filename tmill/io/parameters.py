"""The run file's ``/parameters`` group: the format tag, the resolved scene, the versions and
the run's status (docs/file-format.md). Needs h5py only.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from typing import Any

import h5py

from tmill.scene import SceneConfig

FORMAT_NAME = "tmill-run"
FORMAT_VERSION = 1


@dataclass
class RunMeta:
    """What a run file records about how it was made: the resolved scene (stored as JSON, its
    absent tables dropped), the TOML text it came from, and JSON-serialisable extras."""

    scene: SceneConfig
    scene_source: str = ""
    extra: dict[str, Any] = field(default_factory=dict)


def scene_json(scene: SceneConfig) -> str:
    """The scene as the run file stores it: the resolved dict without absent tables."""
    stored = {k: v for k, v in scene.to_dict().items() if v is not None}
    return json.dumps(stored, sort_keys=True)


def write_parameters(f: h5py.File, meta: RunMeta, versions: dict[str, str]) -> None:
    """tmill's /parameters: the format tag, the scene, the versions and the run's status."""
    params = f.create_group("parameters")
    params.attrs["format"] = FORMAT_NAME
    params.attrs["format_version"] = FORMAT_VERSION
    params.attrs["scene_json"] = scene_json(meta.scene)
    params.attrs["scene_name"] = meta.scene.name
    params.attrs["scene_source"] = meta.scene_source
    params.attrs["seed"] = int(meta.scene.grains.seed)
    params.attrs["dt"] = float(meta.scene.dt)
    for k, v in versions.items():
        params.attrs[f"{k}_version"] = v
    params.attrs["extra_json"] = json.dumps(meta.extra, sort_keys=True)
    params.attrs["status"] = "running"
