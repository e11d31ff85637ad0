"""Simulation: owns the state of one scene, its step counter and an ordered list of operations.

The run loop (``run``), in a fixed order: advance the grains in fused kernel calls up to the next
step at which something happens (a phase boundary, an operation's trigger, the target) → check
the guards → fire, in list order, every operation whose trigger fires at the new step. The drum's
angular velocity follows the scene's phases: 0 while settling, Ω afterwards.

Units are cgs. Arrays returned are numpy copies; shapes are given per method.
"""

from __future__ import annotations

import hashlib
import json
from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, Protocol

import numpy as np

from tmill import runtime
from tmill.errors import SimulationError
from tmill.frame import Collisions, Contacts, Frame
from tmill.scene import Scene

if TYPE_CHECKING:
    from tmill.engine.regrain import GrainState


class Trigger(Protocol):
    def fires(self, step: int) -> bool: ...
    def next_after(self, step: int) -> int | None: ...


@dataclass
class Operation:
    """``action(sim)`` is called after every step at which ``trigger`` fires."""

    trigger: Trigger
    action: Callable[[Simulation], None]
    name: str = ""


def scene_digest(scene: Scene) -> str:
    """Hash of the resolved scene and its grains: a checkpoint only resumes the same run."""
    h = hashlib.sha256(json.dumps(scene.to_dict(), sort_keys=True).encode())
    for a in (scene.position, scene.radius, scene.velocity, scene.spin):
        h.update(np.ascontiguousarray(a).tobytes())
    return h.hexdigest()[:16]


