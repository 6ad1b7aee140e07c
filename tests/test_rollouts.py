"""Differentiable rollout: equal to simulate, gradients against finite differences,
checkpointing, padded neighbour slots, overflow, vmapped ensembles."""

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import pytest

from mpsjax import Config, Params, Rollout, Schemes, SimulationError, ensemble, scenes, simulate, stack_params
from mpsjax.calibration import standing_wave_error

DT = 1.25e-3
N_STEPS = 80  # 0.1 s: DS pairs (closer than 0.9 l0) appear after ~40 steps here


@pytest.fixture(scope="module")
def scene():
    return scenes.build("standing-wave", dx=0.05)


@pytest.fixture(scope="module")
def config():
    return Config(schemes=Schemes.parse("MPS-HS-HL-ECS-GC-DS"), dt=DT, adaptive_dt=False,
                  t_end=N_STEPS * DT, output_every=N_STEPS * DT)


@pytest.fixture(scope="module")
def roll(scene, config):
    return Rollout.build(scene, config, N_STEPS)


@pytest.fixture(scope="module")
def loss_and_grad(roll, scene):
    error = standing_wave_error(roll, scene)
    loss = jax.jit(lambda p: error(roll(p)))
    return loss, jax.jit(jax.grad(lambda p: error(roll(p))))


def test_rollout_reproduces_simulate_with_fixed_dt(roll, scene, config):
    trajectory = jax.jit(lambda p: roll(p))(Params())
    run = simulate(scene, config, progress=False)
    assert not bool(trajectory.failed)
    # the same step function in the same order: equal to round-off
    np.testing.assert_allclose(np.asarray(trajectory.info.gauges), run.steps["gauges"], rtol=0, atol=1e-12)
    np.testing.assert_allclose(np.asarray(trajectory.state.position), np.asarray(run.state.position), rtol=0, atol=1e-12)


def test_gradient_matches_central_differences(loss_and_grad):
    loss, grad = loss_and_grad
    g = grad(Params())
    # Step chosen by measurement: at h = 1e-4 a central difference of this loss can
    # straddle a kink (a clamp or surface flag switching) and is off by up to 20x; for
    # h in 1e-7..1e-5 it is flat and agrees with the gradient to ~1e-6 (relative).
    for name, h in (("ds_strength", 1e-6), ("viscosity", 1e-9), ("ecs_scale", 1e-6)):
        p = Params().to_dict()
        fd = (loss(Params(**{**p, name: p[name] + h})) - loss(Params(**{**p, name: p[name] - h}))) / (2 * h)
        ad = float(getattr(g, name))
        assert abs(ad) > 0, name
        assert ad == pytest.approx(float(fd), rel=1e-4), name


@pytest.mark.slow  # CI budget: see docs/development.md
def test_checkpointing_does_not_change_the_gradient(scene, config, loss_and_grad):
    _, grad = loss_and_grad
    reference = grad(Params())
    for checkpoint in (None, 8):
        roll = Rollout.build(scene, config, N_STEPS, checkpoint=checkpoint)
        error = standing_wave_error(roll, scene)
        g = jax.grad(lambda p: error(roll(p)))(Params())
        for name in ("ds_strength", "viscosity", "compressibility"):
            # the same arithmetic, recomputed: equal up to reassociation round-off
            assert float(getattr(g, name)) == pytest.approx(float(getattr(reference, name)), rel=1e-9)


@pytest.mark.slow  # CI budget: see docs/development.md
def test_padded_neighbour_slots_give_finite_gradients(scene, config):
    # three times the needed slots: most rows end in padding (index n, r = 0)
    roll = Rollout.build(scene, config, 10, capacity=3 * Rollout.build(scene, config, 1).neighbours.idx.shape[1])
    g = jax.grad(lambda p: jnp.sum(roll(p).state.position ** 2))(Params())
    for name, value in Params().to_dict().items():
        assert np.isfinite(float(getattr(g, name))), name
    start = roll.initial
    g0 = jax.grad(lambda x: jnp.sum(roll(Params(), eqx.tree_at(lambda s: s.position, start, x)).state.position ** 2))(
        start.position)
    assert np.all(np.isfinite(np.asarray(g0)))


