"""Coarse standing wave (dx = 0.025 m, 2 periods) with the full preset against theory."""

import numpy as np
import pytest

from mpsjax import Config, Schemes, io, report, scenes, simulate
from mpsjax.theory import StandingWave
from mpsjax.scenes.standing_wave import flat_potential_energy


def test_flat_potential_energy_of_full_rows():
    # 4 rows of 10 particles, dx = 0.1: E_p = rho dx^2 g * 10 * (0.05 + 0.15 + 0.25 + 0.35)
    assert flat_potential_energy(40, 1.0, 0.1, 1000.0, 10.0) == pytest.approx(1000 * 0.01 * 10 * 10 * 0.8)


@pytest.mark.parametrize("dx, dt", [
    (0.02, 5e-4),   # the seed's step scaled with dx: 2x it halves the energy kept at 10 s (FINE_DX)
    (0.01, 1e-3),   # 4x the seed's 2.5e-4 s: rms_error_3T and energy at 10 s kept (FINE_DX)
    (0.005, 5e-4),  # 4x the seed's step scaled with dx, at the same Courant number as dx 0.01 m
])
def test_default_step_is_four_seed_steps_at_fine_resolution_only(dx, dt):
    scene = scenes.build("standing-wave", dx=dx)
    assert scene.defaults["dt"] == pytest.approx(dt, rel=1e-12)
    assert scene.info["seed_dt"] == pytest.approx(2.5e-4 * dx / 0.01, rel=1e-12)


def test_initial_gauges_read_the_initial_surface():
    scene = scenes.build("standing-wave", dx=0.01)
    from mpsjax.report import surface_profile

    fluid = scene.kind == 0
    g = scene.gauges
    xs = np.array([gg.x for gg in g])
    y = np.arange(g[0].y_lo, g[0].y_hi, 0.005)
    eta = surface_profile(scene.position, fluid, scene.l0, xs, y, np.array([gg.normalisation for gg in g])) - g[0].reference
    # centre trough -a, wall crest +a; column heights are rounded to whole particles (dx/2)
    # and the gauge kernel (h = 1.2 dx) smooths the cosine (a (1 - cos(k 2h)) ~ 0.3 mm)
    np.testing.assert_allclose(eta, [-0.05, 0.05], atol=0.5 * scene.l0 + 0.001)


@pytest.fixture(scope="module")
def run_file(tmp_path_factory):
    path = str(tmp_path_factory.mktemp("sw") / "sw.h5")
    scene = scenes.build("standing-wave", dx=0.025)
    period = scene.info["period"]
    simulate(scene, Config(dt=6.25e-4, t_end=round(2 * period, 3), output_every=0.05,
                           schemes=Schemes.parse("MPS-HS-HL-ECS-GC-DS")), out=path, progress=False)
    return path


@pytest.fixture(scope="module")
def metrics(run_file):
    return report.report(run_file)


# Measured on this fixture (dx 0.025 m, 20 rows over the depth, 2 periods, default preset,
# 2026-12-20): rms_error_3T 0.259 a, frequency ratio 1.016, amplitude ratio 0.76,
# energy_retention_profile 0.47 (the coarse wave is damped to ~0.7 of its amplitude).


def test_centre_elevation_follows_theory(metrics):
    # Bound 0.35 a: a wave of half the amplitude exactly in phase already gives
    # 0.5 a / sqrt(2) = 0.354 a; one that lost the wave or went out of phase ~0.7 a.
    assert metrics["rms_error_3T"] < 0.35


def test_wave_oscillates_at_the_theory_frequency(metrics):
    # omega from the dispersion relation (docs/benchmarks.md 1.3); 3 % holds a g or depth
    # error of 6 % out (omega ~ sqrt(g k tanh k d)); measured 1.6 % fast at this dx
    assert metrics["fit_3T_frequency_ratio"] == pytest.approx(1.0, abs=0.03)


