"""A tmill scene (or a state of it) as a LAMMPS input deck: the cross-check and the speed reference.

The deck reproduces the scene with the same grains (positions, radii, velocities, spins, masses),
the same time step and the same contact law, in LAMMPS' ``units cgs``:

====================================  ==========================================================
tmill                                 LAMMPS (checked against 29Sep2021, Debian's ``lammps``)
====================================  ==========================================================
2D discs, cgs                         ``units cgs``, ``dimension 2``, ``atom_style sphere``,
                                      ``boundary f f p``, ``fix enforce2d``
m = ρπR², I = mR²/2 (``disc``)        ``set type 1 density/disc ρ``, ``fix nve/sphere disc``
m = 4/3ρπR³, I = 2/5mR² (``sphere``)  ``set type 1 density ρ``, ``fix nve/sphere``
F_N = Yξ − m_eff γ_N v_n              ``pair_style gran/hooke Y 0 γ_N γ_T μ 1``: kn = Y, no
F_T = −sgn(g_t) min(m_eff γ_T|g_t|,   tangential spring (gran/hooke keeps no shear history),
μ|F_N|), lever arm R                  gamma_n, gamma_t multiplied by m_eff, Coulomb cap xmu|F_N|
clamp_normal = true                   ``limit_damping`` on the pair style and the wall
drum: circle D/2, m_eff = m_i,        ``region drum cylinder z 0 0 D/2 -INF INF side in rotate
surface speed ΩD/2 CCW                v_theta 0 0 0 0 0 1`` + ``fix wall/gran/region hooke ...``
straight wall (point, normal)         ``region plane px py 0 nx ny 0 side in`` + the same fix
gravity g along −y                    ``fix gravity g vector 0 -1 0``
====================================  ==========================================================

The integrators differ (tmill: Gear 5th order or velocity Verlet; LAMMPS: velocity Verlet with the
dashpot evaluated at half-step velocities), so trajectories agree for a while and statistics
agree after that; see docs/lammps.md.

Two details of the 29Sep2021 LAMMPS matter and are handled here. (1) ``fix wall/gran ... zcylinder
R shear x v`` accumulates the wall velocity over the atoms in that version (a grain at the bottom of
the drum sees no wall motion), so the drum is a rotating cylinder *region*. (2) A rotating region
gets its angular velocity by differencing the angle over one step and reports 0 at timestep 0;
the deck therefore starts at the tmill step (at least 1) and offsets the angle by one step, so
the first step already sees the full wall speed.

Nothing here needs LAMMPS; :func:`find_lmp` and :func:`run_lammps` run it when it is installed.
"""

from __future__ import annotations

import math
import os
import re
import shutil
import subprocess
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from tmill.errors import TmillError

INSTALL_HINT = ("LAMMPS not found: install it with 'apt-get install lammps' (Debian/Ubuntu, "
                "binary 'lmp', GRANULAR package included) or conda 'conda install -c conda-forge "
                "lammps', or point TMILL_LMP at an lmp binary")
DECK_NAME = "in.tmill"
DATA_NAME = "tmill.data"
#: Default LAMMPS neighbour skin, × the smallest radius: the middle of the range that the skin
#: scan of benchmarks/lammps_compare.py found fastest on the paper's drum (0.4–1.6); docs/lammps.md.
DEFAULT_SKIN_FRACTION = 0.8


@dataclass(frozen=True)
class ExportState:
    """The grains to export: arrays in tmill order (LAMMPS atom ID = index + 1). cgs units.

    ``position`` (N, 2) cm, ``velocity`` (N, 2) cm/s, ``spin`` (N,) rad/s CCW, ``radius`` (N,) cm,
    ``mass`` (N,) g; ``step`` is the tmill step of this state (fixes the drum phase).
    """

    position: np.ndarray
    velocity: np.ndarray
    spin: np.ndarray
    radius: np.ndarray
    mass: np.ndarray
    step: int = 0

    @property
    def n(self) -> int:
        return int(self.radius.shape[0])


def state_of_scene(scene) -> ExportState:
    """The scene's initial grains (step 0)."""
    return ExportState(scene.position, scene.velocity, scene.spin, scene.radius, scene.mass, 0)


def state_of_simulation(sim) -> ExportState:
    """The current state of a :class:`~tmill.engine.simulation.Simulation`."""
    x, v = sim.kinematics()
    sc = sim.scene
    return ExportState(x[:, :2].copy(), v[:, :2].copy(), v[:, 2].copy(), sc.radius, sc.mass,
                       int(sim.step))


