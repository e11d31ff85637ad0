"""Independent high-resolution reference for impacts: classical RK4 in numpy (no Taichi).

The engine integrates the contact law with Gear or Verlet at a few tens of steps per contact; this
module integrates the *same* law (notes §1) for one contact at a time with RK4 at thousands of
steps per contact, starting exactly at first touch and locating the end of the contact by
bisection, so that neither the force jump at touch nor the one at release costs accuracy. It is
the "converged reference" of ``tmill accuracy`` for the oblique impact, where no closed form
exists between the sticking and the sliding limits (notes §3).

Geometry (the same as :func:`tmill.validation.cases.impacts`): disc a approaches disc b from the
left, and we integrate the relative vector d = r_a − r_b, so the normal n = d/|d| is −x̂ at touch;
a disc on the wall y = 0 has n = +ŷ. cgs units; shapes (K,) for K impacts integrated together.
"""

from __future__ import annotations

from dataclasses import dataclass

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


def _law(xi, vn, gt, meff, stiffness, gamma_n, gamma_t, mu, clamp):
    fn = stiffness * xi - meff * gamma_n * vn
    if clamp:
        fn = np.maximum(fn, 0.0)
    cap = mu * np.abs(fn)
    ft = np.clip(-meff * gamma_t * gt, -cap, cap)
    return fn, ft