def test_wave_amplitude_and_energy_are_damped_but_kept(metrics):
    # two-sided: neither created (> 1) nor lost to the level of a badly over-damped step
    assert 0.6 < metrics["amplitude_ratio"] < 0.95  # measured 0.76
    assert 0.3 < metrics["energy_retention_profile"] < 0.7  # measured 0.47 (~ amplitude^2)


def test_fit_leaves_less_than_the_raw_error(metrics):
    # the fit starts from the theory itself (A = s = 1, lambda = b = 0), so least squares
    # cannot end above rms_error_3T; a damped run needs a positive decay rate
    assert metrics["rms_error_3T_fitted"] < metrics["rms_error_3T"]
    assert metrics["fit_3T_decay_rate"] > 0


def test_report_until_the_end_is_the_whole_report(run_file, metrics):
    cut = report.report(run_file, until=metrics["t_end"])
    for key in ("steps", "rms_error_3T", "energy_retention", "energy_retention_profile", "amplitude_ratio"):
        assert cut[key] == metrics[key], key


def test_report_until_one_period_sees_nothing_after_it(run_file):
    data = io.read(run_file)
    info = data["attrs"]["scene_info"]
    period = float(info["period"])
    cut = report.report(run_file, until=period)
    t = data["probes/time"]
    early = t <= period
    assert cut["steps"] == early.sum() and period - 0.05 < cut["t_end"] <= period  # frames every 0.05 s
    wave = StandingWave(length=info["length"], depth=info["depth"], amplitude=info["amplitude"],
                        mode=info["mode"], g=float(data["attrs"]["g"]))
    centre = data[f"probes/elevation_x{0.5 * info['length']:.3f}"][early]
    rms = np.sqrt(np.mean((centre - wave.elevation(0.5 * info["length"], t[early])) ** 2)) / info["amplitude"]
    assert cut["rms_error_3T"] == pytest.approx(rms, rel=1e-12)  # the first period's error, not the run's
    with pytest.raises(ValueError, match="no frame"):
        report.report(run_file, until=-1.0)


def test_hex_lattice_keeps_the_particle_volume_and_the_initial_surface():
    # the triangular start lattice (area dx^2 per particle): the still level N dx^2 / L within
    # l0/4 of the depth (the bound on the initial surface), and the gauges read the
    # initial surface (rows 0.93 dx apart: quantised to half a row, as on the square lattice)
    hexagonal = scenes.build("standing-wave", dx=0.01, lattice="hex")
    assert hexagonal.lattice.kind == "hex"
    assert hexagonal.info["still_level"] == pytest.approx(0.5, abs=0.25 * hexagonal.l0)
    from mpsjax.report import surface_profile

    fluid = hexagonal.kind == 0
    g = hexagonal.gauges
    xs = np.array([gg.x for gg in g])
    y = np.arange(g[0].y_lo, g[0].y_hi, 0.005)
    eta = surface_profile(hexagonal.position, fluid, hexagonal.l0, xs, y,
                          np.array([gg.normalisation for gg in g])) - g[0].reference
    np.testing.assert_allclose(eta, [-0.05, 0.05], atol=0.5 * 0.93 * hexagonal.l0 + 0.001)


def test_hex_still_potential_is_that_of_full_hex_rows():
    # 93 columns at dx 0.01 over L = 1 (1 / (1.0746 dx) = 93.06), rows h = dx^2 / (L/94) apart
    scene = scenes.build("standing-wave", dx=0.01, lattice="hex")
    h = 0.01**2 / (1.0 / 93)
    assert round(1.0 / (1.0746 * 0.01)) == 93
    n = scene.n_fluid
    full, rest = divmod(n, 93)
    expected = 1000 * 0.01**2 * 9.81 * (93 * ((np.arange(full) + 0.5) * h).sum() + rest * (full + 0.5) * h)
    assert scene.info["potential_still"] == pytest.approx(expected, rel=1e-12)
