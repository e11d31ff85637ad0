"""The run file of a run whose grains break (a variable number of grains): RunWriter's
variable-N layout, RunFile reading it, truncation, --resume, and ordinary files unchanged."""

from __future__ import annotations

import shutil

import h5py
import numpy as np
import pytest
from test_h5md import check_h5md
from variable_helpers import (
    IDS,
    breakages,
    disc,
    fines_mass,
    full_radius,
    make_frame,
    observables,
    species_of,
    write_variable_run,
    writer,
)

from helpers import assert_same_datasets, datasets, row_frame, write_run
from tmill.errors import OutputError, RunFileError
from tmill.frame import Breakages, Frame
from tmill.io import RunFile
from tmill.io.runfile import RunWriter

PER_GRAIN = ("position", "velocity", "angle", "omega", "pressure")


def assert_same_breakages(a: Breakages, b: Breakages) -> None:
    for name, _ in Breakages.EVENT_FIELDS + Breakages.PIECE_FIELDS:
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name), err_msg=name)


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    return write_variable_run(tmp_path_factory.mktemp("var") / "v.h5", with_species=True,
                              with_collisions=True)


def test_frames_read_back_with_their_own_grains(run):
    rad = full_radius()
    with RunFile(run.path) as rf:
        assert rf.variable and rf.n_frames == 5 and rf.n == 18
        for k, written in enumerate(run.frames):
            fr = rf.frame(k)
            assert fr.ids.dtype == np.int64 and fr.n == len(IDS[k])
            np.testing.assert_array_equal(fr.ids, IDS[k])
            for q in PER_GRAIN:
                np.testing.assert_array_equal(getattr(fr, q), getattr(written, q), err_msg=q)
            for q in ("i", "j", "fn", "ft"):
                np.testing.assert_array_equal(getattr(fr.contacts, q),
                                              getattr(written.contacts, q))
            # Radius, mass and inertia by id: a piece at its full size while it grows.
            np.testing.assert_array_equal(fr.radius, [rad[i] for i in IDS[k]])
            np.testing.assert_allclose(fr.mass, disc(fr.radius)[0], rtol=1e-15)
            np.testing.assert_allclose(fr.inertia, disc(fr.radius)[1], rtol=1e-12)
            assert fr.fines_mass == pytest.approx(fines_mass(k), rel=1e-15)
            assert_same_breakages(fr.breakages, breakages(k))


def test_the_per_id_tables_and_lookups_by_id(run):
    rad, species = full_radius(), species_of()
    with RunFile(run.path) as rf:
        ids = np.arange(rf.n)
        np.testing.assert_array_equal(rf.radius, [rad[i] for i in ids])
        np.testing.assert_array_equal(rf.species_id, [species[i] for i in ids])
        assert rf.species_id.dtype == np.int32
        # Piece 14 broke before any frame held it: its row comes from its event alone.
        np.testing.assert_allclose(rf.inertia[14], disc(rad[14])[1], rtol=1e-12)
        # The collisions' i, j are ids: they index the tables directly.
        events = rf.collisions()
        assert events.i.max() >= 12
        np.testing.assert_array_equal(rf.mass[events.i], disc(rf.radius[events.i])[0])


def test_padded_series_ids_and_observables(run):
    with RunFile(run.path) as rf:
        ids = rf.series("id")
        n = rf.series("n_grains")
        assert ids.shape == (5, 12) and ids.dtype == np.int64
        np.testing.assert_array_equal(n, [len(x) for x in IDS])
        for k, row in enumerate(IDS):
            np.testing.assert_array_equal(ids[k, : len(row)], row)
            assert (ids[k, len(row):] == -1).all()
        pos = rf.series("position")
        assert pos.shape == (5, 12, 2)
        for k in range(5):
            assert np.isnan(pos[k, n[k]:]).all() and np.isfinite(pos[k, : n[k]]).all()
            np.testing.assert_array_equal(rf.series("pressure")[k, : n[k]],
                                          run.frames[k].pressure)
        np.testing.assert_allclose(rf.series("fines_mass"), [fines_mass(k) for k in range(5)])


def test_breakages_over_a_range_are_renumbered(run):
    with RunFile(run.path) as rf:
        assert_same_breakages(rf.breakages(), Breakages.concat([breakages(k) for k in range(5)]))
        assert_same_breakages(rf.breakages(2, 5),
                              Breakages.concat([breakages(k) for k in (2, 3, 4)]))
        assert len(rf.breakages(3, 4)) == 0 and len(rf.breakages(4, 99)) == 3


