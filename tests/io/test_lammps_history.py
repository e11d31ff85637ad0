"""The history contact laws in ``tmill export lammps``: the deck names LAMMPS' gran/hooke/history
and gran/hertz/history with the scene's numbers, at the pair and at every wall."""

from __future__ import annotations

import pytest

from helpers import SCENES, assert_one_line_error
from tmill.errors import SceneError
from tmill.io import lammps as lio
from tmill.scene import load_scene

SMALL = SCENES / "tests" / "small-mill.toml"
TWO = SCENES / "tests" / "two-discs.toml"

def commands(deck: str) -> list[str]:
    """Deck commands with runs of spaces collapsed and comments dropped."""
    out = []
    for ln in deck.splitlines():
        ln = ln.split("#", 1)[0].strip()
        if ln:
            out.append(" ".join(ln.split()))
    return out


def deck_of(scene) -> list[str]:
    return commands(lio.input_deck(scene, lio.state_of_scene(scene), 10))


# ------------------------------------------------------------------------------------------------
# The deck
# ------------------------------------------------------------------------------------------------


@pytest.mark.parametrize("model, pair, wall", [
    ("hooke_history", "gran/hooke/history", "hooke/history"),
    ("hertz_history", "gran/hertz/history", "hertz/history"),
])
def test_history_models_name_their_lammps_styles_at_pair_and_drum(model, pair, wall):
    sc = load_scene(SMALL, overrides={"contact.model": model})
    deck = deck_of(sc)
    kt = repr(8e6 * 2 / 7)  # the default k_t: 2/7 of the normal stiffness
    law = f"8000000 {kt} 800 3000 0.5 1"
    assert f"pair_style {pair} {law}" in deck
    assert f"fix drum all wall/gran/region {wall} {law} region drum" in deck
    assert not any("limit_damping" in c for c in deck)


def test_history_deck_carries_stiffness_t_gamma_t_and_clamp():
    sc = load_scene(SMALL, overrides={"contact.model": "hooke_history",
                                      "contact.stiffness_t": 1.5e6, "contact.gamma_t": 400.0,
                                      "contact.mu": 0.3, "contact.clamp_normal": True})
    deck = deck_of(sc)
    law = "8000000 1500000 800 400 0.3 1 limit_damping"
    assert f"pair_style gran/hooke/history {law}" in deck
    assert f"fix drum all wall/gran/region hooke/history {law} region drum" in deck


def test_hertz_numbers_pass_through_and_straight_walls_get_the_same_law():
    sc = load_scene({
        "grains": {"positions": [[0.0, 0.2]], "radii": [0.1]},
        "walls": [{"point": [0.0, 0.0], "normal": [0.0, 1.0]},
                  {"point": [1.0, 0.0], "normal": [-1.0, 1.0]}],
        "contact": {"model": "hertz_history", "stiffness": 1.2e9, "gamma_n": 1.2e5,
                    "gamma_t": 6.0e4, "stiffness_t": 3.0e8},
        "integrator": {"dt": 1e-7},
        "run": {"settle_time": 0.0, "spinup_time": 0.0, "measure_time": 0.0},
    })
    deck = deck_of(sc)
    law = "1200000000 300000000 120000 60000 0.5 1"
    assert f"pair_style gran/hertz/history {law}" in deck
    for k in (0, 1):
        assert f"fix wall{k} all wall/gran/region hertz/history {law} region wall{k}" in deck
    assert not any(c.startswith("region drum") for c in deck)


def test_a_zero_tangential_spring_is_refused_before_anything_is_written(run_cli, tmp_path):
    sc = load_scene(TWO, overrides={"contact.model": "hooke_history", "contact.stiffness_t": 0.0})
    with pytest.raises(SceneError, match="contact.stiffness_t"):
        lio.input_deck(sc, lio.state_of_scene(sc), 10)
    out = tmp_path / "deck"
    r = run_cli("export", "lammps", TWO, "--out", out, "--set", "contact.model=hooke_history",
                "--set", "contact.stiffness_t=0")
    assert_one_line_error(r, "contact.stiffness_t", "k_t > 0")
    assert not out.exists() or not any(out.iterdir())
    # without friction the spring never acts, and the deck is fine
    frictionless = load_scene(TWO, overrides={"contact.model": "hooke_history",
                                              "contact.stiffness_t": 0.0, "contact.mu": 0.0})
    assert "pair_style gran/hooke/history 8000000 0 800 3000 0 1" in deck_of(frictionless)
