"""Every scheme combination traces, compiles and runs (issue: all 64 combinations).

Marked slow (``pytest -m slow``; CI budget, docs/development.md): all 64 on a tank at rest (the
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


def _tracer(schemes):
    """Build the model of a small tank with these switches; return a function that traces
    one step and gives its jaxpr's size (building first: the lattice constants call
    kernel functions that a test may patch afterwards)."""
    import jax

    from mpsjax import Model, Params

    scene = scenes.build("hydrostatic", width=0.24, depth=0.24, dx=0.03)
    model = Model.build(scene, Config(schemes=schemes))
    state = model.initial_state(scene)
    nbrs = model.allocate(state)
    return lambda: len(jax.make_jaxpr(lambda s, n: model.step(s, n, Params(), 1e-3))(state, nbrs).jaxpr.eqns)


def _trace(schemes):
    return _tracer(schemes)()


def _entry_points():
    from mpsjax import kernels, operators
    from mpsjax.schemes import collision, shifting, stabilisation

    # the function only the switch calls (looked up at call time, so a patch reaches it)
    return {"hl": (kernels, "higher_order_laplacian_kernel"), "gc": (operators, "moment_matrix"),
            "ds": (stabilisation, "ds_displacement"), "shifting": (shifting, "shift"),
            "collision": (collision, "collision_velocity"), "hs": (operators, "density_rate")}


class _Traced(Exception):
    pass


@pytest.mark.parametrize("switch", ["hs", "hl", "gc", "ds", "shifting", "collision"])
def test_switch_off_is_not_traced(switch, monkeypatch):
    """Off means absent: with the scheme's own function made to raise, a step with the
    switch off still traces, and one with it on does not (so the patch point is live). A
    scheme computed and then discarded, or selected by ``jnp.where``, fails here."""
    owner, name = _entry_points()[switch]
    off = _tracer(Schemes(**{"collision": False, switch: False}))
    on = _tracer(Schemes(**{"collision": False, switch: True}))

    def boom(*args, **kwargs):
        raise _Traced(switch)

    monkeypatch.setattr(owner, name, boom)
    off()
    with pytest.raises(_Traced):
        on()


def test_ecs_off_is_not_traced():
    # ECS is inline in the step (terms of the HS source): off must trace fewer equations
    assert _trace(Schemes(hs=True, ecs=True, collision=False)) > _trace(Schemes(hs=True, collision=False))