def test_units_of_the_new_datasets(run):
    with h5py.File(run.path, "r") as f:
        assert f["/breakage/parent_radius"].attrs["unit"] == b"cm"
        assert f["/breakage/energy"].attrs["unit"] == b"g cm+2 s-2"
        assert f["/breakage/piece_mass"].attrs["unit"] == b"g"
        assert f["/observables/fines_mass/value"].attrs["unit"] == b"g"
        assert "unit" not in f["/observables/n_grains/value"].attrs
        assert f["/particles/grains/id/value"].fillvalue == -1
        assert np.isnan(f["/particles/grains/position/value"].fillvalue)
        # Every time series shares the frames' step and time (H5MD's hard links).
        assert f["/particles/grains/id/step"] == f["/frames/step"]
        assert f["/observables/n_grains/time"] == f["/frames/time"]


def test_the_file_conforms_to_h5md_and_pyh5md_reads_the_ids(run):
    assert check_h5md(run.path) == 5
    pyh5md = pytest.importorskip("pyh5md", reason="pyh5md is not installed (pip install pyh5md)")
    with pyh5md.File(str(run.path), "r", locking=False) as f:
        grains = f.particles_group("grains")
        ids, pos = pyh5md.element(grains, "id"), pyh5md.element(grains, "position")
        assert ids.element_type == pos.element_type == "TimeElement"
        row = ids.value[-1]
        np.testing.assert_array_equal(row[row != ids.value.fillvalue], IDS[-1])
        np.testing.assert_array_equal(pos.value[-1][: len(IDS[-1])], run.frames[-1].position)


def test_an_ordinary_run_file_has_no_new_datasets(tmp_path):
    path = write_run(tmp_path / "o.h5", [row_frame()] * 2, np.full(5, 0.1))
    assert not [k for k in datasets(path)
                if any(w in k for w in ("/id/", "n_grains", "fines_mass", "breakage"))]
    with h5py.File(path, "r") as f:
        assert set(f) == {"h5md", "parameters", "frames", "particles", "observables",
                          "contacts"}
        assert set(f["/particles/grains"]) == {"box", "radius", "mass", "inertia", *PER_GRAIN}
        assert set(f["/observables"]) == {"drum_omega", "wall_torque", "wall_work",
                                          "kinetic_energy"}
        assert f["/particles/grains/radius"].chunks is None  # contiguous, as always
        ds = f["/particles/grains/position/value"]
        assert ds.maxshape == (None, 5, 2) and ds.chunks == (1, 5, 2)
    with RunFile(path) as rf:
        assert not rf.variable and rf.frame(0).ids is None and rf.frame(0).breakages is None
        for ask in (lambda: rf.series("id"), lambda: rf.series("n_grains"), rf.breakages):
            with pytest.raises(RunFileError, match="fixed number of grains"):
                ask()


def test_a_frame_that_fails_half_way_is_cut_off(tmp_path):
    """A frame wider than all before it that fails after its series and id rows were written
    leaves the file as it was; the good frame after it gives the uninterrupted file."""
    ref = write_variable_run(tmp_path / "ref.h5", with_species=True).path
    good = [make_frame(k) for k in range(5)]
    w = writer(tmp_path / "cut.h5", with_species=True)
    for k in range(4):
        w.append(good[k], observables(k))
    table = good[4].breakages
    bad = Breakages(**{name: getattr(table, name) for name, _ in
                       Breakages.EVENT_FIELDS + Breakages.PIECE_FIELDS}
                    | {"piece_radius": np.append(table.piece_radius, 0.01)})
    wide = make_frame(4)
    ids = np.append(wide.ids, [40, 41])  # two more grains than frame 4: the width grows to 14
    wider = Frame(**{**wide.__dict__, "ids": ids, "breakages": bad,
                     **{q: np.concatenate([getattr(wide, q), getattr(wide, q)[:2]])
                        for q in (*PER_GRAIN, "radius", "mass", "inertia")}})
    with pytest.raises((TypeError, ValueError)):
        w.append(wider, observables(4))
    assert w.frames == 4
    f = w._f  # the writer's own handle: the file cannot be opened twice in one process
    assert f["/particles/grains/id/value"].shape == (4, 10)
    assert f["/particles/grains/velocity/value"].shape == (4, 10, 2)
    assert f["/particles/grains/radius"].shape == (13,) and f["/breakage/step"].shape == (3,)
    assert f["/breakage/piece_radius"].shape == (8,) and f["/frames/step"].shape == (4,)
    w.append(good[4], observables(4))
    w.close()
    assert_same_datasets(ref, tmp_path / "cut.h5")


