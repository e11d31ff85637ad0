"""The data every consumer of a simulation snapshot reads: one recorded frame.

numpy only (no Taichi, no h5py), so the engine, the run-file reader, the analysis package and the
renderer can all share it. Units are cgs throughout: cm, s, g, dyn.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

#: Partner index used in contact lists for the drum wall; straight wall k is ``WALL_BASE - k``.
DRUM = -1
WALL_BASE = -2


@dataclass(frozen=True)
class Contacts:
    """Contacts of one frame, one row per touching pair (or grain–wall pair).

    ``i`` (M,) int32 is the grain; ``j`` (M,) int32 the partner grain (``i < j``) or a negative wall
    code (:data:`DRUM`, ``WALL_BASE - k``); ``fn`` (M,) normal force in dyn, positive when
    repulsive (unclamped scenes allow small negative values at the end of a contact); ``ft`` (M,)
    tangential force in dyn along ``t = (-n_y, n_x)``, ``n`` pointing from ``j`` to ``i``.
    """

    i: np.ndarray
    j: np.ndarray
    fn: np.ndarray
    ft: np.ndarray

    def __len__(self) -> int:
        return int(self.i.shape[0])

    def grain_pairs(self) -> np.ndarray:
        """(M', 2) int array of grain–grain pairs (wall contacts dropped)."""
        keep = self.j >= 0
        return np.stack([self.i[keep], self.j[keep]], axis=1)

    @staticmethod
    def empty() -> Contacts:
        z = np.zeros(0, dtype=np.int32)
        f = np.zeros(0, dtype=np.float64)
        return Contacts(z, z.copy(), f, f.copy())


@dataclass(frozen=True)
class Frame:
    """One snapshot of the grains.

    Arrays: ``position`` (N, 2) cm, ``radius`` (N,) cm, ``pressure`` (N,) dyn (P_i = Σ F_N over all
    contacts, walls included); optional ``velocity`` (N, 2) cm/s, ``angle`` (N,) rad, ``omega`` (N,)
    rad/s counter-clockwise, ``mass`` (N,) g, ``inertia`` (N,) g cm². ``drum_diameter`` is None for
    scene without a drum; ``drum_omega`` is the drum's angular velocity at this frame (rad/s).
    ``wall_torque`` is the torque of the drum on the grains about its axis (dyn cm, CCW positive),
    averaged over the interval since the previous frame.
    """

    step: int
    time: float
    position: np.ndarray
    radius: np.ndarray
    pressure: np.ndarray
    contacts: Contacts
    velocity: np.ndarray | None = None
    angle: np.ndarray | None = None
    omega: np.ndarray | None = None
    mass: np.ndarray | None = None
    inertia: np.ndarray | None = None
    drum_diameter: float | None = None
    drum_omega: float = 0.0
    wall_torque: float = float("nan")

    @property
    def n(self) -> int:
        return int(self.radius.shape[0])
