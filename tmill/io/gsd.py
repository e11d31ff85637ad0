"""GSD trajectories (HOOMD-blue's format, read by OVITO) of a run's recorded frames.

One GSD frame per run frame, in the ``hoomd`` schema. GSD has no units; these are cgs:

- ``configuration``: ``step`` (the run's step), ``box`` [Lx, Ly, 0, 0, 0, 0] cm centred on the
  origin (the drum's diameter, or the grains' extent), ``dimensions`` 2;
- ``particles``: ``position`` (N, 3) cm with z = 0, ``diameter`` 2R cm, ``velocity`` (N, 3)
  cm/s with v_z = 0 (when recorded), ``mass`` g, ``types`` ("grain",), ``typeid`` 0;
- ``bonds``: every grain–grain contact, type ``"contact"`` (typeid 0), or ``"chain"``
  (typeid 1) when the pair is a force-chain bond; a chain bond that is not a recorded contact is
  added as a ``"chain"`` bond with NaN forces. Wall contacts are not bonds;
- ``log/particles/``: ``radius`` cm, ``pressure`` dyn, ``chain_label`` (−1 = none; only when
  labels are given), ``angle`` rad and ``omega`` rad/s (when recorded), ``id`` (int64, each
  grain's stable id; only for a run with breakage, whose frames carry their own N);
- ``log/bonds/``: ``fn``, ``ft`` dyn (normal and tangential contact force);
- ``log/``: ``time`` s, ``drum_omega`` rad/s.

OVITO reads ``log/particles/*`` as per-particle and ``log/bonds/*`` as per-bond properties, so
its Color coding modifier colours grains by ``pressure`` or ``chain_label`` directly.
The chain labels and bonds come from the caller (this layer does not import the analysis).
"""

from __future__ import annotations

import os
from collections.abc import Iterable, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from tmill.errors import OutputError, TmillError
from tmill.frame import Frame
from tmill.io.runfile import check_writable

if TYPE_CHECKING:  # pragma: no cover
    import gsd.hoomd

PARTICLE_TYPES = ("grain",)
BOND_TYPES = ("contact", "chain")
CONTACT, CHAIN = 0, 1

#: One frame to write: the frame, its chain label per grain (N,) or None, its chain bonds (B, 2)
#: or None.
Item = tuple[Frame, np.ndarray | None, np.ndarray | None]


def require_gsd() -> Any:
    """The ``gsd.hoomd`` module, or a one-line TmillError saying how to install it."""
    try:
        import gsd.hoomd
    except ImportError:
        raise TmillError('GSD export needs the gsd package; install it with '
                         'pip install "tmill[gsd]"') from None
    return gsd.hoomd


def box_of(position: np.ndarray | Sequence[np.ndarray], radius: np.ndarray,
           drum_diameter: float | None) -> tuple[float, float]:
    """The 2D box (Lx, Ly) in cm, centred on the origin: the drum's diameter, or (without a drum)
    twice the largest |x| + R and |y| + R of ``position`` ((F,) N, 2) cm (one frame or several),
    ``radius`` (N,) cm, plus a margin of one diameter. Frames of different N (a run with
    breakage): pass their positions and radii concatenated, (M, 2) and (M,)."""
    if drum_diameter:
        return float(drum_diameter), float(drum_diameter)
    pos = np.asarray(position, dtype=np.float64)
    if pos.size == 0:
        return 1.0, 1.0
    ext = np.abs(pos) + np.asarray(radius, dtype=np.float64)[:, None]
    reach = ext.reshape(-1, 2).max(axis=0)
    # A grain exactly on the box's edge would be wrapped by a periodic reader; keep it inside.
    margin = 2.0 * float(np.max(radius))
    return float(2.0 * reach[0] + margin), float(2.0 * reach[1] + margin)


