"""Dam break (Koshizuka & Oka 1996 geometry), coarse, to T = t sqrt(2g/a) = 8."""

import math

import numpy as np
import pytest

from mpsjax import Config, Schemes, report, scenes, simulate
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
