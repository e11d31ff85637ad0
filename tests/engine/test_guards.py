"""Run-time guards, each provoked: NaN, excessive overlap, escape, energy rising without input.

Every failure must stop ``tmill run`` with exit code 3 and one line naming the step, the grain
and a suggested dt, and leave a run file that reads back up to the last good frame (status
"failed", every stored frame finite and from before the failure). The scenes are tiny (one
grain), so each subprocess costs about its Taichi start-up and compile.
"""

from __future__ import annotations

import math
import re

import numpy as np
import pytest

from helpers import assert_one_line_error
from tmill.engine.guards import EnergyGuard, guard_operations
from tmill.engine.simulation import Simulation
from tmill.engine.triggers import AnyOf, At, Every
from tmill.errors import SimulationError
from tmill.io import RunFile
from tmill.scene import load_scene

NO_PHASES = "settle_time = 0.0\nspinup_time = 0.0\n"
FLOOR = "[[walls]]\npoint = [0.0, 0.0]\nnormal = [0.0, 1.0]\n"

def _octagon(radius: float, overlap: float) -> str:
    """Eight straight walls around a disc of ``radius`` at the origin, each overlapping it by
    ``overlap`` (cm), listed in opposite pairs so that their forces cancel bit for bit."""
    out = []
    for nx, ny in ((1, 0), (0, 1), (1, 1), (1, -1)):
        d = (radius - overlap) / math.hypot(nx, ny)
        for s in (1, -1):
            out.append(f"[[walls]]\npoint = [{-s * d * nx!r}, {-s * d * ny!r}]\n"
                       f"normal = [{s * nx}, {s * ny}]\n")
    return "".join(out)


# Grain 0, a disc of R = 5 cm, is held by eight walls; friction is uncapped (μ = 10³⁰⁷: the
# Coulomb cap overflows to +inf). Each contact alone is within the dt check (3γ_T dt = 0.15 <
# 0.163), but the eight together relax its spin at 16γ_T (16γ_T dt = 0.8): Gear amplifies that
# mode ×2.72 per step, from 2·10⁻²⁹⁹ rad/s to an overflow (inf, then NaN) at step ~1400. The
# forces on its centre cancel exactly, so no overlap or escape guard sees it first. Grain 1
# spins freely in a corner of the octagon, touching nothing: its 10³⁰⁰ erg hide grain 0's
# growing energy from the energy guard until step ~1030, after the first frame (step 1000).
NAN_SCENE = f"""name = "nan"
[grains]
positions = [[0.0, 0.0], [4.8042, 1.99]]
radii = [5.0, 0.1]
spins = [2.0e-299, 7.0e151]
allow_overlap = true
[contact]
gamma_t = 1.0e4
mu = 1.0e307
[gravity]
g = 0.0
{_octagon(5.0, 1e-2)}
[integrator]
dt = 5.0e-6
[run]
{NO_PHASES}measure_time = 0.05
frame_interval = 0.005
"""

# 3000 cm/s into the drum wall: the overlap needed to stop it (v/ω₀ ≈ 0.3 cm) is far beyond
# guard_overlap × R (0.05 cm at the default 0.5), whatever the time step.
OVERLAP_SCENE = f"""name = "overlap"
[grains]
positions = [[0.0, 0.0]]
radii = [0.1]
velocities = [[3000.0, 0.0]]
[mill]
diameter = 2.0
[integrator]
dt = 5.0e-6
[run]
{NO_PHASES}measure_time = 0.002
frame_interval = 0.0001
"""

# A wall so soft (Y = 513 g/s²) that gravity pushes the grain's centre through it (static
# overlap m g / Y = 1.5 R), with the overlap guard relaxed to 2 R: only the escape guard sees it.
# No friction: the grain rests at the bottom, and 3γ_T dt at this dt would exceed Gear's bound.
ESCAPE_SCENE = f"""name = "escape"
[grains]
positions = [[0.0, -0.8]]
radii = [0.1]
[contact]
stiffness = 513.0
mu = 0.0
[mill]
diameter = 2.0
[engine]
guard_overlap = 2.0
[integrator]
dt = 1.0e-4
[run]
{NO_PHASES}measure_time = 1.0
frame_interval = 0.01
"""


def energy_scene() -> str:
    """An undamped resting contact (oscillating about equilibrium) integrated by Gear with
    c₀ = 0.02 at ω₀Δt = 0.27: the corrector pumps energy in (amplification 1 + 1.4·10⁻⁵ per
    step), slowly enough that no overlap or NaN guard would ever notice."""
    r = 0.1
    m = 2.5 * math.pi * r * r
    xi = 2 * m * 981.0 / 8.0e6
    return f"""name = "energy"
[grains]
positions = [[0.0, {r - xi!r}]]
radii = [{r}]
allow_overlap = true
[contact]
gamma_n = 0.0
mu = 0.0
{FLOOR}
[integrator]
dt = 2.7e-5
gear_c0 = 0.02
[run]
{NO_PHASES}measure_time = 5.0
frame_interval = 0.0135
"""


CASES = {
    "nan": (NAN_SCENE, "non-finite"),
    "overlap": (OVERLAP_SCENE, "overlap beyond the guard"),
    "escape": (ESCAPE_SCENE, "escaped the drum"),
    "energy": (energy_scene(), "energy rose"),
}