def state_of_frame(frame) -> ExportState:
    """A recorded :class:`~tmill.frame.Frame`; needs velocities and spins in the run file."""
    missing = [q for q in ("velocity", "omega") if getattr(frame, q) is None]
    if missing:
        raise TmillError(f"the run file did not record {' and '.join(missing)} (output."
                         f"{missing[0]} = false); LAMMPS needs them to continue the run")
    return ExportState(np.asarray(frame.position), np.asarray(frame.velocity),
                       np.asarray(frame.omega), np.asarray(frame.radius), np.asarray(frame.mass),
                       int(frame.step))


def _num(x: float) -> str:
    """Shortest text that reads back as the same double."""
    x = float(x)
    if not math.isfinite(x):
        raise TmillError(f"cannot export a non-finite number ({x}) to LAMMPS")
    if x == int(x) and abs(x) < 1e15:
        return str(int(x))
    return repr(x)


def drum_phases(data: dict[str, Any], start: int, steps: int) -> list[tuple[int, float]]:
    """The tmill schedule from ``start`` for ``steps`` steps as [(steps, drum Ω)]: the drum is at
    rest while settling (steps < settle_steps), at Ω afterwards."""
    dt = float(data["integrator"]["dt"])
    settle = int(round(float(data["run"]["settle_time"]) / dt))
    mill = data.get("mill")
    omega = float(mill["omega"]) if mill else 0.0
    phases = []
    if start < settle and steps > 0:
        k = min(steps, settle - start)
        phases.append((k, 0.0))
        steps -= k
    if steps > 0:
        phases.append((steps, omega))
    return phases


def default_skin(radius: np.ndarray) -> float:
    return DEFAULT_SKIN_FRACTION * float(np.min(radius))


def data_file(data: dict[str, Any], state: ExportState, title: str = "") -> str:
    """The LAMMPS data file (atom_style sphere): atoms with diameter and density, velocities and
    angular velocities. Numbers are written so that they read back bit for bit."""
    n = state.n
    if n == 0:
        raise TmillError("nothing to export: the state has no grains")
    pos, rad = np.asarray(state.position, float), np.asarray(state.radius, float)
    xlo, xhi, ylo, yhi, zhalf = _box(data, pos, rad)
    rho = float(data["grains"]["density"])
    lines = [f"LAMMPS data file written by tmill{': ' + title if title else ''}", "",
             f"{n} atoms", "1 atom types", "",
             f"{_num(xlo)} {_num(xhi)} xlo xhi", f"{_num(ylo)} {_num(yhi)} ylo yhi",
             f"{_num(-zhalf)} {_num(zhalf)} zlo zhi", "", "Atoms # sphere", ""]
    # atom-ID atom-type diameter density x y z (the density is reset by 'set ... density/disc')
    r_rho = repr(rho)
    for k in range(n):
        lines.append(f"{k + 1} 1 {repr(2.0 * float(rad[k]))} {r_rho} {repr(float(pos[k, 0]))} "
                     f"{repr(float(pos[k, 1]))} 0")
    lines += ["", "Velocities", ""]
    vel, spin = np.asarray(state.velocity, float), np.asarray(state.spin, float)
    # atom-ID vx vy vz wx wy wz
    for k in range(n):
        lines.append(f"{k + 1} {repr(float(vel[k, 0]))} {repr(float(vel[k, 1]))} 0 0 0 "
                     f"{repr(float(spin[k]))}")
    return "\n".join(lines) + "\n"


def _box(data, pos, rad) -> tuple[float, float, float, float, float]:
    rmax = float(rad.max())
    zhalf = max(0.5, 4.0 * rmax)
    mill = data.get("mill")
    if mill is not None:
        half = 0.5 * float(mill["diameter"]) * 1.02 + 2.0 * rmax
        return -half, half, -half, half, zhalf
    margin = 10.0 * rmax
    lo, hi = pos.min(axis=0) - margin, pos.max(axis=0) + margin
    return float(lo[0]), float(hi[0]), float(lo[1]), float(hi[1]), zhalf


