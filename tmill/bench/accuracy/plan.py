"""What the accuracy study varies: the schemes, the time steps, the cases and their sizes (cgs)."""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field, fields
from typing import Any

import numpy as np

from tmill.validation.cases import Impact


@dataclass(frozen=True)
class Scheme:
    """An integrator configuration: ``key`` for files, ``label`` for humans."""

    key: str
    scheme: str
    c0: float
    label: str


SCHEMES = (
    Scheme("gear5-c3_16", "gear5", 3.0 / 16.0, "Gear5 c₀=3/16"),
    Scheme("gear5-c3_20", "gear5", 3.0 / 20.0, "Gear5 c₀=3/20"),
    Scheme("verlet", "verlet", 3.0 / 20.0, "Verlet"),
)
DEFAULT = SCHEMES[1]  # the scene default: gear5, c₀ = 3/20, dt = 5 µs
DEFAULT_DT = 5.0e-6
LABELS = {s.key: s.label for s in SCHEMES}

#: The paper's contact law, which every case uses: Y (g/s²), γ_N, γ_T (1/s), μ.
STIFFNESS, GAMMA_N, GAMMA_T, MU = 8.0e6, 800.0, 3000.0, 0.5
#: Head-on geometries: (kind, R_a, R_b) in cm, the radii of the paper's drum (0.05…0.11 cm).
HEADON_GEOMETRIES = (("pair", 0.05, 0.05), ("pair", 0.05, 0.11), ("pair", 0.11, 0.11),
                     ("wall", 0.05, 0.0), ("wall", 0.11, 0.0))
#: Statistics of the drum compared with the reference: (DrumRun field, label, unit).
DRUM_STATS = (
    ("pressure_mean", "mean pressure", "dyn"),
    ("frac1000", "fraction P > 1000 dyn", ""),
    ("frac3000", "fraction P > 3000 dyn", ""),
    ("L0", "chain-length decay L₀", "grains"),
    ("com_angle_deg", "centre-of-mass angle", "°"),
)
#: g_t/g_n of the oblique impacts of the full study.
RATIOS = [float(x) for x in np.geomspace(0.01, 50.0, 12)]

#: The history laws' part: each law's ``[contact]`` (F_N clamped, as LAMMPS's limit_damping,
#: where Walton's sliding limit is exact; k_t the default 2/7 of the normal stiffness, a
#: tangential dashpot of γ_N/2, μ = 0.5). Hertz: k_n in g/(cm s²), as stiff as the paper's Y
#: at the overlap of a 10 cm/s impact of two R = 0.05 cm discs; γ_N, γ_T in 1/(cm s).
HISTORY_CONTACT: dict[str, dict[str, Any]] = {
    "hooke_history": {"model": "hooke_history", "gamma_t": 400.0},
    "hertz_history": {"model": "hertz_history", "stiffness": 2e9, "gamma_n": 5e5,
                      "gamma_t": 2.5e5},
}
#: g_t/g_n of the history laws' oblique impacts (full study) and their touch phases.
HISTORY_RATIOS = [float(x) for x in np.geomspace(0.01, 50.0, 8)]
HISTORY_PHASES = (0.125, 0.375, 0.625, 0.875)


def dt_key(dt: float) -> str:
    """The key of a time step (s) in results.json: three significant digits."""
    return f"{dt:.3g}"


def clamp_key(clamp: bool) -> str:
    """The key of a normal-force variant in results.json."""
    return "clamped" if clamp else "unclamped"


@dataclass(frozen=True)
class Plan:
    """Everything the study varies (cgs: s, cm, cm/s). ``quick`` is the smoke version."""

    quick: bool
    dts: tuple[float, ...]  # time steps of the impacts (and of the cost timing), s
    drum_dts: tuple[float, ...]  # time steps of the drum runs, s
    ref_dt: float  # time step of the drum's reference runs, s
    seeds: int  # realisations at the default (scheme, dt), seed 0 included
    ref_seeds: int
    drum_frames: int
    frame_time: float  # s
    prep_settle: float  # s
    prep_spin: float  # s
    drum_overrides: dict[str, Any]  # scene overrides of the drum (dotted keys)
    headon: tuple[Impact, ...]
    oblique: tuple[Impact, ...]
    limits: tuple[Impact, ...]  # oblique impacts at small speed, against the exact limits
    clamps: tuple[bool, ...]
    ref_steps: int  # RK4 steps per contact of the oblique reference
    incline_duration: float  # s
    gas_steps: int
    gas_n: int
    side_schemes: tuple[str, ...]  # schemes for the incline and the gas
    side_dts: tuple[float, ...]
    timing_span: float  # simulated seconds per timed segment
    timing_repeats: int
    time_separately: bool  # cost from dedicated timing runs (else from the drum runs)
    tc: float = 0.0  # t_c of the drum's smallest pair (s), set by the study
    notes: tuple[str, ...] = field(default_factory=tuple)
    # The history laws' part (HISTORY_CONTACT): the laws, schemes (keys), head-on and oblique
    # impacts (run together in one scene per law, scheme and dt of ``dts``), RK4 steps per
    # contact of their reference. Empty: not part of the study (results.json before it).
    history_laws: tuple[str, ...] = ()
    history_schemes: tuple[str, ...] = ()
    history_headon: tuple[Impact, ...] = ()
    history_oblique: tuple[Impact, ...] = ()
    history_ref_steps: int = 600

    def to_json(self) -> dict[str, Any]:
        """As a dict; a plan without the history laws' part leaves its fields out, so that a
        results.json written before that part reads back and writes out byte for byte."""
        d = asdict(self)
        if not self.history_laws:
            d = {k: v for k, v in d.items() if not k.startswith("history_")}
        return d

    @classmethod
    def from_json(cls, d: dict[str, Any]) -> Plan:
        """The plan from its results.json form (impacts as dicts, tuples as lists)."""
        kw = {f.name: d[f.name] for f in fields(cls) if f.name in d}
        for k in ("headon", "oblique", "limits", "history_headon", "history_oblique"):
            if k in kw:
                kw[k] = tuple(Impact(**it) for it in kw[k])
        for k in ("dts", "drum_dts", "clamps", "side_schemes", "side_dts", "notes",
                  "history_laws", "history_schemes"):
            if k in kw:
                kw[k] = tuple(kw[k])
        return cls(**kw)


