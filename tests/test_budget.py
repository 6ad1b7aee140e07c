"""Energy budget (Config.budget): closure, signs, and the gravity term's exact form."""

import h5py
import numpy as np
import pytest

from mpsjax import Config, Params, Schemes, report, scenes, simulate
from mpsjax.operators import FLUID

DT = 2e-3


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    """Coarse standing wave (dx = 0.04 m, 0.3 s, fixed dt) with every scheme, the
    collision model, the clamp and particle shifting on; viscosity raised to 1e-3 m^2/s so that its
    dissipation is far above round-off."""
    path = str(tmp_path_factory.mktemp("budget") / "budget.h5")
    scene = scenes.build("standing-wave", dx=0.04)
    config = Config(schemes=Schemes.parse("all", shifting=True), dt=DT, adaptive_dt=False, t_end=0.3,
                    output_every=0.1, budget=True)
    result = simulate(scene, config, Params(viscosity=1e-3), out=path, progress=False)
    return result, path


def _mechanical_energy_change(result):
    scene = result.scene
    fluid = scene.kind == FLUID
    m = scene.particle_mass
    e0 = 0.5 * m * np.sum(scene.velocity[fluid] ** 2) + m * scene.g * np.sum(scene.position[fluid, 1])
    return result.steps["kinetic"] + result.steps["potential"] - e0


def test_every_mechanism_is_accounted_with_all_schemes_on(run):
    result, _ = run
    assert result.budget_names == ("gravity", "viscosity", "collision", "pressure", "p_min", "clamp", "ds",
                                   "shifting")


def test_mechanisms_sum_to_the_change_of_mechanical_energy(run):
    result, _ = run
    total = sum(result.budget().values())
    measured = _mechanical_energy_change(result)
    # closure is exact algebra (sum of u_bar . du_m = Delta E_k; Delta E_p = m g dt sum v);
    # round-off: E_p ~ 1.2e3 J/m summed over 150 steps in float64 -> ~1e-13 J/m per step.
    # 1e-9 J/m is far below the mechanisms themselves (>= 1e-2 J/m here).
    np.testing.assert_allclose(total, measured, rtol=0, atol=1e-9)
    assert np.abs(measured[-1]) > 1e-3  # the test is not vacuous: the energy does change


def test_viscosity_never_adds_energy(run):
    result, _ = run
    viscosity = result.steps["budget"][:, result.budget_names.index("viscosity")]
    # u . L[u] summed over a symmetric pair sum is -1/2 sum w |u_j - u_i|^2 <= 0; the
    # work is charged at u_bar = u^k + O(dt), so a step may differ from it by
    # O(dt^2 |a|^2) m: bounded by 1e-3 of the mean dissipation per step.
    assert viscosity.sum() < 0
    assert viscosity.max() <= 1e-3 * abs(viscosity.mean())


def test_gravity_term_is_the_symplectic_euler_exchange_error(run):
    # With fixed dt, W_g + Delta E_p telescopes to (m g dt / 2) * sum_fluid (v(T) - v(0)).
    result, _ = run
    scene = result.scene
    fluid = scene.kind == FLUID
    v_end = np.asarray(result.state.velocity)[fluid, 1]
    expected = 0.5 * scene.particle_mass * scene.g * DT * np.sum(v_end - scene.velocity[fluid, 1])
    assert result.budget()["gravity"][-1] == pytest.approx(expected, rel=1e-9, abs=1e-12)


def test_walls_at_rest_do_no_work(run):
    # the budget has no wall term because fixed walls neither move nor change velocity
    result, _ = run
    walls = result.scene.kind != FLUID
    np.testing.assert_array_equal(np.asarray(result.state.position)[walls], result.scene.position[walls])
    np.testing.assert_array_equal(np.asarray(result.state.velocity)[walls], 0.0)


def test_hdf5_budget_group_matches_the_run_and_the_report_closes(run):
    result, path = run
    with h5py.File(path, "r") as f:
        assert f["budget/time"].shape == result.steps["time"].shape
        for name, series in result.budget().items():
            np.testing.assert_allclose(f[f"budget/{name}"][:], series, rtol=1e-12, atol=1e-12)
    b = report.report(path)["budget"]
    assert abs(b["closure_error"]) < 1e-9
    assert set(b["mechanisms"]) == set(result.budget_names)


def test_budget_is_off_by_default(tmp_h5):
    scene = scenes.build("hydrostatic", dx=0.04, width=0.2, depth=0.2)
    result = simulate(scene, Config(t_end=0.02, output_every=0.02, dt=4e-3), out=tmp_h5, progress=False)
    assert result.steps["budget"].shape[1] == 0
    with h5py.File(tmp_h5, "r") as f:
        assert "budget" not in f
    with pytest.raises(ValueError, match="budget"):
        result.budget()


@pytest.mark.slow  # CI budget: see docs/development.md
def test_the_piston_does_work_only_while_it_moves(tmp_h5):
    # solitary-wave piston (dx = 0.02 m, 1.6 m flume) run past the end of its stroke
    scene = scenes.build("solitary-wave", dx=0.02, length=1.6)
    stop = scene.info["paddle_duration"]
    config = Config(dt=2e-3, adaptive_dt=False, t_end=round(stop + 0.1, 3), output_every=0.5, budget=True)
    result = simulate(scene, config, out=tmp_h5, progress=False)
    assert result.budget_names[-1] == "wall_motion"
    work = result.steps["budget"][:, -1]
    after = result.steps["time"] > stop + 2e-3
    assert after.sum() > 10
    np.testing.assert_array_equal(work[after], 0.0)  # a wall at rest does no work
    # while moving it pushes the water: it must supply at least the energy of the
    # solitary wave, (8/(3 sqrt 3)) rho g H^1.5 h^1.5 = 2.5 J/m for H/h = 0.3
    # (docs/benchmarks.md section 2.4); measured 8.5 J/m (the wave plus the water it lifts into it)
    assert work.sum() > 2.5
    total = result.steps["budget"].sum(axis=1).cumsum()
    np.testing.assert_allclose(total, _mechanical_energy_change(result), rtol=0, atol=1e-9)
