"""``tmill paper --variants``: the paper's claims judged again under each of tmill's modelling
choices, one varied at a time from tmill's defaults (plus the combinations that decide a claim).

Three kinds of choice (docs/variants.md): how P_i is summed (``pressure_walls``), how the chain
rule is read (:class:`~tmill.analysis.rule.ChainRule`: ``criterion``, ``linking``) and the grains'
mass model (``grains.mass_model``). The first two analyse the very runs of ``tmill paper``
differently; only another mass model needs runs of its own, ``DIR/runs/<scene>-<model>.h5``, which
the pipeline runs in the same pool as the paper's runs. Each variant's summaries go to
``DIR/summaries/variants/<key>/`` and its verdicts into one Markdown table, ``DIR/variants.md``,
which the report repeats. Summary units: cm, dyn, degrees.
"""

from __future__ import annotations

import multiprocessing
import time
from collections.abc import Callable, Mapping, Sequence
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal

from tmill.analysis.rule import PAPER_RULE, ChainRule
from tmill.errors import OutputError
from tmill.reproduce.claims import Claim, evaluate_claims, num

__all__ = ["MASS_OVERRIDES", "VARIANTS", "MassModel", "Variant", "VariantResult",
           "analyse_variants", "extra_runs", "run_suffix", "variants_table", "write_variants"]

MassModel = Literal["disc", "sphere"]

#: Scene overrides of each mass model's runs. Sphere masses are (4/3)R = 0.067–0.15 of the disc
#: masses, so the lightest pair's contact time falls from 1.10e-4 s to 2.84e-5 s and the disc
#: default's 5 µs exceeds gear5's stability bound (2.7 µs). dt = 2 µs keeps 14.2 steps per
#: contact (the disc default: 22.0; Gear with the crossing correction holds e_n to ~1e-5 from 11
#: steps on, docs/model.md) and 5000 steps per 0.01 s frame; 1.25 µs (22.7 steps) costs 1.6 times
#: as much and gave the same verdicts but for those resting on a handful of events
#: (docs/variants.md).
MASS_OVERRIDES: Mapping[str, Mapping[str, Any]] = {
    "disc": {},
    "sphere": {"grains.mass_model": "sphere", "integrator.dt": 2.0e-6},
}


@dataclass(frozen=True)
class Variant:
    """One set of modelling choices: a ``key`` (file names), a ``title`` (the table's row), what
    it ``reads`` (the paper's sentence and how), the chain ``rule``, ``pressure_walls`` (P_i with
    the wall contacts) and the ``mass_model`` of the runs it analyses."""

    key: str
    title: str
    reads: str
    rule: ChainRule = PAPER_RULE
    pressure_walls: bool = True
    mass_model: MassModel = "disc"

    def changes(self) -> str:
        """What differs from tmill's defaults, in the words of the options."""
        diff = [f"{k} = {v}" for k, v in self.rule.as_dict().items()
                if v != PAPER_RULE.as_dict()[k]]
        if not self.pressure_walls:
            diff.append("pressure_walls = false")
        if self.mass_model != "disc":
            diff.append(f"grains.mass_model = {self.mass_model}")
        return ", ".join(diff) or "none"


_WALLS = ("P_i = Σ_j F^N_ij, \"the index j runs over all neighbors of the i-th particle\": "
          "the wall read as no neighbour")
_MAXIMAL = ("\"Particles are called members of the same force chain if\" (1)–(3) hold: read as "
            "a maximal set of bonds (1)–(3) allow (strongest contacts first, until none can "
            "be added), not as mutual links")
_CROSS = ("(3) \"|u_ki·u_kj| < 0.85 … i.e. these three particles lie almost on a line\": "
          "read as |u_ki × u_kj| < 0.85")
_PRINTED = "(3) read literally, |u_ki·u_kj| < 0.85 (bent triples)"
_SPHERE = ("\"filled with N = 800 spherical grains\", \"a sphere model\": m = (4/3)ρπR³, "
           "I = (2/5)mR², in the same 2D drum")

