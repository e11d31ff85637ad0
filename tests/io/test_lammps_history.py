"""The history contact laws in ``tmill export lammps``: the deck names LAMMPS' gran/hooke/history
and gran/hertz/history with the scene's numbers, at the pair and at every wall; with LAMMPS
installed, an oblique two-disc collision and a small turning drum come out of both codes alike."""

from __future__ import annotations

import math

import numpy as np
import pytest

from helpers import SCENES, assert_one_line_error
from tmill.bench import lammps as lx
from tmill.errors import SceneError
from tmill.io import lammps as lio
from tmill.scene import load_scene

SMALL = SCENES / "tests" / "small-mill.toml"
TWO = SCENES / "tests" / "two-discs.toml"
LMP = lx.find_lmp()
if LMP is None:
    LAMMPS_MISSING = "LAMMPS not found (no lmp on PATH); install the Debian package lammps"
elif not lx.lammps_info(LMP)["granular"]:
    LAMMPS_MISSING = f"{LMP} has no GRANULAR package; install the Debian package lammps"
else:
    LAMMPS_MISSING = ""
needs_lammps = pytest.mark.skipif(bool(LAMMPS_MISSING), reason=LAMMPS_MISSING)

#: A Hertz law as stiff as the paper's Hookean one at these impacts (k_n √(ξ R_eff) ≈ 8e6 g/s² at
#: ξ ≈ 2e-3 cm, R_eff = 0.03 cm): k_n in g/(cm s²), γ_N and γ_T in 1/(cm s).
HERTZ = {"contact.model": "hertz_history", "contact.stiffness": 1.2e9, "contact.gamma_n": 1.2e5,
         "contact.gamma_t": 6.0e4}


def commands(deck: str) -> list[str]:
    """Deck commands with runs of spaces collapsed and comments dropped."""
    out = []
    for ln in deck.splitlines():
        ln = ln.split("#", 1)[0].strip()
        if ln:
            out.append(" ".join(ln.split()))
    return out


def deck_of(scene) -> list[str]:
    return commands(lio.input_deck(scene, lio.state_of_scene(scene), 10))


# ------------------------------------------------------------------------------------------------
# The deck
# ------------------------------------------------------------------------------------------------


@pytest.mark.parametrize("model, pair, wall", [
    ("hooke_history", "gran/hooke/history", "hooke/history"),
    ("hertz_history", "gran/hertz/history", "hertz/history"),
])
def test_history_models_name_their_lammps_styles_at_pair_and_drum(model, pair, wall):
    sc = load_scene(SMALL, overrides={"contact.model": model})
    deck = deck_of(sc)
    kt = repr(8e6 * 2 / 7)  # the default k_t: 2/7 of the normal stiffness
    law = f"8000000 {kt} 800 3000 0.5 1"
    assert f"pair_style {pair} {law}" in deck
    assert f"fix drum all wall/gran/region {wall} {law} region drum" in deck
    assert not any("limit_damping" in c for c in deck)


def test_history_deck_carries_stiffness_t_gamma_t_and_clamp():
    sc = load_scene(SMALL, overrides={"contact.model": "hooke_history",
                                      "contact.stiffness_t": 1.5e6, "contact.gamma_t": 400.0,
                                      "contact.mu": 0.3, "contact.clamp_normal": True})
    deck = deck_of(sc)
    law = "8000000 1500000 800 400 0.3 1 limit_damping"
    assert f"pair_style gran/hooke/history {law}" in deck
    assert f"fix drum all wall/gran/region hooke/history {law} region drum" in deck


def test_hertz_numbers_pass_through_and_straight_walls_get_the_same_law():
    sc = load_scene({
        "grains": {"positions": [[0.0, 0.2]], "radii": [0.1]},
        "walls": [{"point": [0.0, 0.0], "normal": [0.0, 1.0]},
                  {"point": [1.0, 0.0], "normal": [-1.0, 1.0]}],
        "contact": {"model": "hertz_history", "stiffness": 1.2e9, "gamma_n": 1.2e5,
                    "gamma_t": 6.0e4, "stiffness_t": 3.0e8},
        "integrator": {"dt": 1e-7},
        "run": {"settle_time": 0.0, "spinup_time": 0.0, "measure_time": 0.0},
    })
    deck = deck_of(sc)
    law = "1200000000 300000000 120000 60000 0.5 1"
    assert f"pair_style gran/hertz/history {law}" in deck
    for k in (0, 1):
        assert f"fix wall{k} all wall/gran/region hertz/history {law} region wall{k}" in deck
    assert not any(c.startswith("region drum") for c in deck)


