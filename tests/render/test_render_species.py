"""Renders of runs with species: the grains of all but the most numerous species get a coloured
ring (the balls of a ball mill), named in the caption; runs of one material are drawn as always.
Pixel probes on the legacy backend (it runs everywhere), as in test_render.py."""

from __future__ import annotations

import numpy as np
import pytest

from helpers import write_run
from tmill.frame import Contacts, Frame
from tmill.render import Renderer, View, layout, outline_width
from tmill.render.colours import SPECIES_RINGS, species_rings

SIZE = 320
TOL = 2
#: Three grains: 0 a "ball" (pressure above the bold threshold), 1 and 2 "ore".
POS = np.array([[-1.5, -1.0], [0.0, -1.0], [1.5, -1.0]])
RADIUS = np.array([0.5, 0.4, 0.4])
PRESSURE = np.array([3000.0, 50.0, 3000.0])
SPECIES = np.array([0, 1, 1])
RED = np.array(SPECIES_RINGS[0][1])


def frame(time: float = 0.0) -> Frame:
    return Frame(step=1, time=time, position=POS, radius=RADIUS, pressure=PRESSURE,
                 contacts=Contacts.empty(), drum_diameter=8.0, drum_omega=2.0)


def test_the_less_numerous_species_are_ringed():
    rings = species_rings(SPECIES, ("ball", "ore"))
    assert rings.mask.tolist() == [True, False, False] and rings.legend == "red rings: ball"
    np.testing.assert_array_equal(rings.colours[0], RED)
    three = species_rings(np.array([2, 1, 1, 0, 1]), ("a", "b", "c"))
    assert three.mask.tolist() == [True, False, False, True, False]
    assert three.legend == "red rings: a, orange rings: c"
    assert species_rings(np.zeros(3, dtype=np.int32), ()) is None
    assert species_rings(np.zeros(3, dtype=np.int32), ("grains",)) is None


def test_layout_puts_the_ring_outside_the_bold_outline():
    rings = species_rings(SPECIES, ("ball", "ore"))
    plain, view = layout(frame(), None, SIZE)
    ringed, _ = layout(frame(), None, SIZE, rings=rings)
    # One more disc: the ball's ring, at its full radius, after the drum's two.
    assert len(ringed.radii) == len(plain.radii) + 1
    r = RADIUS[0] * view.px_per_cm
    w = float(outline_width(np.array([r]))[0])
    assert ringed.radii[2] == pytest.approx(r) and ringed.colours[2].tolist() == RED.tolist()
    assert ringed.radii[3] == pytest.approx(r - w)  # the bold outline inside the ring
    assert ringed.radii[-3] == pytest.approx(r - 2 * w)  # the fill inside both
    # The ore is drawn as without rings.
    np.testing.assert_array_equal(ringed.radii[-2:], plain.radii[-2:])
    np.testing.assert_array_equal(ringed.colours[-2:], plain.colours[-2:])


@pytest.fixture(scope="module")
def legacy():
    r = Renderer(SIZE, backend="legacy")
    yield r
    r.close()


def ring_probe(view, k: int = 0) -> tuple[int, int]:
    """The pixel half-way across grain k's ring."""
    r = RADIUS[k] * view.px_per_cm
    w = float(outline_width(np.array([r]))[0])
    x = POS[k] + [(r - 0.5 * w) / view.px_per_cm, 0.0]
    return tuple(view.to_image(x))


def test_ring_pixels_have_the_ring_colour(legacy):
    rings = species_rings(SPECIES, ("ball", "ore"))
    f = frame()
    view = legacy.view(f)
    img = legacy.render(f, rings=rings)
    assert np.abs(img[ring_probe(view)].astype(int) - RED).max() <= TOL
    # Without rings that pixel is the bold grain's dark outline.
    assert legacy.render(f)[ring_probe(view)].max() < 90


def test_cli_rings_the_balls_of_a_species_run(tmp_path, capsys):
    from tmill.cli import main

    frames = [{"position": POS, "pressure": PRESSURE, "pairs": np.zeros((0, 2)), "fn": []}] * 2
    run = write_run(tmp_path / "two.h5", frames, RADIUS, species=SPECIES)
    out, plain = tmp_path / "rings.png", tmp_path / "plain.png"
    for path, extra in ((out, []), (plain, ["--no-species"])):
        assert main(["render", str(run), "--snapshot", "0", "--out", str(path), "--size",
                     str(SIZE), "--backend", "legacy", *extra]) == 0
    capsys.readouterr()
    import imageio.v2 as imageio

    view = View.fit(frame(), SIZE)
    ringed, unringed = imageio.imread(out), imageio.imread(plain)
    assert np.abs(ringed[ring_probe(view)][:3].astype(int) - RED).max() <= TOL
    assert unringed[ring_probe(view)][:3].max() < 90