#: The variants of ``tmill paper --variants``, tmill's defaults first; then each choice alone;
#: then the most inclusive reading of the rule, maximal bonds with |u × u|: the longest chains,
#: and the only combination found to turn a verdict the single choices leave (docs/variants.md).
VARIANTS: tuple[Variant, ...] = (
    Variant("defaults", "tmill defaults", "P_i with the walls, mutual links, collinear (3), "
            "disc masses (docs/model.md, docs/analysis.md: the choices marked (tmill))"),
    Variant("no-walls", "P_i without the walls", _WALLS, pressure_walls=False),
    Variant("maximal", "maximal chains", _MAXIMAL, rule=ChainRule(linking="maximal")),
    Variant("cross", "|u × u| < 0.85", _CROSS, rule=ChainRule(criterion="cross")),
    Variant("printed", "|u · u| < 0.85 as printed", _PRINTED, rule=ChainRule(criterion="printed")),
    Variant("sphere", "sphere masses", _SPHERE, mass_model="sphere"),
    Variant("maximal-cross", "maximal chains, |u × u|", f"{_MAXIMAL}; {_CROSS}",
            rule=ChainRule(criterion="cross", linking="maximal")),
)


def run_suffix(mass_model: str) -> str:
    """The run-file suffix of a mass model's runs: ``""`` for discs, ``"-sphere"``."""
    return "" if mass_model == "disc" else f"-{mass_model}"


def extra_runs(variants: Sequence[Variant]) -> list[tuple[str, dict[str, Any]]]:
    """The runs ``variants`` need besides the paper's: (run-file suffix, scene overrides) for
    each mass model other than discs, in the order of ``variants``."""
    models = dict.fromkeys(v.mass_model for v in variants if v.mass_model != "disc")
    return [(run_suffix(m), dict(MASS_OVERRIDES[m])) for m in models]


@dataclass(frozen=True)
class VariantResult:
    """A variant's summaries (one per regime, scene order), its verdicts and its run files."""

    variant: Variant
    summaries: tuple[dict[str, Any], ...]
    claims: tuple[Claim, ...]
    run_files: tuple[Path, ...] = ()


def _summary(path: Path, rule: ChainRule, pressure_walls: bool) -> dict[str, Any]:
    """One run's summary under one variant's analysis options (a pool's task)."""
    from tmill.analysis.statistics import RunStatistics

    st = RunStatistics(rule.threshold, rule.alignment, rule.criterion, linking=rule.linking,
                       pressure_walls=pressure_walls)
    return st.compute(path).summary()


def _summaries(tasks: Sequence[tuple[Path, ChainRule, bool]], jobs: int) -> list[dict[str, Any]]:
    """:func:`_summary` of every task, in order; ``jobs`` processes at a time (spawned: the
    caller may have run Taichi, and a process that did must not fork)."""
    if jobs <= 1 or len(tasks) <= 1:
        return [_summary(*t) for t in tasks]
    ctx = multiprocessing.get_context("spawn")
    with ProcessPoolExecutor(max_workers=min(jobs, len(tasks)), mp_context=ctx) as pool:
        return list(pool.map(_summary, *zip(*tasks, strict=True)))


def analyse_variants(
    variants: Sequence[Variant],
    run_paths: Sequence[Path],
    out: Path,
    known: Sequence[dict[str, Any]] = (),
    say: Callable[[str], None] = lambda m: None,
    jobs: int = 1,
) -> list[VariantResult]:
    """Analyse the runs of every variant and judge the claims. ``run_paths``: the paper's disc
    runs (scene order); another mass model's runs lie beside them (:func:`run_suffix`).
    ``known``: the paper's own summaries, which the defaults variant takes instead of analysing
    again. ``jobs``: analyses at a time, each in its own process. Summaries are written to
    ``out``/summaries/variants/<key>/<run>.json."""
    from tmill.analysis.statistics import write_json

    t0 = time.perf_counter()
    files = {v.key: [p.with_name(f"{p.stem}{run_suffix(v.mass_model)}{p.suffix}")
                     for p in run_paths] for v in variants}
    todo = [v for v in variants if not (v.key == "defaults" and known)]
    say(f"analysing {len(todo)} variants of {len(run_paths)} runs in {max(1, jobs)} processes")
    done = iter(_summaries([(p, v.rule, v.pressure_walls) for v in todo for p in files[v.key]],
                           jobs))
    results = []
    for v in variants:
        paths = files[v.key]
        summaries = list(known) if v not in todo else [next(done) for _ in paths]
        folder = out / "summaries" / "variants" / v.key
        folder.mkdir(parents=True, exist_ok=True)
        for p, s in zip(paths, summaries, strict=True):
            write_json(folder / f"{p.stem}.json", s, overwrite=True)
        results.append(VariantResult(v, tuple(summaries), tuple(evaluate_claims(summaries)),
                                     tuple(paths)))
    say(f"variants analysed in {time.perf_counter() - t0:.0f} s")
    return results


