"""``tmill accuracy``: error against cost for each integrator, and the recommendation it supports.

Schemes: Gear's 5th-order predictor–corrector with c₀ = 3/16 and 3/20, and velocity Verlet
(docs/model.md), each over a grid of time steps from ~t_c/11 to t_c/220 (t_c = 1.10·10⁻⁴ s, the
head-on contact time of the two smallest grains of the paper's drum). Cost is measured once per
(scheme, dt) on the 800-grain drum in steady rotation (wall time per step; its inverse-dt scaling
gives wall time per simulated second), so every error is plotted against what a production run
at that dt costs. Errors: head-on and oblique impacts against exact formulas and an RK4
reference, the disc on an incline, the energy drift of a conservative gas, the drum's paper
statistics and energy ledger against a reference at dt = t_c/220 (docs/accuracy.md), and the
history contact laws' e_n, t_c and ε_t against dt (:mod:`.history`).

Modules: :mod:`.plan` what is varied, :mod:`.cases` the small cases, :mod:`.drum` the drum runs
and their cost, :mod:`.results` the typed results and results.json, :mod:`.verdict` what they
say, :mod:`.history` the history laws' part, :mod:`.plots` and :mod:`.report` the output,
:mod:`.study` the whole run. Units are cgs;
costs in µs per step and wall seconds per simulated second.
"""

from tmill.bench.accuracy.drum import Prepared, carry_state, drum_run, prepare_drum
from tmill.bench.accuracy.plan import (
    DEFAULT,
    DEFAULT_DT,
    SCHEMES,
    Plan,
    Scheme,
    full_plan,
    quick_plan,
)
from tmill.bench.accuracy.plots import write_plots
from tmill.bench.accuracy.report import recommendation_text, write_report
from tmill.bench.accuracy.results import Results
from tmill.bench.accuracy.study import run_history_only, run_study
from tmill.bench.accuracy.verdict import contact_error, drum_comparison, recommend, recommend_drum

__all__ = [
    "DEFAULT", "DEFAULT_DT", "SCHEMES", "Plan", "Prepared", "Results", "Scheme", "carry_state",
    "contact_error", "drum_comparison", "drum_run", "full_plan", "prepare_drum", "quick_plan",
    "recommend", "recommend_drum", "recommendation_text", "run_history_only", "run_study",
    "write_plots",
    "write_report",
]