def smallest_pair_contact_time() -> float:
    """t_c (s) of two R = 0.05 cm discs (ρ = 2.5) under the paper's law: the study's unit."""
    from tmill.scene import ContactSection, contact_time

    law = ContactSection(stiffness=STIFFNESS, gamma_n=GAMMA_N, gamma_t=GAMMA_T, mu=MU,
                         clamp_normal=False)
    m = 2.5 * math.pi * 0.05**2
    return contact_time(law, 0.5 * m, 0.05)


def full_plan() -> Plan:
    """The study behind docs/accuracy (about half an hour on two cores)."""
    phases = (0.125, 0.375, 0.625, 0.875)
    headon = [Impact(k, ra, rb, 10.0, 0.0, p) for k, ra, rb in HEADON_GEOMETRIES for p in phases]
    headon += [Impact("pair", 0.05, 0.05, v, 0.0, p) for v in (1.0, 100.0) for p in phases]
    oblique = [Impact(k, 0.08, 0.08 if k == "pair" else 0.0, 1.0, r, p)
               for k in ("pair", "wall") for r in RATIOS for p in (0.25, 0.75)]
    limits = [Impact(k, 0.08, 0.08 if k == "pair" else 0.0, 0.01, 0.01 * r, 0.5)
              for k in ("pair", "wall") for r in (0.01, 50.0)]
    dts = (1.0e-5, 7.0e-6, 5.0e-6, 3.5e-6, 2.5e-6, 1.75e-6, 1.25e-6, 8.0e-7, 5.0e-7)
    return Plan(
        quick=False, dts=dts, drum_dts=(1.0e-5, 7.0e-6, 5.0e-6, 2.5e-6, 1.25e-6), ref_dt=5.0e-7,
        seeds=6, ref_seeds=3, drum_frames=126, frame_time=0.01, prep_settle=0.5, prep_spin=1.0,
        drum_overrides={}, headon=tuple(headon), oblique=tuple(oblique), limits=tuple(limits),
        clamps=(False, True), ref_steps=2000, incline_duration=0.02, gas_steps=100_000,
        gas_n=40, side_schemes=tuple(s.key for s in SCHEMES), side_dts=dts, timing_span=0.004,
        timing_repeats=7, time_separately=True, **_history_part(full=True),
    )


def _history_part(full: bool) -> dict[str, Any]:
    """The history laws' part of a plan: both laws; full: the default Gear and Verlet (Gear's
    c₀ = 3/16 behaves as 3/20 on damped contacts, see the head-on section), the drum's four
    head-on geometries and two-disc and wall impacts over :data:`HISTORY_RATIOS`, each at
    four touch phases; else the default scheme, a few impacts, a coarse reference."""
    kinds = (("pair", 0.05, 0.05), ("pair", 0.05, 0.11), ("wall", 0.05, 0.0),
             ("wall", 0.11, 0.0))
    phases = HISTORY_PHASES if full else (0.25, 0.75)
    ratios = HISTORY_RATIOS if full else (0.3, 50.0)
    headon = [Impact(k, ra, rb, 10.0, 0.0, p) for k, ra, rb in (kinds if full else kinds[:1])
              for p in phases]
    oblique = [Impact(k, 0.08, 0.08 if k == "pair" else 0.0, 1.0, r, p)
               for k in ("pair", "wall") for r in ratios for p in phases]
    return {"history_laws": tuple(HISTORY_CONTACT),
            "history_schemes": (DEFAULT.key, "verlet") if full else (DEFAULT.key,),
            "history_headon": tuple(headon), "history_oblique": tuple(oblique),
            "history_ref_steps": 600 if full else 200}


def quick_plan() -> Plan:
    """A smoke version of every part: one dt, a few impacts, a tiny drum from rest, so that
    few kernels are compiled (compiling dominates its time)."""
    headon = [Impact("pair", 0.05, 0.05, 10.0, 0.0, p) for p in (0.25, 0.75)]
    headon.append(Impact("wall", 0.05, 0.0, 10.0, 0.0, 0.25))
    oblique = [Impact(k, 0.08, 0.08 if k == "pair" else 0.0, 1.0, r, 0.5)
               for k in ("pair", "wall") for r in (0.01, 0.3, 50.0)]
    return Plan(
        quick=True, dts=(5.0e-6,), drum_dts=(), ref_dt=2.5e-6, seeds=2,
        ref_seeds=1, drum_frames=5, frame_time=0.005, prep_settle=0.0, prep_spin=0.0,
        drum_overrides={"grains.count": 40, "mill.diameter": 2.0},
        headon=tuple(headon), oblique=tuple(oblique), limits=(), clamps=(False,), ref_steps=300,
        incline_duration=0.002, gas_steps=5000, gas_n=12, side_schemes=(DEFAULT.key,),
        side_dts=(5.0e-6,), timing_span=0.0, timing_repeats=1, time_separately=False,
        **_history_part(full=False),
        notes=("--quick: a smoke test of every part on tiny cases (one dt, a 40-grain drum "
               "from rest); its numbers are not evidence for anything",),
    )
