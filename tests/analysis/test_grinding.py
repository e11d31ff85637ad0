"""Grinding kinetics (tmill.analysis.grinding): size classes, distributions, S_i, B_ij, events
per revolution, the run adapter and the summary and figure hooks — on synthetic histories with
known answers (no engine, no run file with breakage)."""

from __future__ import annotations

import json
import math
from types import SimpleNamespace

import numpy as np
import pytest

from helpers import write_run
from tmill.analysis.grinding import (
    SQRT2,
    GrindingAnalysis,
    GrindingHistory,
    GrindingOptions,
    SizeClasses,
    format_grinding,
    grinding,
    grinding_summary,
    median_size,
    passing,
    trapezoid,
)
from tmill.analysis.grinding_figures import draw_grinding_figures, planned_grinding_outputs
from tmill.analysis.summary import json_ready
from tmill.errors import RunFileError
from tmill.frame import Breakages, Contacts, Frame

R0, R_MIN, RHO = 0.1, 0.045, 2.5
#: √2 classes from R0 down to R_MIN: [0.0841, 0.1189), [0.0595, 0.0841), [0.045, 0.0595),
#: fines. Halving a disc's mass divides its radius by √2: one class down, to its middle.
CLASSES = SizeClasses.geometric(R0, R_MIN)


def disc_mass(r):
    return RHO * math.pi * np.asarray(r, dtype=np.float64) ** 2


def breakages(rows: list[tuple]) -> Breakages:
    """Events from (step, parent id, parent radius, parent mass, [(piece id, radius, mass)]);
    pieces with id −1 are fines, booked in the event's fines mass too."""
    ev = {k: [] for k in ("step", "parent", "parent_radius", "parent_mass", "fines_mass",
                          "energy")}
    pc = {k: [] for k in ("piece_event", "piece_id", "piece_radius", "piece_mass")}
    for e, (step, pid, pr, pm, pieces) in enumerate(rows):
        for name, v in zip(ev, (step, pid, pr, pm, sum(m for i, _, m in pieces if i < 0), 0.0),
                           strict=True):
            ev[name].append(v)
        for i, r, m in pieces:
            for name, v in zip(pc, (e, i, r, m), strict=True):
                pc[name].append(v)
    cols = {**ev, **pc}
    return Breakages(**{name: np.asarray(cols[name], dtype=t)
                        for name, t in Breakages.EVENT_FIELDS + Breakages.PIECE_FIELDS})


def history(grains, events, times, omega=0.0) -> GrindingHistory:
    """A history from grains {id: (radius, mass, birth, death)} (alive at frame times t with
    birth ≤ t < death) and events [(time, parent, pieces)] in time order; an event at time τ
    belongs to the first frame at or after it."""
    times = np.asarray(times, dtype=np.float64)
    ids, radius, mass, fines = [], [], [], []
    order = sorted(grains)
    for t in times:
        alive = [i for i in order if grains[i][2] <= t < grains[i][3]]
        ids.append(np.array(alive, dtype=np.int64))
        radius.append(np.array([grains[i][0] for i in alive]))
        mass.append(np.array([grains[i][1] for i in alive]))
        fines.append(sum(m for tau, _, pieces in events if tau <= t for i, _, m in pieces
                         if i < 0))
    rows = [(k, p, grains[p][0], grains[p][1], pieces) for k, (_, p, pieces) in
            enumerate(events)]
    frame = np.searchsorted(times, [tau for tau, _, _ in events], side="left")
    return GrindingHistory(time=times, ids=tuple(ids), radius=tuple(radius), mass=tuple(mass),
                           fines_mass=np.array(fines), events=breakages(rows),
                           event_frame=frame, omega=omega)