def input_deck(data: dict[str, Any], state: ExportState, steps: int, *, skin: float | None = None,
               dump_every: int = 0, dump_file: str = "traj.dump", thermo_every: int = 0,
               snapshots: tuple[int, ...] = (), data_name: str = DATA_NAME,
               title: str = "") -> str:
    """The LAMMPS input script that continues ``state`` for ``steps`` steps like tmill would.

    ``skin``: neighbour skin in cm (default :func:`default_skin`). ``dump_every`` > 0 dumps
    ``id x y vx vy omegaz`` (full precision, sorted by id) every that many steps to ``dump_file``.
    ``thermo_every`` = 0 prints thermo output only at the start and the end of each run.
    ``snapshots``: step counts (from the start) after which ``snap.<k>.dump`` is written.
    """
    if steps < 0:
        raise TmillError("--steps must be ≥ 0")
    c = data["contact"]
    g = data["grains"]
    dt = float(data["integrator"]["dt"])
    rad = np.asarray(state.radius, float)
    skin = default_skin(rad) if skin is None else float(skin)
    if not skin > 0:
        raise TmillError("the neighbour skin must be > 0")
    disc = g["mass_model"] == "disc"
    limit = " limit_damping" if c["clamp_normal"] else ""
    # kn kt gamma_n gamma_t xmu dampflag: gran/hooke has no tangential spring (kt unused).
    law = (f"{_num(c['stiffness'])} 0 {_num(c['gamma_n'])} {_num(c['gamma_t'])} {_num(c['mu'])} 1"
           f"{limit}")
    start = max(1, int(state.step))  # a rotating region reports Ω = 0 at timestep 0
    mill = data.get("mill")
    out = [
        f"# LAMMPS input written by tmill (tmill export lammps){': ' + title if title else ''}",
        f"# {state.n} grains, tmill step {state.step}; run with: lmp -in {DECK_NAME}",
        "# Correspondence: docs/lammps.md. Units cgs: cm, g, s, dyn.",
        "units           cgs",
        "dimension       2",
        "atom_style      sphere",
        "boundary        " + ("f f p" if mill is not None else "m m p"),
        "comm_modify     vel yes",
        f"read_data       {data_name}",
        (f"set             type 1 density/disc {_num(g['density'])}   # m = rho pi R^2" if disc else
         f"set             type 1 density {_num(g['density'])}   # m = 4/3 rho pi R^3"),
        f"reset_timestep  {start}",
        f"timestep        {_num(dt)}",
        "",
        "# F_N = Y xi - m_eff gamma_N v_n; F_T = -sign(g_t) min(m_eff gamma_T |g_t|, mu |F_N|)",
        f"pair_style      gran/hooke {law}",
        "pair_coeff      * *",
        f"neighbor        {_num(skin)} bin",
        "neigh_modify    delay 0 every 1 check yes",
        "",
    ]
    if mill is not None:
        rdrum = 0.5 * float(mill["diameter"])
        out += [
            "# the drum: a smooth circle, same law with m_eff = m_i, surface speed Omega D/2 CCW",
            "variable        theta equal 0.0",
            f"region          drum cylinder z 0 0 {_num(rdrum)} INF INF side in "
            "rotate v_theta 0 0 0 0 0 1",
            f"fix             drum all wall/gran/region hooke {law} region drum",
        ]
    for k, w in enumerate(data.get("walls") or []):
        (px, py), (nx, ny) = w["point"], w["normal"]
        out += [f"region          wall{k} plane {_num(px)} {_num(py)} 0 {_num(nx)} {_num(ny)} 0 "
                "side in",
                f"fix             wall{k} all wall/gran/region hooke {law} region wall{k}"]
    grav = float(data["gravity"]["g"])
    if grav > 0:
        out.append(f"fix             gravity all gravity {_num(grav)} vector 0 -1 0")
    out += [
        "fix             integrate all nve/sphere" + (" disc" if disc else ""),
        "fix             two_d all enforce2d",
        "",
        "thermo_style    custom step atoms ke cpu",
        "thermo_modify   norm no",
        f"thermo          {int(thermo_every)}",
    ]
    if dump_every > 0:
        out += [f"dump            traj all custom {int(dump_every)} {dump_file} "
                "id x y vx vy omegaz",
                "dump_modify     traj sort id format float %.17g"]
    # Runs: the drum phases, cut at the snapshot steps (forces are a function of the state, so
    # splitting a run changes nothing).
    cuts = sorted({int(k) for k in snapshots if 0 < int(k) <= steps})
    step = start
    done = 0
    for n, omega in drum_phases(data, int(state.step), steps):
        if mill is not None:
            # Region angle: its one-step difference is the wall's angular velocity; offset by one
            # step so that the difference taken at the start of this run is already Ω.
            out.append(f"variable        theta equal {_num(omega)}*(step-{step - 1})*dt"
                       if omega != 0.0 else "variable        theta equal 0.0")
        end = done + n
        for k in [c for c in cuts if done < c <= end] + ([end] if end not in cuts else []):
            out.append(f"run             {k - done}")
            if k in cuts:
                out.append(f"write_dump      all custom snap.{k}.dump id x y vx vy omegaz "
                           "modify sort id format float %.17g")
            step += k - done
            done = k
    return "\n".join(out) + "\n"


