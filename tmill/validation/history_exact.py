"""Closed-form results for the history laws (hooke_history, hertz_history; docs/model.md) and
for the paper's law where a history law is compared with it: the tangential oscillator of a
sticking impact and Walton's sliding limit, the elastic Hertz contact time, a disc squeezed
between two walls, a disc rolling down an incline. cgs units: g, cm, s; stiffnesses g/s² (Hertz
k_n g/(cm s²)), damping rates 1/s, angles rad.
"""

from __future__ import annotations

import cmath
import math

import numpy as np


def roll_factor(meff: float, arms: tuple[tuple[float, float], ...]) -> float:
    """k = 1 + m_eff Σ R²/I: how much faster the contact point's tangential speed changes
    than the centres' under a tangential force, ``arms`` the (R cm, I g cm²) of the bodies
    that turn (k = 3 for a uniform disc on a wall and for two equal discs)."""
    return 1.0 + meff * sum(r * r / i for r, i in arms)


def sticking_restitution(kt: float, gamma_t: float, meff: float, t_c: float,
                         k: float = 3.0) -> float:
    """ε_t of a contact that sticks throughout: the tangential oscillator ξ̈ + kγ_T ξ̇ +
    (k k_t/m_eff) ξ = 0 from ξ = 0, ξ̇ = g_t, read at the end of the contact ``t_c`` (s):
    e^{−βt}(cos ω_d t − (β/ω_d) sin ω_d t), β = kγ_T/2, ω_d² = k k_t/m_eff − β² (overdamped:
    the same with hyperbolic functions)."""
    beta = 0.5 * k * gamma_t
    wd = cmath.sqrt(k * kt / meff - beta * beta)
    if abs(wd) < 1e-12:
        return math.exp(-beta * t_c) * (1.0 - beta * t_c)
    val = cmath.exp(-beta * t_c) * (cmath.cos(wd * t_c) - beta / wd * cmath.sin(wd * t_c))
    return float(val.real)


def walton_sliding_restitution(mu: float, e_n: float, g_n: float, g_t: float,
                               k: float = 3.0) -> float:
    """ε_t = 1 − (1 + e_n) μ k g_n/g_t of a contact that slides throughout (Walton's gross
    sliding): the friction impulse is μ times the normal one, m_eff (1 + e_n) g_n. Exact only
    while F_N ≥ 0 (clamped), since the cap is μ|F_N|."""
    return 1.0 - (1.0 + e_n) * mu * k * g_n / g_t


#: (2/5) B(2/5, 1/2) = ∫₀¹ du/√(1 − u^{5/2}): the elastic Hertz contact time in units of
#: 2 ξ_max/v₀.
HERTZ_TIME_FACTOR = 0.4 * math.gamma(0.4) * math.gamma(0.5) / math.gamma(0.9)


def hertz_max_overlap(stiffness: float, meff: float, reff: float, v0: float) -> float:
    """ξ_max (cm) of an elastic Hertz contact m_eff ẍ = −k_n √R_eff x^{3/2} at approach speed
    ``v0``: ½ m_eff v₀² = (2/5) k_n √R_eff ξ_max^{5/2}."""
    return (1.25 * meff * v0 * v0 / (stiffness * math.sqrt(reff))) ** 0.4


def hertz_contact_time(stiffness: float, meff: float, reff: float, v0: float) -> float:
    """Duration (s) of the elastic (γ_N = 0) Hertz contact: 2 ξ_max/v₀ · (2/5) B(2/5, 1/2) =
    2.943 ξ_max/v₀."""
    return 2.0 * HERTZ_TIME_FACTOR * hertz_max_overlap(stiffness, meff, reff, v0) / v0


# -- a disc squeezed between two vertical walls, gravity along them ---------------------------

def squeeze_static_displacement(mass: float, g: float, kt: float) -> float:
    """Where the two springs hold the disc's weight: |y| = m g/(2 k_t) below its start (cm)."""
    return mass * g / (2.0 * kt)


def squeeze_response(t: np.ndarray, mass: float, g: float, kt: float,
                     gamma_t: float) -> tuple[np.ndarray, np.ndarray]:
    """(y, ẏ) (cm, cm/s) of the disc released at rest while both contacts stick: m ÿ =
    −m g − 2k_t y − 2m γ_T ẏ (each wall's spring sees the displacement, the disc does not
    turn), underdamped or not."""
    y_s = squeeze_static_displacement(mass, g, kt)
    beta = gamma_t
    wd = np.emath.sqrt(2.0 * kt / mass - beta * beta) + 0j
    t = np.asarray(t, dtype=np.float64)
    decay = np.exp(-beta * t)
    if abs(wd) < 1e-12:
        shape, rate = (1.0 + beta * t) * decay, beta * beta * t * decay
    else:
        shape = decay * (np.cos(wd * t) + beta / wd * np.sin(wd * t))
        rate = decay * (wd + beta * beta / wd) * np.sin(wd * t)
    return -y_s * (1.0 - shape.real), -y_s * rate.real


def squeeze_overshoot_bound(mass: float, g: float, kt: float, gamma_t: float) -> float:
    """The largest |y| (cm) of the sticking disc: m g/(2k_t) (1 + e^{−πβ/ω_d}) underdamped,
    m g/(2k_t) overdamped; never more than m g/k_t."""
    y_s = squeeze_static_displacement(mass, g, kt)
    w2 = 2.0 * kt / mass - gamma_t * gamma_t
    return y_s * (1.0 + math.exp(-math.pi * gamma_t / math.sqrt(w2))) if w2 > 0 else y_s


def squeeze_peak_force(mass: float, g: float, kt: float, gamma_t: float) -> float:
    """The largest tangential force one wall needs (dyn) while the disc sticks: max over t of
    |k_t y + m γ_T ẏ|, from :func:`squeeze_response` over ten periods (the disc sticks iff
    this is ≤ μN)."""
    w = math.sqrt(2.0 * kt / mass)
    t = np.linspace(0.0, 20.0 * math.pi / w, 20001)
    y, v = squeeze_response(t, mass, g, kt, gamma_t)
    return float(np.abs(kt * y + mass * gamma_t * v).max())


def squeeze_sliding_acceleration(mass: float, g: float, mu: float, normal: float) -> float:
    """|a| (cm/s²) of the disc sliding down between the walls: g − 2μN/m (> 0 iff m g > 2μN)."""
    return g - 2.0 * mu * normal / mass


def squeeze_creep_speed(g: float, gamma_t: float) -> float:
    """The paper's law (no static part): the disc creeps at m g/(2 m γ_T) = g/(2γ_T) (cm/s)
    while m g < 2μN."""
    return g / (2.0 * gamma_t)


# -- a disc on an incline --------------------------------------------------------------------

def incline_creep_lead(g: float, theta: float, gamma_t: float) -> tuple[float, float]:
    """The paper's law on an incline (tan θ < 3μ), released from rest: the contact creeps at
    g sin θ/(3γ_T); the centre's acceleration is the rolling (2/3) g sin θ all the same once
    the creep is steady (t ≫ 1/(3γ_T)), but the centre runs ahead of a rolling disc by
    g sin θ/(9γ_T) and the rim R ω lags it by 2 g sin θ/(9γ_T). Returns those two (cm/s)."""
    u = g * math.sin(theta)
    return u / (9.0 * gamma_t), 2.0 * u / (9.0 * gamma_t)
