"""Tests of tmill.render: pixel tests on synthetic frames for both backends, fallback, video, CLI.

Both backends run in this one process: a GGUI window and ``ti.GUI`` coexist (checked here), and a
second GGUI window (another size) can be created after the first. Tests that need GGUI are marked
``ggui`` and skip where no Vulkan device can be created (tests/conftest.py); the legacy backend
and the fallback run everywhere. The real no-Vulkan fallback runs in a fresh interpreter
(``subprocess``; never fork a process that has started Taichi) with the Vulkan loader pointed at a
missing driver manifest.

Colour tolerance: 2 levels of 255 per channel at a disc's centre. Both backends are handed the
scale's exact 8-bit colour; GGUI returns it exactly (8-bit UNORM swap chain) and ``ti.GUI`` returns
it through its float buffer, so only rounding (±1) separates them. Antialiasing (``ti.GUI`` only)
touches pixels within a pixel of an edge, which is why probes sit at least 2 px inside a feature.
"""

from __future__ import annotations

import os
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest

from tmill.errors import OutputError, TmillError
from tmill.frame import Contacts, Frame
from tmill.render import (
    BACKGROUND,
    DEFAULT_SCALE,
    DRUM_COLOUR,
    FrameSink,
    Renderer,
    RenderError,
    layout,
    make_caption,
    outline_width,
    render_frame,
    render_frames,
)

SIZE = 320
BACKENDS = [pytest.param("ggui", marks=pytest.mark.ggui), "legacy"]
TOL = 2  # colour levels of 255, see module docstring
DARK = 90  # "dark": every channel below this (the darkest grain colour, viridis' bottom, is 84+)

# Grains of the synthetic frame (cm, dyn). Asymmetric in x and y so a flipped image fails.
GRAINS = {
    "soft": ((-2.0, -1.0), 0.3, 50.0),
    "bold": ((0.0, -1.0), 0.3, 3000.0),
    "chain_a": ((-1.5, 1.5), 0.3, 5000.0),
    "chain_b": ((1.5, 1.5), 0.3, 5000.0),
    "free": ((2.5, -2.5), 0.25, 0.0),
    "crushed": ((-0.5, -2.8), 0.25, 1.0e5),
    "mid": ((1.2, -1.8), 0.2, 300.0),
}
NAMES = list(GRAINS)


def idx(name: str) -> int:
    return NAMES.index(name)


def synthetic_frame(drum: float | None = 8.0, time: float = 1.25, omega: float = 2.0) -> Frame:
    pos = np.array([g[0] for g in GRAINS.values()], dtype=np.float64)
    rad = np.array([g[1] for g in GRAINS.values()])
    p = np.array([g[2] for g in GRAINS.values()])
    return Frame(step=100, time=time, position=pos, radius=rad, pressure=p,
                 contacts=Contacts.empty(), drum_diameter=drum, drum_omega=omega)


BONDS = np.array([[idx("chain_a"), idx("chain_b")]])


@pytest.fixture(scope="module", params=BACKENDS)
def renderer(request):
    r = Renderer(SIZE, backend=request.param)
    assert r.backend == request.param
    yield r
    r.close()


@pytest.fixture(scope="module")
def picture(renderer):
    frame = synthetic_frame()
    return frame, renderer.view(frame), renderer.render(frame, bonds=BONDS, caption="")


def pixel(img: np.ndarray, rc) -> np.ndarray:
    return img[int(rc[0]), int(rc[1])].astype(int)


def test_image_shape_and_type(picture):
    _, _, img = picture
    assert img.shape == (SIZE, SIZE, 3) and img.dtype == np.uint8


@pytest.mark.parametrize("name", ["soft", "bold", "free", "crushed", "mid"])
def test_centre_colour_matches_scale(picture, name):
    frame, view, img = picture
    k = idx(name)
    want = DEFAULT_SCALE.rgb8(frame.pressure[k]).astype(int)
    got = pixel(img, view.to_image(frame.position[k]))
    assert np.abs(got - want).max() <= TOL, (name, got, want)