@pytest.mark.parametrize("case", list(CASES))
def test_each_failure_stops_the_run_with_one_line_and_a_readable_file(run_cli, tmp_path, case):
    text, needle = CASES[case]
    (tmp_path / f"{case}.toml").write_text(text)
    out = tmp_path / f"{case}.h5"
    r = run_cli("run", f"{case}.toml", "--out", out, "--quiet")
    assert_one_line_error(r, "blow-up at step", "grain 0", "try", needle, code=3)
    line = r.stderr.strip().splitlines()[-1]
    step = int(re.search(r"step (\d+)", line).group(1))
    suggested = float(re.search(r"try ([0-9.e+-]+) s", line).group(1))
    dt = float(re.search(r"dt = ([0-9.e+-]+)", text).group(1))
    assert 0 < suggested < dt
    with RunFile(out) as rf:
        assert rf.status == "failed" and rf.truncated
        assert rf.n_frames >= 1, "the frames before the blow-up must be kept"
        pos = rf.series("position")
        vel = rf.series("velocity")
        assert np.isfinite(pos).all() and np.isfinite(vel).all()
        assert rf.step[-1] < step + 1
        assert (np.diff(rf.step) > 0).all()
        frame = rf.frame(-1)  # the last good frame reads back whole
        assert frame.position.shape == pos.shape[1:]


@pytest.mark.parametrize("order, component, value", [
    (1, 0, np.nan),  # v_x
    (1, 1, np.inf),  # v_y
    (1, 2, np.nan),  # ω: a free grain's spin reaches no force (missed before 2026-12-15)
    (4, 0, np.nan),  # a higher Nordsieck order
], ids=["v_x-nan", "v_y-inf", "omega-nan", "q4-nan"])
def test_nan_in_the_state_is_caught_at_the_next_step_naming_the_grain(order, component, value):
    """Any non-finite Nordsieck value of a free grain stops the run at the first step."""
    from tmill.bench.accuracy import carry_state

    sc = load_scene({"grains": {"positions": [[0, 0], [1, 0], [2, 0]], "radii": [0.1] * 3},
                     "gravity": {"g": 0.0}, "integrator": {"dt": 1e-5},
                     "run": {"settle_time": 0, "spinup_time": 0, "measure_time": 0,
                             "frame_interval": 1e-5}})
    sim = Simulation(sc)
    q = sim.checkpoint()["q"].copy()
    q[order, 1, component] = value
    carry_state(sim, q, sc.dt)
    with pytest.raises(SimulationError) as err:
        sim.run(steps=5)
    assert err.value.grain == 1 and err.value.step == 0
    assert "non-finite" in str(err.value) and "\n" not in str(err.value)
    sim.close()


def test_guards_stay_quiet_on_an_ordinary_drum_run():
    sc = load_scene("scenes/tests/small-mill.toml")
    sim = Simulation(sc)
    sim.operations += guard_operations(sim, every=500, frame_every=sc.schedule.frame_every,
                                       frame_start=sc.schedule.measure_start,
                                       frame_stop=sc.schedule.total_steps)
    sim.run_until(sc.schedule.total_steps)  # settle from random insertion, spin up, measure
    assert sim.wall_work > 0
    sim.close()


def test_energy_guard_tolerates_verlet_near_its_bound_but_not_a_real_gain():
    """Verlet at ω₀Δt = 1.45 on an undamped bouncing pair: its energy error is large but
    bounded, and the guard's ½(ω₀Δt)² allowance covers it; the same guard, told to allow no
    Verlet term, catches that error as a rise."""
    r = 0.05
    m = 2.5 * math.pi * r * r
    w0 = math.sqrt(8e6 / (0.5 * m))
    dt = 1.45 / w0
    box = [{"point": [-0.3, 0], "normal": [1, 0]}, {"point": [0.3, 0], "normal": [-1, 0]}]
    sc = load_scene({"grains": {"positions": [[-0.1, 0], [0.1, 0]], "radii": [r, r],
                                "velocities": [[10, 0], [-10, 0]]},
                     "contact": {"gamma_n": 0.0, "mu": 0.0}, "gravity": {"g": 0.0},
                     "walls": box, "integrator": {"scheme": "verlet", "dt": dt},
                     "run": {"settle_time": 0, "spinup_time": 0, "measure_time": 0,
                             "frame_interval": dt}})
    sim = Simulation(sc)
    sim.operations += guard_operations(sim, every=7)
    sim.run(steps=20_000)  # many collisions, checks at all phases of them
    strict = EnergyGuard(sim)
    strict.rel = 0.0  # no allowance at all: round-off and Verlet's oscillation both count
    with pytest.raises(SimulationError, match="energy rose"):
        for _ in range(2000):
            sim.run(steps=3)
            strict(sim)
    sim.close()


def test_escape_guard_sees_grains_behind_a_straight_wall():
    from tmill.engine.guards import EscapeGuard

    sc = load_scene({"grains": {"positions": [[0.0, 0.5], [0.0, -0.02]], "radii": [0.1, 0.1],
                                "allow_overlap": True},
                     "walls": [{"point": [0, 0], "normal": [0, 1]}],
                     "engine": {"guard_overlap": 2.0}, "integrator": {"dt": 1e-5},
                     "run": {"settle_time": 0, "spinup_time": 0, "measure_time": 0,
                             "frame_interval": 1e-5}})
    sim = Simulation(sc)
    with pytest.raises(SimulationError, match=r"grain 1: escaped through wall 0"):
        EscapeGuard()(sim)
    sim.close()


def test_any_of_fires_on_the_union_of_its_triggers():
    t = AnyOf((Every(1000), Every(300, start=100, stop=1000), At(50)))
    assert [s for s in range(0, 2001) if t.fires(s)] == [50, 400, 700, 1000, 2000]
    assert t.next_after(0) == 50 and t.next_after(50) == 400 and t.next_after(1000) == 2000
    assert AnyOf((At(5),)).next_after(5) is None