def reference_impacts(
    wall: np.ndarray,
    r_a: np.ndarray,
    r_b: np.ndarray,
    g_n: np.ndarray,
    g_t: np.ndarray,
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

    ``wall`` (K,) bool: disc a on the flat wall (r_b ignored) or two discs a, b. ``g_n`` (K,) cm/s
    approach speed at touch, ``g_t`` (K,) cm/s tangential surface speed at touch (same sign
    convention as the engine: friction drives it towards 0). The step is t_c/steps_per_contact of
    each impact's head-on contact time. Returns per-impact outcomes (see :class:`ReferenceResult`).
    """
    wall = np.asarray(wall, dtype=bool)
    k = wall.shape[0]
    r_a = np.asarray(r_a, dtype=np.float64) * np.ones(k)
    r_b = np.where(wall, 1.0, np.asarray(r_b, dtype=np.float64) * np.ones(k))
    g_n = np.asarray(g_n, dtype=np.float64) * np.ones(k)
    g_t = np.asarray(g_t, dtype=np.float64) * np.ones(k)
    m_a = density * np.pi * r_a**2
    m_b = density * np.pi * r_b**2
    i_a = 0.5 * m_a * r_a**2
    i_b = 0.5 * m_b * r_b**2
    meff = np.where(wall, m_a, m_a * m_b / (m_a + m_b))
    w0 = np.sqrt(stiffness / meff)
    beta = 0.5 * gamma_n
    tc = np.pi / np.sqrt(w0**2 - beta**2)
    h = tc / steps_per_contact
    rsum = np.where(wall, r_a, r_a + r_b)

    # State per impact: d (2) relative position of a (to b, or to the wall's foot point),
    # w (2) relative velocity, spins of a and b. At touch: pair d = (−rsum, 0), n = −x̂,
    # t = (0, −1); the relative velocity of approach is +g_n x̂ and (v_a − v_b)·t = g_t, so
    # w = (g_n, −g_t). Wall: d = (0, R), n = +ŷ, t = (−1, 0): w = (−g_t, −g_n).
    d = np.where(wall[:, None], np.stack([np.zeros(k), r_a], 1), np.stack([-rsum, np.zeros(k)], 1))
    w = np.where(wall[:, None], np.stack([-g_t, -g_n], 1), np.stack([g_n, -g_t], 1))
    state = np.concatenate([d, w, np.zeros((k, 2))], axis=1)  # (K, 6)

    def normal(s):
        dd = s[:, 0:2]
        dist = np.hypot(dd[:, 0], dd[:, 1])
        n_pair = dd / dist[:, None]
        n = np.where(wall[:, None], np.array([[0.0, 1.0]]), n_pair)
        xi = np.where(wall, r_a - dd[:, 1], rsum - dist)
        return n, xi

    def spin_speed(s):
        """R_a ω_a + R_b ω_b: the spins' share of the tangential surface speed (cm/s)."""
        return r_a * s[:, 4] + np.where(wall, 0.0, r_b * s[:, 5])

    def rhs(s):
        n, xi = normal(s)
        t = np.stack([-n[:, 1], n[:, 0]], 1)
        ww = s[:, 2:4]
        vn = np.sum(ww * n, axis=1)
        gt = np.sum(ww * t, axis=1) - spin_speed(s)
        fn, ft = _law(xi, vn, gt, meff, stiffness, gamma_n, gamma_t, mu, clamp)
        f = fn[:, None] * n + ft[:, None] * t
        out = np.empty_like(s)
        out[:, 0:2] = ww
        out[:, 2:4] = f / meff[:, None]
        out[:, 4] = -r_a * ft / i_a
        out[:, 5] = np.where(wall, 0.0, -r_b * ft / i_b)
        return out

    def signal(s):
        """Positive while in contact: the overlap, or the normal force when it is clamped."""
        n, xi = normal(s)
        if not clamp:
            return xi
        vn = np.sum(s[:, 2:4] * n, axis=1)
        return stiffness * xi - meff * gamma_n * vn

    def rk4(s, hh):
        k1 = rhs(s)
        k2 = rhs(s + 0.5 * hh[:, None] * k1)
        k3 = rhs(s + 0.5 * hh[:, None] * k2)
        k4 = rhs(s + hh[:, None] * k3)
        return s + hh[:, None] / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)

    def regime(s):
        """(sign of F_N, sliding?) per impact: the law has kinks where either changes."""
        n, xi = normal(s)
        t = np.stack([-n[:, 1], n[:, 0]], 1)
        ww = s[:, 2:4]
        vn = np.sum(ww * n, axis=1)
        gt = np.sum(ww * t, axis=1) - spin_speed(s)
        fn = stiffness * xi - meff * gamma_n * vn
        sliding = meff * gamma_t * np.abs(gt) > mu * np.abs(fn)
        return (fn > 0.0).astype(np.int8) * 2 + sliding.astype(np.int8)

    def step(s, hh):
        """One RK4 step, redone with ``SUB`` sub-steps where the law switches inside it: near
        F_N = 0 the Coulomb cap vanishes and a contact slides for a sliver of time that a plain
        step can jump over (the reference would then wobble by ~1e-5 in ε_t)."""
        new = rk4(s, hh)
        kink = (regime(new) != regime(s)) & (hh > 0.0)
        if kink.any():
            fine = s.copy()
            sub = np.where(kink, hh / SUB, 0.0)
            for _ in range(SUB):
                fine = rk4(fine, sub)
            new = np.where(kink[:, None], fine, new)
        return new

    done = np.zeros(k, dtype=bool)
    t_end = np.full(k, np.nan)
    final = state.copy()
    xi_max = np.zeros(k)
    t = np.zeros(k)
    n_steps = np.zeros(k, dtype=np.int64)
    limit = 10 * steps_per_contact
    for _ in range(limit):
        live = ~done
        if not live.any():
            break
        new = step(state, np.where(live, h, 0.0))
        sig = signal(new)
        _n, xi_new = normal(new)
        xi_max = np.where(live, np.maximum(xi_max, xi_new), xi_max)
        ended = live & (sig <= 0.0)
        if ended.any():
            # Bisection on the length of the last step: the contact ends inside it.
            lo = np.zeros(k)
            hi = h.copy()
            for _b in range(60):
                mid = 0.5 * (lo + hi)
                s_mid = rk4(state, np.where(ended, mid, 0.0))
                pos = signal(s_mid) > 0.0
                lo = np.where(ended & pos, mid, lo)
                hi = np.where(ended & ~pos, mid, hi)
            s_end = rk4(state, np.where(ended, hi, 0.0))
            final[ended] = s_end[ended]
            t_end[ended] = t[ended] + hi[ended]
            done |= ended
        state = np.where(live[:, None] & ~ended[:, None], new, state)
        t = np.where(live & ~ended, t + h, t)
        n_steps += live
    # The maximal overlap needs no refinement at thousands of steps per contact.
    n, _xi = normal(final)
    tvec = np.stack([-n[:, 1], n[:, 0]], 1)
    ww = final[:, 2:4]
    # e_n: the separating normal speed over the approach speed; vn > 0 when separating.
    en = np.sum(ww * n, axis=1) / g_n
    gt_after = np.sum(ww * tvec, axis=1) - spin_speed(final)
    with np.errstate(invalid="ignore", divide="ignore"):
        et = np.where(g_t != 0.0, gt_after / g_t, np.nan)
    return ReferenceResult(en, et, t_end, xi_max, final[:, 4], n_steps)
