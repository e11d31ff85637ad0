"""Statistics and maps split by species, for runs of scenes with ``[[species]]`` (balls and ore).

:class:`SpeciesSplit` is an accumulator of :class:`~tmill.analysis.statistics.RunStatistics`
(``by_species=True``, ``tmill analyze --by-species``): fed the same analysed frames, it keeps for
each species the mean pressure, the fraction of its grain-frames above each level, its share of
force-chain membership, and its own lab-frame :class:`~tmill.analysis.maps.PressureMaps`. A run of
one material is one species, ``"grains"``. numpy only; units cm, dyn.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from tmill.analysis.accumulators import AnalysedFrame, level_key
from tmill.analysis.maps import PressureMaps

__all__ = ["SPECIES_CSV_NAMES", "SpeciesSplit", "SpeciesStatistics"]

#: The CSV tables of ``tmill analyze --by-species --csv``, besides the usual ones.
SPECIES_CSV_NAMES = ("species.csv", "species_maps.csv")


@dataclass(frozen=True)
class SpeciesStatistics:
    """One species' share of the analysed frames.

    ``grains``: its grains (in a run with breakage: the grain ids of it issued, pieces
    included); ``grain_frames``: its grain-frames with a finite pressure;
    ``pressure_mean`` (dyn) over them; ``fraction_above``: ``{level_key(P): fraction of its
    grain-frames with P_i > P}``; ``chain_fraction``: fraction of its grain-frames in a force
    chain; ``chain_pressure_mean`` (dyn): mean P_i of those; ``chains_with``: fraction of all
    chains (over all frames) with at least one member of this species.
    """

    index: int
    name: str
    grains: int
    grain_frames: int
    pressure_mean: float
    fraction_above: dict[str, float]
    chain_fraction: float
    chain_pressure_mean: float
    chains_with: float

    def as_dict(self) -> dict[str, Any]:
        """The summary entry (JSON-ready once NaN is mapped by ``json_ready``)."""
        return {"index": self.index, "grains": self.grains, "grain_frames": self.grain_frames,
                "pressure_mean": self.pressure_mean, "fraction_above": dict(self.fraction_above),
                "chain_fraction": self.chain_fraction,
                "chain_pressure_mean": self.chain_pressure_mean, "chains_with": self.chains_with}


def _ratio(a: float, b: float) -> float:
    return a / b if b else float("nan")


class SpeciesSplit:
    """Per-species pressure statistics and maps (module docstring).

    ``species_id`` (N,) int: each grain's species; ``names``: the species' names by index;
    ``levels`` (dyn): thresholds of ``fraction_above``; ``half_width`` (cm), ``bins``, ``high``
    (dyn): as for :class:`~tmill.analysis.maps.PressureMaps`, one per species in :attr:`maps`.
    In a run with breakage ``species_id`` is by grain id and each frame's grains are looked
    up by their ``ids``.
    """

    def __init__(self, species_id: np.ndarray, names: Sequence[str], levels: Sequence[float],
                 half_width: float, bins: int = 40, high: float = 3000.0) -> None:
        self.species_id = np.asarray(species_id, dtype=np.int64)
        self.names = tuple(names)
        if self.species_id.size and int(self.species_id.max()) >= len(self.names):
            raise ValueError(f"species index {int(self.species_id.max())} has no name in "
                             f"{self.names}")
        self.levels = tuple(float(x) for x in levels)
        self._masks = [self.species_id == k for k in range(len(self.names))]
        #: Species name → its time-averaged maps (fed the frames' grains of that species).
        self.maps = {name: PressureMaps(half_width, bins, high) for name in self.names}
        s = len(self.names)
        self._count = np.zeros(s, dtype=np.int64)
        self._sum = np.zeros(s)
        self._above = np.zeros((s, len(self.levels)), dtype=np.int64)
        self._chain = np.zeros(s, dtype=np.int64)
        self._chain_sum = np.zeros(s)
        self._chains_with = np.zeros(s, dtype=np.int64)
        self._chains = 0

    def add(self, fr: AnalysedFrame) -> None:
        p, finite, in_chain = fr.pressure, fr.finite, fr.in_chain
        labels = fr.chains.labels
        self._chains += int(fr.chains.n_chains)
        masks = self._masks
        if fr.ids is not None:  # grains break: this frame's grains by their ids
            masks = [self.species_id[fr.ids] == k for k in range(len(self.names))]
        for k, sel in enumerate(masks):
            ok = sel & finite
            member = ok & in_chain
            self._count[k] += int(ok.sum())
            self._sum[k] += float(p[ok].sum())
            for q, lev in enumerate(self.levels):
                self._above[k, q] += int((p[ok] > lev).sum())
            self._chain[k] += int(member.sum())
            self._chain_sum[k] += float(p[member].sum())
            self._chains_with[k] += int(np.unique(labels[sel & in_chain]).size)
            self.maps[self.names[k]].add(fr.position[sel], p[sel], in_chain[sel])

    @property
    def results(self) -> tuple[SpeciesStatistics, ...]:
        """One :class:`SpeciesStatistics` per species, by index."""
        out = []
        for k, name in enumerate(self.names):
            n = int(self._count[k])
            out.append(SpeciesStatistics(
                index=k, name=name, grains=int(self._masks[k].sum()), grain_frames=n,
                pressure_mean=_ratio(float(self._sum[k]), n),
                fraction_above={level_key(lev): _ratio(float(self._above[k, q]), n)
                                for q, lev in enumerate(self.levels)},
                chain_fraction=_ratio(float(self._chain[k]), n),
                chain_pressure_mean=_ratio(float(self._chain_sum[k]), float(self._chain[k])),
                chains_with=_ratio(float(self._chains_with[k]), self._chains)))
        return tuple(out)

    def summary(self) -> dict[str, dict[str, Any]]:
        """``{species name: SpeciesStatistics.as_dict()}``, in index order."""
        return {r.name: r.as_dict() for r in self.results}

    def tables(self) -> dict[str, dict[str, np.ndarray]]:
        """The CSV tables of :data:`SPECIES_CSV_NAMES`: one row per species, and every species'
        map cells (its maps' columns, after ``species`` and ``name``)."""
        res = self.results
        rows: dict[str, np.ndarray] = {
            "species": np.array([r.index for r in res]), "name": np.array([r.name for r in res]),
            "grains": np.array([r.grains for r in res]),
            "grain_frames": np.array([r.grain_frames for r in res]),
            "pressure_mean_dyn": np.array([r.pressure_mean for r in res]),
        }
        for lev in self.levels:
            key = level_key(lev)
            rows[f"fraction_above_{key}_dyn"] = np.array([r.fraction_above[key] for r in res])
        rows["chain_fraction"] = np.array([r.chain_fraction for r in res])
        rows["chain_pressure_mean_dyn"] = np.array([r.chain_pressure_mean for r in res])
        rows["chains_with"] = np.array([r.chains_with for r in res])
        parts = [self.maps[name].table() for name in self.names]
        cells = len(next(iter(parts[0].values())))
        maps = {"species": np.repeat(np.arange(len(self.names)), cells),
                "name": np.repeat(np.array(self.names), cells)}
        maps.update({col: np.concatenate([t[col] for t in parts]) for col in parts[0]})
        return dict(zip(SPECIES_CSV_NAMES, (rows, maps), strict=True))