def write_deck(out_dir: str | os.PathLike, data: dict[str, Any], state: ExportState, steps: int,
               overwrite: bool = False, **deck_options) -> tuple[Path, Path]:
    """Write ``in.tmill`` and ``tmill.data`` into ``out_dir``; returns their paths."""
    from tmill.errors import OutputError

    out = Path(out_dir)
    deck, dat = out / DECK_NAME, out / DATA_NAME
    if not overwrite:
        for p in (deck, dat):
            if p.exists():
                raise OutputError(f"{p} exists; use --overwrite to replace it or choose another "
                                  "--out directory")
    title = deck_options.pop("title", str(data.get("name", "")))
    try:
        out.mkdir(parents=True, exist_ok=True)
        dat.write_text(data_file(data, state, title))
        deck.write_text(input_deck(data, state, steps, title=title, **deck_options))
    except OSError as exc:
        raise OutputError(f"cannot write into {out} ({exc.strerror})") from None
    return deck, dat


# ------------------------------------------------------------------------------------------------
# Running LAMMPS
# ------------------------------------------------------------------------------------------------


def find_lmp() -> str | None:
    """Path of a LAMMPS binary: $TMILL_LMP, else lmp, lmp_serial, lmp_stable, lmp_mpi on PATH."""
    env = os.environ.get("TMILL_LMP")
    if env:
        return env if shutil.which(env) else None
    for name in ("lmp", "lmp_serial", "lmp_stable", "lmp_mpi"):
        p = shutil.which(name)
        if p:
            return p
    return None


def lammps_info(lmp: str) -> dict[str, Any]:
    """Version line and installed packages of ``lmp`` (from ``lmp -h``)."""
    r = subprocess.run([lmp, "-h"], capture_output=True, text=True, timeout=60,
                       env=_serial_env())
    text = r.stdout
    version = next((ln.strip() for ln in text.splitlines() if "Large-scale" in ln), "unknown")
    m = re.search(r"Installed packages:\s*\n(.*?)\n\s*\n", text, re.S)
    packages = m.group(1).split() if m else []
    return {"version": version, "packages": packages, "granular": "GRANULAR" in packages}


def _serial_env() -> dict[str, str]:
    return {**os.environ, "OMP_NUM_THREADS": "1"}


@dataclass
class LammpsRun:
    loop_seconds: list[float]  # "Loop time" of each run command (setup excluded)
    steps: list[int]
    atoms: int
    log: str

    @property
    def seconds(self) -> float:
        return float(sum(self.loop_seconds))


_LOOP = re.compile(r"Loop time of ([0-9.eE+-]+) on (\d+) procs for (\d+) steps with (\d+) atoms")


def run_lammps(deck_dir: str | os.PathLike, lmp: str | None = None, timeout: float = 3600,
               deck: str = DECK_NAME) -> LammpsRun:
    """Run ``lmp -in in.tmill`` in ``deck_dir`` on one core (OMP_NUM_THREADS=1, no mpirun)."""
    lmp = lmp or find_lmp()
    if lmp is None:
        raise TmillError(INSTALL_HINT)
    r = subprocess.run([lmp, "-in", deck, "-log", "log.lammps", "-nocite"], cwd=deck_dir,
                       capture_output=True, text=True, timeout=timeout, env=_serial_env())
    log = r.stdout + r.stderr
    if r.returncode != 0 or "ERROR" in log:
        err = next((ln for ln in log.splitlines() if "ERROR" in ln), f"exit code {r.returncode}")
        raise TmillError(f"LAMMPS failed in {deck_dir}: {err.strip()}")
    loops = _LOOP.findall(log)
    return LammpsRun([float(t) for t, *_ in loops], [int(s) for _, _, s, _ in loops],
                     int(loops[-1][3]) if loops else 0, log)