def test_overflow_is_reported_not_ignored(scene, config):
    roll = Rollout.build(scene, config, 5)
    # a list sized for the lattice stretched 1.5x has too few slots for the real one
    sparse = eqx.tree_at(lambda s: s.position, roll.initial, 1.5 * roll.initial.position)
    roll = eqx.tree_at(lambda r: r.neighbours, roll, roll.model.allocate(sparse))
    trajectory = roll(Params())
    assert bool(trajectory.overflow) and bool(trajectory.failed)
    with pytest.raises(SimulationError, match="overflow"):
        trajectory.check()


@pytest.mark.slow  # CI budget: see docs/development.md
def test_vmapped_ensemble_equals_members_run_alone(scene, config):
    roll = Rollout.build(scene, config, 40)
    members = [Params(ds_strength=s) for s in (0.2, 0.5, 1.0)]
    together = jax.jit(lambda p: ensemble(roll, p))(stack_params(members))
    for i, p in enumerate(members):
        alone = roll(p)
        np.testing.assert_allclose(np.asarray(together.state.position[i]), np.asarray(alone.state.position),
                                   rtol=0, atol=1e-12)  # same arithmetic per member (round-off)
        np.testing.assert_allclose(np.asarray(together.info.gauges[i]), np.asarray(alone.info.gauges), rtol=0, atol=1e-12)


SHARDED = """
import json, sys
import jax
import numpy as np
import mpsjax
from mpsjax import Config, Params, Rollout, Schemes, ensemble, scenes, stack_params

mpsjax.configure_jax()
assert len(jax.devices()) == 2, jax.devices()
scene = scenes.build("standing-wave", dx=0.05)
config = Config(schemes=Schemes.parse("MPS-HS-HL-ECS-GC-DS"), dt=1.25e-3, adaptive_dt=False)
roll = Rollout.build(scene, config, 40, checkpoint=None)
members = [Params(ds_strength=s) for s in (0.2, 0.5, 1.0, 2.0)]
together = jax.jit(lambda p: ensemble(roll, p, devices=jax.devices()))(stack_params(members))
shards = {str(s.device) for s in together.state.position.addressable_shards}
out = {"shards": sorted(shards), "drift": [], "cg_equal": []}
for i, p in enumerate(members):
    alone = jax.jit(lambda q: roll(q))(p)
    out["drift"].append(float(np.abs(np.asarray(together.state.position[i]) - np.asarray(alone.state.position)).max()
                              / scene.l0))
    out["cg_equal"].append(bool(np.array_equal(np.asarray(together.info.cg_iterations[i]),
                                               np.asarray(alone.info.cg_iterations))))
print(json.dumps(out))
"""


@pytest.mark.slow  # CI budget: see docs/development.md (47-52 s in CI's slow spell of 2026-12-24)
def test_sharded_ensemble_on_two_devices_equals_the_members_run_alone(tmp_path):
    """4 members on 2 forced CPU devices (``--xla_force_host_platform_device_count=2``, a
    fresh process: the device count is fixed at JAX's start): each device runs its two
    members one after the other, so each member's arithmetic is its lone run's (same CG
    iteration counts; positions to round-off, bound 1e-8 l0), and the result is spread
    over both devices."""
    import json
    import os
    import subprocess
    import sys

    env = dict(os.environ, XLA_FLAGS="--xla_force_host_platform_device_count=2")
    r = subprocess.run([sys.executable, "-c", SHARDED], capture_output=True, text=True, timeout=900, env=env)
    assert r.returncode == 0, r.stderr[-3000:]
    out = json.loads(r.stdout.strip().splitlines()[-1])
    assert len(out["shards"]) == 2
    assert max(out["drift"]) < 1e-8
    assert all(out["cg_equal"])