class Simulation:
    """A running scene.

    >>> sim = Simulation(load_scene("scenes/mill-omega10.toml"))
    >>> sim.run(time=0.1)
    >>> s = sim.state()  # dict of numpy arrays, see :meth:`state`
    """

    def __init__(
        self,
        scene: Scene,
        arch: str = "cpu",
        threads: int | None = None,
        track_dissipation: bool = False,
        list_capacity: int | None = None,
    ) -> None:
        runtime.init(arch, threads)
        from tmill.engine.sizing import ListSizing, list_pairs

        self.scene = scene
        self._arch, self._track = arch, track_dissipation
        from tmill.engine.grains import GrainTable

        #: The grains held, sorted by id (they change only where grains break), and how many
        #: times they changed.
        self.grains = GrainTable.of_scene(scene)
        self.grain_changes = 0
        eng = scene.engine
        self._sizing = ListSizing.of(scene.n, eng.list_sizing, eng.list_headroom)
        if scene.breakage is not None:
            # Grains that break take the packing bound over all their slots (spec.py): a list
            # measured on the grains of one moment would not hold those of the next.
            self._sizing = ListSizing(measured=False, headroom=eng.list_headroom)
        if list_capacity is None and self._sizing.measured:
            list_capacity = self._sizing.capacity(
                list_pairs(scene.position, scene.radius, scene.skin), scene.n)
        if list_capacity is not None and not self._sizing.measured:
            self._sizing = ListSizing(measured=True, headroom=eng.list_headroom)
        #: Times the list outgrew its slots and the engine was rebuilt larger (sizing.py).
        self.list_regrowths = 0
        self._build_engine(list_capacity)
        self.step = 0
        self.operations: list[Operation] = []
        self.stop_requested = False  # set from a signal handler; honoured between kernel calls
        self.steps_per_call = scene.engine.steps_per_call
        q = np.zeros((self._st.order, scene.n, 3))
        q[0, :, :2] = scene.position
        q[1, :, :2] = scene.velocity * scene.dt
        q[1, :, 2] = scene.spin * scene.dt
        self._st.q.from_numpy(self._pad(q, axis=1))
        self._k.rebuild()
        self._k.initialise(self.scene.schedule.omega_at(0))
        self._check_fault()
        #: Grains that break (engine/breaking.py): its check runs before the other operations.
        self.breaker = None
        if scene.breakage is not None:
            from tmill.engine.breaking import Breaker

            self.breaker = Breaker(self)
            self.operations.append(self.breaker.operation())

    def replace_grains(self, new: GrainState) -> None:
        """Continue with other grains (``regrain.GrainState``: grains that broke)."""
        from tmill.engine.regrain import load

        load(self, new)
        self.grain_changes += 1

    @property
    def digest(self) -> str:
        """The scene's :func:`scene_digest`: a checkpoint only resumes the run it came from."""
        return scene_digest(self.scene)

    @property
    def n(self) -> int:
        """Grains held now (the scene's count unless grains break)."""
        return len(self.grains)

    def _pad(self, a: np.ndarray, axis: int = 0) -> np.ndarray:
        """``a`` with its grain axis padded with zeros to the engine's slots (a no-op unless
        grains break: the engine then holds a capacity of slots)."""
        extra = self.spec.n - a.shape[axis]
        if extra == 0:
            return a
        widths = [(0, 0)] * a.ndim
        widths[axis] = (0, extra)
        return np.pad(a, widths)

    def _build_engine(self, list_capacity: int | None) -> None:
        """Fields and kernels for the scene with ``list_capacity`` list slots (None: the packing
        bound), the grains' constants loaded in scene order; the state is set by the caller."""
        from tmill.engine.kernels import Kernels
        from tmill.engine.spec import make_spec
        from tmill.engine.state import State

        scene = self.scene
        self.spec = make_spec(scene, track_dissipation=self._track, arch=self._arch,
                              nb_capacity=list_capacity)
        self._st = State(self.spec)
        g = self.grains
        self._st.load_grains(g.radius, g.mass, g.inertia, g.species)
        self._k = Kernels(self.spec, self._st)
        if self.spec.parallel:
            from tmill.engine.parallel import ParallelKernels

            self._k = ParallelKernels(self.spec, self._st, self._k)
        self._events = None
        if self.spec.collisions:
            from tmill.engine.collisions import EventLog

            self._events = EventLog(self.spec, self._st)

    def _rebuild_engine(self, list_capacity: int, ckpt: dict[str, Any]) -> None:
        """The engine again with ``list_capacity`` slots, continuing from ``ckpt`` (bitwise:
        the list holds the same pairs in the same slots, only its room differs)."""
        self._destroy_engine()
        self._build_engine(list_capacity)
        self.restore(ckpt)
        self.list_regrowths += 1

    def _destroy_engine(self) -> None:
        if hasattr(self._k, "destroy"):
            self._k.destroy()
        self._st.destroy()

    def _fit_list(self, x_ref: np.ndarray) -> None:
        """Measured sizing: room for the list a build at ``x_ref`` ((N, 2) cm, scene order)
        holds, before a checkpoint is restored (a resumed run's bed is denser than the
        scene's insertion that sized the list)."""
        from tmill.engine.sizing import GROW_FILL, list_pairs

        pairs = list_pairs(x_ref, self.grains.radius, self.scene.skin)
        if pairs > GROW_FILL * self.spec.nb_capacity:
            self._destroy_engine()
            self._build_engine(self._sizing.regrown(pairs, self.n))

    # -- schedule ----------------------------------------------------------------------------
    @property
    def time(self) -> float:
        """Simulated time (s): ``step × dt`` exactly, never accumulated."""
        return self.step * self.scene.dt

    @property
    def drum_omega(self) -> float:
        """Drum angular velocity (rad/s) of the step about to be integrated."""
        return self.scene.schedule.omega_at(self.step)

    # -- the run loop ------------------------------------------------------------------------
    def run(self, steps: int | None = None, time: float | None = None) -> None:
        """Advance by ``steps`` steps or by simulated ``time`` seconds (rounded to whole steps)."""
        if (steps is None) == (time is None):
            raise ValueError("give exactly one of steps= or time=")
        if steps is None:
            steps = int(round(time / self.scene.dt))
        if int(steps) != steps:
            raise ValueError(f"steps must be a whole number, got {steps!r}")
        steps = int(steps)
        if steps < 0:
            raise ValueError("steps must be ≥ 0")
        self.run_until(self.step + steps)

    def run_until(self, target: int) -> None:
        schedule = self.scene.schedule
        boundary = schedule.settle_steps
        while self.step < target:
            stop = min(target, self.step + self.steps_per_call)
            if self.step < boundary:
                stop = min(stop, boundary)
            for op in self.operations:
                nxt = op.trigger.next_after(self.step)
                if nxt is not None:
                    stop = min(stop, nxt)
            omega = schedule.omega_at(self.step)
            snapshot = self._before_call() if self._sizing.measured else None
            done = int(self._k.advance(stop - self.step, omega, self.step))
            if snapshot is not None and self._outgrown(snapshot):
                continue  # the call is run again from the snapshot, with a larger list
            self.step += done
            if self._events is not None:
                self._drain_events()
            self._check_fault()
            for op in self.operations:
                if op.trigger.fires(self.step):
                    op.action(self)
            if self.stop_requested:
                # Raised here, never inside a kernel call or halfway through the operations, so
                # the step counter, the state and the written frames always agree.
                self.stop_requested = False
                raise KeyboardInterrupt

    def _before_call(self) -> dict[str, Any] | None:
        """Measured list sizing, between kernel calls: grow the list if it fills more than
        GROW_FILL of its slots; the checkpoint to run the call again from, should a build in
        it not fit (None while the list fills less than SNAPSHOT_FILL)."""
        from tmill.engine.sizing import GROW_FILL, SNAPSHOT_FILL

        length, capacity = int(self._st.nb_start[self.n]), self.spec.nb_capacity
        if length > GROW_FILL * capacity:
            self._rebuild_engine(self._sizing.regrown(length, self.n), self.checkpoint())
            capacity = self.spec.nb_capacity
        return self.checkpoint() if length > SNAPSHOT_FILL * capacity else None

    def _outgrown(self, snapshot: dict[str, Any]) -> bool:
        """After a call: if a list build did not fit, rebuild the engine with room for twice
        the length it needed, back at ``snapshot``, and say so."""
        from tmill.engine.state import FAULT_CAPACITY

        st = self._st
        if int(st.fault[None]) != FAULT_CAPACITY:
            return False
        needed = int(st.fault_value[None])
        self._rebuild_engine(self._sizing.regrown(needed, self.n), snapshot)
        return True

    def _check_fault(self) -> None:
        from tmill.engine.state import FAULT_CAPACITY, FAULT_NAMES, FAULT_OVERLAP

        st = self._st
        code = int(st.fault[None])
        if code == 0:
            return
        step, grain = int(st.fault_step[None]), int(st.fault_grain[None])
        if 0 <= grain < self.n:
            grain = int(self.grains.ids[self._slots()[grain]])
        dt = self.scene.dt
        if code == FAULT_CAPACITY:
            raise SimulationError(
                f"the neighbour list outgrew its {self.spec.nb_capacity} slots by step "
                f"{self.step} (grain {grain}); set engine.list_headroom above "
                f"{self.scene.engine.list_headroom:g} or engine.list_sizing = \"bound\"",
                step=self.step, grain=grain, suggested_dt=dt)
        what = FAULT_NAMES.get(code, f"fault {code}")
        if code == FAULT_OVERLAP:
            what += f" ({st.fault_value[None]:.2f} of the radius > {self.spec.guard_overlap:g})"
        raise SimulationError(
            f"blow-up at step {step} (t = {step * dt:.6g} s), grain {grain}: {what}; "
            f"reduce integrator.dt (try {dt / 2:.3g} s) or check the scene",
            step=step, grain=grain, suggested_dt=dt / 2,
        )

    # -- observation -------------------------------------------------------------------------
    # The kernels keep grains in slots that the spatial sort permutes; everything returned
    # here is in the scene's grain order (slot k holds grain ``_slots()[k]``).
    def _slots(self) -> np.ndarray:
        return self._st.ident.to_numpy()[: self.n]

    def _in_scene_order(self, a: np.ndarray, axis: int = 0) -> np.ndarray:
        """``a`` (a field's copy, one entry per slot along ``axis``) in table order."""
        index: list[Any] = [slice(None)] * a.ndim
        index[axis] = slice(0, self.n)
        a = a[tuple(index)]
        out = np.empty_like(a)
        index[axis] = self._slots()
        out[tuple(index)] = a
        return out

    def state(self) -> dict[str, np.ndarray]:
        """Numpy copies: ``position`` (N,2) cm, ``velocity`` (N,2) cm/s, ``angle`` (N,) rad,
        ``omega`` (N,) rad/s, ``radius`` (N,) cm, ``mass`` (N,) g, ``inertia`` (N,) g cm²,
        ``pressure`` (N,) dyn (P_i = Σ F_N over all contacts at this state), ``species``
        (N,) int32 each grain's material."""
        q = self._in_scene_order(self._st.q.to_numpy(), axis=1)
        self._measure()
        inv_dt = 1.0 / self.scene.dt
        g = self.grains
        return {
            "position": q[0, :, :2].copy(),
            "velocity": q[1, :, :2] * inv_dt,
            "angle": q[0, :, 2].copy(),
            "omega": q[1, :, 2] * inv_dt,
            "radius": g.radius.copy(),
            "mass": g.mass.copy(),
            "inertia": g.inertia.copy(),
            "pressure": self._in_scene_order(self._st.pressure.to_numpy()),
            "species": g.species.copy(),
        }

    def kinematics(self) -> tuple[np.ndarray, np.ndarray]:
        """(x, y, φ) and (v_x, v_y, ω), each (N, 3), without evaluating forces (cheap)."""
        q = self._in_scene_order(self._st.q.to_numpy(), axis=1)
        return q[0].copy(), q[1] / self.scene.dt

    def neighbour_pairs(self) -> np.ndarray:
        """(L, 2) pairs (i < j) currently in the Verlet list, for tests against brute force."""
        start = self._st.nb_start.to_numpy()[: self.n + 1]
        slots = self._slots()
        nb = slots[self._st.nb_list.to_numpy()[: start[-1]]]
        i = slots[np.repeat(np.arange(self.n), np.diff(start))]
        return np.stack([np.minimum(i, nb), np.maximum(i, nb)], axis=1)

    def springs(self) -> tuple[dict[tuple[int, int], np.ndarray], np.ndarray]:
        """The tangential springs of a law with history: ``{(i, j): ξ_t}`` for the listed
        grain pairs with a nonzero spring (i < j, scene indices; ξ_t (2,) cm, i's relative to
        j) and the (N, B) × 2 array of each grain's against each boundary (the drum first,
        then the walls in scene order), in scene order."""
        if not self.spec.history:
            raise ValueError("the scene's contact model keeps no springs")
        st = self._st
        start = st.nb_start.to_numpy()[: self.n + 1]
        slots = self._slots()
        hist = st.nb_hist.to_numpy()[: start[-1]]
        owner = slots[np.repeat(np.arange(self.n), np.diff(start))]
        partner = slots[st.nb_list.to_numpy()[: start[-1]]]
        pairs = {}
        for a, b, h in zip(owner, partner, hist, strict=True):
            if h[0] != 0.0 or h[1] != 0.0:
                pairs[(int(min(a, b)), int(max(a, b)))] = h if a < b else -h
        walls = self._in_scene_order(st.wall_hist.to_numpy())[:, : self.spec.n_boundaries]
        return pairs, walls

    def list_positions(self) -> np.ndarray:
        """(N, 2) positions (cm) the Verlet list was last built at, in scene order."""
        return self._in_scene_order(self._st.x_ref.to_numpy())

    def _measure(self) -> None:
        self._k.measure(self.drum_omega, self.step)
        self._check_fault()

    def contacts(self) -> Contacts:
        """Contacts at the current state: grain pairs (i < j) and wall contacts (j < 0), sorted
        by (i, j) — an order that does not depend on how the engine stores the grains."""
        self._measure()
        m = int(self._st.n_contacts[None])
        slots = self._slots()
        ci, b = np.empty(m, np.int32), np.empty(m, np.int32)
        fn, ft = np.empty(m, np.float64), np.empty(m, np.float64)
        if m:
            self._k.read_contacts(m, ci, b, fn, ft)
        a = slots[ci]
        wall = b < 0
        b = np.where(wall, b, slots[np.maximum(b, 0)])
        i, j = np.where(wall, a, np.minimum(a, b)), np.where(wall, b, np.maximum(a, b))
        order = np.lexsort((j, i))
        return Contacts(i[order], j[order], fn[order], ft[order])

    def frame(self) -> Frame:
        """Everything recorded for a frame, at the current state."""
        c = self.contacts()
        s = self.state()  # measures again: cheap, and keeps the two views consistent
        st = self._st
        steps = int(st.torque_steps[None])
        torque = float(st.torque_sum[None]) / steps if steps else 0.0
        events = self._events is not None and self.scene.output.collisions
        broken = self.breaker.take() if self.breaker is not None else None
        return Frame(
            step=self.step, time=self.time, position=s["position"],
            radius=self.grains.radius.copy(),
            pressure=s["pressure"], contacts=c, velocity=s["velocity"], angle=s["angle"],
            omega=s["omega"], mass=s["mass"], inertia=s["inertia"],
            drum_diameter=self.scene.mill.diameter if self.scene.mill else None,
            drum_omega=self.drum_omega,
            wall_torque=torque,
            collisions=self.take_collisions() if events else None,
            dissipated=self.dissipated if events else None,
            open_dissipation=self._events.open_energy() if events else None,
            wear=st.wear.to_numpy() if self.spec.wear_bins else None,
            ids=self.grains.ids.copy() if broken is not None else None,
            breakages=broken,
            fines_mass=self.breaker.fines_mass if self.breaker is not None else None,
        )

    def end_contacts(self, events: Collisions) -> None:
        """Contacts that ended between kernel calls (``events`` by table row: grains about to
        break): into the frames' record by stable id, where it is kept."""
        if self._events is None or not self.scene.output.collisions or len(events) == 0:
            return
        ids = self.grains.ids
        j = events.j
        self._events.append(Collisions(**{
            **{f: getattr(events, f) for f, _ in Collisions.FIELDS},
            "i": ids[events.i].astype(np.int32),
            "j": np.where(j >= 0, ids[np.maximum(j, 0)], j).astype(np.int32)}))

    def _drain_events(self) -> None:
        """Move the engine's ended contacts to the host after a kernel call: to the frames'
        record (by stable id where grains break) and to the impact criterion."""
        ids = self.grains.ids if self.breaker is not None else None
        batch = self._events.drain(ids=ids, keep=self.scene.output.collisions)
        if batch is not None and self.breaker is not None:
            self.breaker.observe(batch)

    def take_collisions(self) -> Collisions:
        """The contacts that ended since the last call (``output.collisions``), sorted by end
        step, then i, then j; :meth:`frame` calls it, so a frame's are those since the last."""
        if self._events is None:
            raise ValueError("the scene does not record collisions (output.collisions)")
        return self._events.take()

    def reset_wear(self) -> None:
        """Start the wear record (``output.wear``) from zero."""
        self._st.wear.fill(0.0)

    def reset_torque_average(self) -> None:
        self._st.torque_sum[None] = 0.0
        self._st.torque_steps[None] = 0

    @property
    def wall_work(self) -> float:
        """Work done by the drum on the grains since step 0 (erg)."""
        return float(self._st.work[None])

    @property
    def dissipated(self) -> tuple[float, float]:
        """Energy dissipated by the normal dashpot and by friction since step 0 (erg);
        zero unless the simulation was created with ``track_dissipation=True``."""
        return float(self._st.diss_n[None]), float(self._st.diss_t[None])

    def memory_bytes(self) -> int:
        """Bytes held in this simulation's Taichi fields (the parallel step's included)."""
        return self._st.nbytes() + (self._k.nbytes() if hasattr(self._k, "nbytes") else 0)

    @property
    def rebuilds(self) -> int:
        return int(self._st.rebuilds[None])

    def energies(self) -> dict[str, float]:
        """Kinetic (translational, rotational), gravitational and elastic energy (erg)."""
        s = self.state()
        c = self.contacts()
        m, inertia = s["mass"], s["inertia"]
        kin_t = 0.5 * float(np.sum(m * np.sum(s["velocity"] ** 2, axis=1)))
        kin_r = 0.5 * float(np.sum(inertia * s["omega"] ** 2))
        pot = float(np.sum(m * self.scene.gravity.g * s["position"][:, 1]))
        from tmill.engine.energy import elastic_energy

        elastic = elastic_energy(self.scene, self.spec, s, c,
                                 self.springs() if self.spec.history else None,
                                 self.scene.schedule.drum_angle(self.step))
        return {"kinetic_translational": kin_t, "kinetic_rotational": kin_r,
                "potential": pot, "elastic": elastic, "total": kin_t + kin_r + pot + elastic}

    # -- checkpoints -------------------------------------------------------------------------
    def checkpoint(self) -> dict[str, Any]:
        """Everything needed to continue bitwise identically (numpy arrays and numbers;
        engine/checkpointing.py)."""
        from tmill.engine.checkpointing import take_checkpoint

        return take_checkpoint(self)

    def restore(self, ckpt: dict[str, Any]) -> None:
        """Continue from ``ckpt`` (of this scene: its digest must match)."""
        from tmill.engine.checkpointing import restore_checkpoint

        restore_checkpoint(self, ckpt)

    def close(self) -> None:
        """Free the Taichi fields (the object is unusable afterwards)."""
        self._destroy_engine()
