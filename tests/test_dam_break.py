"""Dam break (Koshizuka & Oka 1996 geometry), coarse, to T = t sqrt(2g/a) = 8."""

import math

import numpy as np
import pytest

from mpsjax import Config, Model, Schemes, report, scenes, simulate
from mpsjax.operators import FLUID

A = 0.146


@pytest.fixture(scope="module")
def result(tmp_path_factory):
    path = str(tmp_path_factory.mktemp("dam") / "d.h5")
    scene = scenes.build("dam-break", dx=0.0146)
    t_end = round(8 / math.sqrt(2 * 9.81 / A) + 0.01, 2)
    run = simulate(scene, Config(dt=scene.defaults["dt"], t_end=t_end, output_every=0.01,
                                 schemes=Schemes.parse("MPS-HS-HL-ECS-GC-DS")), out=path, progress=False)
    return run, report.report(path)


def test_runs_past_the_impact(result):
    run, m = result
    assert m["front_T"][-1] >= 8.0
    assert max(m["front_over_a"]) >= 3.9  # the front reached the far wall at x = 4a


def test_mass_is_conserved(result):
    # MPS mass is the fluid particle count: all 200 must still be finite and inside the
    # tank (none lost through a wall or out of the domain) at every frame.
    run, _ = result
    fluid = run.scene.kind == FLUID
    P = run.frames["position"][:, fluid]
    assert np.all(np.isfinite(P))
    assert np.all((P[..., 0] > 0) & (P[..., 0] < 4 * A) & (P[..., 1] > 0))


def test_energy_never_rises_above_its_start(result):
    _, m = result
    # Not round-off: MPS pressure noise adds up to 0.4 % of the available energy
    # (measured); the bound below is 1 % of E_p(0) - E_p(inf).
    assert m["energy_rise_max_over_available"] < 0.01


def test_front_is_slower_than_shallow_water_bound(result):
    _, m = result
    assert m["front_speed_max"] < m["front_speed_bound"]


def test_time_step_does_not_collapse_after_impact(result):
    run, m = result
    assert m["dt_min"] > 0.5 * run.config.dt


def test_the_next_solve_starts_from_the_unclamped_pressure(result):
    """The state keeps CG's solution before the clamp (the next step's start, mpsjax/step.py
    ``_keeps_solved_pressure``) and the clamped pressure it moved the particles with: after
    the impact the surge's tail holds tensile pressures, which the clamp sets to zero."""
    run, _ = result
    solved, pressure = np.asarray(run.state.solved_pressure), np.asarray(run.state.pressure)
    assert np.array_equal(pressure, np.maximum(solved, 0.0))
    assert np.sum(solved < 0) > 10  # the clamp acted: the two differ


def test_a_step_without_the_clamp_keeps_no_second_pressure():
    scene = scenes.build("dam-break", dx=0.0146)
    for schemes, kept in (("EC", False), ("MPS", True)):
        state = Model.build(scene, Config(schemes=Schemes.parse(schemes))).initial_state(scene)
        assert (state.solved_pressure is not None) == kept, schemes
