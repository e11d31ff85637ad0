"""Taichi fields of one simulation, allocated together in one SNode tree (freed by ``destroy``).

Grain kinematics are kept in scaled Nordsieck form for x, y and the angle φ:
``q[k, i] = (Δt^k / k!) d^k(x, y, φ)/dt^k``, k = 0..5 (Gear) or k = 0..2 (velocity Verlet, where
q₁ holds the half-step velocity between kicks). Units: cm and rad for k = 0; cm and rad for the
scaled derivatives as well (they carry the Δt^k factor).
"""

from __future__ import annotations

import numpy as np
import taichi as ti

from tmill.engine.spec import Spec

#: Fault codes reported by the kernels (see guards in kernels.py).
FAULT_NONE, FAULT_OVERLAP, FAULT_NAN, FAULT_CAPACITY, FAULT_LIST, FAULT_EVENTS = range(6)
FAULT_NAMES = {
    FAULT_OVERLAP: "overlap beyond the guard",
    FAULT_NAN: "non-finite position or velocity",
    FAULT_CAPACITY: "neighbour list overflow",
    FAULT_LIST: "stale neighbour list at a frame",
    FAULT_EVENTS: "collision event buffer overflow",
}

#: A contact's running record (``State.nb_event``, ``State.wall_event``): start step + 1 (0: not
#: in contact), approach and sliding speed (cm/s) and contact point (cm) at first touch, peak
#: overlap (cm), peak F_N (dyn), energy dissipated so far in the normal and tangential
#: direction (erg).
EV_START, EV_VN, EV_VT, EV_X, EV_Y, EV_OVERLAP, EV_FN, EV_EN, EV_ET = range(9)
EV_SIZE = 9


