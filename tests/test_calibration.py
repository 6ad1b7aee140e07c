"""Gradient calibration (mpsjax calibrate): a tiny standing-wave case."""

import json
import subprocess
import sys

import pytest

from mpsjax import Config, ConfigError, Params, calibrate, scenes


@pytest.mark.slow  # CI budget: see docs/development.md
def test_calibration_reduces_the_loss_and_writes_the_result(tmp_path):
    out = tmp_path / "cal.json"
    r = subprocess.run([sys.executable, "-m", "mpsjax.cli", "calibrate", "standing-wave", "--dx", "0.05",
                        "--param", "ds_strength", "--horizon", "0.1", "--iters", "10", "--lr", "0.1",
                        "--dt", "1.25e-3", "--validate-horizon", "0.2", "--out", str(out)],
                       capture_output=True, text=True, timeout=900)
    assert r.returncode == 0, r.stderr
    assert r.stdout.count("loss") >= 10  # the loss is printed per iteration
    result = json.loads(out.read_text())
    losses = result["loss_history"]
    assert len(losses) == 10
    # Adam follows the gradient downhill: the loss (rms error / a against the
    # second-order theory) must fall; its gradient was checked against differences.
    assert min(losses[1:]) < losses[0]
    assert result["params"]["ds_strength"] != result["initial_params"]["ds_strength"]
    v = result["validation"]
    assert v["calibrated"]["error_train_horizon"] < v["initial"]["error_train_horizon"]
    assert v["horizon"] == pytest.approx(0.2)


def test_unknown_parameter_is_a_clear_error():
    scene = scenes.build("standing-wave", dx=0.05)
    with pytest.raises(ConfigError, match="param"):
        calibrate(scene, Config(dt=1.25e-3), ("ds_strenght",), horizon=0.01, iters=1)


@pytest.mark.slow  # CI budget: see docs/development.md (28-48 s in CI's slow spell of 2026-12-24)
def test_a_user_loss_is_minimised():
    """Any traceable ``loss(trajectory)``: here the kinetic energy after 20 steps of a
    hydrostatic tank (dx 0.04 m) settling from a 0.1 l0 perturbation, against the
    viscosity (more viscosity, less motion: d loss / d nu < 0). Adam in log space must
    lower it (the first update moves nu by lr = 20 %)."""
    scene = scenes.build("hydrostatic", dx=0.04, perturbation=0.1)
    config = Config(dt=2e-3, adaptive_dt=False)

    def kinetic_at_the_end(trajectory):
        return trajectory.info.kinetic[-1]

    result = calibrate(scene, config, ("viscosity",), loss=kinetic_at_the_end, params=Params(viscosity=1e-3),
                       horizon=0.04, iters=3, learning_rate=0.2, checkpoint=None, log=None)
    assert result.gradient_history[0]["viscosity"] < 0
    assert min(result.loss_history[1:]) < result.loss_history[0]
    assert result.params["viscosity"] > 1e-3
    v = result.validation
    assert v["calibrated"]["loss"] < v["initial"]["loss"] and "energy_retention" not in v["initial"]


def test_a_loss_of_another_scene_or_none_is_a_clear_error():
    with pytest.raises(ConfigError, match="solitary wave"):
        calibrate(scenes.build("standing-wave", dx=0.05), Config(dt=1.25e-3), loss="solitary-crest",
                  horizon=0.01, iters=1)
    with pytest.raises(ConfigError, match="no default"):
        calibrate(scenes.build("hydrostatic", dx=0.04), Config(dt=2e-3), ("viscosity",), horizon=0.01, iters=1)


@pytest.mark.slow  # CI budget: see docs/development.md (47-52 s in CI's slow spell of 2026-12-24)
def test_an_ensemble_loss_is_the_mean_of_its_members():
    """``members = 2``: the loss and its gradient are the means over the two perturbed
    starts of :func:`mpsjax.rollouts.perturbed_states` (same seed), each computed here
    by a lone rollout: equal to rounding (1e-12 relative; one compiled gradient either
    way, only the order of the two additions differs)."""
    import jax
    import jax.numpy as jnp

    from mpsjax import Rollout
    from mpsjax.calibration import make_loss
    from mpsjax.rollouts import perturbed_states

    scene = scenes.build("hydrostatic", dx=0.04, perturbation=0.1)
    config = Config(dt=2e-3, adaptive_dt=False)

    def kinetic_at_the_end(trajectory):
        return trajectory.info.kinetic[-1]

    result = calibrate(scene, config, ("viscosity",), loss=kinetic_at_the_end, params=Params(viscosity=1e-3),
                       horizon=0.02, iters=1, checkpoint=None, members=2, perturbation=0.05, seed=3, log=None)
    assert (result.members, result.perturbation) == (2, 0.05)
    roll = Rollout.build(scene, config, horizon=0.02, checkpoint=None)
    starts = perturbed_states(roll, 2, 0.05, seed=3)
    loss = make_loss(kinetic_at_the_end, roll, scene)

    def member(log_nu, m):
        start = jax.tree_util.tree_map(lambda a: a[m], starts)
        return loss(roll(Params(viscosity=jnp.exp(log_nu)), start))

    values = [jax.value_and_grad(member)(jnp.log(1e-3), m) for m in range(2)]
    assert values[0][0] != pytest.approx(float(values[1][0]), rel=1e-3)  # the members differ
    assert result.loss_history[0] == pytest.approx(float(values[0][0] + values[1][0]) / 2, rel=1e-12)
    grad = float(values[0][1] + values[1][1]) / 2 / 1e-3  # d/d nu = (d/d log nu) / nu
    assert result.gradient_history[0]["viscosity"] == pytest.approx(grad, rel=1e-12)


def test_perturbed_states_move_only_the_fluid_by_the_given_spread():
    """Walls stay; fluid displacements have the requested standard deviation (0.1 l0;
    with ~2x300 fluid coordinates per member the sample std is within 10 % of it at
    >5 sigma); the same seed gives the same members."""
    import numpy as np

    from mpsjax import Rollout
    from mpsjax.operators import FLUID
    from mpsjax.rollouts import perturbed_states

    scene = scenes.build("hydrostatic", dx=0.04)
    roll = Rollout.build(scene, Config(dt=2e-3, adaptive_dt=False), n_steps=1)
    states = perturbed_states(roll, 3, 0.1, seed=1)
    shift = np.asarray(states.position) - np.asarray(roll.initial.position)[None]
    fluid = np.asarray(roll.initial.kind) == FLUID
    assert np.all(shift[:, ~fluid] == 0)
    assert np.std(shift[:, fluid]) == pytest.approx(0.1 * scene.l0, rel=0.1)
    assert np.array_equal(np.asarray(perturbed_states(roll, 3, 0.1, seed=1).position), np.asarray(states.position))
    with pytest.raises(ConfigError, match="perturbation"):
        calibrate(scene, Config(dt=2e-3), ("viscosity",), params=Params(viscosity=1e-3), loss=lambda t: 0.0,
                  horizon=0.01, iters=1, members=2)
