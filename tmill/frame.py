"""The data every consumer of a simulation snapshot reads: one recorded frame.

numpy only (no Taichi, no h5py), so the engine, the run-file reader, the analysis package and the
renderer can all share it. Units are cgs throughout: cm, s, g, dyn.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

#: Partner index used in contact lists for the drum wall; straight wall k is ``WALL_BASE - k``
#: and lifter bar k ``LIFTER_BASE - k`` (walls number fewer than a million).
DRUM = -1
WALL_BASE = -2
LIFTER_BASE = -1_000_000


def lifter_of(code: np.ndarray | int) -> np.ndarray:
    """The lifter bar of each partner code (its index k), −1 where the partner is no bar."""
    c = np.asarray(code)
    return np.where(c <= LIFTER_BASE, LIFTER_BASE - c, -1)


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
    averaged over the interval since the previous frame. With ``output.collisions``:
    ``collisions``, the contacts that ended since the previous frame (:class:`Collisions`,
    defined below); ``dissipated``, the energy ledger's dissipation since step 0 (normal,
    tangential; erg); ``open_dissipation``, what the contacts still open at the frame have
    dissipated so far (normal, tangential; erg). With ``output.wear``: ``wear`` (B,) erg, the
    sliding work per wear bin since the measurement began. ``wall_torque`` includes the torque
    of the lifter bars. With ``[breakage]`` the grains change between frames: ``ids`` (N,)
    int64 are the frame's grains' stable ids (ascending; a grain keeps its id for life, pieces
    get new ones), the per-grain arrays and the contacts' ``i``, ``j`` index this frame's rows,
    ``breakages`` holds the events since the previous frame (:class:`Breakages`) and
    ``fines_mass`` the mass that has left as fines since step 0 (g).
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
    collisions: Collisions | None = None
    dissipated: tuple[float, float] | None = None
    open_dissipation: tuple[float, float] | None = None
    wear: np.ndarray | None = None
    ids: np.ndarray | None = None
    breakages: Breakages | None = None
    fines_mass: float | None = None

    @property
    def n(self) -> int:
        return int(self.radius.shape[0])


@dataclass(frozen=True)
class Collisions:
    """Contact events, one row per contact from first touch to release (``[output]
    collisions``): grain–grain and grain–boundary alike.

    ``i`` (E,) int32 is the grain; ``j`` (E,) int32 the partner grain (``i < j``) or a wall code
    (:data:`DRUM`, ``WALL_BASE - k``), as in :class:`Contacts`. ``start`` (E,) int64 is the first
    step whose force evaluation found the pair overlapping, ``end`` (E,) int64 the first that
    found it apart (the contact lasted ``end - start`` steps). At first touch: ``vn`` (E,) the
    approach speed −(v_i − v_j)·n (cm/s, positive when closing), ``vt`` (E,) the sliding speed
    |g_t| of the surfaces (cm/s) and ``x``, ``y`` (E,) the contact point (cm, lab frame: the middle
    of the overlap along the normal, for walls as for pairs). Over the contact: ``overlap``
    (E,) the largest overlap (cm), ``fn`` (E,) the largest normal force (dyn), ``e_n`` and
    ``e_t`` (E,) the energy dissipated by the normal dashpot and by the tangential force (erg;
    the crossing corrections included, booked as the energy ledger books them).
    """

    i: np.ndarray
    j: np.ndarray
    start: np.ndarray
    end: np.ndarray
    vn: np.ndarray
    vt: np.ndarray
    x: np.ndarray
    y: np.ndarray
    overlap: np.ndarray
    fn: np.ndarray
    e_n: np.ndarray
    e_t: np.ndarray

    #: The fields in storage order, with their dtypes.
    FIELDS = (("i", np.int32), ("j", np.int32), ("start", np.int64), ("end", np.int64),
              ("vn", np.float64), ("vt", np.float64), ("x", np.float64), ("y", np.float64),
              ("overlap", np.float64),
              ("fn", np.float64), ("e_n", np.float64), ("e_t", np.float64))

    def __len__(self) -> int:
        return int(self.i.shape[0])

    @property
    def dissipated(self) -> np.ndarray:
        """(E,) erg: ``e_n + e_t``."""
        return self.e_n + self.e_t

    @property
    def with_wall(self) -> np.ndarray:
        """(E,) bool: the partner is a boundary."""
        return self.j < 0

    def duration(self, dt: float) -> np.ndarray:
        """(E,) s: the contact's duration, ``(end − start) dt``."""
        return (self.end - self.start) * dt

    def effective_mass(self, mass: np.ndarray) -> np.ndarray:
        """(E,) g: m_i m_j/(m_i + m_j) for grain pairs, m_i at a boundary; ``mass`` (N,) g."""
        mi = mass[self.i]
        mj = np.where(self.j >= 0, mass[np.maximum(self.j, 0)], np.inf)
        return np.where(self.j >= 0, mi * mj / (mi + mj), mi)

    def select(self, keep: np.ndarray) -> Collisions:
        """The rows where ``keep`` ((E,) bool, or indices) holds."""
        return Collisions(**{name: getattr(self, name)[keep] for name, _ in self.FIELDS})

    @staticmethod
    def concat(parts: list[Collisions]) -> Collisions:
        if not parts:
            return Collisions.empty()
        return Collisions(**{name: np.concatenate([getattr(p, name) for p in parts])
                             for name, _ in Collisions.FIELDS})

    @staticmethod
    def empty() -> Collisions:
        return Collisions(**{name: np.zeros(0, dtype=t) for name, t in Collisions.FIELDS})


