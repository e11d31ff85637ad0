"""The contact law against exact results (notes §2–§4).

Tolerances: each is the acceptance bound of the engine issue; the observed errors at these step
sizes are 10–1000× smaller (see docs/accuracy.md), so the tests fail on a real regression, not on
round-off.
"""

from __future__ import annotations

import math

import pytest

from tmill.validation import cases, exact


@pytest.mark.parametrize("clamp", [False, True])
@pytest.mark.parametrize("radii, v0", [((0.05, 0.05), 10.0), ((0.05, 0.11), 3.0)])
def test_head_on_collision(clamp, radii, v0):
    r = cases.head_on(radii=radii, v0=v0, steps_per_contact=50, clamp=clamp)
    e = r.exact
    # 1e-4 is the acceptance bound; measured ≤ 3e-6 (the crossing correction, docs/model.md).
    assert r.restitution == pytest.approx(e.restitution(clamp), rel=1e-4)
    assert r.contact_time == pytest.approx(e.contact_time(clamp), rel=1e-2)
    assert r.max_overlap == pytest.approx(e.max_overlap, rel=5e-3)
    assert r.momentum_error < 1e-12  # pair forces are equal and opposite: round-off only


@pytest.mark.parametrize("clamp", [False, True])
def test_head_on_restitution_at_arbitrary_step_phases(clamp):
    """dt = t_c/50 exactly puts onset and release at the same phase of a step, where plain
    sampling's errors cancel; the acceptance bound 1e-4 must hold at any phase. The phases below
    are the worst of a 16-phase sweep for plain sampling (1.6e-3 unclamped, 8e-4 clamped); with
    the crossing correction the sweep's maximum is 2.1e-6 (1.6e-6 clamped)."""
    for frac in (0.3, 0.6):
        r = cases.head_on(steps_per_contact=50 + frac, clamp=clamp)
        assert r.restitution == pytest.approx(r.exact.restitution(clamp), rel=1e-4), frac


def test_crossing_correction_is_what_removes_the_phase_error():
    """Plain sampling (the flag off) at the same phase misses the bound by an order of
    magnitude: the test above cannot pass by luck of the phase."""
    r = cases.head_on(steps_per_contact=50.6, contact={},
                      integrator={"crossing_correction": False})
    assert abs(r.restitution / r.exact.restitution() - 1) > 5e-4


def test_head_on_restitution_does_not_depend_on_speed():
    """The linear law: at 0.1 and 50 cm/s e_n is the same exact value and ξ_max the exact one
    of its speed (HeadOn); measured 5.0e-7 and 6.6e-4 at both speeds."""
    m = 2.5 * math.pi * 0.05**2  # two discs of R = 0.05 cm, ρ = 2.5 g/cm³
    for v0 in (0.1, 50.0):
        r = cases.head_on(v0=v0, steps_per_contact=50)
        exact_e = exact.HeadOn(8e6, 800.0, 0.5 * m, v0)
        assert r.restitution == pytest.approx(exact_e.restitution(), rel=1e-5), v0
        assert r.max_overlap == pytest.approx(exact_e.max_overlap, rel=2e-3), v0


def test_verlet_head_on():
    r = cases.head_on(scheme="verlet", steps_per_contact=200.3)
    # Measured 4.4e-6 over phases (1.2e-5 at t_c/50): Verlet's weights are trapezoidal, which the
    # crossing correction assumes; 1e-4 as for Gear.
    assert r.restitution == pytest.approx(r.exact.restitution(), rel=1e-4)
    assert r.momentum_error < 1e-12


def test_disc_on_a_wall_sliding_spin_change():
    """Sliding throughout (g_t/g_n = 20 ≫ μ γ_N/γ_T): Δω = 2μ(1+e_n)g_n/R, clamped F_N."""
    g_n, g_t, radius = 0.01, 0.2, 0.08
    o = cases.oblique(g_n, g_t, wall=True, radius=radius)
    want = exact.sliding_spin_change_wall(0.5, o.restitution_n, g_n, radius)
    assert abs(o.spin_change) == pytest.approx(want, rel=1e-2)
    # Friction reduces the slip, and the spin it gives turns the disc the way it slides.
    assert 0 < o.restitution_t < 1
    assert o.restitution_t == pytest.approx(
        exact.sliding_tangential_restitution(0.5, o.restitution_n, g_n, g_t), rel=1e-2)


def test_disc_disc_oblique_sliding_limit():
    g_n, g_t, radius = 0.01, 0.2, 0.08
    o = cases.oblique(g_n, g_t, wall=False, radius=radius)
    # Each disc: |Δω| = μ(1+e_n) g_n m_eff R / I = μ (1+e_n) g_n / R for two equal discs.
    want = 0.5 * (1 + o.restitution_n) * g_n / radius
    assert abs(o.spin_change) == pytest.approx(want, rel=1e-2)
    assert o.restitution_t == pytest.approx(
        exact.sliding_tangential_restitution(0.5, o.restitution_n, g_n, g_t), rel=1e-2)


def test_oblique_sticking_limit():
    """Small g_t/g_n: never sliding, ε_t = exp(−3 γ_T t_c) (at a small impact speed, notes §3)."""
    o = cases.oblique(0.01, 0.0001, wall=False, radius=0.08, clamp=False)
    import numpy as np

    from tmill.scene import masses

    m, _ = masses(np.array([0.08]), 2.5, "disc")
    tc = exact.HeadOn(8e6, 800.0, 0.5 * float(m[0]), 0.01).contact_time()
    assert o.restitution_t == pytest.approx(exact.sticking_tangential_restitution(3000.0, tc),
                                            rel=1e-2)


def test_disc_on_incline_rolls():
    theta = 20.0  # tan θ = 0.36 < 3μ = 1.5
    r = cases.incline(theta, mu=0.5)
    t = math.radians(theta)
    assert r.acceleration == pytest.approx(exact.incline_rolling_acceleration(981.0, t), rel=5e-3)
    assert r.slip_speed == pytest.approx(exact.incline_creep_speed(981.0, t, 3000.0), rel=5e-3)


def test_disc_on_incline_slides():
    theta = 30.0  # tan θ = 0.58 > 3μ = 0.3
    r = cases.incline(theta, mu=0.1, radius=0.1)
    a, alpha = exact.incline_sliding(981.0, math.radians(theta), 0.1, 0.1)
    assert r.acceleration == pytest.approx(a, rel=5e-3)
    assert r.spin_acceleration == pytest.approx(alpha, rel=5e-3)
