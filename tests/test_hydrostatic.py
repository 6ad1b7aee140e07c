"""Hydrostatic tank (docs/benchmarks.md section 4), coarse, 2 s."""

import pytest

from mpsjax import Config, Schemes, report, scenes, simulate

PRESET = "MPS-HS-HL-ECS-GC-DS"  # plain MPS is unstable here: see README "Known problems"


@pytest.fixture(scope="module")
def metrics(tmp_path_factory):
    path = str(tmp_path_factory.mktemp("hydro") / "h.h5")
    scene = scenes.build("hydrostatic", dx=0.02)
    simulate(scene, Config(dt=2e-3, t_end=2.0, output_every=0.1, schemes=Schemes.parse(PRESET)), out=path,
             progress=False)
    return report.report(path)


def test_time_averaged_pressure_profile_matches_the_weight_of_the_water(metrics):
    # Issue target: within 2 % of rho g H of rho g (H_c - y), H_c the fill depth (the weight
    # of the water above y; docs/benchmarks.md section 4.2), over the solved layers. Measured 1.54 %
    # (max) / 0.49 % (l2) at dx = 0.02 m.
    assert metrics["pressure_profile_error_continuum_linf"] < 0.02


def test_pressure_profile_against_the_surface_particle_centres(metrics):
    # The MPS convention (p = 0 at the top-row centres) is l0/2 = 2.1 % of H lower; the
    # solved bulk pressure sits 1.9 % above it. Measured 1.93 % (l2), 3.7 % (max).
    assert metrics["pressure_profile_error_l2"] < 0.025


def test_kinetic_energy_stays_small(metrics):
    # issue target 1e-4 g H per unit mass (docs/benchmarks.md section 4.2); measured 0.88x of it at dx = 0.02
    # (the full preset, dt 2e-3, second second)
    assert metrics["kinetic_energy_per_mass_max_late"] < metrics["kinetic_energy_per_mass_limit"]


def test_pressure_solve_converges_every_step(metrics):
    assert metrics["cg_residual_max"] <= 1e-8
    assert metrics["steps"] == 1000