def test_a_frame_without_ids_is_refused_before_anything_is_written(tmp_path):
    w = writer(tmp_path / "no-ids.h5")
    w.append(make_frame(0), observables(0))
    fr = make_frame(1)
    with pytest.raises(ValueError, match="ids"):
        w.append(Frame(**{**fr.__dict__, "ids": None}), observables(1))
    with pytest.raises(ValueError, match="ascending"):
        w.append(Frame(**{**fr.__dict__, "ids": fr.ids[::-1].copy()}), observables(1))
    w.close()
    with RunFile(tmp_path / "no-ids.h5") as rf:
        assert rf.n_frames == 1


def test_room_is_checked_for_a_variable_frame(tmp_path, monkeypatch):
    w = writer(tmp_path / "full.h5")
    w.append(make_frame(0), observables(0))
    monkeypatch.setattr(w, "_room", lambda: 1000.0)
    with pytest.raises(OutputError, match="frames 0..0 are intact"):
        w.append(make_frame(1), observables(1))
    w.close()
    with RunFile(tmp_path / "full.h5") as rf:
        assert rf.n_frames == 1 and rf.n == 6


@pytest.mark.parametrize("keep, width, issued", [(0, 6, 6), (2, 7, 8), (3, 10, 13)])
def test_reopen_truncates_every_dataset_and_resumes_bitwise(tmp_path, keep, width, issued):
    ref = write_variable_run(tmp_path / "ref.h5", with_species=True,
                             with_collisions=True).path
    part = write_variable_run(tmp_path / "part.h5", with_species=True, with_collisions=True,
                              status="interrupted").path
    RunWriter.reopen(part, keep).close("interrupted")
    with RunFile(part) as rf:
        assert rf.n_frames == keep and rf.n == issued
        assert rf.series("id").shape == (keep, width)
        assert len(rf.breakages()) == sum(len(breakages(k)) for k in range(keep))
    w = RunWriter.reopen(part, keep)
    for k in range(keep, 5):
        w.append(make_frame(k, with_collisions=True), observables(k))
    w.close()
    assert_same_datasets(ref, part)


def test_a_kill_during_a_wider_frame_leaves_the_frames_before_it(tmp_path, monkeypatch):
    """A copy of the file after each dataset write or resize of a frame that widens the series
    and issues ids is what a kill at that moment leaves (tests/io/test_h5md.py): the frames
    before it, whole."""
    path = tmp_path / "w.h5"
    w = writer(path, with_species=True, with_collisions=True)
    for k in range(2):
        w.append(make_frame(k, with_collisions=True), observables(k))
    snapshots: list = []

    def snapshot(real):
        def wrapped(self, *args, **kw):
            out = real(self, *args, **kw)
            snapshots.append(tmp_path / f"kill{len(snapshots)}.h5")
            shutil.copyfile(path, snapshots[-1])
            return out
        return wrapped

    monkeypatch.setattr(h5py.Dataset, "__setitem__", snapshot(h5py.Dataset.__setitem__))
    monkeypatch.setattr(h5py.Dataset, "resize", snapshot(h5py.Dataset.resize))
    w.append(make_frame(2, with_collisions=True), observables(2))
    monkeypatch.undo()
    w.close()
    assert len(snapshots) > 20
    for snap in snapshots:
        assert check_h5md(snap) == 2, snap
        with RunFile(snap) as rf:
            assert rf.n_frames == 2 and rf.frame(1).n == 7
            assert len(rf.breakages()) == 1
    with RunFile(path) as rf:
        assert rf.n_frames == 3 and rf.frame(2).n == 10


def test_a_frame_with_incomplete_pieces_is_not_committed(tmp_path):
    path = write_variable_run(tmp_path / "v.h5").path
    with h5py.File(path, "a") as f:  # as a kill during the last flush may leave it
        f["/breakage/piece_mass"].resize(9, axis=0)
    with RunFile(path) as rf:
        assert rf.n_frames == 4
