"""Rendering a run whose grains break: each frame is drawn with its own grains, and the species
rings (per grain id) are picked by the frame's ids."""

from __future__ import annotations

import numpy as np
from variable_helpers import IDS, write_variable_run

from tmill.io import RunFile
from tmill.render import BOLD_PRESSURE, layout
from tmill.render.colours import species_rings


def test_each_frame_is_laid_out_with_its_own_grains_and_rings(tmp_path):
    run = write_variable_run(tmp_path / "v.h5", with_species=True)
    with RunFile(run.path) as rf:
        rings = species_rings(rf.species_id, rf.species_names)
        assert rings is not None and rings.mask.shape == (rf.n,)
        for k in range(rf.n_frames):
            f = rf.frame(k)
            draw, _ = layout(f, np.array([[0, 1]]), 200, rings=rings)
            ringed = int(rings.mask[f.ids].sum())
            bold = int((f.pressure > BOLD_PRESSURE).sum())
            assert len(draw.radii) == 2 + ringed + bold + len(IDS[k])
            marked = draw.colours[2:2 + ringed]
            np.testing.assert_array_equal(marked, rings.colours[f.ids][rings.mask[f.ids]])


def test_pieces_beyond_the_rings_get_none(tmp_path):
    """A live render's rings come from the scene's initial grains: a piece has no ring."""
    run = write_variable_run(tmp_path / "v.h5", with_species=True)
    with RunFile(run.path) as rf:
        f = rf.frame(-1)
        initial = species_rings(rf.species_id[:6], rf.species_names)
    draw, _ = layout(f, None, 200, rings=initial)
    ringed = int(initial.mask[f.ids[f.ids < 6]].sum())
    bold = int((f.pressure > BOLD_PRESSURE).sum())
    assert len(draw.radii) == 2 + ringed + bold + f.n