def cascade(rates, n0, seed, t0=0.5, dt=0.01, frames=101, fragments=(0.5, 0.5)):
    """n0 grains of R0 break with a first-order rate rates[g] in generation g (memoryless
    clocks, exponential waiting times); each breaks into ``fragments`` (mass fractions, radius
    ∝ √mass); pieces below R_MIN are fines. Returns the grains and events of [t0, t_end]."""
    rng = np.random.default_rng(seed)
    t_end = t0 + dt * (frames - 1)
    grains: dict[int, tuple] = {}
    events: list[tuple] = []
    queue = [(i, R0, float(disc_mass(R0)), t0, 0) for i in range(n0)]
    next_id = n0
    while queue:
        gid, r, m, born, gen = queue.pop()
        death = born + rng.exponential(1.0 / rates[gen]) if gen < len(rates) else math.inf
        grains[gid] = (r, m, born, death)
        if death > t_end:
            continue
        pieces = []
        for f in fragments:
            rr, mm = r * math.sqrt(f), m * f
            if rr < R_MIN:
                pieces.append((-1, rr, mm))
            else:
                pieces.append((next_id, rr, mm))
                queue.append((next_id, rr, mm, death, gen + 1))
                next_id += 1
        events.append((death, gid, pieces))
    events.sort(key=lambda e: e[0])
    return grains, events, t0 + dt * np.arange(frames)


@pytest.fixture(scope="module")
def stochastic():
    """2000 grains, S = 2, 1, 0.5 1/s for the three classes, 1 s measured at Ω = π rad/s."""
    grains, events, times = cascade((2.0, 1.0, 0.5), 2000, seed=7)
    h = history(grains, events, times, omega=math.pi)
    return h, grinding(h, CLASSES)


def test_classes_are_a_sqrt2_radius_series_down_to_min_radius():
    top = R0 * 2 ** 0.25
    np.testing.assert_allclose(CLASSES.edges, [top, top / SQRT2, top / 2, R_MIN], rtol=1e-12)
    np.testing.assert_allclose(CLASSES.centre[:2], [R0, R0 / SQRT2], rtol=1e-12)
    assert CLASSES.classify([R0, R0 / SQRT2, R0 / 2, 0.03]).tolist() == [0, 1, 2, 3]
    assert CLASSES.classify(CLASSES.edges[1:]).tolist() == [0, 1, 2]  # [x_{i+1}, x_i)
    with pytest.raises(ValueError, match="above the top"):
        CLASSES.classify([top])


def test_known_rates_are_recovered_within_three_standard_errors(stochastic):
    """The event-based S_i is the maximum-likelihood rate of a Poisson process, its stated error
    S/√n. 3σ: a seed would fail by chance 0.3 % of the time per class (the seed is fixed)."""
    _, g = stochastic
    r = g.rates
    assert r.events.min() > 150  # enough events that 1/√n is a fair error
    np.testing.assert_allclose(r.rate_err, r.rate / np.sqrt(r.events), rtol=1e-12)
    assert np.all(np.abs(r.rate - [2.0, 1.0, 0.5]) < 3.0 * r.rate_err), (r.rate, r.rate_err)


def test_top_class_disappearance_fit_gives_the_rate(stochastic):
    """ln m_1°(t) of 2000 grains: the surviving fraction at 1 s (e⁻² = 0.14) has a binomial
    relative spread of √((1 − p)/(p N)) = 5.7 %, so the slope is within 10 % (≈ 2σ at the end,
    more where the fit weighs the earlier, tighter points). Lower classes start empty: NaN."""
    _, g = stochastic
    assert abs(g.rates.fit_rate[0] - 2.0) < 0.2
    assert np.isnan(g.rates.fit_rate[1:]).all()


