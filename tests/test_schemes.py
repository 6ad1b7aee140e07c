"""Every scheme combination traces, compiles and runs (issue: all 64 combinations).

Marked slow (``pytest -m slow``; CI budget, README *Tests*): all 64 on a tank at rest (the
7 seed presets among them) and the switches outside the 64. In CI the 7 presets run in
``notebooks/schemes.ipynb`` (standing wave, each to completion with finite energy, the GC
presets near the theory). Compile time dominates on CPU (about 3-5 s per combination on
the 2-core CI machine).
"""

import itertools

import numpy as np
import pytest

from mpsjax import Config, Schemes, scenes, simulate

FLAGS = ("hs", "hl", "ecs", "gc", "ds")
ALL = [Schemes(**dict(zip(FLAGS, bits)), kernel=kernel)
       for bits in itertools.product([False, True], repeat=5) for kernel in ("standard", "wendland")]


def run_small(schemes):
    scene = scenes.build("hydrostatic", width=0.24, depth=0.24, dx=0.03)
    run = simulate(scene, Config(dt=2e-3, t_end=0.5, output_every=0.25, schemes=schemes), progress=False)
    mass = scene.rho * scene.l0**2 * scene.n_fluid
    return run, run.steps["kinetic"].max() / mass, 9.81 * 0.24


def check(schemes):
    run, ke_per_mass, gH = run_small(schemes)
    assert np.all(np.isfinite(run.frames["position"]))
    assert np.all(np.isfinite(run.frames["pressure"]))
    # "bounded": no blow-up. A particle falling freely for the whole 0.5 s would have
    # KE/m = (g t)^2/2 = 12 J/kg = 5 g H; a still tank stays far below 0.05 g H.
    assert ke_per_mass < 0.05 * gH


# the switches outside the 64 (gradient form, mixed source, shifting), in the combinations
# the README's standing-wave study recommends looking at
SWITCHES = {
    "no-DS-midpoint-mixed": Schemes.parse("MPS-HS-HL-ECS-GC", gradient="midpoint", mixed_source=True),
    "full-midpoint-shifting-mixed": Schemes.parse("MPS-HS-HL-ECS-GC-DS", gradient="midpoint", shifting=True,
                                                  mixed_source=True),
}


@pytest.mark.slow
@pytest.mark.parametrize("name", SWITCHES)
def test_other_switches_run(name):
    check(SWITCHES[name])


@pytest.mark.slow
@pytest.mark.parametrize("schemes", ALL, ids=[s.label for s in ALL])
def test_all_64_combinations_run(schemes):
    check(schemes)


@pytest.fixture(scope="module")
def jaxpr_size():
    """Number of equations in the step's jaxpr for a set of switches (a small tank)."""
    import jax

    from mpsjax import Model, Params

    scene = scenes.build("hydrostatic", width=0.24, depth=0.24, dx=0.03)

    def size(schemes):
        model = Model.build(scene, Config(schemes=schemes))
        state = model.initial_state(scene)
        nbrs = model.allocate(state)
        return len(jax.make_jaxpr(lambda s, n: model.step(s, n, Params(), 1e-3))(state, nbrs).jaxpr.eqns)

    return size


@pytest.mark.parametrize("switch", ["hs", "hl", "ecs", "gc", "ds", "shifting", "collision"])
def test_switch_off_is_not_traced(switch, jaxpr_size):
    """Off means absent: switching one scheme on adds equations to the step's jaxpr. A
    switch applied by ``jnp.where(flag, with, without)`` (traced either way) gives the
    same count on and off and fails here."""
    base = dict(hs=switch == "ecs", collision=False)  # ECS is a term of the HS source
    on, off = Schemes(**{**base, switch: True}), Schemes(**{**base, switch: False})
    assert jaxpr_size(on) > jaxpr_size(off)
