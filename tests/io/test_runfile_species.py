"""Each grain's species in the run file: /particles/grains/species for scenes with species,
nothing new for scenes of one material, RunFile.species_id either way."""

from __future__ import annotations

import h5py
import numpy as np
import pytest

from helpers import datasets, row_frame, write_run
from tmill.io import RunFile
from tmill.scene import load_scene

RADIUS = np.full(5, 0.1)
SPECIES = np.array([1, 0, 1, 1, 0])
#: A tiny two-material drum, run for a few frames.
TWO = {
    "grains": {"seed": 3},
    "species": [
        {"name": "ball", "count": 4, "radius": [0.2, 0.2], "density": 7.8},
        {"name": "ore", "count": 40, "radius": [0.05, 0.1]},
    ],
    "mill": {"diameter": 2.5, "omega": 8.0},
    "run": {"settle_time": 0.01, "spinup_time": 0.005, "measure_time": 0.015,
            "frame_interval": 0.005},
}


def test_species_round_trip_through_a_synthetic_file(tmp_path):
    path = write_run(tmp_path / "s.h5", [row_frame()] * 2, RADIUS, species=SPECIES)
    with h5py.File(path, "r") as f:
        ds = f["/particles/grains/species"]
        assert ds.dtype == np.int32 and ds.shape == (5,) and "unit" not in ds.attrs
    with RunFile(path) as rf:
        assert rf.species_id.dtype == np.int32
        np.testing.assert_array_equal(rf.species_id, SPECIES)
        assert rf.species_names == ("ball", "ore")
        assert [s.count for s in rf.scene.species] == [2, 3]


def test_files_of_one_material_have_no_species_dataset(tmp_path):
    path = write_run(tmp_path / "one.h5", [row_frame()] * 2, RADIUS)
    assert not any(k.endswith("species") for k in datasets(path))
    with RunFile(path) as rf:
        assert rf.species_id.dtype == np.int32
        np.testing.assert_array_equal(rf.species_id, np.zeros(5, dtype=np.int32))
        assert rf.species_names == () and rf.scene.species == ()


@pytest.fixture(scope="module")
def species_run(tmp_path_factory):
    from tmill import runner

    scene = load_scene(TWO)
    out = tmp_path_factory.mktemp("species") / "two.h5"
    runner.execute(scene, out, progress=False)
    return scene, out


def test_a_run_stores_the_scene_species_and_reads_back_the_scene(species_run):
    scene, out = species_run
    with RunFile(out) as rf:
        assert rf.n_frames == 3 and rf.status == "complete"
        np.testing.assert_array_equal(rf.species_id, scene.species_id)
        np.testing.assert_array_equal(rf.mass, scene.mass)
        assert rf.scene == scene.config() and rf.species_names == ("ball", "ore")
        # The stored scene gives the same pair laws and, loaded again, the same grains.
        assert rf.scene.pair_contact(0, 1) == scene.pair_contact(0, 1)
        again = load_scene(rf.scene.to_dict())
    np.testing.assert_array_equal(again.position, scene.position)
    np.testing.assert_array_equal(again.species_id, scene.species_id)


def test_pyh5md_finds_the_species_element(species_run):
    pyh5md = pytest.importorskip("pyh5md", reason="pyh5md is not installed (pip install pyh5md)")
    scene, out = species_run
    with pyh5md.File(str(out), "r", locking=False) as f:
        element = pyh5md.element(f.particles_group("grains"), "species")
        assert element.element_type == "FixedElement"
        np.testing.assert_array_equal(element.value[...], scene.species_id)
