"""``tmill export lammps SCENE``: the scene (or a recorded frame of a run) as a LAMMPS input deck.

    tmill export lammps SCENE [--out DIR] [--steps N] [--set KEY=VALUE ...] [--skin CM]
    tmill export lammps --from-run RUN.h5 --frame K [--out DIR] [--steps N]

Writes DIR/in.tmill and DIR/tmill.data (default DIR: lammps/<scene name>); run them with
``cd DIR && lmp -in in.tmill``. The deck has the same grains, time step, contact law and drum
schedule; docs/lammps.md gives the exact correspondence.
"""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import TYPE_CHECKING

from tmill.errors import TmillError

if TYPE_CHECKING:
    from tmill.scene import SceneConfig

FORMATS = ("lammps",)


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("export", help="write a scene or a run frame as a LAMMPS input deck",
                       description=__doc__.split("\n\n")[0] + " Writes in.tmill and tmill.data.")
    p.add_argument("format", choices=FORMATS, help="target code (only 'lammps')")
    p.add_argument("scene", nargs="?", help="scene TOML file (omit with --from-run)")
    p.add_argument("--out", help="output directory (default lammps/<scene name>)")
    p.add_argument("--steps", type=int, default=None,
                   help="steps for LAMMPS to run (default: the scene's whole run from the state)")
    p.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE",
                   help="override a scene key, e.g. --set mill.omega=2.0 (repeatable)")
    p.add_argument("--from-run", metavar="RUN.h5", help="export a recorded frame of a run file")
    p.add_argument("--frame", type=int, default=None, metavar="K",
                   help="frame index in the run file (negative counts from the end)")
    p.add_argument("--skin", type=float, default=None, metavar="CM",
                   help="LAMMPS neighbour skin (default 0.8 × smallest radius)")
    p.add_argument("--dump-every", type=int, default=0, metavar="N",
                   help="also dump id x y vx vy omegaz every N steps to traj.dump")
    p.add_argument("--overwrite", action="store_true", help="replace existing deck files")
    p.set_defaults(func=main)


def main(args: argparse.Namespace) -> int:
    from tmill.io import lammps as lio

    _check_args(args)
    if args.from_run:
        from tmill.io import RunFile

        with RunFile(args.from_run) as rf:
            if rf.n_frames == 0:
                raise TmillError(f"{args.from_run}: the run file has no committed frames")
            if not -rf.n_frames <= args.frame < rf.n_frames:
                raise TmillError(f"--frame {args.frame}: the run has frames 0..{rf.n_frames - 1}")
            scene: SceneConfig = rf.scene
            state = lio.state_of_frame(rf.frame(args.frame))
        title = f"{scene.name}, frame {args.frame % rf.n_frames} of {args.from_run}"
    else:
        from tmill.scene import load_scene, parse_override

        overrides = dict(parse_override(o) for o in args.overrides)
        scene = load_scene(args.scene, overrides=overrides)
        state = lio.state_of_scene(scene)
        title = scene.name
    steps = args.steps if args.steps is not None else scene.schedule.remaining(state.step)
    out = Path(args.out) if args.out else Path("lammps") / scene.name
    deck, dat = lio.write_deck(out, scene, state, steps, overwrite=args.overwrite, skin=args.skin,
                               dump_every=args.dump_every, title=title)
    print(f"wrote {deck} and {dat}: {state.n} grains, {steps} steps of dt = "
          f"{scene.dt:g} s from tmill step {state.step}; run with "
          f"'cd {out} && lmp -in {deck.name}'")
    return 0


def _check_args(args: argparse.Namespace) -> None:
    """Refuse contradictory or out-of-range options before anything is read."""
    if args.from_run and (args.scene or args.overrides):
        raise TmillError("--from-run takes the scene from the run file; drop SCENE and --set")
    if not args.from_run and not args.scene:
        raise TmillError("give a scene file, e.g. 'tmill export lammps scenes/mill-omega10.toml', "
                         "or --from-run RUN.h5 --frame K")
    if args.frame is not None and not args.from_run:
        raise TmillError("--frame selects a frame of --from-run RUN.h5; give the run file too")
    if args.from_run and args.frame is None:
        raise TmillError("--from-run needs --frame K (e.g. --frame -1 for the last frame)")
    if args.steps is not None and args.steps < 0:
        raise TmillError("--steps must be ≥ 0")
    if args.skin is not None and not args.skin > 0:
        raise TmillError("--skin must be > 0 (cm)")
    if args.dump_every < 0:
        raise TmillError("--dump-every must be ≥ 0")
