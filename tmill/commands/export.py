"""``tmill export FORMAT ...``: a scene or a run in another code's format.

    tmill export lammps SCENE [--out DIR] [--steps N] [--set KEY=VALUE ...] [--skin CM]
    tmill export lammps --from-run RUN.h5 --frame K [--out DIR] [--steps N]
    tmill export gsd RUN.h5 [--out FILE.gsd] [--frames A:B] [--no-chains]

``lammps`` writes DIR/in.tmill and DIR/tmill.data (default DIR: lammps/<scene name>); run them
with ``cd DIR && lmp -in in.tmill``. The deck has the same grains, time step, contact law and drum
schedule; docs/lammps.md gives the exact correspondence. SCENE is a file or a shipped scene's name.

``gsd`` writes the run's frames as a GSD trajectory (default RUN.gsd beside the run) that OVITO
opens: grains with radius, pressure and force-chain label (the paper's rule, computed here), and
the grain–grain contacts as bonds of type "contact" or "chain" (:mod:`tmill.io.gsd`).
"""

from __future__ import annotations

import argparse
from collections.abc import Iterator
from pathlib import Path
from typing import TYPE_CHECKING

from tmill.errors import TmillError

if TYPE_CHECKING:
    from tmill.io import RunFile
    from tmill.io.gsd import Item
    from tmill.scene import SceneConfig

FORMATS = ("lammps", "gsd")


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("export", help="write a scene or run frame as a LAMMPS deck, or a run as "
                       "a GSD trajectory (OVITO)",
                       description="Export a scene or a run. lammps: a scene (or a recorded "
                       "frame) as a LAMMPS input deck, in.tmill and tmill.data. gsd: a run's "
                       "frames as a GSD trajectory for OVITO, with pressure, force-chain labels "
                       "and the contacts as bonds ('contact', 'chain').")
    p.add_argument("format", choices=FORMATS, help="target: 'lammps' (input deck) or 'gsd' "
                   "(trajectory)")
    p.add_argument("scene", nargs="?", metavar="SCENE|RUN.h5",
                   help="lammps: scene file or shipped scene name (omit with --from-run); "
                   "gsd: the run file")
    p.add_argument("--out", help="output: lammps: directory (default lammps/<scene name>); "
                   "gsd: file (default RUN.gsd)")
    p.add_argument("--overwrite", action="store_true", help="replace existing output files")
    lmp = p.add_argument_group("lammps")
    lmp.add_argument("--steps", type=int, default=None,
                     help="steps for LAMMPS to run (default: the scene's whole run from the state)")
    lmp.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE",
                     help="override a scene key, e.g. --set mill.omega=2.0 (repeatable)")
    lmp.add_argument("--from-run", metavar="RUN.h5", help="export a recorded frame of a run file")
    lmp.add_argument("--frame", type=int, default=None, metavar="K",
                     help="frame index in the run file (negative counts from the end)")
    lmp.add_argument("--skin", type=float, default=None, metavar="CM",
                     help="LAMMPS neighbour skin (default 0.8 × smallest radius)")
    lmp.add_argument("--dump-every", type=int, default=0, metavar="N",
                     help="also dump id x y vx vy omegaz every N steps to traj.dump")
    gsd = p.add_argument_group("gsd")
    gsd.add_argument("--frames", metavar="A:B",
                     help="frames to write, Python slice style (e.g. 0:100, ::10; default all)")
    gsd.add_argument("--no-chains", action="store_true",
                     help="no force-chain labels (every contact bond is of type 'contact')")
    p.set_defaults(func=main)


def main(args: argparse.Namespace) -> int:
    if args.format == "gsd":
        return _export_gsd(args)
    from tmill.io import lammps as lio

    _check_args(args)
    if args.from_run:
        from tmill.io import RunFile

        with RunFile(args.from_run) as rf:
            if rf.n_frames == 0:
                raise TmillError(f"{args.from_run}: the run file has no committed frames")
            if rf.variable:
                # The deck would continue the run without breakage: another model, silently.
                raise TmillError(f"{args.from_run}: its grains break ([breakage]), which LAMMPS "
                                 "cannot continue; export a frame of a run without breakage")
            if not -rf.n_frames <= args.frame < rf.n_frames:
                raise TmillError(f"--frame {args.frame}: the run has frames 0..{rf.n_frames - 1}")
            scene: SceneConfig = rf.scene
            state = lio.state_of_frame(rf.frame(args.frame))
        title = f"{scene.name}, frame {args.frame % rf.n_frames} of {args.from_run}"
    else:
        from tmill.paths import scene_path
        from tmill.scene import load_scene, parse_override

        overrides = dict(parse_override(o) for o in args.overrides)
        scene = load_scene(scene_path(args.scene), overrides=overrides)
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
    if args.frames is not None or args.no_chains:
        raise TmillError("--frames and --no-chains are for 'tmill export gsd RUN.h5'; LAMMPS "
                         "takes one frame: --from-run RUN.h5 --frame K")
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