def bond_table(frame: Frame, chain_bonds: np.ndarray | None) -> dict[str, np.ndarray]:
    """The frame's bonds: ``group`` (B, 2) grain indices (i < j), ``typeid`` (B,) (0 contact,
    1 chain), ``fn`` and ``ft`` (B,) dyn (NaN for a chain bond that is not a recorded contact)."""
    n = frame.n
    c = frame.contacts
    grain = c.j >= 0
    a = np.minimum(c.i[grain], c.j[grain]).astype(np.int64)
    b = np.maximum(c.i[grain], c.j[grain]).astype(np.int64)
    fn = np.asarray(c.fn[grain], dtype=np.float64)
    ft = np.asarray(c.ft[grain], dtype=np.float64)
    typeid = np.full(a.shape[0], CONTACT, dtype=np.uint32)
    if chain_bonds is not None and len(chain_bonds):
        cb = np.asarray(chain_bonds, dtype=np.int64).reshape(-1, 2)
        ckey = np.unique(cb.min(axis=1) * n + cb.max(axis=1))
        key = a * n + b
        typeid[np.isin(key, ckey)] = CHAIN
        extra = ckey[~np.isin(ckey, key)]
        a = np.concatenate([a, extra // n])
        b = np.concatenate([b, extra % n])
        nan = np.full(extra.shape[0], np.nan)
        fn, ft = np.concatenate([fn, nan]), np.concatenate([ft, nan])
        typeid = np.concatenate([typeid, np.full(extra.shape[0], CHAIN, dtype=np.uint32)])
    group = np.stack([a, b], axis=1).astype(np.uint32) if a.size else np.zeros((0, 2), np.uint32)
    return {"group": group, "typeid": typeid, "fn": fn, "ft": ft}


def _xyz(v: np.ndarray) -> np.ndarray:
    """(N, 2) → (N, 3) float32 with z = 0 (GSD's particle vectors are 3D)."""
    out = np.zeros((v.shape[0], 3), dtype=np.float32)
    out[:, :2] = v
    return out


def gsd_frame(frame: Frame, labels: np.ndarray | None, chain_bonds: np.ndarray | None,
              box: tuple[float, float]) -> gsd.hoomd.Frame:
    """One ``gsd.hoomd.Frame`` of ``frame`` (layout in the module docstring). ``labels`` (N,)
    chain label per grain (−1 = none) or None; ``chain_bonds`` (B, 2) or None; ``box`` (Lx, Ly)
    cm."""
    hoomd = require_gsd()
    n = frame.n
    g = hoomd.Frame()
    g.configuration.step = int(frame.step)
    g.configuration.box = [box[0], box[1], 0.0, 0.0, 0.0, 0.0]
    g.configuration.dimensions = 2
    p = g.particles
    p.N = n
    p.types = list(PARTICLE_TYPES)
    p.typeid = np.zeros(n, dtype=np.uint32)
    p.position = _xyz(frame.position)
    p.diameter = (2.0 * frame.radius).astype(np.float32)
    if frame.velocity is not None:
        p.velocity = _xyz(frame.velocity)
    if frame.mass is not None:
        p.mass = np.asarray(frame.mass, dtype=np.float32)
    bonds = bond_table(frame, chain_bonds)
    g.bonds.N = int(bonds["group"].shape[0])
    g.bonds.types = list(BOND_TYPES)
    g.bonds.typeid = bonds["typeid"]
    g.bonds.group = bonds["group"]
    log: dict[str, np.ndarray] = {
        "time": np.array([frame.time], dtype=np.float64),
        "drum_omega": np.array([frame.drum_omega], dtype=np.float64),
        "particles/radius": np.asarray(frame.radius, dtype=np.float64),
        "particles/pressure": np.asarray(frame.pressure, dtype=np.float64),
        "bonds/fn": bonds["fn"],
        "bonds/ft": bonds["ft"],
    }
    if labels is not None:
        if np.shape(labels) != (n,):
            raise ValueError(f"labels must have shape ({n},), got {np.shape(labels)}")
        log["particles/chain_label"] = np.asarray(labels, dtype=np.int32)
    for name in ("angle", "omega"):
        value = getattr(frame, name)
        if value is not None:
            log[f"particles/{name}"] = np.asarray(value, dtype=np.float64)
    if frame.ids is not None:  # grains break: OVITO follows them by this identifier
        log["particles/id"] = np.asarray(frame.ids, dtype=np.int64)
    g.log = log
    return g


def write_gsd(path: str | os.PathLike, items: Iterable[Item], box: tuple[float, float],
              overwrite: bool = False) -> int:
    """Write ``items`` ((frame, labels, chain_bonds) each, as for :func:`gsd_frame`) to the GSD
    file ``path`` with the fixed 2D ``box`` (Lx, Ly) cm; returns the number of frames written.

    The file appears complete or not at all: frames go to ``path``.part, renamed at the end."""
    hoomd = require_gsd()
    path = Path(path)
    check_writable(path, overwrite)
    part = path.with_name(path.name + ".part")
    count = 0
    try:
        with hoomd.open(str(part), mode="w") as traj:
            for frame, labels, bonds in items:
                traj.append(gsd_frame(frame, labels, bonds, box))
                count += 1
        os.replace(part, path)
    except OSError as exc:
        part.unlink(missing_ok=True)
        raise OutputError(f"{path}: cannot write ({exc.strerror or exc}); check the disk and "
                          "the directory") from None
    except BaseException:
        part.unlink(missing_ok=True)
        raise
    return count
