"""The C++ reference of the CPU speed target (benchmarks/cpp/mps_reference.cpp) is the
same method as mpsjax's ``MPS`` preset: from the same particles and dt, the two codes
agree to round-off. Without this the speed comparison would compare two methods.

Coarse dam break (dx = 14.6 mm, 1,048 particles, 400 steps of 0.86 ms = 0.35 s: the
surge has hit the right wall, so the collision model, the surface test, the clamp and the
neighbour rebuilds all act; CG ~40 iterations a step). The codes sum pairs in different
orders, so they differ by rounding only, which the flow amplifies: measured 5.6e-10 l0
after these 400 steps (9e-8 l0 after 500; 1.9e-9 l0 with CG started from the unclamped
solution in both, 2026-12-24). Tolerance 1e-6 l0; a change of method is far outside it
(measured, mpsjax changed and the C++ not: without the collision model 1.07 l0, with the
PND-only surface test 10.6 l0; the C++ CG started from the clamped pressure
(``--warm-start clamped``) 2.1e-4 l0 and 39.76 CG iterations a step against 38.01).
"""

import os
import shutil
import sys

import pytest

from mpsjax import scenes

BENCH = os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), "benchmarks")
sys.path.insert(0, BENCH)
try:
    import cpp_reference
finally:
    sys.path.remove(BENCH)

STEPS = 400


@pytest.fixture(scope="module")
def codes(tmp_path_factory):
    if shutil.which("g++") is None:
        pytest.skip("g++ not found: the C++ reference code cannot be built here (g++ is a system tool, not a Python dependency; the CI machine has g++ 12, so this test runs in CI)")
    folder = tmp_path_factory.mktemp("cpp")
    exe = cpp_reference.compile_reference(str(folder))
    scene = scenes.build("dam-break", dx=0.0146)
    dt = scene.defaults["dt"]
    particles, state = str(folder / "particles.txt"), str(folder / "state.txt")
    cpp_reference.write_particles(scene, particles)
    cpp = cpp_reference.run_reference(exe, particles, scene.l0, dt, STEPS, 2, state)
    run, jax_stats = cpp_reference.run_mpsjax(scene, dt, STEPS, "MPS", "jacobi")
    return cpp, jax_stats, cpp_reference.agreement(scene, run, state)


def test_particles_agree_to_round_off(codes):
    _, _, agreement = codes
    assert agreement["max_fluid_displacement_over_l0"] > 10  # the water has moved: not a trivial check
    assert agreement["max_position_difference_over_l0"] < 1e-6
    assert agreement["max_pressure_difference_over_max_pressure"] < 1e-6


def test_same_cg_iterations(codes):
    cpp, jax_stats, _ = codes
    assert cpp["steps"] == jax_stats["steps"] == STEPS
    # the same system from the same warm start: rounding may move a stop by one iteration
    assert abs(cpp["cg_iterations_mean"] - jax_stats["cg_iterations_mean"]) <= 1.0
    assert cpp["cg_iterations_mean"] > 5
