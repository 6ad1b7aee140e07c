"""Multigrid preconditioner: a fixed SPD map (what CG needs), the same solution as Jacobi-PCG
in fewer iterations, and the same gradient through a rollout."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from mpsjax import Config, Params, Rollout, Schemes, multigrid, pressure, scenes
from mpsjax.calibration import standing_wave_error
from mpsjax.step import Model

from test_operators import L0, ppe_problem


@pytest.fixture(scope="module")
def problem():
    """A 21 x 21 jittered lattice with unknowns inside a disc; grids coarsened to 3 levels."""
    pos, op, unknown = ppe_problem(21, 9 * L0)
    grids = multigrid.Hierarchy.build((-11 * L0, -11 * L0), (11 * L0, 11 * L0), L0, 3.1 * L0, coarsest=16)
    assert len(grids.levels) == 3  # 12 x 12 cells, 6 x 6, 3 x 3 (solved exactly)
    return pos, op, unknown, multigrid.Multigrid.build(grids, op, pos)


def dense(fn, n):
    return np.asarray(jax.vmap(fn)(jnp.eye(n))).T


def test_vcycle_is_symmetric_positive_definite_on_the_unknowns(problem):
    pos, op, unknown, mg = problem
    m = dense(mg, pos.shape[0])
    u = np.asarray(unknown)
    m_uu = m[np.ix_(u, u)]
    np.testing.assert_allclose(m_uu, m_uu.T, rtol=0, atol=1e-12 * np.abs(m_uu).max())  # round-off
    assert np.linalg.eigvalsh(m_uu).min() > 0
    # Dirichlet / dummy rows (identity in A) stay decoupled from the unknowns
    assert np.abs(m[np.ix_(~u, u)]).max() == 0 and np.abs(m[np.ix_(u, ~u)]).max() == 0


def test_overcorrection_lifts_the_bottom_of_the_spectrum_and_keeps_the_cycle_spd(problem, monkeypatch):
    """Eigenvalues of ``M A`` on the unknowns. With the factor 1 the symmetric V-cycle is an
    energy-norm contraction: all in (0, 1] (up to round-off). Over-correction lifts the
    smallest (the smooth errors the piecewise-constant coarse space under-corrects; measured
    0.39 -> 0.56 at 1.4) at the price of a top above 1, and leaves ``M`` SPD for any
    positive factor (still at 3)."""
    pos, op, unknown, mg = problem
    n = pos.shape[0]
    u = np.asarray(unknown)
    a_uu = dense(op, n)[np.ix_(u, u)]

    def spectrum(factor):
        monkeypatch.setattr(multigrid, "OVERCORRECTION", factor)
        m_uu = dense(multigrid.Multigrid.build(mg.hierarchy, op, pos), n)[np.ix_(u, u)]
        assert np.linalg.eigvalsh(0.5 * (m_uu + m_uu.T)).min() > 0  # SPD (symmetry: the test above)
        return np.sort(np.linalg.eigvals(m_uu @ a_uu).real)

    default = multigrid.OVERCORRECTION
    plain, over, large = spectrum(1.0), spectrum(default), spectrum(3.0)
    assert 0 < plain[0] and plain[-1] <= 1 + 1e-10  # round-off of the dense products
    assert over[0] > 1.2 * plain[0] and over[-1] > 1
    assert large[0] > 0


def test_occupied_cell_level_is_the_same_cycle_as_the_whole_grid(problem):
    """Level 1 stored as its occupied cells only (``Hierarchy.active``) is a re-indexing:
    the same preconditioner, to round-off (the Galerkin sums run in another order)."""
    pos, op, unknown, mg = problem
    h = mg.hierarchy
    active = multigrid.Hierarchy(origin=h.origin, spacing=h.spacing, levels=h.levels, sweeps=h.sweeps,
                                 active=pos.shape[0])  # one row per particle bounds the occupied cells
    compact = multigrid.Multigrid.build(active, op, pos)
    occupied = np.unique(np.asarray(mg.coarse.row)[np.asarray(unknown)]).size
    assert occupied < h.levels[0].cells  # the disc leaves cells of the grid empty
    assert int(np.sum(np.asarray(compact.coarse.active_cells) < h.levels[0].cells)) == occupied
    m, m_compact = dense(mg, pos.shape[0]), dense(compact, pos.shape[0])
    np.testing.assert_allclose(m_compact, m, rtol=0, atol=1e-12 * np.abs(m).max())


def test_occupied_cell_level_too_small_for_the_occupied_cells_stays_spd_and_solves(problem):
    """Fewer level-1 rows than occupied cells (``Hierarchy.active`` too small): the unknowns
    of the cells past the last row are left out of the coarse levels, and the cycle is
    still SPD on the unknowns, so CG reaches the dense solution."""
    pos, op, unknown, mg = problem
    n = pos.shape[0]
    h = mg.hierarchy
    occupied = np.unique(np.asarray(mg.coarse.row)[np.asarray(unknown)]).size
    small = multigrid.Hierarchy(origin=h.origin, spacing=h.spacing, levels=h.levels, sweeps=h.sweeps,
                                active=occupied // 2)
    cut = multigrid.Multigrid.build(small, op, pos)
    left_out = np.asarray(unknown) & (np.asarray(cut.prolongation) == 0)
    assert left_out.sum() > 0.3 * np.asarray(unknown).sum()
    m = dense(cut, n)
    u = np.asarray(unknown)
    m_uu = m[np.ix_(u, u)]
    np.testing.assert_allclose(m_uu, m_uu.T, rtol=0, atol=1e-12 * np.abs(m_uu).max())  # round-off
    assert np.linalg.eigvalsh(m_uu).min() > 0
    b = jnp.where(unknown, jnp.asarray(np.random.default_rng(3).normal(size=n)), 0.0)
    x, _ = pressure.solve(op, b, jnp.zeros(n), 1e-10, 500, "multigrid", cut)
    np.testing.assert_allclose(np.asarray(x), np.linalg.solve(dense(op, n), np.asarray(b)), rtol=1e-8, atol=1e-12)


def test_coarse_levels_of_an_earlier_operator_keep_the_cycle_spd_on_todays_unknowns(problem):
    """Coarse levels built at other positions and unknowns (``CoarseLevels``, kept between
    steps): the cycle is still symmetric positive definite on today's unknowns and leaves
    today's Dirichlet rows decoupled, so CG reaches the same solution."""
    pos, op, unknown, mg = problem
    n = pos.shape[0]
    pos_now, op_now, unknown_now = ppe_problem(21, 8 * L0, seed=1)  # another jitter, a smaller disc
    kept = multigrid.Multigrid.build(mg.hierarchy, op_now, pos_now, coarse=mg.coarse)
    m = dense(kept, n)
    u = np.asarray(unknown_now)
    m_uu = m[np.ix_(u, u)]
    np.testing.assert_allclose(m_uu, m_uu.T, rtol=0, atol=1e-12 * np.abs(m_uu).max())  # round-off
    assert np.linalg.eigvalsh(m_uu).min() > 0
    assert np.abs(m[np.ix_(~u, u)]).max() == 0 and np.abs(m[np.ix_(u, ~u)]).max() == 0
    b = jnp.where(unknown_now, jnp.asarray(np.random.default_rng(2).normal(size=n)), 0.0)
    x, _ = pressure.solve(op_now, b, jnp.zeros(n), 1e-10, 500, "multigrid", kept)
    np.testing.assert_allclose(np.asarray(x), np.linalg.solve(dense(op_now, n), np.asarray(b)), rtol=1e-8, atol=1e-12)


