"""Checkpoints of a :class:`~tmill.engine.simulation.Simulation`: what continues a run bitwise.

A checkpoint holds the step, the Nordsieck values, the positions of the last list build and of
the last force evaluation (by grain), the engine's slot order (the force summation order), the
accumulators, and per law and output the springs, the contact records and their pending
events, the wear; with ``[breakage]`` the grain table and the breakage state. Restoring
rebuilds the list from the build positions keeping the slots, so it holds the same pairs in the
same slots as the interrupted run. numpy arrays and numbers only (io/checkpoint.py writes them).
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np

from tmill.engine.grains import GrainTable
from tmill.engine.prefix import read_prefix, write_prefix
from tmill.errors import SimulationError
from tmill.frame import Collisions

if TYPE_CHECKING:
    from tmill.engine.simulation import Simulation


def take_checkpoint(sim: Simulation) -> dict[str, Any]:
    """Everything needed to continue bitwise identically (numpy arrays and numbers).

    Per-grain arrays are in the scene's grain order; ``slots`` is the engine's storage order
    (slot k holds grain ``slots[k]``), which the force summation order depends on."""
    st = sim._st
    ckpt = {
        "step": sim.step,
        "q": sim._in_scene_order(st.q.to_numpy(), axis=1),
        "x_ref": sim._in_scene_order(st.x_ref.to_numpy()),
        "x_prev": sim._in_scene_order(st.x_prev.to_numpy()),
        "slots": sim._slots(),
        "digest": sim.digest,
        **{f"acc_{k}": v for k, v in st.accumulators().items()},
    }
    length = int(st.nb_start[sim.n])
    if sim.spec.history:
        # By slot, as the restored list is slot for slot this one.
        ckpt["springs_list"] = read_prefix(st.nb_hist, length)
        ckpt["springs_walls"] = st.wall_hist.to_numpy()
    if sim._events is not None:
        ckpt["events_list"] = read_prefix(st.nb_event, length)
        ckpt["events_walls"] = st.wall_event.to_numpy()
        pending = sim._events.pending()
        ckpt.update({f"events_{name}": getattr(pending, name)
                     for name, _ in Collisions.FIELDS})
    if sim.spec.wear_bins:
        ckpt["wear"] = st.wear.to_numpy()
    if sim.breaker is not None:
        ckpt.update(sim.grains.to_checkpoint())
        ckpt.update(sim.breaker.to_checkpoint())
    return ckpt


def restore_checkpoint(sim: Simulation, ckpt: dict[str, Any]) -> None:
    """Continue ``sim`` from ``ckpt``: the grains, a list rebuilt slot for slot, the springs,
    contact records, wear, accumulators and the step."""
    if str(ckpt["digest"]) != sim.digest:
        raise SimulationError("checkpoint belongs to another scene or seed", 0, -1, 0.0)
    if "x_prev" not in ckpt or "slots" not in ckpt:
        raise SimulationError("checkpoint was written by an older tmill; run again without "
                              "--resume", 0, -1, 0.0)
    if sim.breaker is not None:
        sim.grains = GrainTable.from_checkpoint(ckpt)
        sim.breaker.from_checkpoint(ckpt)
    if sim._sizing.measured:
        sim._fit_list(np.asarray(ckpt["x_ref"]))
    st = sim._st
    slots = np.asarray(ckpt["slots"], dtype=np.int32)
    g = sim.grains
    st.load_grains(g.radius, g.mass, g.inertia, g.species, ident=slots)
    q = np.array(ckpt["q"], dtype=np.float64)
    # The Verlet list is a deterministic function of the slot order and the positions it
    # was built from: rebuild it from x_ref, keeping the checkpoint's slots, so the force
    # summation order matches the interrupted run.
    q_build = q[:, slots]
    q_build[0, :, :2] = np.asarray(ckpt["x_ref"])[slots]
    st.x_prev.from_numpy(sim._pad(np.array(ckpt["x_prev"], dtype=np.float64)[slots]))
    st.q.from_numpy(sim._pad(q_build, axis=1))
    sim._k.rebuild(keep_slots=True)
    st.q.from_numpy(sim._pad(q[:, slots], axis=1))
    if sim.spec.history:
        if "springs_list" not in ckpt:
            raise SimulationError("checkpoint has no contact springs (written for another "
                                  "contact.model); run again without --resume", 0, -1, 0.0)
        write_prefix(st.nb_hist, np.asarray(ckpt["springs_list"]))
        st.wall_hist.from_numpy(np.asarray(ckpt["springs_walls"], dtype=np.float64))
    if sim._events is not None:
        _restore_events(sim, ckpt)
    if sim.spec.wear_bins:
        st.wear.from_numpy(np.asarray(ckpt["wear"], dtype=np.float64))
    st.set_accumulators({k: ckpt[f"acc_{k}"].item() if hasattr(ckpt[f"acc_{k}"], "item")
                         else ckpt[f"acc_{k}"] for k in st.ACCUMULATORS})
    sim.step = int(ckpt["step"])


def _restore_events(sim: Simulation, ckpt: dict[str, Any]) -> None:
    if "events_list" not in ckpt:
        raise SimulationError("checkpoint has no contact records (written without "
                              "output.collisions); run again without --resume", 0, -1, 0.0)
    st = sim._st
    write_prefix(st.nb_event, np.asarray(ckpt["events_list"]))
    st.wall_event.from_numpy(np.asarray(ckpt["events_walls"], dtype=np.float64))
    sim._events.load(Collisions(**{name: np.asarray(ckpt[f"events_{name}"], dtype=t)
                                    for name, t in Collisions.FIELDS}))
