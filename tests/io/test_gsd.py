"""GSD export (tmill.io.gsd, ``tmill export gsd``): what a GSD reader gets back is the run file's
frames, with the chain labels and bonds of ForceChains."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest

from helpers import SCENES, assert_one_line_error
from tmill.analysis.chains import ForceChains
from tmill.cli import main
from tmill.frame import Contacts, Frame
from tmill.io import RunFile
from tmill.io.gsd import CHAIN, CONTACT, bond_table, box_of
from tmill.scene import load_scene

hoomd = pytest.importorskip("gsd.hoomd", reason="gsd is not installed (pip install 'tmill[gsd]')")

SHORT = {"run.settle_time": 0.02, "run.spinup_time": 0.01, "run.measure_time": 0.02}


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    from tmill import runner

    path = tmp_path_factory.mktemp("gsd") / "small.h5"
    runner.execute(load_scene(SCENES / "tests" / "small-mill.toml", overrides=SHORT), path,
                   progress=False)
    return path


def pairs(group: np.ndarray) -> set[tuple[int, int]]:
    return {(int(a), int(b)) for a, b in group}


def test_export_reads_back_as_the_run(run, tmp_path):
    out = tmp_path / "small.gsd"
    assert main(["export", "gsd", str(run), "--out", str(out)]) == 0
    fc = ForceChains()
    with RunFile(run) as rf, hoomd.open(str(out), "r") as traj:
        assert len(traj) == rf.n_frames >= 3
        for k, g in enumerate(traj):
            f = rf.frame(k)
            fc.compute_frame(f)
            assert g.configuration.step == f.step and g.configuration.dimensions == 2
            np.testing.assert_array_equal(g.configuration.box, np.float32([3.2, 3.2, 0, 0, 0, 0]))
            p = g.particles
            assert p.N == rf.n and list(p.types) == ["grain"] and not p.typeid.any()
            np.testing.assert_array_equal(p.position[:, :2], f.position.astype(np.float32))
            assert not p.position[:, 2].any() and not p.velocity[:, 2].any()
            np.testing.assert_array_equal(p.velocity[:, :2], f.velocity.astype(np.float32))
            np.testing.assert_array_equal(p.diameter, (2 * f.radius).astype(np.float32))
            np.testing.assert_array_equal(g.log["particles/radius"], f.radius)
            np.testing.assert_array_equal(g.log["particles/pressure"], f.pressure)
            np.testing.assert_array_equal(g.log["particles/chain_label"], fc.labels)
            np.testing.assert_array_equal(g.log["time"], [f.time])
            check_bonds(g, f, fc.bonds)


def check_bonds(g, f: Frame, chain_bonds: np.ndarray) -> None:
    """Bonds: every grain–grain contact once, the chain bonds typed "chain", forces per bond."""
    assert list(g.bonds.types) == ["contact", "chain"]
    group, typeid = g.bonds.group, g.bonds.typeid
    assert g.bonds.N == len(group) == len(typeid) == len(g.log["bonds/fn"])
    c = f.contacts
    grain = c.j >= 0
    contacts = pairs(np.sort(np.stack([c.i[grain], c.j[grain]], axis=1), axis=1))
    assert len(chain_bonds) > 0, "the test drum should have chains"
    assert pairs(group) == contacts | pairs(chain_bonds)
    assert pairs(group[typeid == CHAIN]) == pairs(chain_bonds)
    fn = {(int(min(a, b)), int(max(a, b))): v
          for a, b, v in zip(c.i[grain], c.j[grain], c.fn[grain], strict=True)}
    for (a, b), v in zip(group, g.log["bonds/fn"], strict=True):
        assert v == fn[(int(a), int(b))]


def test_frames_and_no_chains(run, tmp_path):
    out = tmp_path / "pick.gsd"
    assert main(["export", "gsd", str(run), "--out", str(out), "--frames", "1:3",
                 "--no-chains"]) == 0
    with RunFile(run) as rf, hoomd.open(str(out), "r") as traj:
        assert [g.configuration.step for g in traj] == [int(s) for s in rf.step[1:3]]
        for g in traj:
            assert "particles/chain_label" not in g.log
            assert (g.bonds.typeid == CONTACT).all()


def test_bond_table_adds_chain_bonds_that_are_not_contacts():
    c = Contacts(np.array([0, 2, 1], np.int32), np.array([1, -1, 2], np.int32),
                 np.array([5.0, 7.0, 3.0]), np.array([0.5, 0.7, 0.3]))
    f = Frame(step=0, time=0.0, position=np.zeros((4, 2)), radius=np.full(4, 0.1),
              pressure=np.zeros(4), contacts=c)
    t = bond_table(f, np.array([[2, 1], [3, 0]]))
    assert [tuple(p) for p in t["group"]] == [(0, 1), (1, 2), (0, 3)]  # the wall contact dropped
    assert list(t["typeid"]) == [CONTACT, CHAIN, CHAIN]
    np.testing.assert_array_equal(t["fn"], [5.0, 3.0, np.nan])


def test_box_without_a_drum_holds_every_grain():
    pos = np.array([[[1.0, 0.5], [-2.0, 0.0]], [[0.0, 3.0], [0.0, 0.0]]])
    lx, ly = box_of(pos, np.array([0.1, 0.2]), None)
    assert lx == pytest.approx(2 * 2.2 + 0.4) and ly == pytest.approx(2 * 3.1 + 0.4)
    assert box_of(pos, np.array([0.1, 0.2]), 8.0) == (8.0, 8.0)


@pytest.mark.cli
def test_missing_gsd_is_one_line_with_the_install_hint(run, tmp_path):
    out = str(tmp_path / "x.gsd")
    code = ("import sys; sys.modules['gsd'] = None; from tmill.cli import main; "
            f"sys.exit(main(['export', 'gsd', {str(run)!r}, '--out', {out!r}]))")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert_one_line_error(r, 'pip install "tmill[gsd]"')
    assert not (tmp_path / "x.gsd").exists()


@pytest.mark.parametrize("args, needle", [
    (["--steps", "3"], "--steps: only for 'tmill export lammps'"),
    (["--out", "RUN"], "the run file itself"),
    (["--frames", "9:"], "selects no frames"),
])
def test_gsd_errors_are_one_line(run_cli, run, args, needle):
    args = [str(run) if a == "RUN" else a for a in args]
    assert_one_line_error(run_cli("export", "gsd", run, *args), needle)