@pytest.mark.slow  # CI budget: see docs/development.md (28-48 s in CI's slow spell of 2026-12-24)
def test_kept_coarse_levels_give_the_step_its_answer_and_are_rebuilt_every_max_age_steps():
    """40 steps of the standing wave (2,534 particles, multigrid) carrying the coarse levels
    (``initial_state``'s default) against rebuilding them every step: the same CG counts to
    within one iteration on average, the same flow to the solve's tolerance, and the levels
    rebuilt every ``MAX_AGE`` steps, whether the neighbour list was rebuilt or not."""
    scene = scenes.build("standing-wave", dx=0.016)
    model = Model.build(scene, Config(dt=1e-3, cg_preconditioner="multigrid"))
    step = jax.jit(model.step)
    runs = {}
    for keep in (True, False):
        state = model.initial_state(scene, keep_coarse_levels=keep)
        nbrs = model.allocate(state)
        iterations, built = [], []
        for _ in range(40):
            state, nbrs, info = step(state, nbrs, Params(), 1e-3)
            iterations.append(int(info.cg_iterations))
            if keep:
                built.append((int(state.coarse_levels.built_step), int(state.step) - 1))
        runs[keep] = state, np.mean(iterations), built
    (kept, it_kept, built), (fresh, it_fresh, _) = runs[True], runs[False]
    assert fresh.coarse_levels is None
    assert abs(it_kept - it_fresh) <= 1.0
    # each pressure solved to ||r|| <= 1e-8 ||b|| (measured: the final pressures 8e-10 of the
    # largest apart); over 40 steps the positions moved 3.6e-12 m apart (measured 2026-12-23;
    # 13.3 and 13.2 CG iterations)
    np.testing.assert_allclose(np.asarray(kept.position), np.asarray(fresh.position), rtol=0, atol=1e-10)
    assert built == [(k - k % multigrid.MAX_AGE, k) for k in range(40)]


