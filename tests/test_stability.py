"""Hard cases, small and short (the full map is benchmarks/stability.py).

* rotating square patch (docs/benchmarks.md section 5.3): the antisymmetric ``p_i + p_j`` gradient
  exerts no torque, so angular momentum drifts only by the splitting error;
* custom scene from Python: a wall-less blob in free fall keeps its centre of mass on
  the exact discrete parabola (internal forces cancel pairwise);
* hydrostatic tank from positions perturbed by 0.05 l0: the perturbation decays;
* a time step beyond the CFL limit stops with the CFL error, never with NaN.
"""

import math

import numpy as np
import pytest

from mpsjax import (Config, ConfigError, Params, Scene, Schemes, SimulationError, diagnostics, lattice,
                    scenes, simulate)
from mpsjax.theory import rotating_patch as patch_theory

DX_PATCH = 0.05  # 400 particles, side 1 m


@pytest.fixture(scope="module")
def patch():
    return scenes.build("rotating-patch", dx=DX_PATCH)


def _torque_ratio(run, dt):
    """``|sum x* x du| / sum |x*| |du|`` per step, ``x* = x^n + dt u^n`` (g = 0, nu = 0, no
    collision: the predictor moves particles at ``u^n``), ``du = u^{n+1} - u^n`` the
    pressure impulse, applied at ``x*``."""
    x, u = run.frames["position"], run.frames["velocity"]
    out = []
    for n in range(len(x) - 1):
        xs, du = x[n] + dt * u[n], u[n + 1] - u[n]
        torque = np.sum(xs[:, 0] * du[:, 1] - xs[:, 1] * du[:, 0])
        scale = np.sum(np.linalg.norm(xs, axis=1) * np.linalg.norm(du, axis=1))
        out.append(abs(torque) / scale)
    return np.array(out)


def test_midpoint_gradient_exerts_no_torque_on_the_rotating_patch(patch):
    dt = patch.defaults["dt"]
    cfg = dict(dt=dt, t_end=8 * dt, output_every=dt, adaptive_dt=False)
    run = simulate(patch, Config(**cfg, schemes=Schemes(gradient="midpoint", clamp_negative=False, collision=False)),
                   Params(viscosity=0.0), progress=False)
    # central pair forces F_ij || r*_ij: sum x* x F = 0 exactly; 1e-17 measured, the
    # bound is float64 round-off over ~400 x 12 pair terms
    assert np.max(_torque_ratio(run, dt)) < 1e-12
    # control: the p_min gradient is not antisymmetric (measured 3e-4 .. 1e-3 from step 5)
    pmin = simulate(patch, Config(**cfg, schemes=Schemes(gradient="pmin", clamp_negative=False, collision=False)),
                    Params(viscosity=0.0), progress=False)
    assert np.max(_torque_ratio(pmin, dt)) > 1e-5


def test_rotating_patch_angular_momentum_drift_and_tensile_pressure(patch):
    dt, omega, t_end = patch.defaults["dt"], patch.info["omega"], 0.2
    run = simulate(patch, Config(dt=dt, t_end=t_end, output_every=0.05, adaptive_dt=False,
                                 schemes=Schemes(gradient="midpoint", clamp_negative=False)), progress=False)
    fluid = patch.kind == 0
    lz = np.array([float(diagnostics.angular_momentum(x, u, fluid, patch.particle_mass))
                   for x, u in zip(run.frames["position"], run.frames["velocity"])])
    # lattice sum of the rigid rotation vs the continuum -omega rho L^4/6: the lattice
    # misses the -dx^2/(6 L^2) second moment of its cells, i.e. (1 - dx^2/L^2) exactly
    assert lz[0] / patch_theory.angular_momentum() == pytest.approx(1 - DX_PATCH**2, rel=1e-12)
    # with central forces at r* the only drift is the splitting error
    # dL = -dt sum m u^n x du per step; a centripetal impulse |du| <= omega^2 r dt gives
    # |L(t)/L(0) - 1| <= (omega dt)(omega t) = 1e-3 here (measured 6.2e-4)
    drift = abs(lz[-1] / lz[0] - 1)
    assert drift < (omega * dt) * (omega * t_end)
    # tensile pressure at the centre after 10 steps vs the series -0.14734 rho omega^2 L^2
    # (measured 1.10x: the PND source lags by a step and dx/L = 0.05; 20 % allowed)
    centre = np.argmin(np.sum(run.frames["position"][1] ** 2, axis=1))
    assert run.frames["pressure"][1][centre] / patch.info["centre_pressure"] == pytest.approx(1.0, abs=0.2)
    # inviscid rigid rotation: kinetic energy constant (measured +0.07 % to t omega = 0.2)
    ke = run.steps["kinetic"]
    assert ke[-1] / ke[0] == pytest.approx(1.0, abs=0.01)
    assert diagnostics.detached_fraction(run.frames["position"][-1], fluid, patch.l0) == 0.0


