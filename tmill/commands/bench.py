"""Microseconds per step and particle-steps per second of the paper's drum, steady and rotating."""

from __future__ import annotations

import argparse
import json
import platform
import sys
from pathlib import Path

from tmill.runtime import ARCHES


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("bench",
                       help="how fast the paper's drum runs at several grain counts (µs per step)",
                       description=__doc__)
    p.add_argument("--sizes", default="800,3200,12800",
                   help="comma-separated grain counts (drum scaled to equal fill)")
    p.add_argument("--froude", action="store_true",
                   help="scale the drum at the paper's Froude number (Ω ∝ 1/√D, the same physics "
                        "at every size) instead of at its Ω (Fr grows with D)")
    p.add_argument("--prep", choices=("auto", "full", "quick"), default="auto",
                   help="how the rotating state is prepared: full (settle from a random "
                        "insertion, spin up), quick (the bed built at its packing density, "
                        "damped, released), auto (full up to 12 800 grains, quick above)")
    p.add_argument("--quick-tau", default=None, metavar="DAMP,RELEASE",
                   help="durations of the quick preparation's damped and released phases in "
                        "units of √(D/g) (default 0.15,3; shorter ones are not a steady state)")
    p.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE",
                   help="override a scene key of every size's drum, e.g. --set engine.skin=0.04 "
                        "or --set contact.model=hooke_history (repeatable; the drum's size, Ω "
                        "and schedule are the bench's)")
    p.add_argument("--steps", type=int, default=2000, help="steps per timed repeat")
    p.add_argument("--repeats", type=int, default=5, help="timed repeats (median reported)")
    p.add_argument("--arch", default="cpu", choices=ARCHES)
    p.add_argument("--threads", type=int, default=None)
    p.add_argument("--no-cache", action="store_true", help="prepare every state afresh")
    p.add_argument("--startup", action="store_true",
                   help="also time the start-up (fresh processes, warm and cold Taichi cache)")
    p.add_argument("--json", metavar="FILE", help="also write the results as JSON")
    p.set_defaults(func=main)


def main(args: argparse.Namespace) -> int:
    from tmill.errors import TmillError

    try:
        sizes = [int(s) for s in args.sizes.split(",") if s.strip()]
    except ValueError:
        raise TmillError(f"--sizes: expected integers like 800,3200, got {args.sizes!r}") from None
    if not sizes or min(sizes) < 2:
        raise TmillError("--sizes: give grain counts ≥ 2")
    if args.steps < 1 or args.repeats < 1:
        raise TmillError("--steps and --repeats must be ≥ 1")
    from tmill.bench.speed import SIZING_KEYS, bench_scene, format_table, run_benches, to_json
    from tmill.scene import parse_override

    overrides = dict(parse_override(o) for o in args.overrides)
    for key in overrides:
        if key in SIZING_KEYS:
            raise TmillError(f"--set {key}: the bench sizes the drum and its schedule itself "
                             "(--sizes, --froude); override another key")
    scaling = "froude" if args.froude else "omega"
    if overrides:  # a bad key or value: one line now, not after preparing the first size
        bench_scene(sizes[0], overrides={**overrides, "grains.count": 2}, scaling=scaling)

    quick_tau = None
    if args.quick_tau:
        try:
            damp, release = (float(v) for v in args.quick_tau.split(","))
        except ValueError:
            raise TmillError(f"--quick-tau: expected DAMP,RELEASE like 0.15,3, got "
                             f"{args.quick_tau!r}") from None
        quick_tau = (damp, release)
    results = run_benches(sizes, args.steps, args.repeats, args.arch, args.threads,
                          use_cache=not args.no_cache, scaling=scaling, prep=args.prep,
                          log=lambda msg: print(msg, file=sys.stderr, flush=True),
                          quick_tau=quick_tau, overrides=overrides)
    how = ("at the paper's Froude number Fr = 0.41 (Ω = 10 rad/s × √(8 cm/D))" if args.froude
           else "at the paper's Ω = 10 rad/s (Fr = Ω²D/2g grows with D)")
    print(f"tmill bench — paper drum scaled to equal fill {how}, dt = 5 µs, arch {args.arch}, "
          f"threads {args.threads or 'default'}, {platform.processor() or platform.machine()}")
    if overrides:
        print("scene keys set: " + ", ".join(f"{k} = {v!r}" for k, v in overrides.items()))
    print(format_table(results))
    print(f"× first: ns/particle-step over N = {sizes[0]}'s, the median of {args.repeats} rounds "
          "that time every size in turn")
    for r in results:
        took = f"prepared in {r.prep_seconds:.0f} s" if r.prep_seconds else "from the cache"
        print(f"N = {r.n}: {r.prep} preparation ({r.prep_recipe}), {took}")
    startup = []
    if args.startup:
        from tmill.bench.startup import format_startup, measure_startup, startup_json

        print("start-up: fresh processes, default scene ...", file=sys.stderr)
        startup = measure_startup()
        print(format_startup(startup))
    if args.json:
        doc = json.loads(to_json(results))
        if startup:
            doc = {"steady": doc, "startup": startup_json(startup)}
        # Each result also says its scaling, Ω, Fr and preparation (see BenchResult).
        Path(args.json).write_text(json.dumps(doc, indent=2))
    return 0