def _ring_probe(frame, view, k, angle):
    """Point in the middle of where a bold outline of grain k would be."""
    r_px = frame.radius[k] * view.px_per_cm
    depth = 0.5 * float(outline_width(r_px)) / view.px_per_cm  # cm inward from the rim
    rr = frame.radius[k] - depth
    return frame.position[k] + rr * np.array([np.cos(angle), np.sin(angle)])


@pytest.mark.parametrize("angle", np.linspace(0, 2 * np.pi, 8, endpoint=False))
def test_bold_grain_has_dark_outline_soft_grain_none(picture, angle):
    frame, view, img = picture
    bold = pixel(img, view.to_image(_ring_probe(frame, view, idx("bold"), angle)))
    assert bold.max() < DARK, bold
    k = idx("soft")
    soft = pixel(img, view.to_image(_ring_probe(frame, view, k, angle)))
    want = DEFAULT_SCALE.rgb8(frame.pressure[k]).astype(int)
    # No outline: the fill colour, or (ti.GUI antialiasing ~1 px at the rim) a blend of it with
    # the white background, so never darker than the fill.
    assert (soft >= want - TOL).all(), (soft, want)


def test_bond_pixels_are_dark(picture):
    frame, view, img = picture
    a, b = frame.position[idx("chain_a")], frame.position[idx("chain_b")]
    gap = [a + s * (b - a) for s in np.linspace(0.2, 0.8, 13)]  # between the two discs
    for p in gap:
        assert pixel(img, view.to_image(p)).max() < DARK, p
    # ... and it is a line, not a band: 6 px above it is background again.
    above = view.to_image(0.5 * (a + b)) - np.array([6, 0])
    assert (pixel(img, above) == BACKGROUND).all()


