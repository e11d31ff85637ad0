"""Render + encode speed of an 800-grain frame sequence at 800×800, for each backend.

    python benchmarks/render_speed.py [--frames 150] [--size 800] [--backend ggui legacy]
                                      [--run RUN.h5]

Without ``--run`` the frames are synthetic: the paper's bed (800 grains, radii uniform in
[0.05, 0.11] cm, D = 8 cm) on a jittered triangular lattice in the lower part of the drum, with a
hydrostatic-like pressure (about a third of the grains above 1000 dyn, so bold) and contacts
between lattice neighbours, moved slightly every frame. Reported per backend, in frames/s:

- ``render``: :meth:`Renderer.render` with precomputed chain bonds and the caption;
- ``render+encode``: the same into an H.264 MP4 through :class:`FrameSink` (ffmpeg runs in its own
  process, so on a multi-core machine encoding overlaps rendering);
- ``+chains``: what ``tmill render`` does per frame: force chains by its rule
  (:func:`tmill.commands.render.chain_rule`, the paper's ForceChains), caption, render, encode.

The first frame (window creation, kernel compilation) is excluded from every figure.
"""

from __future__ import annotations

import argparse
import os
import platform
import tempfile
import time
from pathlib import Path

import numpy as np

from tmill.frame import Contacts, Frame


def synthetic_frames(n_frames: int, n: int = 800, seed: int = 1) -> list[Frame]:
    """``n_frames`` frames of an ``n``-grain bed in an 8 cm drum (cm, dyn), slowly jittering."""
    rng = np.random.default_rng(seed)
    spacing = 2 * 0.11
    pts = []
    row = 0
    y = -4.0 + 0.11
    while len(pts) < n:
        x = -4.0 + 0.11 + (row % 2) * 0.11
        while x < 4.0 and len(pts) < n:
            if np.hypot(x, y) < 4.0 - 0.11:
                pts.append((x, y))
            x += spacing
        y += spacing * np.sqrt(3) / 2
        row += 1
    base = np.array(pts)
    radius = rng.uniform(0.05, 0.11, n)
    top = base[:, 1].max()
    # Pressure grows with depth below the surface: ~50 dyn at the top, ~5000 at the bottom.
    p0 = 50.0 * (1.0 + 100.0 * ((top - base[:, 1]) / (top + 4.0)) ** 1.5)
    d = np.linalg.norm(base[:, None, :] - base[None, :, :], axis=2)
    i, j = np.nonzero(np.triu(d < 1.01 * spacing, k=1))
    frames = []
    for k in range(n_frames):
        pos = base + rng.normal(0.0, 0.004, base.shape)
        pressure = p0 * rng.lognormal(0.0, 0.4, n)
        fn = 0.5 * (pressure[i] + pressure[j]) / 3.0
        contacts = Contacts(i.astype(np.int32), j.astype(np.int32), fn, np.zeros_like(fn))
        frames.append(Frame(step=k * 2000, time=2.5 + 0.01 * k, position=pos, radius=radius,
                            pressure=pressure, contacts=contacts, drum_diameter=8.0,
                            drum_omega=10.0))
    return frames


def bench(backend: str, frames: list[Frame], size: int, scene: str) -> dict[str, float]:
    from tmill.commands.render import chain_rule
    from tmill.render import FrameSink, Renderer, make_caption, render_frame

    r = Renderer(size, backend)
    bonds_of = chain_rule()  # the renderer draws the bonds it is given; this is tmill render's
    fixed = bonds_of(frames[0])
    r.render(frames[0], fixed, make_caption(frames[0], scene))  # warm-up
    out: dict[str, float] = {"backend_active": 0.0}
    rest = frames[1:]
    t = time.perf_counter()
    for f in rest:
        r.render(f, fixed, make_caption(f, scene))
    out["render"] = len(rest) / (time.perf_counter() - t)
    with tempfile.TemporaryDirectory() as tmp:
        mp4 = Path(tmp) / "bench.mp4"
        with FrameSink(mp4, None, fps=30) as sink:
            sink.add(r.render(frames[0], fixed, make_caption(frames[0], scene)))
            t = time.perf_counter()
            for f in rest:
                sink.add(r.render(f, fixed, make_caption(f, scene)))
        out["render+encode"] = len(rest) / (time.perf_counter() - t)  # includes ffmpeg's finish
        with FrameSink(mp4, None, fps=30, overwrite=True) as sink:
            sink.add(render_frame(r, frames[0], scene, bonds=bonds_of))
            t = time.perf_counter()
            for f in rest:
                sink.add(render_frame(r, f, scene, bonds=bonds_of))
        out["+chains"] = len(rest) / (time.perf_counter() - t)
        out["mp4_kB"] = mp4.stat().st_size / 1e3
    out["n_bonds"] = float(len(fixed))
    print(f"{r.backend:7s} render {out['render']:6.1f} fps   render+encode "
          f"{out['render+encode']:6.1f} fps   +chains {out['+chains']:6.1f} fps   "
          f"({len(rest)} frames, {int(out['n_bonds'])} chain bonds, MP4 {out['mp4_kB']:.0f} kB)")
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--frames", type=int, default=150)
    ap.add_argument("--size", type=int, default=800)
    ap.add_argument("--backend", nargs="+", default=["ggui", "legacy"])
    ap.add_argument("--run", help="benchmark on the frames of this run file instead")
    args = ap.parse_args()
    if args.run:
        from tmill.io import RunFile

        with RunFile(args.run) as rf:
            frames = [rf.frame(k) for k in range(min(args.frames, rf.n_frames))]
            scene = str(rf.meta.get("scene_name", "run"))
    else:
        frames = synthetic_frames(args.frames)
        scene = "synthetic-800"
    print(f"{len(frames)} frames of {frames[0].n} grains at {args.size}×{args.size}; "
          f"{platform.processor() or platform.machine()}, {os.cpu_count()} CPUs")
    for b in args.backend:
        bench(b, frames, args.size, scene)


if __name__ == "__main__":
    main()