def test_a_zero_tangential_spring_is_refused_before_anything_is_written(run_cli, tmp_path):
    sc = load_scene(TWO, overrides={"contact.model": "hooke_history", "contact.stiffness_t": 0.0})
    with pytest.raises(SceneError, match="contact.stiffness_t"):
        lio.input_deck(sc, lio.state_of_scene(sc), 10)
    out = tmp_path / "deck"
    r = run_cli("export", "lammps", TWO, "--out", out, "--set", "contact.model=hooke_history",
                "--set", "contact.stiffness_t=0")
    assert_one_line_error(r, "contact.stiffness_t", "k_t > 0")
    assert not out.exists() or not any(out.iterdir())
    # without friction the spring never acts, and the deck is fine
    frictionless = load_scene(TWO, overrides={"contact.model": "hooke_history",
                                              "contact.stiffness_t": 0.0, "contact.mu": 0.0})
    assert "pair_style gran/hooke/history 8000000 0 800 3000 0 1" in deck_of(frictionless)


def test_a_scene_of_several_materials_is_refused_naming_species():
    sc = load_scene(SMALL, overrides={"grains.count": None, "grains.radius": None, "species": [
        {"name": "steel", "count": 20, "radius": [0.08, 0.1], "density": 7.8},
        {"name": "ore", "count": 60, "radius": [0.05, 0.07]}]})
    with pytest.raises(SceneError, match="species"):
        lio.input_deck(sc, lio.state_of_scene(sc), 10)
    with pytest.raises(SceneError, match="species"):
        lio.data_file(sc, lio.state_of_scene(sc))


# ------------------------------------------------------------------------------------------------
# With LAMMPS: an oblique collision of two discs
# ------------------------------------------------------------------------------------------------

R_REST, R_MOVING, V0 = 0.05, 0.08, 50.0  # cm, cm, cm/s
#: Impact angles between the velocity and the line of centres at touch: at 30° the contact
#: sticks for most of its duration (the spring carries it), at 60° it slides (Coulomb cap).
ANGLES = (30.0, 60.0)
#: 220 steps per contact of the Hookean pair (t_c = 1.1e-4 s), and half that step.
DTS = (5e-7, 2.5e-7)
DURATION = 4e-4  # s: the collision (≤ 1.3e-4 s) and free flight after it
#: LAMMPS integrates the shear displacement by g_t dt once per step and samples the contact's
#: onset at the steps: first order in dt. Measured, as max |code − reference| / V0 over the
#: velocities and surface speeds R ω at 5e-7 s, against LAMMPS extrapolated to dt → 0: LAMMPS
#: 7.8e-4 (hooke) and 7.0e-4 (hertz), tmill 7.7e-4 and 1.3e-5; between the codes 3.4e-4 and
#: 6.8e-4, halving with each halving of dt (to 4.3e-5 and 8.5e-5 at dt/8): both converge to the
#: same collision. The bound is the sum of both codes' errors at the coarser dt, and halving dt
#: must halve the difference.
TOLERANCE = 1.5e-3
HALVING = (1.6, 2.5)


def oblique_scene(overrides: dict, dt: float):
    """Two pairs, 2 cm apart: a disc at rest, and a larger one arriving at V0 along +x with no
    spin, at the impact angles of :data:`ANGLES`; touching within the first step. No gravity."""
    pos, vel, rad = [], [], []
    for k, angle in enumerate(ANGLES):
        b = math.sin(math.radians(angle)) * (R_REST + R_MOVING)  # impact parameter
        s = math.sqrt((R_REST + R_MOVING) ** 2 - b * b) + 0.37 * V0 * dt
        pos += [[0.0, 2.0 * k], [-s, 2.0 * k + b]]
        vel += [[0.0, 0.0], [V0, 0.0]]
        rad += [R_REST, R_MOVING]
    return load_scene({
        "name": "oblique",
        "grains": {"positions": pos, "radii": rad, "velocities": vel},
        "gravity": {"g": 0.0}, "integrator": {"dt": dt},
        "run": {"settle_time": 0.0, "spinup_time": 0.0, "measure_time": 0.0, "frame_interval": dt},
    }, overrides={"contact.mu": 0.5, **overrides})


