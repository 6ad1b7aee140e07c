"""Driver contract: overflow redo, resume, errors, HDF5 layout."""

import h5py
import json
import numpy as np
import pytest

from mpsjax import Config, ConfigError, Schemes, SimulationError, scenes, simulate, simulation
from mpsjax.io import RunFileError
from mpsjax.step import Model

CFG = dict(dt=2e-3, t_end=0.2, output_every=0.05, schemes=Schemes.parse("MPS-HS-HL-ECS-GC-DS"))


def small():
    return scenes.build("hydrostatic", width=0.24, depth=0.24, dx=0.02)


@pytest.fixture(scope="module")
def ample():
    """The reference run, default capacity (shared: each run here costs ~10 s of compile)."""
    return simulate(small(), Config(**CFG), progress=False)


def test_overflow_reallocates_and_matches_ample_capacity(ample):
    # capacity_multiplier 1: the initial pair count exactly; the first compression overflows
    tight = simulate(small(), Config(**CFG, capacity_multiplier=1.0), progress=False)
    assert tight.stats["reallocations"] >= 1
    np.testing.assert_allclose(tight.state.position, ample.state.position, rtol=0, atol=1e-10)
    np.testing.assert_allclose(tight.state.pressure, ample.state.pressure, rtol=1e-8, atol=1e-6)


def test_packed_copies_of_a_lattice_are_the_lattice_sizing():
    # on the tank's square lattice the most pairs any particle has are the lattice counts
    # within 2.1 l0 and 3.1 l0 (12 and 28, kernels.lattice_distances); 1.15x of them
    # (14, 33) is under the lattice sizing (18, 36), which the first chunk therefore keeps
    scene = small()
    model = Model.build(scene, Config(**CFG))
    state = model.initial_state(scene)
    nbrs = model.allocate(state, model.lattice_capacity)
    assert model.pair_counts(state.position, nbrs) == (12, 28)
    assert simulation.fit_packed_slots(model, state, nbrs) == (18, 36)
    # a copy that ran out grows 1.15x over what it had, the other keeps its slots
    assert simulation.fit_packed_slots(model, state, nbrs, crowded=(False, True)) == (18, 42)


def test_crowded_packed_copies_widen_and_the_list_keeps_its_slots(ample, monkeypatch):
    # packed copies one slot short of the lattice counts within re_pnd = re_grad = 2.1 l0
    # (12) and re_lap = 3.1 l0 (28), and no measured count to size them from: the tank's
    # interior rows crowd both at the first step
    short = (11, 27)
    monkeypatch.setattr(Model, "packed_slots", lambda self, capacity: self.packed or short)
    monkeypatch.setattr(Model, "pair_counts", lambda self, position, nbrs: (0, 0))
    run = simulate(small(), Config(**CFG), progress=False)
    assert run.stats["packed_slots"] == (13, 32)  # each widened once, by GROWTH = 1.15
    assert run.stats["capacity"] == ample.stats["capacity"]  # the list keeps its slots
    # the same sums, grouped differently: rounding only (as the reallocation test above)
    np.testing.assert_allclose(run.state.position, ample.state.position, rtol=0, atol=1e-10)
    np.testing.assert_allclose(run.state.pressure, ample.state.pressure, rtol=1e-8, atol=1e-6)


def test_a_run_with_a_file_reads_its_frames_from_it(ample, tmp_h5):
    # the frames are not held while the run goes (memory would grow with every frame);
    # Run.frames reads the file's, which are the frames a run without a file holds
    run = simulate(small(), Config(**CFG), out=tmp_h5, progress=False)
    assert run.memory_frames is None and ample.memory_frames is not None
    assert run.frames.keys() == ample.frames.keys()
    np.testing.assert_array_equal(run.frames["time"], ample.frames["time"])  # 0, 0.05, ..., 0.2
    np.testing.assert_array_equal(run.frames["step"], ample.frames["step"])
    np.testing.assert_array_equal(run.frames["position"], ample.frames["position"])  # same steps, float64 file


def test_resume_gives_the_same_final_state(ample, tmp_h5):
    simulate(small(), Config(**{**CFG, "t_end": 0.1}), out=tmp_h5, progress=False)
    resumed = simulate(small(), Config(**CFG), resume=tmp_h5, progress=False)
    np.testing.assert_allclose(resumed.state.position, ample.state.position, rtol=0, atol=1e-10)
    np.testing.assert_allclose(resumed.state.velocity, ample.state.velocity, rtol=0, atol=1e-8)
    with h5py.File(tmp_h5) as f:
        assert f["frames/time"][-1] == pytest.approx(0.2)
        assert np.all(np.diff(f["energy/time"][:]) > 0)  # no duplicated step records
        assert f.attrs["status"] == "completed"