class State:
    """All fields of a simulation. Shapes: N grains, C cells, L list and M contact capacity."""

    def __init__(self, spec: Spec) -> None:
        n = spec.n
        order = 6 if spec.scheme == "gear5" else 3
        fb = ti.FieldsBuilder()
        f64, i32 = ti.f64, ti.i32

        def place(field, shape):
            return _place(fb, field, shape)

        self.order = order
        # Layout: Taichi lays the fields out in the order they are placed. The 0-d counters
        # and accumulators come first, then what every step touches (per-grain state, the
        # Verlet list), then what list builds and frames touch, the capacity arrays last: a
        # memory-system effect, measured rather than derived (docs/model.md, field layout).
        self._place_scalars(fb, spec.variable)
        # Grain-major: a grain's Nordsieck values are contiguous (the pair loop reads a
        # partner's position and velocity together).
        self.q = ti.Vector.field(3, f64)
        fb.dense(ti.j, n).dense(ti.i, order).place(self.q)
        self.radius = place(ti.field(f64), n)
        self.mass = place(ti.field(f64), n)
        self.inv_mass = place(ti.field(f64), n)
        self.inv_inertia = place(ti.field(f64), n)
        self.force = place(ti.Vector.field(3, f64), n)  # (F_x, F_y, torque) dyn, dyn cm
        self.x_ref = place(ti.Vector.field(2, f64), n)  # positions at the last list build
        self.x_prev = place(ti.Vector.field(2, f64), n)  # positions of the last force evaluation
        if spec.has_drum:
            # Per grain: can it touch the drum before the next list build? Set by every build
            # (neighbours.py): the other grains skip the drum test.
            self.near_drum = place(ti.field(ti.i8), n)
        self.nb_start = place(ti.field(i32), n + 1)
        self.nb_list = place(ti.field(i32), spec.nb_capacity)
        if spec.crossing_correction:
            # Per list slot: did the pair overlap at the previous force evaluation (x_prev)? Set
            # by the list build, updated where it changes: spotting a crossing then costs one
            # byte per pair, not the partner's x_prev and a distance.
            self.nb_touch = place(ti.field(ti.i8), spec.nb_capacity)
        if spec.history:
            # Per list slot: the pair's tangential spring ξ_t (cm, a vector in the contact's
            # tangent plane, from the partner to the slot's owner as t is); per grain and
            # boundary: the grain's against that boundary. Kept across list builds
            # (neighbours.py carries each pair's over to its new slot).
            self.nb_hist = place(ti.Vector.field(2, f64), spec.nb_capacity)
            self.wall_hist = place(ti.Vector.field(2, f64), (n, max(1, spec.n_boundaries)))
        if spec.collisions:
            self._place_events(fb, spec)
        if spec.parallel:
            # Faults found by many threads at once are reduced to the serial step's choice
            # (parallel.py): each grain's first overlap ratio, written only by its own thread,
            # and the lowest faulting slot (integer atomic_min: independent of thread timing).
            self.grain_fault = place(ti.field(f64), n)
            self.overlap_first = ti.field(i32)
            self.nan_first = ti.field(i32)
            fb.place(self.overlap_first, self.nan_first)
        # Touched at list builds, or (the crossing lists) by a few pairs per step.
        self.cell_count = place(ti.field(i32), spec.n_cells)
        self.cell_start = place(ti.field(i32), spec.n_cells + 1)
        self.cell_grains = place(ti.field(i32), n)
        self.ident = place(ti.field(i32), n)  # the scene's index of the grain in each slot
        if spec.species:
            self.species = place(ti.field(i32), n)  # each slot's material
            self.coeffs = place(ti.Vector.field(5, f64), len(spec.coeffs))
        if spec.crossing_correction:
            # The pairs whose overlap changed sign in this step.
            self.cross_i = place(ti.field(i32), spec.nb_capacity)
            self.cross_j = place(ti.field(i32), spec.nb_capacity)
        if spec.crossing_correction and spec.collisions:
            self.cross_s = place(ti.field(i32), spec.nb_capacity)  # the pair's list slot
        if spec.history or spec.collisions:
            # The previous list while a build carries the springs and contact records over
            # (neighbours.py).
            self.old_start = place(ti.field(i32), n + 1)
            self.old_list = place(ti.field(i32), spec.nb_capacity)
            if spec.history:
                self.old_hist = place(ti.Vector.field(2, f64), spec.nb_capacity)
            if spec.collisions:
                self.old_event = place(ti.Vector.field(EV_SIZE, f64), spec.nb_capacity)
            self.old_slot = place(ti.field(i32), n)  # by the scene's index: its slot before
        # Frame quantities (measure) and scratch.
        self.pressure = place(ti.field(f64), n)
        m = spec.contact_capacity
        self.c_i = place(ti.field(i32), m)
        self.c_j = place(ti.field(i32), m)
        self.c_fn = place(ti.field(f64), m)
        self.c_ft = place(ti.field(f64), m)
        if spec.has_liner:
            self._place_liner(fb, spec)
        if spec.wear_bins > 0:
            self.wear = place(ti.field(f64), spec.wear_bins)  # erg: Σ|F_N||g_t|Δt per bin
        if spec.spatial_sort:
            self._place_sort_scratch(fb, spec)
        self._tree = fb.finalize()
        if spec.species:
            self.coeffs.from_numpy(np.array(spec.coeffs, dtype=np.float64))
        if spec.has_liner:
            self._load_liner(spec)
        if spec.parallel:
            self.overlap_first[None] = n  # n: no fault
            self.nan_first[None] = n

    def _place_scalars(self, fb: ti.FieldsBuilder, variable: bool) -> None:
        """Counters, accumulators and the fault record (0-d fields); where grains break, the
        live count (grains in slots 0 … n_live − 1, the rest are free)."""
        if variable:
            self.n_live = ti.field(ti.i32)
            fb.place(self.n_live)
        f64, i32, i64 = ti.f64, ti.i32, ti.i64
        self.n_contacts = ti.field(i32)
        self.steps_done = ti.field(i32)
        self.rebuilds = ti.field(i32)
        self.fault = ti.field(i32)
        self.fault_step = ti.field(i64)
        self.fault_grain = ti.field(i32)
        self.fault_value = ti.field(f64)
        self.torque_sum = ti.field(f64)  # Σ over steps of the drum torque (dyn cm)
        self.torque_steps = ti.field(i64)
        self.work = ti.field(f64)  # erg, work of the drum on the grains
        self.diss_n = ti.field(f64)  # erg, dissipated by the normal dashpot
        self.diss_t = ti.field(f64)  # erg, dissipated by tangential friction
        fb.place(self.n_contacts, self.steps_done, self.rebuilds, self.fault, self.fault_step,
                 self.fault_grain, self.fault_value, self.torque_sum, self.torque_steps,
                 self.work, self.diss_n, self.diss_t)

    def _place_sort_scratch(self, fb: ti.FieldsBuilder, spec: Spec) -> None:
        """Scratch for the spatial sort's permutation (neighbours.py): a copy of what moves
        with a grain."""
        def place(field, shape):
            return _place(fb, field, shape)

        n, f64, i32 = spec.n, ti.f64, ti.i32
        self.q_tmp = ti.Vector.field(3, f64)
        fb.dense(ti.j, n).dense(ti.i, self.order).place(self.q_tmp)
        self.grain_tmp = place(ti.Vector.field(4, f64), n)
        self.x_tmp = place(ti.Vector.field(2, f64), n)
        self.ident_tmp = place(ti.field(i32), n)
        if spec.species:
            self.species_tmp = place(ti.field(i32), n)
        if spec.history:
            self.wall_hist_tmp = place(ti.Vector.field(2, f64), (n, max(1, spec.n_boundaries)))
        if spec.collisions:
            self.wall_event_tmp = place(ti.Vector.field(EV_SIZE, f64),
                                        (n, max(1, spec.n_boundaries)))

    def _place_liner(self, fb: ti.FieldsBuilder, spec: Spec) -> None:
        """The liner's segments (a, u, length, u of the segment before, ridge flag: 8 numbers
        each, tmill.scene.liner.segment_frames) and the candidate segments per angular bin."""
        from tmill.scene.liner import candidate_table

        self.liner_table = candidate_table(np.array(spec.liner), spec.liner_reach)
        start, segs = self.liner_table
        self.liner_seg = _place(fb, ti.Vector.field(8, ti.f64), len(spec.liner))
        self.liner_start = _place(fb, ti.field(ti.i32), len(start))
        self.liner_cand = _place(fb, ti.field(ti.i32), max(1, len(segs)))

    def _load_liner(self, spec: Spec) -> None:
        from tmill.scene.liner import segment_frames

        f = segment_frames(np.array(spec.liner))
        rows = np.column_stack([f["a"], f["u"], f["length"], f["u_prev"],
                                f["ridge"].astype(np.float64)])
        self.liner_seg.from_numpy(rows)
        start, segs = self.liner_table
        self.liner_start.from_numpy(start)
        self.liner_cand.from_numpy(segs if len(segs) else np.zeros(1, dtype=np.int32))

    def _place_events(self, fb: ti.FieldsBuilder, spec: Spec) -> None:
        """The contacts' running records (per list slot, per grain and boundary) and the buffer
        of ended contacts, which the host drains after every kernel call (collisions.py)."""
        def place(field, shape):
            return _place(fb, field, shape)

        f64, i32 = ti.f64, ti.i32
        self.n_events = ti.field(i32)
        fb.place(self.n_events)
        self.nb_event = place(ti.Vector.field(EV_SIZE, f64), spec.nb_capacity)
        self.wall_event = place(ti.Vector.field(EV_SIZE, f64),
                                (spec.n, max(1, spec.n_boundaries)))
        cap = spec.event_capacity
        self.ev_pair = place(ti.Vector.field(2, i32), cap)  # (i, j) by scene index, or wall code
        self.ev_value = place(ti.Vector.field(EV_SIZE + 1, f64), cap)  # start, end, the rest

    # Scalars carried across checkpoints; everything else is either derived or per-step scratch.
    ACCUMULATORS = ("torque_sum", "torque_steps", "work", "diss_n", "diss_t", "rebuilds")

    def accumulators(self) -> dict[str, float]:
        return {k: getattr(self, k)[None] for k in self.ACCUMULATORS}

    def set_accumulators(self, values: dict[str, float]) -> None:
        for k in self.ACCUMULATORS:
            getattr(self, k)[None] = values[k]

    def load_grains(self, radius: np.ndarray, mass: np.ndarray, inertia: np.ndarray,
                    species: np.ndarray, ident: np.ndarray | None = None) -> None:
        """Per-grain constants in the scene's order (arrays of shape (N,): radius cm, mass g,
        moment of inertia g cm², species index), placed so that slot k holds grain
        ``ident[k]`` (default: slot k holds grain k). With a variable grain count N may be
        below the capacity: the free slots get inert values and ``n_live`` = N."""
        ident = np.arange(len(radius), dtype=np.int32) if ident is None else ident
        size = self.radius.shape[0]

        def slots(a: np.ndarray, dtype, fill: float) -> np.ndarray:
            out = np.full(size, fill, dtype=dtype)
            out[: len(ident)] = a[ident]
            return out

        if hasattr(self, "species"):
            self.species.from_numpy(slots(species, np.int32, 0))
        self.radius.from_numpy(slots(radius, np.float64, 0.0))
        self.mass.from_numpy(slots(mass, np.float64, 1.0))
        self.inv_mass.from_numpy(slots(1.0 / mass, np.float64, 0.0))
        self.inv_inertia.from_numpy(slots(1.0 / inertia, np.float64, 0.0))
        ident_slots = np.zeros(size, dtype=np.int32)
        ident_slots[: len(ident)] = ident
        self.ident.from_numpy(ident_slots)
        if hasattr(self, "n_live"):
            self.n_live[None] = len(ident)

    def nbytes(self) -> int:
        """Bytes of all fields (their dense payload; Taichi adds little besides)."""
        return fields_nbytes(vars(self).values())

    def destroy(self) -> None:
        if self._tree is not None:
            self._tree.destroy()
            self._tree = None


def live_count(spec: Spec, st: State):
    """A Taichi function giving the grains the kernels loop over: ``spec.n``, a constant, or
    the live count of a scene whose grains break (``State.n_live``)."""
    n = spec.n
    if spec.variable:
        @ti.func
        def live():
            return st.n_live[None]
    else:
        @ti.func
        def live():
            return n
    return live


def _place(fb: ti.FieldsBuilder, field, shape):
    """Place ``field`` densely with ``shape`` (an int or a pair) in ``fb``; returns it."""
    fb.dense(ti.ij if isinstance(shape, tuple) else ti.i, shape).place(field)
    return field


def fields_nbytes(objects) -> int:
    """Bytes of the dense payload of the Taichi fields among ``objects`` (others ignored)."""
    size = {ti.f64: 8, ti.i64: 8, ti.f32: 4, ti.i32: 4, ti.i8: 1}
    total = 0
    for v in objects:
        if isinstance(v, ti.MatrixField):
            total += int(np.prod(v.shape)) * v.n * v.m * size[v.dtype]
        elif isinstance(v, ti.ScalarField):
            total += int(np.prod(v.shape or (1,))) * size[v.dtype]
    return total
