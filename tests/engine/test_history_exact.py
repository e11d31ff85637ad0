"""The history laws (hooke_history, hertz_history) against exact results, with the paper's law
(haff_werner, no static friction) beside them where the difference is the point.

References: closed forms (tmill.validation.history_exact) and an independent RK4 integration
of the law in numpy at 600 steps per contact (tmill.validation.history_reference; its ε_t
within 1e-8 and e_n within 3e-8 of the same at 4000 steps, far below what the tests bound). Each
tolerance is stated with the error it bounds; the measured errors are in docs/model.md and in
docs/accuracy/ (`tmill accuracy`), whose convergence study of these laws runs there rather
than here (slow)."""

from __future__ import annotations

import functools
import math

import numpy as np
import pytest

from tmill.validation import exact
from tmill.validation import history_exact as hx
from tmill.validation.cases import Impact
from tmill.validation.exact import HeadOn
from tmill.validation.history_cases import history_impacts, incline, law_of, squeeze
from tmill.validation.history_reference import reference_history_impacts

G = 981.0  # cm/s²
GAMMA_T = 3000.0  # 1/s: the paper's value, which also ends every start-up transient quickly
KT = 2.0 / 7.0 * 8e6  # g/s²: the default k_t with the paper's Y
MU = 0.5
REF_STEPS = 600  # RK4 steps per contact of the reference


# -- a disc on an incline ------------------------------------------------------------------------

THETA = 10.0  # degrees: tan θ = 0.18 < 3μ = 1.5, the disc rolls
DURATION = 0.02  # s; the motion is measured from DURATION/4 on


def test_a_disc_rolls_down_an_incline_without_slip():
    """hooke_history: a = (2/3) g sin θ and the contact point at rest. Tolerance 1e-9 (relative,
    and cm/s for the slip): the start-up transient of the tangential oscillator decays at
    3γ_T/2 = 4500 /s (e⁻²² by the first sample), after which every force is constant and
    Gear integrates constant forces exactly; what is left is round-off (measured 5e-14)."""
    r = incline({"model": "hooke_history", "gamma_t": GAMMA_T}, THETA, duration=DURATION)
    th = math.radians(THETA)
    assert r.acceleration == pytest.approx(exact.incline_rolling_acceleration(G, th), rel=1e-9)
    assert abs(r.slip) < 1e-9


def test_the_papers_law_creeps_down_the_incline():
    """haff_werner: the contact slips at g sin θ/(3γ_T) = 0.0189 cm/s, yet the centre's
    acceleration is the rolling one (a steady creep changes no force: F_T = −m g sin θ/3 as in
    rolling); the centre is ahead of a rolling disc by g sin θ/(9γ_T). Tolerances as for the
    rolling disc (constant forces after a transient at rate 3γ_T)."""
    r = incline({"model": "haff_werner", "gamma_t": GAMMA_T}, THETA, duration=DURATION)
    th = math.radians(THETA)
    rolling = exact.incline_rolling_acceleration(G, th)
    assert r.acceleration == pytest.approx(rolling, rel=1e-9)
    assert r.slip == pytest.approx(exact.incline_creep_speed(G, th, GAMMA_T), rel=1e-9)
    lead, _rim = hx.incline_creep_lead(G, th, GAMMA_T)
    assert r.speed - rolling * DURATION == pytest.approx(lead, rel=1e-6)


# -- static friction: a disc squeezed between two walls, pulled by gravity ---------------------

#: Each wall overlaps disc 0 by 1e-4 cm (2μN = 800 dyn against its weight m g = 77 dyn: it
#: holds) and disc 1 by 5e-6 cm (2μN = 40 dyn: it slides).
OVERLAPS = (1e-4, 5e-6)
SQUEEZE_DT = 2e-6