@dataclass(frozen=True)
class Breakages:
    """Breakage events (``[breakage]``): E events, one row each, and their K pieces.

    Per event (E,): ``step`` int64 the step after which the grain broke, ``parent`` int64 its
    stable id, ``parent_radius`` (cm), ``parent_mass`` (g), ``fines_mass`` (g) the mass of its
    pieces below ``min_radius`` that left as fines, ``energy`` (erg) the kinetic energy the
    pieces have minus the parent's. Per piece (K,): ``piece_event`` int64 its event's row,
    ``piece_id`` int64 its stable id (−1: a fine), ``piece_radius`` (cm, the size it is
    simulated at: placed inside the parent, tmill.scene.fragments) and ``piece_mass`` (g).
    The pieces of an event are consecutive rows.
    """

    step: np.ndarray
    parent: np.ndarray
    parent_radius: np.ndarray
    parent_mass: np.ndarray
    fines_mass: np.ndarray
    energy: np.ndarray
    piece_event: np.ndarray
    piece_id: np.ndarray
    piece_radius: np.ndarray
    piece_mass: np.ndarray

    #: Per-event and per-piece fields in storage order, with their dtypes.
    EVENT_FIELDS = (("step", np.int64), ("parent", np.int64), ("parent_radius", np.float64),
                    ("parent_mass", np.float64), ("fines_mass", np.float64),
                    ("energy", np.float64))
    PIECE_FIELDS = (("piece_event", np.int64), ("piece_id", np.int64),
                    ("piece_radius", np.float64), ("piece_mass", np.float64))

    def __len__(self) -> int:
        return int(self.step.shape[0])

    @property
    def pieces(self) -> int:
        return int(self.piece_id.shape[0])

    @staticmethod
    def concat(parts: list[Breakages]) -> Breakages:
        """The events of ``parts`` in order, the pieces' ``event`` renumbered to the whole."""
        if not parts:
            return Breakages.empty()
        out: dict[str, np.ndarray] = {}
        for name, t in Breakages.EVENT_FIELDS + Breakages.PIECE_FIELDS:
            out[name] = np.concatenate([np.asarray(getattr(p, name), dtype=t) for p in parts])
        shift = np.cumsum([0] + [len(p) for p in parts[:-1]])
        out["piece_event"] = np.concatenate(
            [np.asarray(p.piece_event, dtype=np.int64) + s for p, s in zip(parts, shift,
                                                                            strict=True)])
        return Breakages(**out)

    @staticmethod
    def empty() -> Breakages:
        return Breakages(**{name: np.zeros(0, dtype=t) for name, t in
                            Breakages.EVENT_FIELDS + Breakages.PIECE_FIELDS})
