"""The grains a simulation holds: a table sorted by stable id that changes when grains break.

Without ``[breakage]`` the table is the scene's grains, ids 0 … N−1, for the whole run. With it,
a broken grain's row leaves and its pieces join with new ids above every id issued before, so
the table stays sorted by id and "table order" (the engine's scene index, the rows of a frame)
is id order. numpy only. cgs: cm, g, g cm², erg/g.
"""

from __future__ import annotations

from dataclasses import dataclass, fields

import numpy as np

from tmill.scene import Scene


@dataclass(frozen=True)
class GrainTable:
    """(N,) arrays: ``ids`` int64 ascending, full ``radius`` (cm), ``mass`` (g), ``inertia``
    (g cm²), ``species`` int32 (index into the scene's species; 0 for one material) and
    ``strength`` (erg/g): the present specific fracture energy of the impact criterion (NaN
    where it is not used or the grain may not break)."""

    ids: np.ndarray
    radius: np.ndarray
    mass: np.ndarray
    inertia: np.ndarray
    species: np.ndarray
    strength: np.ndarray

    @classmethod
    def of_scene(cls, scene: Scene) -> GrainTable:
        n = scene.n
        return cls(ids=np.arange(n, dtype=np.int64), radius=scene.radius.astype(np.float64),
                   mass=scene.mass.astype(np.float64),
                   inertia=scene.inertia.astype(np.float64),
                   species=np.asarray(scene.species_id, dtype=np.int32),
                   strength=np.full(n, np.nan))

    def __len__(self) -> int:
        return int(self.ids.shape[0])

    def take(self, rows: np.ndarray) -> GrainTable:
        """The table of ``rows`` (indices or a boolean mask), in their order."""
        return GrainTable(**{f.name: getattr(self, f.name)[rows] for f in fields(self)})

    def append(self, other: GrainTable) -> GrainTable:
        """This table followed by ``other`` (whose ids must all be larger)."""
        if len(other) and len(self) and other.ids[0] <= self.ids[-1]:
            raise ValueError("appended grains must have larger ids")
        return GrainTable(**{f.name: np.concatenate([getattr(self, f.name),
                                                     getattr(other, f.name)])
                             for f in fields(self)})

    def with_strength(self, strength: np.ndarray) -> GrainTable:
        return GrainTable(**{**{f.name: getattr(self, f.name) for f in fields(self)},
                             "strength": np.asarray(strength, dtype=np.float64)})

    def to_checkpoint(self) -> dict[str, np.ndarray]:
        return {f"grains_{f.name}": getattr(self, f.name) for f in fields(self)}

    @classmethod
    def from_checkpoint(cls, ckpt: dict) -> GrainTable:
        dtypes = {"ids": np.int64, "species": np.int32}
        return cls(**{f.name: np.asarray(ckpt[f"grains_{f.name}"],
                                         dtype=dtypes.get(f.name, np.float64))
                      for f in fields(cls)})