def test_fit_is_exact_on_an_exponential_and_the_trapezoid_bias_is_known():
    """One grain breaks in each frame interval, of the mass that makes the top class's mass
    M0 e^{−St} at every frame: the fit's slope is S to round-off; the event-based S_i divides
    by the trapezoid of the frames, (SΔt/2) coth(SΔt/2) × the exact integral."""
    s, dt, f, m0 = 3.0, 0.02, 51, 10.0
    times = dt * np.arange(f)
    left = m0 * np.exp(-s * times)
    grains = {k: (R0, left[k - 1] - left[k], 0.0, times[k] - dt / 2) for k in range(1, f)}
    grains[0] = (R0, left[-1], 0.0, math.inf)
    events = []
    for k in range(1, f):
        half = 0.5 * grains[k][1]
        ids = (1000 + 2 * k, 1001 + 2 * k)
        for i in ids:
            grains[i] = (R0 / SQRT2, half, grains[k][3], math.inf)
        events.append((grains[k][3], k, [(i, R0 / SQRT2, half) for i in ids]))
    g = grinding(history(grains, events, times), CLASSES)
    np.testing.assert_allclose(g.rates.original_mass[:, 0], left, rtol=1e-12)
    assert g.rates.fit_rate[0] == pytest.approx(s, rel=1e-12)
    assert g.rates.fit_rate_err[0] < 1e-10
    x = s * dt / 2
    assert g.rates.rate[0] == pytest.approx(s * math.tanh(x) / x, rel=1e-12)


def test_equal_halves_put_all_their_mass_one_class_down(stochastic):
    """B_ij of two equal pieces: mass fraction 1 into the class of r/√2 (the smallest class's
    pieces are fines); cumulative B = 1 down to that class's upper edge, 0 below."""
    _, g = stochastic
    b = g.breakage
    np.testing.assert_array_equal(b.b, [[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1]])
    np.testing.assert_array_equal(b.cumulative, [[1, 1, 1], [1, 1, 1], [0, 1, 1], [0, 0, 1]])
    np.testing.assert_array_equal(b.events, g.rates.events)
    np.testing.assert_array_equal(g.rate_out, g.rates.rate)  # nothing stays in its class


def test_a_piece_that_stays_in_its_class_is_self_breakage():
    """Fragments 0.8 + 0.2 of an R0 grain: r √0.8 = 0.089 cm stays in the top class, r √0.2 =
    0.045 cm < min_radius is fines: b_11 = 0.8, b_fines,1 = 0.2; Austin's rate out of the class
    is S (1 − b_11)."""
    grains, events, times = cascade((2.0,), 200, seed=3, fragments=(0.8, 0.2))
    g = grinding(history(grains, events, times), CLASSES)
    np.testing.assert_allclose(g.breakage.b[:, 0], [0.8, 0, 0, 0.2], rtol=1e-12)
    assert np.isnan(g.breakage.b[:, 1:]).all()  # no parent of those classes broke
    assert g.rate_out[0] == pytest.approx(0.2 * g.rates.rate[0], rel=1e-12)


def test_grains_and_fines_keep_the_initial_mass_every_frame(stochastic):
    h, g = stochastic
    d = g.distribution
    np.testing.assert_allclose(d.total, 2000 * disc_mass(R0), rtol=1e-12)
    np.testing.assert_allclose(d.mass.sum(axis=1), d.total, rtol=1e-12)
    np.testing.assert_allclose(d.mass[:, -1], h.fines_mass, rtol=1e-12)
    assert d.fines_fraction[-1] > 0.05 and not g.notes
    np.testing.assert_allclose(d.passing[:, 0], 1.0)
    np.testing.assert_allclose(d.passing[:, -1], d.fines_fraction, rtol=1e-12)


def test_median_of_known_distributions():
    """Classes [2, 4) and [1, 2) cm: 3/4 above 2 cm puts r50 a third of the way up the top
    class in ln r; exactly half passing an edge gives that edge; fines holding half: NaN. All
    grains of R0 (the top class's geometric middle): r50 = R0."""
    c = SizeClasses(np.array([4.0, 2.0, 1.0]))
    p = passing(np.array([[0.75, 0.25, 0.0], [0.5, 0.5, 0.0], [0.2, 0.2, 0.6]]))
    np.testing.assert_allclose(p[0], [1.0, 0.25, 0.0])
    med = median_size(c, p)
    assert med[0] == pytest.approx(2.0 * 2.0 ** (1.0 / 3.0), rel=1e-12)
    assert med[1] == pytest.approx(2.0, rel=1e-12)
    assert np.isnan(med[2])
    g = grinding(history({i: (R0, 1.0, 0.0, math.inf) for i in range(10)}, [], [0.0, 0.1]),
                 CLASSES)
    np.testing.assert_allclose(g.distribution.median, R0, rtol=1e-12)


