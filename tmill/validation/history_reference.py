"""Independent fine-step reference for impacts under the history laws (hooke_history,
hertz_history; docs/model.md): classical RK4 in numpy, no Taichi.

The law, written here from its definition and not from the engine: per contact a tangential
spring s (cm, along the tangent t) with ds/dt = g_t while the contact sticks, the normal force
F_N = σ (k_n ξ − m_eff γ_N v_n) and the tangential force F_T = −σ (k_t s + m_eff γ_T g_t),
σ = 1 (Hooke) or √(ξ R_eff) (Hertz), and Coulomb's cap |F_T| ≤ μ|F_N|. Where the cap binds the
contact slides: F_T = ∓μ|F_N| and the spring is held on the cap, s = (±μ|F_N|/σ − m_eff γ_T
g_t)/k_t (in 2D the continuum limit of LAMMPS's rescaling: the spring is projected back onto
the cap). In continuous time a spring carried along a turning tangent keeps its length (the
projection LAMMPS applies each step removes only a normal part of O(Δθ²)), so s is a scalar.

The integration: RK4 on (d, ḋ, ω_a, ω_b, s) with F_T clipped to the cap inside the stages and
s projected onto the cap after every step (a first-order splitting, run at thousands of steps
per contact), sub-stepped where the law switches (stick ↔ slide, the sign of F_N); first touch
exactly at t = 0 and release located by bisection, as in :mod:`tmill.validation.reference`,
whose geometry (pair along x, disc on the wall y = 0) and conventions this module shares.
cgs units; arrays (K,) for K impacts integrated together.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from tmill.validation.reference import (
    ReferenceResult,
    _Discs,
    _integrate,
    _touch_state,
    impact_arrays,
)

#: Sub-steps of a step inside which the law switches (or the contact ends), and how many
#: times such a sub-step is refined again.
SUB, DEPTH = 64, 2
#: Relative distance from the cap within which a contact counts as sliding (round-off of the
#: projection is ~10⁻¹⁶).
SLIDE_TOL = 1e-9


@dataclass(frozen=True)
class HistoryLaw:
    """The parameters of a history law: ``stiffness`` k_n (Hooke g/s², Hertz g/(cm s²)),
    ``stiffness_t`` k_t (same units), ``gamma_n``, ``gamma_t`` (1/s), ``mu``; ``hertz`` scales
    both forces by √(ξ R_eff); ``clamp`` keeps F_N ≥ 0 (the contact then ends where F_N
    reaches 0)."""

    stiffness: float
    stiffness_t: float
    gamma_n: float
    gamma_t: float
    mu: float
    hertz: bool = False
    clamp: bool = False

    def scale(self, xi: np.ndarray, reff: np.ndarray) -> np.ndarray:
        """σ: 1, or √(ξ R_eff) for Hertz (cm)."""
        if not self.hertz:
            return np.ones_like(xi)
        return np.sqrt(np.maximum(xi, 0.0) * reff)

    def normal(self, xi: np.ndarray, vn: np.ndarray, meff: np.ndarray,
               sig: np.ndarray) -> np.ndarray:
        """F_N (dyn)."""
        fn = sig * (self.stiffness * xi - meff * self.gamma_n * vn)
        return np.maximum(fn, 0.0) if self.clamp else fn

    def trial(self, s: np.ndarray, gt: np.ndarray, meff: np.ndarray,
              sig: np.ndarray) -> np.ndarray:
        """The untruncated tangential force −σ (k_t s + m_eff γ_T g_t), dyn."""
        return -sig * (self.stiffness_t * s + meff * self.gamma_t * gt)

    def project(self, s: np.ndarray, fn: np.ndarray, gt: np.ndarray, meff: np.ndarray,
                sig: np.ndarray) -> np.ndarray:
        """The spring held on the cap where the trial force exceeds it (cm)."""
        trial = self.trial(s, gt, meff, sig)
        cap = self.mu * np.abs(fn)
        over = (np.abs(trial) > cap) & (sig > 0.0) & (self.stiffness_t > 0.0)
        with np.errstate(divide="ignore", invalid="ignore"):
            held = (np.sign(-trial) * cap / sig - meff * self.gamma_t * gt) / self.stiffness_t
        return np.where(over, held, s)


@dataclass(frozen=True)
class _HistoryDiscs(_Discs):
    """:class:`tmill.validation.reference._Discs` with the history law: the state (K, 7) is
    d, ḋ, ω_a, ω_b and the spring s (cm); ``reff`` (K,) cm."""

    law: HistoryLaw = None  # type: ignore[assignment]
    reff: np.ndarray = None  # type: ignore[assignment]

    def forces(self, st: np.ndarray) -> tuple[np.ndarray, ...]:
        """n, t (K, 2), F_N, F_T, the trial force, the cap (K,) dyn and g_t (K,) cm/s of state
        ``st``."""
        n, t, xi, vn, gt = self.speeds(st)
        sig = self.law.scale(xi, self.reff)
        fn = self.law.normal(xi, vn, self.meff, sig)
        trial = self.law.trial(st[:, 6], gt, self.meff, sig)
        cap = self.law.mu * np.abs(fn)
        return n, t, fn, np.clip(trial, -cap, cap), trial, cap, gt

    def rhs(self, st: np.ndarray) -> np.ndarray:
        n, t, fn, ft, _trial, _cap, gt = self.forces(st)
        f = fn[:, None] * n + ft[:, None] * t
        out = np.empty_like(st)
        out[:, 0:2] = st[:, 2:4]
        out[:, 2:4] = f / self.meff[:, None]
        out[:, 4] = -self.r_a * ft / self.i_a
        out[:, 5] = np.where(self.wall, 0.0, -self.r_b * ft / self.i_b)
        out[:, 6] = gt
        return out

    def signal(self, st: np.ndarray) -> np.ndarray:
        """Positive while in contact: the overlap, or k_n ξ − m_eff γ_N v_n when clamped."""
        n, xi = self.normal(st)
        if not self.law.clamp:
            return xi
        vn = np.sum(st[:, 2:4] * n, axis=1)
        return self.law.stiffness * xi - self.meff * self.law.gamma_n * vn

    def regime(self, st: np.ndarray) -> np.ndarray:
        """(sign of F_N, sliding?) per impact. A spring just projected sits on the cap to
        round-off, so "on the cap" counts as sliding: else the boundary would flicker between
        the regimes and every sliding step be sub-stepped."""
        _n, _t, fn, _ft, trial, cap, _gt = self.forces(st)
        sliding = np.abs(trial) >= cap * (1.0 - SLIDE_TOL)
        return (fn > 0.0).astype(np.int8) * 2 + sliding.astype(np.int8)

    def project(self, st: np.ndarray) -> np.ndarray:
        """``st`` with its spring held on the cap where it slides."""
        _n, _t, xi, vn, gt = self.speeds(st)
        sig = self.law.scale(xi, self.reff)
        fn = self.law.normal(xi, vn, self.meff, sig)
        out = st.copy()
        out[:, 6] = self.law.project(st[:, 6], fn, gt, self.meff, sig)
        return out

    def step(self, st: np.ndarray, hh: np.ndarray) -> np.ndarray:
        """One projected RK4 step, refined where the law switches inside it and from touch:
        see :meth:`advance`."""
        return self.advance(st, hh, DEPTH)

    def advance(self, st: np.ndarray, hh: np.ndarray, depth: int) -> np.ndarray:
        """A projected RK4 step of ``hh`` (K,) from ``st``, redone as ``SUB`` sub-steps where
        the law switches inside it, each of those refined the same way ``depth`` − 1 more
        times. Where a sliding contact sticks again its spring leaves the cap somewhere inside
        a step, and projecting only at step ends misplaces it by O(step): refined twice, that
        is SUB² times smaller."""
        new = self.project(self.rk4(st, hh))
        kink = (self.regime(new) != self.regime(st)) & (hh > 0.0)
        # The step from touch too: Hertz's √(ξ R_eff) rises as √t, and a contact that slides
        # from touch (m_eff γ_T g_t above the cap μ m_eff γ_N g_n) can stick again within it,
        # unseen by the regimes at its ends (ε_t 8e-4 off at g_t/g_n = 1.3, 600 steps).
        kink |= (self.normal(st)[1] <= 0.0) & (self.normal(new)[1] > 0.0) & (hh > 0.0)
        if depth > 0 and kink.any():
            fine = st.copy()
            sub = np.where(kink, hh / SUB, 0.0)
            for _ in range(SUB):
                fine = self.advance(fine, sub, depth - 1)
            new = np.where(kink[:, None], fine, new)
        return new

    def end_of_contact(self, st: np.ndarray, h: np.ndarray,
                       ended: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Where the contacts flagged ``ended`` end inside a step of length ``h`` from ``st``:
        the step walked in ``SUB`` projected sub-steps to the one in which the contact ends,
        then bisection inside it. A sticking contact's friction drops to the falling cap just
        before release, a kink inside the last step: one RK4 step across it would cost an
        error of first order in the step (1.2e-4 in ε_t at 600 steps per contact)."""
        sub = np.where(ended, h / SUB, 0.0)
        s = st.copy()
        t_in = np.zeros(len(h))
        open_ = ended.copy()
        last = st.copy()
        for _ in range(SUB):
            if not open_.any():
                break
            nxt = self.project(self.rk4(s, np.where(open_, sub, 0.0)))
            over = open_ & (self.signal(nxt) <= 0.0)
            last = np.where(over[:, None], s, last)
            open_ &= ~over
            s = np.where(open_[:, None], nxt, s)
            t_in = np.where(open_, t_in + sub, t_in)
        last = np.where(open_[:, None], s, last)  # round-off: ended at the step's very end
        s_end, hi = super().end_of_contact(last, sub, ended)
        return s_end, t_in + hi


