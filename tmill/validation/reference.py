"""Independent high-resolution reference for impacts: classical RK4 in numpy (no Taichi).

The engine integrates the contact law with Gear or Verlet at a few tens of steps per contact; this
module integrates the *same* law (docs/model.md) for one contact at a time with RK4 at thousands of
steps per contact, starting exactly at first touch and locating the end of the contact by
bisection, so that neither the force jump at touch nor the one at release costs accuracy. It is
the "converged reference" of ``tmill accuracy`` for the oblique impact, where no closed form
exists between the sticking and the sliding limits.

Geometry (the same as :func:`tmill.validation.cases.impacts`): disc a approaches disc b from the
left, and we integrate the relative vector d = r_a − r_b, so the normal n = d/|d| is −x̂ at touch;
a disc on the wall y = 0 has n = +ŷ. cgs units; shapes (K,) for K impacts integrated together.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np


@dataclass
class ReferenceResult:
    """Outcome of K impacts, each (K,): ``restitution_n`` e_n, ``restitution_t`` ε_t = g_t'/g_t
    (NaN where g_t = 0), ``contact_time`` (s), ``max_overlap`` (cm), ``spin_change`` Δω of disc a
    (rad/s), ``steps`` RK4 steps used per impact."""

    restitution_n: np.ndarray
    restitution_t: np.ndarray
    contact_time: np.ndarray
    max_overlap: np.ndarray
    spin_change: np.ndarray
    steps: np.ndarray


#: Sub-steps of an RK4 step inside which the friction law switches regime.
SUB = 256


def _law(xi: np.ndarray, vn: np.ndarray, gt: np.ndarray, meff: np.ndarray, stiffness: float,
         gamma_n: float, gamma_t: float, mu: float, clamp: bool) -> tuple[np.ndarray, np.ndarray]:
    """F_N and F_T (K,) in dyn for overlaps ξ (cm), normal and tangential speeds (cm/s)."""
    fn = stiffness * xi - meff * gamma_n * vn
    if clamp:
        fn = np.maximum(fn, 0.0)
    cap = mu * np.abs(fn)
    ft = np.clip(-meff * gamma_t * gt, -cap, cap)
    return fn, ft


@dataclass(frozen=True)
class _Discs:
    """K impacts integrated together: per impact (K,) the wall flag, radii (cm; r_b = 1 on a
    wall), the sum of radii at touch, m_eff (g), moments of inertia (g cm²), and the law.

    The state ``s`` (K, 6) is d = r_a − r_b (cm, 2), its rate w (cm/s, 2) and the spins of a and
    b (rad/s)."""

    wall: np.ndarray
    r_a: np.ndarray
    r_b: np.ndarray
    rsum: np.ndarray
    meff: np.ndarray
    i_a: np.ndarray
    i_b: np.ndarray
    stiffness: float
    gamma_n: float
    gamma_t: float
    mu: float
    clamp: bool

    def normal(self, s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The unit normal n (K, 2) from b (or the wall) to a, and the overlap ξ (K,) in cm."""
        dd = s[:, 0:2]
        dist = np.hypot(dd[:, 0], dd[:, 1])
        n_pair = dd / dist[:, None]
        n = np.where(self.wall[:, None], np.array([[0.0, 1.0]]), n_pair)
        xi = np.where(self.wall, self.r_a - dd[:, 1], self.rsum - dist)
        return n, xi

    def spin_speed(self, s: np.ndarray) -> np.ndarray:
        """R_a ω_a + R_b ω_b: the spins' share of the tangential surface speed (cm/s)."""
        return self.r_a * s[:, 4] + np.where(self.wall, 0.0, self.r_b * s[:, 5])

    def speeds(self, s: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray,
                                                 np.ndarray]:
        """n, t (K, 2), ξ, v_n and g_t (K,) of state ``s``."""
        n, xi = self.normal(s)
        t = np.stack([-n[:, 1], n[:, 0]], 1)
        ww = s[:, 2:4]
        vn = np.sum(ww * n, axis=1)
        gt = np.sum(ww * t, axis=1) - self.spin_speed(s)
        return n, t, xi, vn, gt

    def rhs(self, s: np.ndarray) -> np.ndarray:
        """ds/dt (K, 6)."""
        n, t, xi, vn, gt = self.speeds(s)
        fn, ft = _law(xi, vn, gt, self.meff, self.stiffness, self.gamma_n, self.gamma_t,
                      self.mu, self.clamp)
        f = fn[:, None] * n + ft[:, None] * t
        out = np.empty_like(s)
        out[:, 0:2] = s[:, 2:4]
        out[:, 2:4] = f / self.meff[:, None]
        out[:, 4] = -self.r_a * ft / self.i_a
        out[:, 5] = np.where(self.wall, 0.0, -self.r_b * ft / self.i_b)
        return out

    def signal(self, s: np.ndarray) -> np.ndarray:
        """Positive while in contact: the overlap, or the normal force when it is clamped."""
        n, xi = self.normal(s)
        if not self.clamp:
            return xi
        vn = np.sum(s[:, 2:4] * n, axis=1)
        return self.stiffness * xi - self.meff * self.gamma_n * vn

    def rk4(self, s: np.ndarray, hh: np.ndarray) -> np.ndarray:
        """One classical RK4 step of length ``hh`` (K,) s per impact (0: stays)."""
        k1 = self.rhs(s)
        k2 = self.rhs(s + 0.5 * hh[:, None] * k1)
        k3 = self.rhs(s + 0.5 * hh[:, None] * k2)
        k4 = self.rhs(s + hh[:, None] * k3)
        return s + hh[:, None] / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)

    def regime(self, s: np.ndarray) -> np.ndarray:
        """(sign of F_N, sliding?) per impact: the law has kinks where either changes."""
        _n, _t, xi, vn, gt = self.speeds(s)
        fn = self.stiffness * xi - self.meff * self.gamma_n * vn
        sliding = self.meff * self.gamma_t * np.abs(gt) > self.mu * np.abs(fn)
        return (fn > 0.0).astype(np.int8) * 2 + sliding.astype(np.int8)

    def step(self, s: np.ndarray, hh: np.ndarray) -> np.ndarray:
        """One RK4 step, redone with ``SUB`` sub-steps where the law switches inside it: near
        F_N = 0 the Coulomb cap vanishes and a contact slides for a sliver of time that a plain
        step can jump over."""
        new = self.rk4(s, hh)
        kink = (self.regime(new) != self.regime(s)) & (hh > 0.0)
        if kink.any():
            fine = s.copy()
            sub = np.where(kink, hh / SUB, 0.0)
            for _ in range(SUB):
                fine = self.rk4(fine, sub)
            new = np.where(kink[:, None], fine, new)
        return new

    def end_of_contact(self, s: np.ndarray, h: np.ndarray,
                       ended: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Where the contacts flagged ``ended`` end inside a step of length ``h`` (K,) from
        ``s``: bisection on the step's length. Returns the state there and that length (s)."""
        lo = np.zeros(len(h))
        hi = h.copy()
        for _b in range(60):
            mid = 0.5 * (lo + hi)
            s_mid = self.rk4(s, np.where(ended, mid, 0.0))
            pos = self.signal(s_mid) > 0.0
            lo = np.where(ended & pos, mid, lo)
            hi = np.where(ended & ~pos, mid, hi)
        return self.rk4(s, np.where(ended, hi, 0.0)), hi


def _integrate(discs: _Discs, state: np.ndarray, h: np.ndarray,
               limit: int) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Step every impact with its ``h`` (K,) s until its contact ends (at most ``limit``
    steps). Returns the states at release (K, 6), the contact times (s, NaN if never ended),
    the largest overlaps (cm) and the steps taken (K,)."""
    k = state.shape[0]
    done = np.zeros(k, dtype=bool)
    t_end = np.full(k, np.nan)
    final = state.copy()
    xi_max = np.zeros(k)
    t = np.zeros(k)
    n_steps = np.zeros(k, dtype=np.int64)
    for _ in range(limit):
        live = ~done
        if not live.any():
            break
        new = discs.step(state, np.where(live, h, 0.0))
        sig = discs.signal(new)
        _n, xi_new = discs.normal(new)
        # The maximal overlap needs no refinement at thousands of steps per contact.
        xi_max = np.where(live, np.maximum(xi_max, xi_new), xi_max)
        ended = live & (sig <= 0.0)
        if ended.any():
            s_end, hi = discs.end_of_contact(state, h, ended)
            final[ended] = s_end[ended]
            t_end[ended] = t[ended] + hi[ended]
            done |= ended
        state = np.where(live[:, None] & ~ended[:, None], new, state)
        t = np.where(live & ~ended, t + h, t)
        n_steps += live
    return final, t_end, xi_max, n_steps


def _touch_state(wall: np.ndarray, r_a: np.ndarray, rsum: np.ndarray, g_n: np.ndarray,
                 g_t: np.ndarray) -> np.ndarray:
    """The state (K, 6) at first touch.

    Pair: d = (−rsum, 0), n = −x̂, t = (0, −1); the relative velocity of approach is +g_n x̂
    and (v_a − v_b)·t = g_t, so w = (g_n, −g_t). Wall: d = (0, R), n = +ŷ, t = (−1, 0):
    w = (−g_t, −g_n). Spins start at 0."""
    k = wall.shape[0]
    d = np.where(wall[:, None], np.stack([np.zeros(k), r_a], 1), np.stack([-rsum, np.zeros(k)], 1))
    w = np.where(wall[:, None], np.stack([-g_t, -g_n], 1), np.stack([g_n, -g_t], 1))
    return np.concatenate([d, w, np.zeros((k, 2))], axis=1)


def impact_arrays(wall: Any, r_a: Any, r_b: Any, g_n: Any, g_t: Any, density: float) -> tuple:
    """K impacts' inputs as (K,) arrays: (wall, K, r_a, r_b, g_n, g_t, m_a, m_b, m_eff); r_b is
    1 cm for wall impacts (unused there), masses of discs m = ρπR² (g)."""
    wall = np.asarray(wall, dtype=bool)
    k = wall.shape[0]
    r_a = np.asarray(r_a, dtype=np.float64) * np.ones(k)
    r_b = np.where(wall, 1.0, np.asarray(r_b, dtype=np.float64) * np.ones(k))
    g_n = np.asarray(g_n, dtype=np.float64) * np.ones(k)
    g_t = np.asarray(g_t, dtype=np.float64) * np.ones(k)
    m_a = density * np.pi * r_a**2
    m_b = density * np.pi * r_b**2
    meff = np.where(wall, m_a, m_a * m_b / (m_a + m_b))
    return wall, k, r_a, r_b, g_n, g_t, m_a, m_b, meff


def reference_impacts(
    wall: np.ndarray,
    r_a: Any,
    r_b: Any,
    g_n: Any,
    g_t: Any,
    *,
    density: float = 2.5,
    stiffness: float = 8.0e6,
    gamma_n: float = 800.0,
    gamma_t: float = 3000.0,
    mu: float = 0.5,
    clamp: bool = False,
    steps_per_contact: int = 4000,
) -> ReferenceResult:
    """Integrate K impacts of uniform discs (disc masses m = ρπR², I = mR²/2) through contact.

    ``wall`` (K,) bool: disc a on the flat wall (r_b ignored) or two discs a, b. ``r_a``, ``r_b``
    (K,) or scalars, cm; ``g_n`` (K,) cm/s approach speed at touch, ``g_t`` (K,) cm/s tangential
    surface speed at touch (same sign convention as the engine: friction drives it towards 0).
    ``density`` ρ in m = ρπR², ``stiffness`` g/s², ``gamma_n``, ``gamma_t`` 1/s. The step is
    t_c/steps_per_contact of each impact's head-on contact time. Returns per-impact outcomes
    (see :class:`ReferenceResult`).
    """
    wall, k, r_a, r_b, g_n, g_t, m_a, m_b, meff = impact_arrays(wall, r_a, r_b, g_n, g_t,
                                                                density)
    w0 = np.sqrt(stiffness / meff)
    beta = 0.5 * gamma_n
    tc = np.pi / np.sqrt(w0**2 - beta**2)
    rsum = np.where(wall, r_a, r_a + r_b)
    discs = _Discs(wall, r_a, r_b, rsum, meff, 0.5 * m_a * r_a**2, 0.5 * m_b * r_b**2,
                   stiffness, gamma_n, gamma_t, mu, clamp)
    final, t_end, xi_max, n_steps = _integrate(discs, _touch_state(wall, r_a, rsum, g_n, g_t),
                                               tc / steps_per_contact, 10 * steps_per_contact)
    n, _t, _xi, vn, gt_after = discs.speeds(final)
    # e_n: the separating normal speed over the approach speed; vn > 0 when separating.
    en = vn / g_n
    with np.errstate(invalid="ignore", divide="ignore"):
        et = np.where(g_t != 0.0, gt_after / g_t, np.nan)
    return ReferenceResult(en, et, t_end, xi_max, final[:, 4], n_steps)