def test_static_friction_holds_a_squeezed_disc_and_coulomb_lets_it_slide():
    """hooke_history. Disc 0 sticks: it sinks as the damped oscillator m ÿ = −m g − 2k_t y −
    2mγ_T ẏ to y_s = −m g/(2k_t) (1.7e-5 cm) and stays there; |y| never exceeds
    y_s (1 + e^{−πγ_T/ω_d}) ≤ m g/k_t. Tolerance 1e-3 y_s on the whole trajectory: Gear with
    the trapezoidal spring is second order in ω_t Δt, (ω_t Δt)² = 2.3e-4 here (measured
    1.2e-4 y_s at 2 µs, 4.7e-4 at 4 µs). Disc 1 slides at a = g − 2μN/m once its springs reach
    the cap (constant forces: 1e-9). By symmetry neither turns."""
    r = squeeze({"model": "hooke_history", "gamma_t": GAMMA_T}, OVERLAPS, dt=SQUEEZE_DT,
                samples=500)
    m, n = r.mass, r.normal
    assert m[0] * G < 2 * MU * n[0] and m[1] * G > 2 * MU * n[1]
    # The premise of the exact response: no spring ever reaches the cap μN.
    assert hx.squeeze_peak_force(m[0], G, KT, GAMMA_T) < MU * n[0]
    y_s = hx.squeeze_static_displacement(m[0], G, KT)
    y, _v = hx.squeeze_response(r.t, m[0], G, KT, GAMMA_T)
    assert np.abs(r.y[:, 0] - y).max() < 1e-3 * y_s
    bound = hx.squeeze_overshoot_bound(m[0], G, KT, GAMMA_T)
    assert bound <= m[0] * G / KT
    assert np.abs(r.y[:, 0]).max() < bound * (1 + 1e-3)
    assert r.y[-1, 0] == pytest.approx(-y_s, rel=1e-3) and abs(r.v[-1, 0]) < 1e-9
    late = r.t >= 0.25 * r.t[-1]
    a = -np.polyfit(r.t[late], r.v[late, 1], 1)[0]
    assert a == pytest.approx(hx.squeeze_sliding_acceleration(m[1], G, MU, n[1]), rel=1e-9)
    assert np.abs(r.omega).max() < 1e-12


def test_the_papers_law_creeps_where_the_spring_holds():
    """haff_werner, the same two discs: disc 0 cannot stand, it creeps at m g/(2 m γ_T) =
    0.1635 cm/s; disc 1 slides as under Coulomb. Both steady after a transient at rate 2γ_T
    (e⁻⁶⁰ by the end): 1e-9."""
    r = squeeze({"model": "haff_werner", "gamma_t": GAMMA_T}, OVERLAPS, dt=SQUEEZE_DT)
    assert -r.v[-1, 0] == pytest.approx(hx.squeeze_creep_speed(G, GAMMA_T), rel=1e-9)
    late = r.t >= 0.25 * r.t[-1]
    a = -np.polyfit(r.t[late], r.v[late, 1], 1)[0]
    assert a == pytest.approx(hx.squeeze_sliding_acceleration(r.mass[1], G, MU, r.normal[1]),
                              rel=1e-9)


def test_a_wall_keeps_its_spring_without_the_crossing_correction():
    r = squeeze({"model": "hooke_history", "gamma_t": GAMMA_T}, OVERLAPS[:1], dt=SQUEEZE_DT,
                integrator={"crossing_correction": False})
    assert abs(r.v[-1, 0]) < 1e-9


# -- oblique impacts ---------------------------------------------------------------------------

#: The oblique impacts: discs of R = 0.08 cm at g_n = 1 cm/s, k_t = 2/7 Y, γ_T = γ_N/2 = 400 /s,
#: μ = 0.5, the normal force clamped (F_N ≥ 0: Walton's sliding limit assumes it).
OBLIQUE = {"model": "hooke_history", "gamma_t": 400.0}
#: g_t/g_n: sticking; sticking, then sliding at the end; sliding from touch and sticking again
#: within a step (above μγ_N/γ_T = 1); sliding most of the contact; sliding throughout.
RATIOS = (0.01, 0.5, 1.3, 2.0, 50.0)
PHASES = (0.125, 0.375, 0.625, 0.875)  # where in a step the contact starts
OBLIQUE_DT = 2.5e-6  # s: 98 steps per contact on the wall, 69 for the pair
RADIUS = 0.08


