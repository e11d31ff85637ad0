"""Closed-form results for the paper's contact law (docs/model.md, "The pair law"): the head-on
impact, the sticking and sliding limits of an oblique impact, a disc on an incline. cgs units:
g, cm, s; stiffness in g/s², damping rates in 1/s, angles in rad."""

from __future__ import annotations

import math
from dataclasses import dataclass


@dataclass(frozen=True)
class HeadOn:
    """Head-on collision of a linear spring–dashpot pair with effective mass ``meff``."""

    stiffness: float  # Y, g/s²
    gamma_n: float  # γ_N, 1/s
    meff: float  # g
    v0: float  # approach speed, cm/s

    @property
    def omega0(self) -> float:
        """Undamped angular frequency √(Y/m_eff), rad/s."""
        return math.sqrt(self.stiffness / self.meff)

    @property
    def beta(self) -> float:
        return 0.5 * self.gamma_n

    @property
    def omega(self) -> float:
        """Damped angular frequency √(ω₀² − β²), rad/s."""
        return math.sqrt(self.omega0**2 - self.beta**2)

    def contact_time(self, clamped: bool = False) -> float:
        """Duration of the contact (s): until the overlap, or with ``clamped`` the force,
        returns to zero."""
        w, b = self.omega, self.beta
        if not clamped:
            return math.pi / w
        # With F_N ≥ 0 the contact ends when the force (not the overlap) reaches zero.
        return (math.pi - math.atan2(2 * b * w, w * w - b * b)) / w

    def restitution(self, clamped: bool = False) -> float:
        """Normal coefficient of restitution e_n = exp(−β t_c)."""
        return math.exp(-self.beta * self.contact_time(clamped))

    @property
    def max_overlap(self) -> float:
        """Largest overlap ξ_max (cm)."""
        w, b = self.omega, self.beta
        return self.v0 / self.omega0 * math.exp(-(b / w) * math.atan(w / b)) if b > 0 else \
            self.v0 / self.omega0


def sliding_spin_change_wall(mu: float, e_n: float, g_n: float, radius: float) -> float:
    """|Δω| (rad/s) of a uniform disc of ``radius`` (cm) sliding throughout an impact on a flat
    wall at normal speed ``g_n`` (cm/s)."""
    return 2.0 * mu * (1.0 + e_n) * g_n / radius


def sliding_tangential_restitution(mu: float, e_n: float, g_n: float, g_t: float,
                                   k: float = 3.0) -> float:
    """ε_t = 1 − k μ (1 + e_n) g_n / g_t for contacts that slide throughout (k = 3 for discs);
    ``g_n``, ``g_t`` in cm/s (``g_t`` may be an array)."""
    return 1.0 - k * mu * (1.0 + e_n) * g_n / g_t


def sticking_tangential_restitution(gamma_t: float, t_c: float, k: float = 3.0) -> float:
    """ε_t = exp(−k γ_T t_c) for contacts that never slide (γ_T in 1/s, t_c in s)."""
    return math.exp(-k * gamma_t * t_c)


def incline_rolling_acceleration(g: float, theta: float) -> float:
    """Centre acceleration (cm/s²) of a uniform disc rolling down an incline (tan θ < 3μ)."""
    return 2.0 / 3.0 * g * math.sin(theta)


def incline_creep_speed(g: float, theta: float, gamma_t: float) -> float:
    """Steady slip speed (cm/s) of the rolling disc's contact: g sin θ / (3 γ_T)."""
    return g * math.sin(theta) / (3.0 * gamma_t)


def incline_sliding(g: float, theta: float, mu: float, radius: float) -> tuple[float, float]:
    """(dv/dt in cm/s², dω/dt in rad/s²) of a uniform disc of ``radius`` (cm) sliding down an
    incline (tan θ > 3μ)."""
    return g * (math.sin(theta) - mu * math.cos(theta)), 2.0 * mu * g * math.cos(theta) / radius