def test_events_per_revolution_and_the_exact_exposure():
    """Ten equal grains, one breaking in the middle of each 0.1 s interval: ∫N dt by the
    trapezoid is 0.1 Σ (N_k + N_{k+1})/2 = 5 grain-seconds exactly, so S = 10/5 = 2 1/s; at
    Ω = π rad/s 1 s is half a revolution: 20 events per revolution."""
    times = 0.1 * np.arange(11)
    grains = {k: (R0, 1.0, 0.0, times[k] + 0.05) for k in range(10)}
    events = []
    for k in range(10):
        grains[100 + k] = (R0 / SQRT2, 1.0, grains[k][3], math.inf)
        events.append((grains[k][3], k, [(100 + k, R0 / SQRT2, 1.0)]))
    g = grinding(history(grains, events, times, omega=math.pi), CLASSES)
    assert g.rates.rate[0] == pytest.approx(2.0, rel=1e-12)
    assert g.rates.rate_err[0] == pytest.approx(2.0 / math.sqrt(10), rel=1e-12)
    assert g.rates.exposure[0] == pytest.approx(5.0, rel=1e-12)
    e = g.events
    assert (e.total, e.revolutions, e.per_revolution) == (10, pytest.approx(0.5), 20.0)
    np.testing.assert_allclose(e.per_class, [20.0, 0.0, 0.0])
    np.testing.assert_array_equal(e.cumulative, np.arange(11))
    assert math.isnan(grinding(history(grains, events, times), CLASSES).events.per_revolution)


def test_trapezoid_matches_numpy():
    t, y = np.array([0.0, 0.5, 2.0]), np.array([[1.0, 2.0], [3.0, 0.0], [1.0, 1.0]])
    np.testing.assert_allclose(trapezoid(y, t), [4.0, 1.25])


# -- the run adapter, the summary and the figures -------------------------------------------------
class FakeRun:
    """The RunFile API of a variable run (docs of tmill.frame.Frame and Breakages): frames with
    ids, radius, mass and fines; ``breakages(start, stop)`` the events of frames start..stop−1."""

    def __init__(self, h: GrindingHistory, variable: bool = True) -> None:
        self.h, self.variable, self.path = h, variable, "fake.h5"
        self.n_frames = len(h.time)
        self.time = h.time
        self.scene = SimpleNamespace(breakage=SimpleNamespace(min_radius=R_MIN),
                                     mill=SimpleNamespace(omega=h.omega), dt=1e-4)

    def frame(self, k: int) -> Frame:
        h = self.h
        r = h.radius[k]
        n = len(r)
        return Frame(step=k, time=float(h.time[k]), position=np.zeros((n, 2)), radius=r,
                     pressure=np.zeros(n), contacts=Contacts.empty(), mass=h.mass[k],
                     ids=h.ids[k], fines_mass=float(h.fines_mass[k]))

    def breakages(self, start: int = 0, stop: int | None = None) -> Breakages:
        ev = self.h.events
        stop = self.n_frames if stop is None else stop
        rows = np.flatnonzero((self.h.event_frame >= start) & (self.h.event_frame < stop))
        keep = np.isin(ev.piece_event, rows)
        out = {name: getattr(ev, name)[rows] for name, _ in Breakages.EVENT_FIELDS}
        out.update({name: getattr(ev, name)[keep] for name, _ in Breakages.PIECE_FIELDS})
        out["piece_event"] = np.searchsorted(rows, ev.piece_event[keep])
        return Breakages(**out)