def test_resume_into_another_file_leaves_the_first_untouched(ample, tmp_path):
    first, second = str(tmp_path / "a.h5"), str(tmp_path / "b.h5")
    simulate(small(), Config(**{**CFG, "t_end": 0.1}), out=first, progress=False)
    with open(first, "rb") as f:
        before = f.read()
    resumed = simulate(small(), Config(**CFG), resume=first, out=second, progress=False)
    with open(first, "rb") as f:
        assert f.read() == before  # A is not appended to
    np.testing.assert_allclose(resumed.state.position, ample.state.position, rtol=0, atol=1e-10)
    with h5py.File(second) as f:  # B holds the whole run, 0 to 0.2 s
        assert f["frames/time"][0] == 0 and f["frames/time"][-1] == pytest.approx(0.2)


def test_resume_refuses_an_existing_other_file(tmp_path):
    first, second = str(tmp_path / "a.h5"), str(tmp_path / "b.h5")
    simulate(small(), Config(**{**CFG, "t_end": 0.02}), out=first, progress=False)
    open(second, "w").close()
    with pytest.raises(ConfigError, match="b.h5 exists"):
        simulate(small(), Config(**CFG), resume=first, out=second, progress=False)


def test_resume_refuses_a_run_of_another_scene(tmp_h5):
    simulate(small(), Config(**{**CFG, "t_end": 0.02}), out=tmp_h5, progress=False)
    with pytest.raises(RunFileError, match="scene 'hydrostatic', not 'dam-break'"):
        simulate(scenes.build("dam-break", dx=0.04), Config(**CFG), resume=tmp_h5, progress=False)


def test_a_failed_run_keeps_its_last_good_state(tmp_h5):
    """A fixed dt far beyond the CFL limit: the run stops (by its CFL check or, first, a
    blow-up: either is a failure; tests/test_stability.py pins the CFL message) and the
    file keeps the last good state."""
    scene = scenes.build("dam-break", dx=0.0146)
    scene.velocity_scale = 0.1  # get past the up-front check: the run itself must catch it
    cfg = Config(dt=8e-3, adaptive_dt=False, t_end=0.5, output_every=0.04, schemes=Schemes.parse("MPS-HS-HL-ECS-GC-DS"))
    with pytest.raises(SimulationError, match="CFL|non-finite|left the domain") as err:
        simulate(scene, cfg, out=tmp_h5, progress=False)
    assert err.value.step > 0 and err.value.time > 0
    with h5py.File(tmp_h5) as f:
        assert f.attrs["status"].startswith("failed")
        assert np.all(np.isfinite(f["frames/position"][-1]))  # the last good state was kept


def test_hdf5_layout(tmp_h5):
    scene = small()
    simulate(scene, Config(**CFG), out=tmp_h5, progress=False)
    with h5py.File(tmp_h5) as f:
        for key in ("config", "scene", "mpsjax_version", "kinds", "l0", "rho", "g"):
            assert key in f.attrs
        assert json.loads(f.attrs["kinds"]) == {"fluid": 0, "wall": 1, "dummy": 2, "moving_wall": 3}
        n = scene.n
        frames = f["frames/time"].shape[0]
        assert frames == 5  # t = 0, 0.05, ..., 0.2
        assert f["frames/position"].shape == (frames, n, 2)
        assert f["frames/pressure"].shape == (frames, n)
        assert f["frames/kind"].shape == (n,)
        steps = f["energy/time"].shape[0]
        assert steps == 100
        for name in ("solver/cg_iterations", "solver/cg_residual", "solver/rebuilds", "energy/kinetic",
                     "energy/potential", "probes/time"):
            assert f[name].shape == (steps,)
        probe = [k for k in f["probes"] if k.startswith("pressure_")][0]
        assert "x" in f["probes"][probe].attrs and "y" in f["probes"][probe].attrs


def test_float32_run_takes_no_sliver_steps_at_output_times():
    # float32 particles, float64 clock: every chunk ends on its output time without a
    # leftover step of ~1e-11 s, whose 1/dt terms (HS source, DS) once blew the run up
    scene = scenes.build("standing-wave", dx=0.05)
    config = Config(schemes=Schemes.parse("MPS-HS-HL-ECS-GC-DS"), dt=1e-3, t_end=0.1, output_every=0.01,
                    dtype="float32", cg_tol=1e-6)
    run = simulate(scene, config, progress=False)
    dt = run.steps["dt"]
    assert len(dt) >= 100 and dt.min() > 0.5 * dt.max()  # even splits of each 0.01 s interval
    np.testing.assert_allclose(run.frames["time"][-1], 0.1, rtol=1e-12)