def test_hierarchy_stores_occupied_cells_only_for_sparse_domains():
    lo, hi = (0.0, 0.0), (40 * L0, 40 * L0)  # 21 x 21 cells of 2 l0
    # 0.23 of the cells: CELLS_PER_PARTICLE (0.35) rows per particle
    assert multigrid.Hierarchy.build(lo, hi, L0, 3.1 * L0, particles=100).active == 35
    assert multigrid.Hierarchy.build(lo, hi, L0, 3.1 * L0, particles=400).active is None
    assert multigrid.Hierarchy.build(lo, hi, L0, 3.1 * L0).active is None


def test_multigrid_cg_matches_the_dense_solve_in_fewer_iterations(problem):
    pos, op, unknown, mg = problem
    n = pos.shape[0]
    b = jnp.where(unknown, jnp.asarray(np.random.default_rng(1).normal(size=n)), 0.0)
    exact = np.linalg.solve(dense(op, n), np.asarray(b))
    x, info = pressure.solve(op, b, jnp.zeros(n), 1e-10, 500, "multigrid", mg)
    _, jacobi = pressure.solve(op, b, jnp.zeros(n), 1e-10, 500, "jacobi")
    np.testing.assert_allclose(np.asarray(x), exact, rtol=1e-8, atol=1e-12)
    assert int(info.iterations) * 2 < int(jacobi.iterations)


def test_multigrid_needs_its_preconditioner_object(problem):
    pos, op, unknown, _ = problem
    with pytest.raises(ValueError, match="Multigrid"):
        pressure.solve(op, jnp.zeros(pos.shape[0]), jnp.zeros(pos.shape[0]), 1e-8, 10, "multigrid")


def test_step_pressure_equals_jacobi_with_fewer_iterations():
    scene = scenes.build("hydrostatic", dx=0.01)  # 1,360 particles
    out = {}
    for pre in ("jacobi", "multigrid"):
        model = Model.build(scene, Config(dt=2e-3, cg_preconditioner=pre))
        state = model.initial_state(scene)
        step = jax.jit(model.step)
        nbrs = model.allocate(state)
        for _ in range(3):
            state, nbrs, info = step(state, nbrs, Params(), 2e-3)
        out[pre] = (np.asarray(state.pressure), int(info.cg_iterations))
    p_j, it_j = out["jacobi"]
    p_m, it_m = out["multigrid"]
    # both solved to ||r|| <= 1e-8 ||b||: the pressures agree to that order (condition number
    # of a few hundred); measured 1e-9 of the largest pressure
    assert np.abs(p_m - p_j).max() < 1e-6 * np.abs(p_j).max()
    assert it_m * 3 < it_j


@pytest.mark.slow  # CI budget: see docs/development.md
def test_gradient_is_the_same_with_either_preconditioner():
    scene = scenes.build("standing-wave", dx=0.05)
    grads = {}
    for pre in ("jacobi", "multigrid"):
        config = Config(schemes=Schemes.parse("MPS-HS-HL-ECS-GC-DS"), dt=1.25e-3, adaptive_dt=False,
                        cg_preconditioner=pre)
        roll = Rollout.build(scene, config, 40)
        error = standing_wave_error(roll, scene)
        grads[pre] = jax.jit(jax.grad(lambda p: error(roll(p))))(Params())
    for name in ("ds_strength", "ecs_scale", "viscosity"):
        # two CG paths to the same 1e-8 relative residual: the gradients agree far below
        # the 1e-4 of the finite-difference check (tests/test_rollouts.py)
        assert float(getattr(grads["multigrid"], name)) == pytest.approx(float(getattr(grads["jacobi"], name)),
                                                                        rel=1e-6), name


@pytest.mark.slow  # CI budget: see docs/development.md (47-52 s in CI's slow spell of 2026-12-24)
def test_gradient_through_kept_coarse_levels_is_the_same():
    """A Rollout that carries the coarse levels (``keep_coarse_levels=True``) differentiates
    as one that rebuilds them every step: they carry no gradient (built from the operator
    with the gradient stopped), and both solves reach the same 1e-8 relative residual."""
    scene = scenes.build("standing-wave", dx=0.05)
    config = Config(schemes=Schemes.parse("MPS-HS-HL-ECS-GC-DS"), dt=1.25e-3, adaptive_dt=False,
                    cg_preconditioner="multigrid")
    grads = {}
    for keep in (False, True):
        roll = Rollout.build(scene, config, 20, keep_coarse_levels=keep)
        error = standing_wave_error(roll, scene)
        grads[keep] = jax.jit(jax.grad(lambda p: error(roll(p))))(Params())
    for name in ("ds_strength", "ecs_scale", "viscosity"):
        # as test_gradient_is_the_same_with_either_preconditioner: two CG paths to 1e-8
        assert float(getattr(grads[True], name)) == pytest.approx(float(getattr(grads[False], name)), rel=1e-6), name