def after_collision(sc, where) -> tuple[np.ndarray, np.ndarray]:
    """(tmill, LAMMPS): (4, 3) arrays of vx, vy and R ω (cm/s) after :data:`DURATION`."""
    from tmill.engine.simulation import Simulation

    steps = int(round(DURATION / sc.dt))
    sim = Simulation(sc)
    sim.run(steps=steps)
    _, v = sim.kinematics()
    sim.close()
    lio.write_deck(where, sc, lio.state_of_scene(sc), steps, dump_every=steps)
    lx.run_lammps(where, LMP)
    f = lx.read_dump(where / "traj.dump")[-1][1]
    lv = np.stack([f["vx"], f["vy"], f["omegaz"]], axis=1)
    tv = np.array(v[:, :3], float)
    for a in (tv, lv):
        a[:, 2] *= sc.radius  # spins as surface speeds, comparable with the velocities
    return tv, lv


@needs_lammps
@pytest.mark.parametrize("overrides", [{"contact.model": "hooke_history"}, HERTZ],
                         ids=["hooke_history", "hertz_history"])
def test_oblique_collision_comes_out_alike_and_converges_together(overrides, tmp_path):
    diffs = []
    for k, dt in enumerate(DTS):
        tv, lv = after_collision(oblique_scene(overrides, dt), tmp_path / f"dt{k}")
        # the collisions happened: the discs at rest move, and the tangential law spun them up
        assert np.all(np.abs(tv[0::2, 0]) > 0.1 * V0) and np.all(np.abs(tv[:, 2]) > 0.01 * V0)
        diffs.append(float(np.abs(tv - lv).max()) / V0)
    assert diffs[0] < TOLERANCE, diffs
    assert HALVING[0] < diffs[0] / diffs[1] < HALVING[1], diffs


# ------------------------------------------------------------------------------------------------
# With LAMMPS: a small turning drum, the same protocol in both codes
# ------------------------------------------------------------------------------------------------

#: Seeds of the drum test, and its bounds on the mean over them of the codes' difference. Both
#: codes start from the same insertion but part during the settling, so what they share is
#: the seed's grains; over 8 seeds (1997, 1, ..., 7) the same-seed difference LAMMPS − tmill
#: had mean and SD: centre-of-mass angle +0.1° and 1.1° (each code's seeds spread by 1.8°),
#: kinetic energy +3.7 % and 5 %, mean pressure −2.1 % and 5 %. One seed keeps the test near
#: 10 s; the bounds are 4 of those SDs.
DRUM_SEEDS = (1997,)
ANGLE_TOL = 4.5  # degrees
REL_TOL = {"kinetic_energy": 0.20, "pressure_mean": 0.20}


@needs_lammps
def test_small_history_drum_statistics_agree(tmp_path):
    """200 grains in a 4 cm drum at Ω = 10 rad/s, hooke_history (k_t = 2/7 Y, γ_T = 400 1/s):
    both codes settle 0.15 s from the same insertion, spin up 0.1 s and measure 0.2 s."""
    from tmill.bench import lammps_protocol as lp

    diff = {q: [] for q in ("com_angle_deg", *REL_TOL)}
    for seed in DRUM_SEEDS:
        sc = load_scene(SCENES / "mill-omega10.toml", overrides={
            "grains.count": 200, "grains.seed": seed, "mill.diameter": 4.0,
            "contact.model": "hooke_history", "contact.gamma_t": 400.0,
            "run.settle_time": 0.15, "run.spinup_time": 0.1, "run.measure_time": 0.2,
            "run.frame_interval": 0.004})
        both = lp.side_by_side(sc, tmp_path / f"s{seed}", LMP, threads=None)
        t, m = lp.statistics(both.tmill), lp.statistics(both.lammps)
        # the drum drags the bed up on its rising (+x) side in both
        assert t["com_angle_deg"][0] > 20 and m["com_angle_deg"][0] > 20, (t, m)
        diff["com_angle_deg"].append(m["com_angle_deg"][0] - t["com_angle_deg"][0])
        for q in REL_TOL:
            diff[q].append((m[q][0] - t[q][0]) / t[q][0])
    assert abs(np.mean(diff["com_angle_deg"])) < ANGLE_TOL, diff
    for q, tol in REL_TOL.items():
        assert abs(np.mean(diff[q])) < tol, (q, diff)
