"""Hydrostatic tank (docs/benchmarks.md section 4), coarse, 2 s."""

import numpy as np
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


@pytest.mark.parametrize("kernel", ["wendland", "wendland6"])
def test_hex_tank_starts_at_the_reference_number_density(kernel):
    # the walls and the floor are the lattice continued, so every fluid particle whose
    # kernel support stays below the free surface sees exactly the lattice's n0 (round-off)
    from mpsjax import kernels

    scene = scenes.build("hydrostatic", dx=0.02, lattice="hex")
    re = 2.1 * scene.l0
    p = scene.position
    d = np.linalg.norm(p[:, None] - p[None], axis=-1)
    w = np.where((d > 0) & (d < re), np.asarray(kernels.weight(kernel, np.where(d > 0, d, re), re)), 0.0).sum(1)
    n0 = kernels.lattice_reference(kernel, re, scene.l0, scene.lattice).n0
    deep = (scene.kind == 0) & (p[:, 1] < scene.info["surface_height"] - re)
    np.testing.assert_allclose(w[deep] / n0, 1.0, atol=1e-12)
