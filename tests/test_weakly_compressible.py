"""The explicit weakly compressible step (``WC``): its configuration, the tank at rest,
energy conservation, the budget, resume, and gradients through a rollout."""

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from mpsjax import Config, ConfigError, Params, Rollout, Schemes, scenes, simulate
from mpsjax.operators import FLUID
from mpsjax.schemes import wc
from mpsjax.weakly_compressible import WeaklyCompressible


def wc_config(**changes) -> Config:
    return Config(**{"schemes": Schemes.parse("WC"), **changes})


def test_preset_parses_and_names_itself():
    s = Schemes.parse("WC")
    assert s.method == "weakly-compressible" and s.preset == "WC" and s.label == "WC"
    assert Schemes.parse("WC", kernel="wendland6").label == "WC [kernel=wendland6]"


def test_semi_implicit_schemes_are_refused_with_the_field():
    with pytest.raises(ConfigError, match="switch off"):
        Schemes.parse("WC", hs=True)
    with pytest.raises(ConfigError, match="pressure_diffusion"):
        Schemes.parse("MPS", pressure_diffusion=True)


def test_unset_dt_is_the_acoustic_limit_and_a_larger_one_is_refused():
    scene = scenes.build("hydrostatic", dx=0.04)
    config = wc_config().for_scene(scene)
    c0 = wc.sound_speed(scene, 10.0)
    assert config.dt == pytest.approx(0.2 * scene.l0 / c0)  # the acoustic CFL binds for water
    with pytest.raises(ConfigError, match="limit"):
        wc_config(dt=2 * config.dt).for_scene(scene)


def test_tank_at_rest_holds_the_hydrostatic_pressure():
    """Tank at rest, dx 0.04 m, 1 s, from the hydrostatic field of each column: max E_k <=
    1e-4 m g H (m the whole water's mass) after the first 0.5 s (the issue's target), and p
    within 1 % of rho g (H - y) in the lower half (c0 = 10 sqrt(g H) compresses the water by
    up to 1 %, the model's own size; measured 0.6 %). Nearer the surface, within the
    kernel's reach (4 l0) of it, the error grows to 1.5 % here and to 2-4 % at dx 0.02 m
    (benchmarks/wc.py, docs/numerics.md)."""
    scene = scenes.build("hydrostatic", dx=0.04)
    run = simulate(scene, wc_config(t_end=1.0, output_every=0.5))
    depth = scene.info["depth"]
    m = scene.rho * scene.l0**2
    late = run.steps["time"] >= 0.5
    assert np.max(run.steps["kinetic"][late]) < 1e-4 * m * scene.g * depth * scene.n_fluid
    fluid = np.asarray(scene.kind) == FLUID
    y = np.asarray(run.state.position)[fluid, 1]
    p = np.asarray(run.state.pressure)[fluid]
    deep = y < depth / 2
    expected = scene.rho * scene.g * (depth - y[deep])
    assert np.max(np.abs(p[deep] - expected) / expected) < 0.01


def _rotating_patch_energy(dt_fraction: float) -> float:
    """Relative change of E_k + E_el over 0.1 s of the rotating patch (no gravity, no
    walls) without pressure diffusion or viscosity: the conservative system of
    mpsjax.schemes.wc (with water's viscosity the MPS Laplacian at the patch's edges
    removes ~2e-5 of the energy in 0.2 s at any dt)."""
    scene = scenes.build("rotating-patch", dx=0.1)
    config = wc_config(schemes=Schemes.parse("WC", pressure_diffusion=False)).for_scene(scene)
    config = config.replace(dt=config.dt * dt_fraction, adaptive_dt=False, t_end=0.1, output_every=0.1)
    model = WeaklyCompressible.build(scene, config)
    run = simulate(scene, config, Params(viscosity=0.0))

    def energy(position, velocity, pressure):
        fluid = np.asarray(scene.kind) == FLUID
        kinetic = 0.5 * model.mass * np.sum(np.asarray(velocity)[fluid] ** 2)
        return kinetic + float(wc.elastic_energy(jnp.asarray(pressure), jnp.asarray(fluid), scene.l0**2,
                                                 model.bulk_modulus))

    start = energy(scene.position, scene.velocity, np.zeros(scene.n))
    return abs(energy(run.state.position, run.state.velocity, run.state.pressure) - start) / start


def test_energy_is_conserved_to_second_order_in_dt():
    """Kick-drift-kick is second order: halving dt cuts the energy error ~4x (at least 2.5x
    here, the rest being rounding and the neighbour list's rebuild times), and at the
    limit step it is below 1e-3 of the energy over 0.1 s."""
    coarse, fine = _rotating_patch_energy(1.0), _rotating_patch_energy(0.5)
    assert coarse < 1e-3
    assert fine < coarse / 2.5


def test_budget_sums_to_the_change_of_mechanical_energy():
    scene = scenes.build("standing-wave", dx=0.05)
    run = simulate(scene, wc_config(t_end=0.05, output_every=0.05, budget=True))
    budget = run.budget()
    assert set(budget) == {"gravity", "viscosity", "pressure", "elastic", "pressure_diffusion"}
    measured = (run.steps["kinetic"][-1] + run.steps["potential"][-1]
                - 0.5 * scene.rho * scene.l0**2 * np.sum(scene.velocity[scene.kind == FLUID] ** 2)
                - scene.rho * scene.l0**2 * scene.g * np.sum(scene.position[scene.kind == FLUID, 1]))
    total = sum(v[-1] for v in budget.values())
    assert total == pytest.approx(measured, abs=1e-9 * abs(run.steps["potential"][-1]))
    assert budget["pressure_diffusion"][-1] <= 0  # the diffusion only removes energy


def test_resume_continues_the_run(tmp_path):
    scene = scenes.build("standing-wave", dx=0.05)
    config = wc_config(t_end=0.04, output_every=0.02)
    straight = simulate(scene, config)
    first = str(tmp_path / "a.h5")
    simulate(scene, config.replace(t_end=0.02), out=first)
    resumed = simulate(scene, config, resume=first)
    # a fresh neighbour list orders the pair sums differently: rounding, grown over 0.02 s of steps
    np.testing.assert_allclose(resumed.state.position, straight.state.position, rtol=0, atol=1e-10)
    np.testing.assert_allclose(resumed.state.pressure, straight.state.pressure, rtol=1e-9, atol=1e-6)


def test_gradient_through_a_rollout_matches_central_differences():
    """d(final kinetic energy)/d(pressure diffusion) through 20 WC steps against a central
    difference (step 1e-4 of 0.1: truncation ~1e-8 relative)."""
    scene = scenes.build("standing-wave", dx=0.05)
    config = wc_config(adaptive_dt=False).for_scene(scene)
    roll = Rollout.build(scene, config, 20)

    def loss(delta):
        return roll(dataclasses.replace(Params(), pressure_diffusion=delta)).info.kinetic[-1]

    grad = jax.grad(loss)(jnp.asarray(0.1))
    h = 1e-5
    fd = (loss(jnp.asarray(0.1 + h)) - loss(jnp.asarray(0.1 - h))) / (2 * h)
    assert float(grad) == pytest.approx(float(fd), rel=1e-6)