@functools.cache
def _oblique() -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """(engine ε_t (K, P), reference ε_t (K,), engine e_n (K, P), reference e_n (K,)) of the
    K = 2 × len(RATIOS) impacts (wall, then pair), P touch phases."""
    kinds = [(k, r) for k in ("wall", "pair") for r in RATIOS]
    items = [Impact(k, RADIUS, RADIUS if k == "pair" else 0.0, 1.0, r, p)
             for k, r in kinds for p in PHASES]
    rs = history_impacts(items, OBLIQUE_DT, OBLIQUE, clamp=True)
    law = law_of(OBLIQUE, clamp=True)
    ref = reference_history_impacts(np.array([k == "wall" for k, _ in kinds]), RADIUS, RADIUS,
                                    1.0, np.array([r for _, r in kinds]), law,
                                    steps_per_contact=REF_STEPS)
    shape = (len(kinds), len(PHASES))
    et = np.array([r.restitution_t for r in rs]).reshape(shape)
    en = np.array([r.restitution_n for r in rs]).reshape(shape)
    return et, ref.restitution_t, en, ref.restitution_n


def _half_omega_t_dt() -> np.ndarray:
    """½ ω_t Δt (K,) of the oblique impacts, ω_t² = 3 k_t/m_eff (k = 3 for both geometries)."""
    m = 2.5 * math.pi * RADIUS**2
    meff = np.array([m] * len(RATIOS) + [m / 2] * len(RATIOS))
    return 0.5 * np.sqrt(3 * KT / meff) * OBLIQUE_DT


def test_reference_reproduces_walton_sticking_and_sliding():
    """The reference against the closed forms on the wall (where the normal does not turn),
    clamped: g_t/g_n = 50 slides throughout, ε_t = 1 − (1 + e_n) μ k g_n/g_t, to 1e-9; at
    g_t/g_n = 1e-3 the contact sticks but for the sliver before release where the cap μF_N
    falls below the spring: the tangential oscillator's ε_t holds to 3e-5 (the sliver's share
    is 0.0086 g_t/g_n, measured from 1e-4 to 0.1)."""
    law = law_of(OBLIQUE, clamp=True)
    ref = reference_history_impacts(np.array([True, True]), RADIUS, 1.0, 0.01,
                                    np.array([50 * 0.01, 1e-3 * 0.01]), law,
                                    steps_per_contact=REF_STEPS)
    m = 2.5 * math.pi * RADIUS**2
    head = HeadOn(law.stiffness, law.gamma_n, m, 0.01)
    slide = hx.walton_sliding_restitution(MU, head.restitution(True), 0.01, 0.5)
    stick = hx.sticking_restitution(KT, law.gamma_t, m, head.contact_time(True))
    assert ref.restitution_t[0] == pytest.approx(slide, abs=1e-9)
    assert ref.restitution_t[1] == pytest.approx(stick, abs=3e-5)


def test_oblique_impacts_follow_the_reference():
    """Engine against the reference over g_t/g_n = 0.01…50, pair and wall, four touch phases.
    The error is first order: the spring's force −k_t ξ_t(t_c) ≠ 0 at release (and the
    switches between sticking and sliding) falls between two steps and is sampled whole or
    not at all. With |ξ_t| ≤ g_t/ω_t that misplaces at most k_t (g_t/ω_t) Δt/2 of impulse,
    i.e. |Δε_t| ≤ ½ ω_t Δt (0.015 wall, 0.021 pair; measured ≤ 2.8e-3)."""
    et, ref, _en, _ref_n = _oblique()
    err = np.abs(et - ref[:, None])
    assert np.all(err.max(axis=1) < _half_omega_t_dt()), err.max(axis=1)


def test_oblique_impacts_have_no_bias_from_the_spring_integration():
    """The release error changes sign with the touch phase; averaged over four phases it
    cancels. Two ways of integrating the spring bias it instead, by ~½ ω_t Δt: as a right
    Riemann sum of g_t Δt (Gear's end-of-step velocity), it leads by ½ g_t Δt, an artificial
    dashpot k_t Δt/(2 m_eff) in every sticking contact; and a contact that slides from touch
    (g_t/g_n = 1.3) sticks again at once, which a spring rescaled onto the cap only at the
    step's end does a step late (−4.6e-3 at this dt). The mean must stay below a tenth of
    ½ ω_t Δt (measured ≤ 4.8e-4 against 1.5e-3)."""
    et, ref, _en, _ref_n = _oblique()
    bias = np.abs((et - ref[:, None]).mean(axis=1))
    assert np.all(bias < 0.1 * _half_omega_t_dt()), bias