def test_a_run_gives_the_history_result(stochastic):
    h, g = stochastic
    got = GrindingAnalysis.of(FakeRun(h))
    np.testing.assert_allclose(got.classes.edges, g.classes.edges, rtol=1e-12)
    np.testing.assert_allclose(got.distribution.mass, g.distribution.mass, rtol=1e-12)
    np.testing.assert_allclose(got.rates.rate, g.rates.rate, rtol=1e-12)
    np.testing.assert_array_equal(got.events.cumulative, g.events.cumulative)
    strided = GrindingAnalysis.of(FakeRun(h), stride=4)  # events between analysed frames
    assert strided.events.total == int(np.sum(h.event_frame <= 4 * ((len(h.time) - 1) // 4)))
    assert strided.events.cumulative[-1] == strided.events.total


def test_ordinary_runs_get_no_grinding(tmp_path):
    """A run whose grains do not break: refused where asked for, silent in a statistics pass
    (the summary equals the one without the analysis)."""
    from tmill.analysis.statistics import RunStatistics

    with pytest.raises(RunFileError, match="do not break"):
        GrindingAnalysis().compute(FakeRun(history({0: (R0, 1, 0, 9)}, [], [0, 1]),
                                           variable=False))
    rng = np.random.default_rng(0)
    frames = [{"position": rng.uniform(-2, 2, (4, 2)), "pressure": np.zeros(4)}
              for _ in range(3)]
    path = write_run(tmp_path / "plain.h5", frames, np.full(4, 0.1))
    quiet = GrindingAnalysis(GrindingOptions(required=False))
    with_it = RunStatistics(extra=[quiet]).compute(path).summary()
    without = RunStatistics().compute(path).summary()
    assert quiet.result is None and "grinding" not in with_it
    assert json.dumps(with_it, sort_keys=True) == json.dumps(without, sort_keys=True)


def test_summary_and_text_report_rates_and_median(stochastic):
    _, g = stochastic
    s = json_ready(grinding_summary(g))  # as RunStatistics.summary() hands it on
    json.dumps(s, allow_nan=False)
    assert s["size_basis"] == "radius" and s["events"] == g.events.total
    assert s["rate"] == pytest.approx(g.rates.rate.tolist())
    assert len(s["median_radius"]) == len(g.distribution.time)
    lines = format_grinding(s)
    assert lines[0].startswith("  grinding") and len(lines) == 1 + 3 + 2
    assert "S_i 0.0841-0.119 cm" in lines[1] and "fit" in lines[1]
    assert lines[4].startswith("  median r50") and lines[4].count("cm") == 5
    assert format_grinding(None) == []


def test_analyze_hook_puts_grinding_in_the_summary(stochastic, tmp_path, monkeypatch):
    """`tmill analyze --summary` on a variable run: RunStatistics is faked (the engine's
    variable runs are not readable by it yet); the grinding accumulator it is given does the
    rest."""
    import tmill.analysis.statistics as statistics
    from tmill.cli import main

    h, _ = stochastic
    rng = np.random.default_rng(0)
    plain = write_run(tmp_path / "plain.h5", [{"position": rng.uniform(-2, 2, (4, 2)),
                                               "pressure": np.zeros(4)} for _ in range(2)],
                      np.full(4, 0.1))
    base = statistics.RunStatistics().compute(plain).summary()

    class Stats:
        def __init__(self, *args, extra=(), **kw):
            self.extra, self.truncated = extra, False

        def compute(self, path):
            for acc in self.extra:
                if isinstance(acc, GrindingAnalysis):
                    acc.begin(FakeRun(h), np.arange(len(h.time)), 0.0)
                    acc.finish()
                    self.grinding = acc
            return self

        def summary(self):
            return {**base, **self.grinding.summary()}

    monkeypatch.setattr(statistics, "RunStatistics", Stats)
    out = tmp_path / "s.json"
    assert main(["analyze", str(plain), "--summary", str(out)]) == 0
    s = json.loads(out.read_text())
    assert s["grinding"]["events"] == len(h.events)


def test_figure_is_written_for_runs_with_a_result(stochastic, tmp_path):
    _, g = stochastic
    assert planned_grinding_outputs([False, True], ("png",)) == ["grinding_2.png"]
    paths = draw_grinding_figures([None, g], ["plain", "Ω = π rad/s"], tmp_path,
                                  formats=("png",))
    assert [p.name for p in paths] == ["grinding_2.png"] and paths[0].stat().st_size > 10_000
    assert draw_grinding_figures([None], ["plain"], tmp_path / "none") == []
