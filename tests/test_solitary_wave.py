"""Solitary wave from a Goring piston: moving walls, crest height and celerity."""

import jax
import numpy as np
import pytest

from mpsjax import Config, Model, Schemes, report, scenes, simulate
from mpsjax.operators import MOVING_WALL
from mpsjax.theory import GoringPaddle


def test_moving_walls_follow_the_prescribed_motion():
    scene = scenes.build("solitary-wave", dx=0.02, length=1.6)
    model = Model.build(scene, Config(dt=2e-3))
    state = model.initial_state(scene)
    nbrs = model.allocate(state)
    paddle = GoringPaddle(height=scene.info["height"], depth=scene.info["depth"])
    step = jax.jit(lambda s, n: model.step(s, n, model_params, 2e-3))
    from mpsjax import Params

    model_params = Params()
    for _ in range(300):  # 0.6 s: the paddle is at full speed near T_p / 2 = 0.77 s
        state, nbrs, _ = step(state, nbrs)
    moving = scene.moving
    t = float(state.time)
    shift = np.asarray(state.position)[moving] - scene.position[moving]
    # rigid translation by X(t) - X(0) along x, to round-off
    np.testing.assert_allclose(shift[:, 0], paddle.position(t) - paddle.position(0.0), rtol=0, atol=1e-12)
    np.testing.assert_allclose(shift[:, 1], 0.0, atol=1e-15)
    np.testing.assert_allclose(np.asarray(state.velocity)[moving, 0], paddle.velocity(t), rtol=1e-12)
    fixed = ~moving & (scene.kind != 0)
    np.testing.assert_array_equal(np.asarray(state.position)[fixed], scene.position[fixed])


def test_scene_without_moving_walls_carries_no_motion():
    scene = scenes.build("standing-wave", dx=0.05)
    state = Model.build(scene, Config()).initial_state(scene)
    assert scene.motion is None and state.moving is None


def test_piston_scene_flags_its_walls():
    scene = scenes.build("solitary-wave", dx=0.02, length=1.6)
    assert np.all(scene.kind[scene.moving] != 0)
    assert np.sum(scene.kind == MOVING_WALL) > 0
    assert np.all(scene.position[scene.moving, 0] < 0)  # the piston starts left of the fluid
    assert scene.info["gauges"] == [1.0]


@pytest.fixture(scope="module")
def short_run(tmp_path_factory):
    """dx = 0.01 m (10 particles over the depth), H/h = 0.3, a 3 m flume to the 2 m gauge,
    dt = 1e-3 s (2e-3 s stops on the CFL check as the crest forms), preset
    MPS-HS-HL-ECS-GC: at this resolution DS at its default strength 0.5 damps the crest
    to a/h = 0.247 at 1 m (-18 %); with DS strength 0.2 it is 0.278 (2 m flume)."""
    path = str(tmp_path_factory.mktemp("sol") / "sol.h5")
    scene = scenes.build("solitary-wave", dx=0.01, length=3.0)
    config = Config(dt=scene.defaults["dt"], t_end=scene.defaults["t_end"], output_every=0.5,
                    schemes=Schemes.parse("MPS-HS-HL-ECS-GC"))
    simulate(scene, config, out=path, progress=False)
    return report.report(path)


@pytest.mark.slow  # CI budget: see docs/development.md
def test_crest_height_near_the_target(short_run):
    # target H/h = 0.3 (first-order Goring generation, so a few % low at H/h = 0.3);
    # band 15 % (issue 4). Measured: 0.267 (1 m), 0.292 (2 m).
    assert short_run["gauges"] == [1.0, 2.0]
    for a in short_run["a_over_h"]:
        assert a == pytest.approx(0.3, rel=0.15)


@pytest.mark.slow  # CI budget: see docs/development.md
def test_crest_travels_at_the_solitary_wave_celerity(short_run):
    # c = sqrt(g (h + H)) = 1.129 m/s for H/h = 0.3 (docs/benchmarks.md section 2.2); band 5 % (issue 4);
    # measured 1.116 m/s (crest times: centroid of the top half of each peak)
    assert short_run["celerity"] == pytest.approx(short_run["celerity_theory"], rel=0.05)