def test_custom_wall_less_blob_falls_on_the_discrete_parabola():
    dx, g = 0.05, 9.81
    fluid = lattice(-0.25, 0.25, 0.0, 0.5, dx)
    spin = 2.0 * np.stack([fluid[:, 1] - 0.25, -fluid[:, 0]], axis=1)  # rotating, so the blob deforms
    scene = Scene.from_particles(fluid, dx, velocity=spin, g=g, room=1.0)
    dt, steps = 2e-3, 20
    run = simulate(scene, Config(dt=dt, t_end=steps * dt, output_every=steps * dt, adaptive_dt=False,
                                 schemes=Schemes(gradient="midpoint", clamp_negative=False)), progress=False)
    y_mean = run.frames["position"][:, :, 1].mean(axis=1)
    v_mean = run.frames["velocity"][:, :, 1].mean(axis=1)
    # pressure, collision and viscous pair forces cancel pairwise, so the centre of
    # mass sees gravity only: v = v0 - g n dt, y = y0 + v0 t - g dt^2 n (n+1)/2 (the
    # predictor moves with the updated velocity); round-off bound 1e-12 m
    assert v_mean[-1] == pytest.approx(v_mean[0] - g * steps * dt, abs=1e-12)
    assert y_mean[-1] == pytest.approx(y_mean[0] + v_mean[0] * steps * dt - g * dt**2 * steps * (steps + 1) / 2,
                                       abs=1e-12)


@pytest.mark.slow  # CI budget: see docs/development.md (28-48 s in CI's slow spell of 2026-12-24)
def test_perturbed_hydrostatic_tank_settles():
    """Three tanks perturbed by 0.05 dx (seeds 0-2) settle. One seed is not a measurement:
    the perturbed flow is chaotic, and a change of the rounding alone (the order of the
    pair sums, 2026-12-21) moved seed 0's late kinetic energy from 2.07e-4 to 2.46e-4 and
    seed 2's from 0.99e-4 to 1.24e-4 (seed 1: 1.65e-4 both), so the mean over the seeds is
    tested."""
    ratios, late = [], []
    for seed in range(3):
        scene = scenes.build("hydrostatic", width=0.24, depth=0.24, dx=0.03, perturbation=0.05, seed=seed)
        run = simulate(scene, Config(dt=5e-3, t_end=4.0, output_every=1.0, adaptive_dt=False,
                                     schemes=Schemes.parse("MPS-HS-HL-ECS-GC-DS")), progress=False)
        ke = run.steps["kinetic"] / (scene.particle_mass * scene.n_fluid)
        k = len(ke) // 10
        ratios.append(ke[-k:].mean() / ke[:k].mean())
        late.append(ke[-k:].mean())
    # the perturbation's energy is released in the first 0.4 s and damped: mean KE of the
    # last 10 % of the steps over the first 10 % measured 0.34 / 0.23 / 0.16 (mean 0.24);
    # decay means below 1, 0.5 leaves room for the rounding
    assert np.mean(ratios) < 0.5
    # and it settles below the still-tank target 1e-4 g H per unit mass of
    # tests/test_hydrostatic.py: measured mean 1.78e-4 against 2.21e-4 (single steps spike to 1.2e-3)
    assert np.mean(late) < 1e-4 * scene.g * scene.info["surface_height"]


def test_dt_beyond_the_cfl_limit_is_rejected_up_front():
    scene = scenes.build("dam-break", dx=0.0292)
    # courant_max dx / (2 sqrt(g H0)): the front's shallow-water speed bound, worked from
    # the scene's column height (not read back from scene.velocity_scale, which it pins)
    limit = 0.5 * scene.l0 / (2 * math.sqrt(scene.g * scene.info["column_height"]))
    with pytest.raises(ConfigError, match="CFL limit") as err:
        simulate(scene, Config(dt=1.2 * limit, adaptive_dt=False, t_end=0.1, output_every=0.05), progress=False)
    assert err.value.field == "dt"
    assert f"{limit:.3g}" in str(err.value)


def test_dt_beyond_the_cfl_limit_stops_the_run_with_the_cfl_error():
    scene = scenes.build("dam-break", dx=0.0292)
    limit = 0.5 * scene.l0 / (2 * math.sqrt(scene.g * scene.info["column_height"]))
    scene.velocity_scale = 1e-3  # past the up-front check: the run itself must stop
    cfg = Config(dt=2 * limit, adaptive_dt=False, t_end=0.4, output_every=0.1,
                 schemes=Schemes.parse("MPS-HS-HL-ECS-GC-DS"))
    with pytest.raises(SimulationError) as err:
        simulate(scene, cfg, progress=False)
    # the surge front passes |u| = courant_max dx / dt = sqrt(g H0) after about
    # t = sqrt(H0/g) / 2 ~ 0.09 s (free fall of the column front), before t = 0.4 s
    assert err.value.reason.startswith("CFL violation")
    assert 0 < err.value.time < 0.4