def test_oblique_impacts_keep_the_normal_restitution():
    """hooke_history's normal force is the paper's, with its crossing correction: e_n to 1e-4
    as in test_contact_physics (measured 6e-5, the reference's own step included)."""
    _et, _ref, en, ref_n = _oblique()
    assert np.abs(en - ref_n[:, None]).max() < 1e-4


# -- Hertz ----------------------------------------------------------------------------------

#: hertz_history: k_n in g/(cm s²), γ_N in 1/(cm s) (its dashpot is scaled by √(ξ R_eff) like
#: the spring), frictionless: m ẍ = −√(R_eff x)(k_n x + m_eff γ_N ẋ).
HERTZ = {"model": "hertz_history", "stiffness": 2e9, "gamma_n": 5e5, "mu": 0.0}
HERTZ_DT = 2.5e-6  # s: 51 steps in the shortest contact


def test_hertz_reference_has_the_elastic_contact_time():
    """Without damping the Hertz contact lasts 2 (2/5) B(2/5, 1/2) ξ_max/v₀ and gives e_n = 1;
    the reference reproduces t_c to 1e-9 and e_n to 1e-8 (measured 3e-12 and 1.4e-9 at 1000
    steps: RK4 loses order on the force's ξ^{3/2} at touch and release)."""
    law = law_of({**HERTZ, "gamma_n": 0.0}, clamp=False)
    m = 2.5 * math.pi * 0.05**2
    ref = reference_history_impacts(np.array([True, False]), 0.05, 0.05, 10.0, 0.0, law,
                                    steps_per_contact=1000)
    tc = [hx.hertz_contact_time(law.stiffness, m, 0.05, 10.0),
          hx.hertz_contact_time(law.stiffness, m / 2, 0.025, 10.0)]
    np.testing.assert_allclose(ref.contact_time, tc, rtol=1e-9)
    np.testing.assert_allclose(ref.restitution_n, 1.0, rtol=1e-8)


def test_hertz_head_on_against_the_exact_solution():
    """Pairs and wall impacts of the paper's radii at 10 cm/s, four touch phases, against the
    numerically exact solution. The force rises from zero without a jump (no crossing
    correction), but its dashpot part grows as √t after touch and falls as √(t_c − t) before
    release, so sampling it costs an impulse error of order Δt^{3/2}: S^{−3/2} = 3e-3 of the
    impulse at S = 51 steps per contact is the tolerance on e_n (measured 2.1e-4); t_c, read
    off the smooth overlap, to 1e-3 (measured 5e-5)."""
    geo = (("pair", 0.05, 0.05), ("pair", 0.05, 0.11), ("wall", 0.05, 0.0), ("wall", 0.11, 0.0))
    items = [Impact(k, a, b, 10.0, 0.0, p) for k, a, b in geo for p in PHASES]
    rs = history_impacts(items, HERTZ_DT, HERTZ, clamp=False)
    law = law_of(HERTZ, clamp=False)
    ref = reference_history_impacts(np.array([k == "wall" for k, _, _ in geo]),
                                    [a for _, a, _ in geo], [b or 1.0 for *_, b in geo],
                                    10.0, 0.0, law, steps_per_contact=REF_STEPS)
    shape = (len(geo), len(PHASES))
    en = np.array([r.restitution_n for r in rs]).reshape(shape)
    tc = np.array([r.contact_time for r in rs]).reshape(shape)
    assert np.all(ref.restitution_n < 0.95)  # the dashpot acts
    assert np.abs(en / ref.restitution_n[:, None] - 1).max() < 3e-3
    assert np.abs(tc / ref.contact_time[:, None] - 1).max() < 1e-3