def read_dump(path: str | os.PathLike) -> list[tuple[int, dict[str, np.ndarray]]]:
    """Frames of a ``dump custom`` file as [(timestep, {column: (N,) array})], sorted by id."""
    frames = []
    with open(path) as fh:
        lines = fh.read().splitlines()
    k = 0
    while k < len(lines):
        if lines[k].startswith("ITEM: TIMESTEP"):
            step = int(lines[k + 1])
            n = int(lines[k + 3])
            cols = lines[k + 8].split()[2:]
            table = np.array([ln.split() for ln in lines[k + 9:k + 9 + n]], dtype=float)
            table = table.reshape(n, len(cols))
            frame = {c: table[:, j] for j, c in enumerate(cols)}
            order = np.argsort(frame["id"])
            frames.append((step, {c: v[order] for c, v in frame.items()}))
            k += 9 + n
        else:
            k += 1
    return frames


def dump_state(frame: dict[str, np.ndarray], radius: np.ndarray, mass: np.ndarray,
               step: int) -> ExportState:
    """A dump frame (columns id x y vx vy omegaz) as an :class:`ExportState`."""
    return ExportState(np.stack([frame["x"], frame["y"]], axis=1),
                       np.stack([frame["vx"], frame["vy"]], axis=1), frame["omegaz"].copy(),
                       radius, mass, step)


# ------------------------------------------------------------------------------------------------
# Observables of a state, evaluated the same way for both codes
# ------------------------------------------------------------------------------------------------


def observables(data: dict[str, Any], state: ExportState, inertia: np.ndarray,
                drum_omega: float) -> dict[str, float]:
    """Instantaneous observables of a state from the contact law itself (numpy, no Taichi), so that
    tmill and LAMMPS states are measured by the same code.

    Returns kinetic energies (erg), the mean grain pressure ⟨P_i⟩ (P_i = Σ F_N over all contacts,
    dyn), the torque of the drum on the grains about the axis (dyn cm, CCW positive), the number of
    grain–grain and wall contacts and the centre of mass (cm).
    """
    from tmill.neighbours_np import pairs_within

    c = data["contact"]
    y, gn, gt, mu = c["stiffness"], c["gamma_n"], c["gamma_t"], c["mu"]
    pos, vel = np.asarray(state.position, float), np.asarray(state.velocity, float)
    w, rad, m = np.asarray(state.spin, float), np.asarray(state.radius, float), state.mass
    n = len(rad)
    pressure = np.zeros(n)
    i, j, d = pairs_within(pos, rad, 0.0)
    nvec = (pos[i] - pos[j]) / d[:, None]
    meff = m[i] * m[j] / (m[i] + m[j])
    vn = np.sum((vel[i] - vel[j]) * nvec, axis=1)
    fn = y * (rad[i] + rad[j] - d) - meff * gn * vn
    if c["clamp_normal"]:
        fn = np.maximum(fn, 0.0)
    np.add.at(pressure, i, fn)
    np.add.at(pressure, j, fn)
    torque = 0.0
    n_wall = 0
    mill = data.get("mill")
    if mill is not None:
        big_r = 0.5 * float(mill["diameter"])
        rr = np.hypot(pos[:, 0], pos[:, 1])
        k = np.flatnonzero(rr + rad > big_r)
        n_wall = int(k.size)
        if k.size:
            u = pos[k] / rr[k, None]  # outward unit vector; the wall pushes along n = −u
            nw = -u
            tw = np.stack([-nw[:, 1], nw[:, 0]], axis=1)
            vwall = drum_omega * big_r * np.stack([-u[:, 1], u[:, 0]], axis=1)
            rel = vel[k] - vwall
            fnw = y * (rr[k] + rad[k] - big_r) - m[k] * gn * np.sum(rel * nw, axis=1)
            if c["clamp_normal"]:
                fnw = np.maximum(fnw, 0.0)
            g_t = np.sum(rel * tw, axis=1) - rad[k] * w[k]
            cap = mu * np.abs(fnw)
            ft = np.clip(-m[k] * gt * g_t, -cap, cap)
            force = fnw[:, None] * nw + ft[:, None] * tw
            cp = big_r * u  # contact point on the wall
            torque = float(np.sum(cp[:, 0] * force[:, 1] - cp[:, 1] * force[:, 0]))
            np.add.at(pressure, k, fnw)
    mtot = float(np.sum(m))
    return {
        "kinetic_translational": 0.5 * float(np.sum(m * np.sum(vel**2, axis=1))),
        "kinetic_rotational": 0.5 * float(np.sum(inertia * w**2)),
        "mean_pressure": float(np.mean(pressure)),
        "wall_torque": torque,
        "grain_contacts": int(np.count_nonzero(d < rad[i] + rad[j])),
        "wall_contacts": n_wall,
        "x_cm": float(np.sum(m * pos[:, 0]) / mtot),
        "y_cm": float(np.sum(m * pos[:, 1]) / mtot),
    }