def _check_gsd_args(args: argparse.Namespace) -> None:
    """Refuse the LAMMPS-only options and a missing run file before anything is computed."""
    lammps_only = {"--steps": args.steps is not None, "--set": bool(args.overrides),
                   "--from-run": bool(args.from_run), "--frame": args.frame is not None,
                   "--skin": args.skin is not None, "--dump-every": bool(args.dump_every)}
    given = [opt for opt, used in lammps_only.items() if used]
    if given:
        raise TmillError(f"{', '.join(given)}: only for 'tmill export lammps'; a GSD export "
                         "takes RUN.h5 [--out FILE.gsd] [--frames A:B] [--no-chains]")
    if not args.scene:
        raise TmillError("give the run file, e.g. 'tmill export gsd runs/mill-omega10.h5'")
    if args.scene.endswith(".toml"):
        raise TmillError(f"{args.scene}: a GSD export takes a run file (RUN.h5), not a scene; "
                         f"run it first with 'tmill run {args.scene}'")


def _export_gsd(args: argparse.Namespace) -> int:
    from tmill.commands.render import parse_frames
    from tmill.io import RunFile
    from tmill.io import gsd as gio
    from tmill.io.runfile import check_writable

    _check_gsd_args(args)
    gio.require_gsd()  # the install hint before the run is read
    out = Path(args.out) if args.out else Path(args.scene).with_suffix(".gsd")
    with RunFile(args.scene) as rf:
        if rf.n_frames == 0:
            raise TmillError(f"{args.scene}: the run file has no committed frames")
        picked = parse_frames(args.frames, rf.n_frames)
        if out.resolve() == rf.path.resolve():
            raise TmillError(f"--out {out}: that is the run file itself; choose FILE.gsd")
        check_writable(out, args.overwrite)  # before the chains are computed
        box = _box(rf, picked)
        chains = not args.no_chains and rf.has_contacts
        n = gio.write_gsd(out, _items(rf, picked, chains), box, overwrite=args.overwrite)
        grains = str(rf.n)
        if rf.variable:  # each GSD frame carries its own N
            count = rf.series("n_grains")[list(picked)] if len(picked) else [0]
            grains = f"{min(count)}–{max(count)}"
        note = "" if rf.has_contacts else " (the run recorded no contacts: no bonds, no chains)"
    print(f"wrote {out}: {n} frames of {grains} grains, 2D box {box[0]:g} × {box[1]:g} cm; bonds "
          f"'contact' and 'chain'{note}; open it in OVITO")
    return 0


def _box(rf: RunFile, picked: range) -> tuple[float, float]:
    """The GSD box: the drum, or without one the grains' reach over the frames written (a
    second read; frames of a run with breakage each with their own grains)."""
    import numpy as np

    from tmill.io import gsd as gio

    if rf.drum_diameter:
        return gio.box_of([], rf.radius, rf.drum_diameter)
    frames = [rf.frame(k) for k in picked]
    if not rf.variable:
        return gio.box_of([fr.position for fr in frames], rf.radius, None)
    if not frames:
        return gio.box_of(np.zeros((0, 2)), np.zeros(0), None)
    return gio.box_of(np.concatenate([fr.position for fr in frames]),
                      np.concatenate([fr.radius for fr in frames]), None)


def _items(rf: RunFile, picked: range, chains: bool) -> Iterator[Item]:
    """(frame, chain labels, chain bonds) of each picked frame, by the paper's rule."""
    fc = None
    if chains:
        from tmill.analysis.chains import ForceChains

        fc = ForceChains()
    for k in picked:
        frame = rf.frame(k)
        if fc is None:
            yield frame, None, None
        else:
            fc.compute_frame(frame)
            yield frame, fc.labels, fc.bonds