def hertz_time_scale(stiffness: float, meff: np.ndarray, reff: np.ndarray,
                     g_n: np.ndarray) -> np.ndarray:
    """The elastic Hertz contact time (s) at approach speed ``g_n`` (cm/s), the step unit of
    the reference (see :func:`tmill.validation.history_exact.hertz_contact_time`)."""
    from tmill.validation.history_exact import hertz_contact_time

    return np.array([hertz_contact_time(stiffness, m, r, v)
                     for m, r, v in zip(meff, reff, g_n, strict=True)])


def reference_history_impacts(wall: Any, r_a: Any, r_b: Any, g_n: Any, g_t: Any,
                              law: HistoryLaw, *, density: float = 2.5,
                              steps_per_contact: int = 4000) -> ReferenceResult:
    """Integrate K impacts of uniform discs (m = ρπR², I = mR²/2) under ``law``; arguments and
    result as :func:`tmill.validation.reference.reference_impacts` (``wall`` (K,) bool, radii
    cm, speeds at touch cm/s). The step is t_c/``steps_per_contact`` of each impact's head-on
    contact time (Hooke: π/√(ω₀² − β²); Hertz: the elastic one at g_n)."""
    wall, k, r_a, r_b, g_n, g_t, m_a, m_b, meff = impact_arrays(wall, r_a, r_b, g_n, g_t,
                                                                density)
    reff = np.where(wall, r_a, r_a * r_b / (r_a + r_b))
    if law.hertz:
        tc = hertz_time_scale(law.stiffness, meff, reff, g_n)
    else:
        tc = np.pi / np.sqrt(law.stiffness / meff - (0.5 * law.gamma_n) ** 2)
    rsum = np.where(wall, r_a, r_a + r_b)
    discs = _HistoryDiscs(wall, r_a, r_b, rsum, meff, 0.5 * m_a * r_a**2, 0.5 * m_b * r_b**2,
                          law.stiffness, law.gamma_n, law.gamma_t, law.mu, law.clamp,
                          law=law, reff=reff)
    start = np.concatenate([_touch_state(wall, r_a, rsum, g_n, g_t), np.zeros((k, 1))], axis=1)
    final, t_end, xi_max, n_steps = _integrate(discs, start, tc / steps_per_contact,
                                               10 * steps_per_contact)
    _n, _t, _xi, vn, gt_after = discs.speeds(final)
    with np.errstate(invalid="ignore", divide="ignore"):
        et = np.where(g_t != 0.0, gt_after / g_t, np.nan)
    return ReferenceResult(vn / g_n, et, t_end, xi_max, final[:, 4], n_steps)


def converged(wall: Any, r_a: Any, r_b: Any, g_n: Any, g_t: Any, law: HistoryLaw,
              steps_per_contact: int = 4000) -> tuple[ReferenceResult, float]:
    """The reference and its own uncertainty: the largest change of e_n, ε_t or t_c/t_c when
    the step is doubled (relative for t_c, absolute for the restitutions)."""
    fine = reference_history_impacts(wall, r_a, r_b, g_n, g_t, law,
                                     steps_per_contact=steps_per_contact)
    coarse = reference_history_impacts(wall, r_a, r_b, g_n, g_t, law,
                                       steps_per_contact=steps_per_contact // 2)
    diffs = [np.abs(fine.restitution_n - coarse.restitution_n),
             np.abs(fine.contact_time / coarse.contact_time - 1.0)]
    et = np.abs(fine.restitution_t - coarse.restitution_t)
    diffs.append(np.where(np.isfinite(et), et, 0.0))
    return fine, max(float(d.max()) for d in diffs)