def _left_out(s: dict[str, Any]) -> str:
    """Percentage of the strong grain-frames in no chain (every chain member is strong)."""
    strong = s["pressure_fraction_above"].get(f"{s['chain_rule']['threshold']:g}")
    if not strong:
        return "n/a"
    return num(100 * (1 - s["chain_grain_fraction"] / strong), ".0f")


def _escape(cell: str) -> str:
    """A table cell's text with its bars escaped (|u × u| would end the cell)."""
    return cell.replace("|", "\\|")


def _cell(c: Claim) -> str:
    mark = " (borderline)" if c.borderline else ""
    return f"**{c.verdict}**{mark}: {c.deciding}"


def variants_table(results: Sequence[VariantResult]) -> list[str]:
    """The Markdown table: a row per variant, a column per claim (verdict and deciding numbers,
    regimes slowest first), and the strong grains left in no chain."""
    if not results:
        return []
    claims = results[0].claims
    head = ["choice (what differs)"] + [c.short for c in claims] + [
        "strong grain-frames in no chain (%)"]
    lines = ["| " + " | ".join(head) + " |", "|---" * len(head) + "|"]
    for r in results:
        title = f"{r.variant.title} ({r.variant.changes()})"
        cells = [_cell(c) for c in r.claims]
        cells.append(" / ".join(_left_out(s) for s in r.summaries))
        lines.append("| " + " | ".join(_escape(c) for c in [title, *cells]) + " |")
    return lines


def _readings(results: Sequence[VariantResult]) -> list[str]:
    return [f"- **{r.variant.title}** (`{r.variant.key}`): {r.variant.reads}." for r in results]


def variants_section(results: Sequence[VariantResult]) -> list[str]:
    """The table with its legend, as ``variants.md`` and the report show it."""
    if not results:
        return []
    regimes = " / ".join(f"{num(s.get('drum_omega'), 'g')}" for s in results[0].summaries)
    lines = [f"Each cell: the verdict, then the deciding numbers per regime (Ω = {regimes} rad/s; "
             "the stress maximum: the two slower regimes, angle from the bottom and distance "
             "from the wall). One choice is varied at a time from tmill's defaults, then the "
             "combinations. The criteria are those of the claims table.", ""]
    lines += variants_table(results)
    lines += ["", "What each choice reads:", ""] + _readings(results)
    return lines


def write_variants(path: Path, results: Sequence[VariantResult], timings: Mapping[str, float],
                   command: str) -> Path:
    """Write ``variants.md``: the table, the readings, and how long ``command`` took
    (``timings``: s per stage, ``"total"`` among them)."""
    total = timings.get("total", float("nan"))
    lines = ["# tmill paper --variants: the paper's claims under tmill's modelling choices", "",
             f"`{command}`: {total:.0f} s in all ({total / 60:.1f} min); "
             + ", ".join(f"{k} {v:.0f} s" for k, v in timings.items() if k != "total") + ".", ""]
    lines += variants_section(results)
    try:
        path.write_text("\n".join(lines) + "\n")
    except OSError as exc:
        raise OutputError(f"{path}: cannot write ({exc.strerror}); check --out") from None
    return path