def test_background_and_drum(picture):
    frame, view, img = picture
    # Outside the drum: corners on the caption-free diagonals and the middle of each side.
    for rc in [(SIZE // 2, 3), (SIZE // 2, SIZE - 4), (3, SIZE // 2), (8, SIZE - 8)]:
        assert (pixel(img, rc) == BACKGROUND).all(), rc
    # Inside the drum, away from grains: background too.
    assert (pixel(img, view.to_image(np.array([0.0, 3.0]))) == BACKGROUND).all()
    # The drum wall: a dark grey ring just outside R = 4 cm.
    ring = max(2.0, SIZE / 266.0) / view.px_per_cm
    got = pixel(img, view.to_image(np.array([-(4.0 + 0.5 * ring), 0.0])))
    assert np.abs(got - np.array(DRUM_COLOUR)).max() <= 40, got


@pytest.mark.ggui
def test_backends_agree():
    frame = synthetic_frame()
    a = Renderer(SIZE, "ggui").render(frame, BONDS, caption=make_caption(frame, "synthetic"))
    b = Renderer(SIZE, "legacy").render(frame, BONDS, caption=make_caption(frame, "synthetic"))
    # ti.GUI antialiases edges, GGUI does not, so edge pixels differ by up to half the contrast;
    # a pixel painted differently (a disc or line in one, not the other) differs by more.
    differ = (np.abs(a.astype(int) - b.astype(int)).max(axis=2) > 128).mean()
    assert differ < 1e-3, differ


def test_caption_and_colour_bar_drawn(renderer):
    frame = synthetic_frame()
    plain = renderer.render(frame, caption="")
    captioned = renderer.render(frame, caption=make_caption(frame, "synthetic"))
    corner = (slice(0, 30), slice(0, 80))  # outside the drum (R = 138 px about the centre)
    assert (plain[corner] == BACKGROUND).all()
    assert (captioned[corner].max(axis=2) < DARK).any()  # text pixels
    # The colour bar (bottom right) shows the scale's exact end colours.
    row = plain[SIZE - 40 : SIZE - 5, SIZE // 2 :]
    lo, hi = DEFAULT_SCALE.rgb8(0.0), DEFAULT_SCALE.rgb8(1e9)
    assert (row == lo).all(axis=2).any() and (row == hi).all(axis=2).any()


def test_no_drum_fits_bounding_box(renderer):
    frame = synthetic_frame(drum=None)
    view = renderer.view(frame)
    img = renderer.render(frame)
    lo = (frame.position - frame.radius[:, None]).min(axis=0)
    hi = (frame.position + frame.radius[:, None]).max(axis=0)
    span = view.to_canvas(np.stack([lo, hi]))
    assert span.min() >= 0 and span.max() <= SIZE
    assert np.isclose((span[1] - span[0]).max(), 0.86 * SIZE)
    k = idx("free")  # the grain at the bounding box's corner is drawn
    want = DEFAULT_SCALE.rgb8(0.0).astype(int)
    assert np.abs(pixel(img, view.to_image(frame.position[k])) - want).max() <= TOL


def test_y_up_orientation(renderer):
    """A grain high in the drum is in the upper half of the image, one on the left in the left."""
    frame = synthetic_frame()
    view = renderer.view(frame)
    row, col = view.to_image(np.array([[-3.0, 3.0]]))[0]
    assert row < SIZE // 2 and col < SIZE // 2


def test_bad_size_and_backend():
    for bad in (100, 0, 8000, 800.0):
        with pytest.raises(RenderError) as err:
            Renderer(bad)
        assert "\n" not in str(err.value)
    with pytest.raises(RenderError):
        Renderer(64, backend="opengl")


def test_bad_bonds(renderer):
    with pytest.raises(RenderError):
        renderer.render(synthetic_frame(), bonds=np.array([[0, 99]]))


def test_forced_fallback_notice_once(monkeypatch, capsys):
    import tmill.render as render
    import tmill.render.ggui as ggui

    def no_vulkan(size):
        raise RuntimeError("Vulkan must be available for GGUI")

    monkeypatch.setattr(ggui, "GGUIBackend", no_vulkan)
    monkeypatch.setattr(render, "_fallback_noticed", False)
    r1 = Renderer(64)
    r2 = Renderer(64, backend="auto")
    assert r1.backend == r2.backend == "legacy"
    err = capsys.readouterr().err
    assert err.count("GGUI unavailable") == 1 and "Vulkan" in err
    with pytest.raises(RenderError, match="legacy"):
        Renderer(64, backend="ggui")
    frame = synthetic_frame()
    img = r1.render(frame)
    view = r1.view(frame)
    k = idx("soft")
    want = DEFAULT_SCALE.rgb8(frame.pressure[k]).astype(int)
    assert np.abs(pixel(img, view.to_image(frame.position[k])) - want).max() <= TOL


# The start of a fresh-interpreter snippet: one bold grain in a drum, as frame f.
FRESH_FRAME = """
        import numpy as np
        from tmill.frame import Contacts, Frame
        from tmill.render import Renderer
        f = Frame(0, 0.0, np.zeros((1, 2)), np.array([0.5]), np.array([2e3]), Contacts.empty(),
                  drum_diameter=8.0)
"""


def _run_fresh(code: str, cwd: Path, **env: str) -> subprocess.CompletedProcess:
    full = dict(os.environ, **env)
    repo = Path(__file__).resolve().parents[2]
    full["PYTHONPATH"] = os.pathsep.join([str(repo), full.get("PYTHONPATH", "")])
    return subprocess.run([sys.executable, "-c", textwrap.dedent(code)], env=full, cwd=cwd,
                          capture_output=True, text=True, timeout=120)


@pytest.mark.cli
def test_real_fallback_without_vulkan(tmp_path):
    """No Vulkan driver at all (fresh interpreter): every way in falls back to legacy, says so once,
    and rendering imports no tmill.analysis (the renderer draws the bonds it is given)."""
    code = FRESH_FRAME + """
        import sys
        from pathlib import Path
        from tmill.render import live_renderer, render_frames
        for _ in range(2):
            r = Renderer(64)
            img = r.render(f)
        print("BACKEND", r.backend, img.shape, render_frames([f], lambda im: None, size=64))
        sink, on_frame = live_renderer(None, "x", size=64, png_dir=Path("png"))
        on_frame(f)
        sink.close()
        print("LIVE", on_frame.backend, sorted(m for m in sys.modules if "tmill.analysis" in m))
        """
    none = str(tmp_path / "none.json")
    res = _run_fresh(code, tmp_path, VK_ICD_FILENAMES=none, VK_DRIVER_FILES=none)
    assert res.returncode == 0, res.stderr
    assert "BACKEND legacy (64, 64, 3) legacy" in res.stdout
    assert "LIVE legacy []" in res.stdout
    assert res.stderr.count("GGUI unavailable") == 1


@pytest.mark.cli
@pytest.mark.ggui
def test_ggui_sizes_switch_and_exit_cleanly(tmp_path):
    """Renderers of different sizes take turns with the one GGUI window; the process exits with
    status 0 (two live GGUI windows segfault at exit) and leaves no imgui.ini behind."""
    res = _run_fresh(
        FRESH_FRAME + """
        for size in (160, 64, 160):
            r = Renderer(size, "ggui")
            img = r.render(f)
            assert img.shape == (size, size, 3)
            assert (img[size // 2, size // 2] == r.scale.rgb8(2e3)).all()
        print("OK")
        """,
        tmp_path,
    )
    assert res.returncode == 0, res.stderr[-2000:]
    assert "OK" in res.stdout
    assert not (tmp_path / "imgui.ini").exists()


def test_mp4_and_png_sink(tmp_path, renderer):
    frames = [synthetic_frame(time=0.1 * k, omega=10.0) for k in range(12)]
    mp4, pngs = tmp_path / "v.mp4", tmp_path / "png"
    with FrameSink(mp4, pngs, fps=24) as sink:
        for f in frames:
            sink.add(render_frame(renderer, f, "synthetic"))
    assert mp4.exists() and not (tmp_path / "v.part.mp4").exists()
    import imageio.v2 as imageio

    with imageio.get_reader(mp4, format="FFMPEG") as reader:
        decoded = [im for im in reader]
    assert len(decoded) == 12
    assert decoded[0].shape == (SIZE, SIZE, 3)
    assert len(sorted(pngs.glob("frame_*.png"))) == 12
    # Never overwrite without being asked.
    with pytest.raises(OutputError):
        FrameSink(mp4, None)
    with pytest.raises(OutputError):
        FrameSink(None, pngs)
    with FrameSink(mp4, None, overwrite=True) as sink:
        sink.add(decoded[0])
    with pytest.raises(OutputError):
        FrameSink(tmp_path / "v.avi", None)


def test_sink_rejects_odd_frames(tmp_path):
    sink = FrameSink(None, tmp_path / "p")
    with pytest.raises(ValueError):
        sink.add(np.zeros((100, 100, 3), np.uint8))
    sink.close()


def test_layout_draw_order():
    """Drum ring, drum interior, dark discs under bold grains, then every grain's fill."""
    frame = synthetic_frame()
    draw, view = layout(frame, None, SIZE)
    n_bold = int((frame.pressure > 1000).sum())
    assert len(draw.radii) == 2 + n_bold + frame.n
    assert draw.radii[0] > draw.radii[1] == pytest.approx(4.0 * view.px_per_cm)
    fills = draw.radii[2 + n_bold :]
    r_px = frame.radius * view.px_per_cm
    bold = frame.pressure > 1000
    assert np.allclose(fills[~bold], r_px[~bold]) and (fills[bold] < r_px[bold]).all()


def test_bonds_from_the_caller(renderer):
    """The renderer draws the bonds it is handed (array or bonds_of callable); the CLI's chain
    rule is the paper's (tmill.analysis.chains defaults): a straight loaded triple is a chain."""
    from tmill.commands.render import chain_rule

    pos = np.array([[-0.6, 0.0], [0.0, 0.0], [0.6, 0.0], [0.0, 2.0]])
    contacts = Contacts(np.array([0, 1], np.int32), np.array([1, 2], np.int32),
                        np.array([2000.0, 2000.0]), np.zeros(2))
    frame = Frame(0, 0.0, pos, np.full(4, 0.3), np.array([2000.0, 4000.0, 2000.0, 5.0]),
                  contacts, drum_diameter=8.0)
    bonds = chain_rule()(frame)
    assert {tuple(sorted(b)) for b in bonds.tolist()} == {(0, 1), (1, 2)}
    assert chain_rule(False) is None
    view = renderer.view(frame)
    # The gap between grains 0 and 1 is only the overlap region; probe the line on grain 1's fill.
    probe = view.to_image(np.array([0.15, 0.0]))
    for given in (bonds, lambda f: bonds):
        assert pixel(render_frame(renderer, frame, "chain", given), probe).max() < DARK
    plain = render_frame(renderer, frame, "chain")  # no bonds given: no lines
    want = DEFAULT_SCALE.rgb8(frame.pressure[1]).astype(int)
    assert np.abs(pixel(plain, probe) - want).max() <= TOL


def test_render_frames_one_loop(renderer):
    """render_frames: per frame the caption (scene name or callable) and bonds_of, images in order
    to a callback, the backend's name back; no frames, no renderer."""
    frames = [synthetic_frame(time=0.1 * k) for k in range(3)]
    seen, images = [], []
    backend = render_frames(frames, images.append, size=SIZE, backend=renderer.backend,
                            caption="synthetic", bonds_of=lambda f: seen.append(f.time) or BONDS)
    assert backend == renderer.backend and seen == [0.0, 0.1, 0.2]
    want = [renderer.render(f, BONDS, make_caption(f, "synthetic")) for f in frames]
    assert all(np.array_equal(a, b) for a, b in zip(images, want, strict=True))
    render_frames(frames[:1], images.append, SIZE, renderer.backend, caption=lambda f: "")
    assert np.array_equal(images[-1], renderer.render(frames[0], caption=""))
    assert render_frames([], images.append, backend="ggui") is None


# ---------------------------------------------------------------------------------------------
# CLI


@pytest.fixture(scope="module")
def run_file(tmp_path_factory):
    from tmill.io.runfile import RunMeta, RunWriter
    from tmill.scene import resolve

    path = tmp_path_factory.mktemp("run") / "synthetic.h5"
    f0 = synthetic_frame()
    scene = resolve({"name": "synthetic-omega02", "grains": {"count": f0.n},
                     "mill": {"diameter": 8.0, "omega": 2.0}})
    meta = RunMeta(scene=scene)
    static = {"radius": f0.radius, "mass": np.ones(f0.n), "inertia": np.ones(f0.n)}
    with RunWriter(path, meta, static) as w:
        for k in range(6):
            f = synthetic_frame(time=0.05 * k)
            f = Frame(k * 5000, f.time, f.position + [0.0, 0.01 * k], f.radius, f.pressure,
                      f.contacts, velocity=np.zeros((f.n, 2)), angle=np.zeros(f.n),
                      omega=np.zeros(f.n), drum_diameter=8.0, drum_omega=2.0)
            w.append(f, {"drum_omega": 2.0, "wall_torque": 0.0})
    return path


def cli(*argv: str) -> int:
    from tmill.cli import main

    return main([str(a) for a in argv])


def test_cli_video_and_snapshot(run_file, tmp_path, capsys):
    out = tmp_path / "v.mp4"
    assert cli("render", run_file, "--out", out, "--size", 160, "--frames", "1:5",
               "--backend", "legacy") == 0
    import imageio.v2 as imageio

    with imageio.get_reader(out, format="FFMPEG") as reader:
        assert sum(1 for _ in reader) == 4
    assert cli("render", run_file, "--out", out, "--size", 160) == 2  # exists, no --overwrite
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--overwrite" in err[0]
    snap = tmp_path / "s.png"
    assert cli("render", run_file, "--snapshot", 0.11, "--out", snap, "--size", 160) == 0
    assert "frame 2 " in capsys.readouterr().out  # t = 0.10 is nearest to 0.11
    from PIL import Image

    assert Image.open(snap).size == (160, 160)


@pytest.mark.parametrize(
    "args",
    [
        ["--out", "x.mp4", "--size", "100"],
        ["--out", "x.mp4", "--frames", "9:20"],
        ["--out", "x.mp4", "--frames", "a:b"],
        ["--out", "x.avi"],
        ["--snapshot", "5.0", "--out", "x.png"],
        ["--snapshot", "0.1", "--out", "x.mp4"],
        ["--out", "x.mp4", "--fps", "0"],
        [],
    ],
)
def test_cli_bad_arguments(run_file, tmp_path, capsys, args):
    args = [a if not a.startswith("x.") else str(tmp_path / a) for a in args]
    assert cli("render", run_file, *args) == 2
    err = capsys.readouterr().err.strip()
    assert err and "\n" not in err and "Traceback" not in err


def test_cli_bad_file(tmp_path, capsys):
    bad = tmp_path / "bad.h5"
    bad.write_text("not hdf5")
    assert cli("render", bad, "--out", tmp_path / "x.mp4") == 2
    assert cli("render", tmp_path / "missing.h5", "--out", tmp_path / "x.mp4") == 2
    assert len(capsys.readouterr().err.strip().splitlines()) == 2


def test_live_renderer(tmp_path):
    from tmill.render import live_renderer

    out = tmp_path / "live.mp4"
    calls = []
    sink, on_frame = live_renderer(out, "synthetic", size=160, backend="legacy",
                                   bonds_of=lambda f: calls.append(f.time) or BONDS)
    assert on_frame.renderer is None  # created at the first frame, after the engine's ti.init
    try:
        for k in range(3):
            on_frame(synthetic_frame(time=0.1 * k))
    finally:
        sink.close()
    assert calls == [0.0, 0.1, 0.2] and on_frame.backend == "legacy"
    import imageio.v2 as imageio

    with imageio.get_reader(out, format="FFMPEG") as reader:
        assert sum(1 for _ in reader) == 3
    with pytest.raises(TmillError):
        live_renderer(out, "synthetic")  # exists
    for bad in ({"size": 100}, {"backend": "opengl"}):  # refused before any file is made
        with pytest.raises(RenderError):
            live_renderer(tmp_path / "never.mp4", "synthetic", png_dir=tmp_path / "p", **bad)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["live.mp4"]


@pytest.mark.cli
def test_run_render_matches_offline_render(tmp_path):
    """``tmill run --render`` and ``tmill render`` of the same run give the same video (one code
    path: the run loop calls the same renderer on each recorded frame)."""
    repo = Path(__file__).resolve().parents[2]
    scene = repo / "scenes" / "tests" / "small-mill.toml"
    if not scene.exists():
        pytest.skip("small-mill test scene not present")
    path = os.pathsep.join([str(repo), os.environ.get("PYTHONPATH", "")])
    env = dict(os.environ, PYTHONPATH=path)

    def tmill(*args):
        return subprocess.run([sys.executable, "-m", "tmill", *map(str, args)], cwd=tmp_path,
                              env=env, capture_output=True, text=True, timeout=300)

    res = tmill("run", scene, "--out", "r.h5", "--render", "live.mp4", "--quiet")
    assert res.returncode == 0, res.stderr[-2000:]
    res = tmill("render", "r.h5", "--out", "offline.mp4", "--size", 800)
    assert res.returncode == 0, res.stderr[-2000:]
    import imageio.v2 as imageio

    with imageio.get_reader(tmp_path / "live.mp4", format="FFMPEG") as a, \
            imageio.get_reader(tmp_path / "offline.mp4", format="FFMPEG") as b:
        live, offline = [im for im in a], [im for im in b]  # list() trips on len() = inf
    from tmill.io import RunFile

    with RunFile(tmp_path / "r.h5") as rf:
        assert len(live) == len(offline) == rf.n_frames > 0
    assert all(np.array_equal(x, y) for x, y in zip(live, offline, strict=True))
    assert not (tmp_path / "imgui.ini").exists()
