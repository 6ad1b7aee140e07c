"""The exact projection (mpsjax.schemes.projection): D = -G^T, a symmetric PPE operator,
``D u = 0`` after the correction, and a correction that only removes kinetic energy."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import mpsjax
from mpsjax import kernels, operators, pressure
from mpsjax.operators import FLUID
from mpsjax.schemes import projection


@pytest.fixture(scope="module")
def disordered_tank():
    """A 605-particle tank (hydrostatic scene, dx 0.04) with the fluid displaced by
    0.1 l0 at random: off the lattice, with walls, dummies and a free surface."""
    scene = mpsjax.scenes.build("hydrostatic", dx=0.04)
    model = mpsjax.Model.build(scene, mpsjax.Config(schemes=mpsjax.Schemes.parse("EC")))
    state = model.initial_state(scene)
    fluid = state.kind == FLUID
    rng = np.random.default_rng(0)
    position = state.position + jnp.where(fluid[:, None], 0.1 * model.l0 * rng.standard_normal(state.position.shape), 0.0)
    nbrs = model.search.update(position, model.allocate(state))
    pairs = operators.pairs(position, nbrs.idx)
    re = model.config.re_pnd * model.l0
    c = pairs.kernel("standard", re, kernels.weight_derivative_over_r)
    n = operators.number_density(pairs.kernel("standard", re))
    unknown = ~model._surface(pairs, n, state.kind)
    laplacian = model._laplacian_coefficient(pairs, None)
    kappa_n0 = model.ref_pnd.kappa * model.ref_pnd.n0

    def build(stabilisation):
        return projection.assemble(pairs, c, fluid, unknown, kappa_n0, laplacian, stabilisation)

    velocity = jnp.where(fluid[:, None], jnp.asarray(rng.standard_normal(state.position.shape)), 0.0)
    build.position = position  # the disordered positions the pairs were taken at
    return build, velocity, fluid


def dense(operator, n):
    return np.asarray(jax.vmap(operator)(jnp.eye(n)).T)


@pytest.mark.parametrize("stabilisation", [0.0, 0.05])
def test_operator_is_symmetric_with_its_diagonal(disordered_tank, stabilisation):
    build, velocity, _ = disordered_tank
    op = build(stabilisation)
    a = dense(op, velocity.shape[0])
    scale = np.abs(a).max()
    # round-off of sums of ~40 terms: 1e-13 of the largest entry
    assert np.abs(a - a.T).max() <= 1e-13 * scale
    np.testing.assert_allclose(np.diag(a), np.asarray(op.diagonal), rtol=1e-12, atol=1e-13 * scale)
    # positive semi-definite on the unknowns (D M D^T and L both are)
    u = np.asarray(op.unknown)
    assert np.linalg.eigvalsh(a[np.ix_(u, u)]).min() >= -1e-10 * scale


def test_gradient_is_minus_the_adjoint_of_the_divergence(disordered_tank):
    """<p, D u> = (kappa n0) <G p, M u> for any p on the unknowns and u: the identity
    the energy argument rests on (G = D^T / (kappa n0), up to the sign convention of D)."""
    build, velocity, fluid = disordered_tank
    op = build(0.0)
    p = jnp.where(op.unknown, jnp.asarray(np.random.default_rng(1).standard_normal(velocity.shape[0])), 0.0)
    lhs = jnp.vdot(p, jnp.where(op.unknown, op.divergence(velocity), 0.0))
    rhs = (1.0 / op.scale) * jnp.vdot(op.gradient(p), velocity)
    np.testing.assert_allclose(float(lhs), float(rhs), rtol=1e-12)


def test_projection_leaves_no_divergence_and_only_removes_energy(disordered_tank):
    """Solve ``A p = D u* / (kappa n0)`` (CG, Jacobi, tolerance 1e-10), correct
    ``u = u* - G p``: ``D u`` on the unknowns falls to the CG tolerance (it is the CG
    residual times kappa n0), and ``|u*|^2 = |u|^2 + |u* - u|^2`` (an orthogonal
    projection) to the same order."""
    build, u_star, fluid = disordered_tank
    op = build(0.0)
    b = jnp.where(op.unknown, op.scale * op.divergence(u_star), 0.0)
    p, info = pressure.solve(op, b, jnp.zeros_like(b), 1e-10, 20000, "jacobi")
    assert float(info.residual) <= 1e-10
    u = u_star - op.gradient(p)
    div_before = np.linalg.norm(np.asarray(op.divergence(u_star))[np.asarray(op.unknown)])
    div_after = np.linalg.norm(np.asarray(op.divergence(u))[np.asarray(op.unknown)])
    assert div_after <= 2e-10 * div_before
    ke_star, ke, removed = (float(jnp.sum(v**2)) for v in (u_star, u, u_star - u))
    assert ke < ke_star
    np.testing.assert_allclose(ke + removed, ke_star, rtol=1e-8)


def test_stabilised_projection_still_only_removes_energy(disordered_tank):
    """With ``epsilon`` = 0.05 the change of kinetic energy is
    ``-[(1 - 2 epsilon) p.A p + 2 epsilon p.L p] <= 0`` (schemes/projection.py)."""
    build, u_star, _ = disordered_tank
    op = build(0.05)
    b = jnp.where(op.unknown, op.scale * op.divergence(u_star), 0.0)
    p, info = pressure.solve(op, b, jnp.zeros_like(b), 1e-10, 5000, "jacobi")
    u = u_star - op.gradient(p)
    change = float(jnp.sum(u**2) - jnp.sum(u_star**2))
    expected = -float((1 - 2 * 0.05) * jnp.vdot(p, op.exact(p)) + 2 * 0.05 * jnp.vdot(p, jnp.where(op.unknown, op.laplacian(p), 0.0)))
    assert change < 0
    np.testing.assert_allclose(change, expected, rtol=1e-7)


def test_ec_holds_a_tank_at_rest_at_hydrostatic_pressure():
    """The EC step end to end (source, offset defect, variational gradient): 20 steps of a
    tank at rest (dx 0.04 m, fill depth H = 0.48 m, the continuum convention of
    docs/benchmarks.md 4.2). Measured (2026-12-20): p / (rho g (H - y)) over the lower half
    0.996 on average, 0.93-1.06 per particle, speed 3e-3 m/s. A source off by kappa (1.86
    for Wendland at 2.1 l0), a dropped p^k offset or a gradient over n0 instead of kappa n0
    is off by tens of per cent; bounds 2 % on the mean, 15 % per particle, 0.01 m/s."""
    scene = mpsjax.scenes.build("hydrostatic", dx=0.04)
    config = mpsjax.Config(dt=2e-3, adaptive_dt=False, t_end=0.04, output_every=0.04,
                           schemes=mpsjax.Schemes.parse("EC"))
    run = mpsjax.simulate(scene, config, progress=False)
    fluid = scene.kind == FLUID
    depth = scene.position[fluid, 1].max() + scene.l0 / 2
    y = np.asarray(run.state.position[:, 1])
    lower = fluid & (scene.position[:, 1] < depth / 2)
    ratio = np.asarray(run.state.pressure)[lower] / (scene.rho * scene.g * (depth - y[lower]))
    assert abs(ratio.mean() - 1) < 0.02
    assert np.all(np.abs(ratio - 1) < 0.15)
    assert np.abs(np.asarray(run.state.velocity)).max() < 0.01


def test_multigrid_smoothing_with_the_projection_keeps_the_cycle_spd_and_needs_fewer_iterations(disordered_tank):
    """The V-cycle for ``D M D^T`` keeps the coarse levels of the compact Laplacian ``L``
    and smooths with ``D M D^T`` (``Multigrid.build(..., smoother=)``): still a symmetric
    positive-definite map (what CG needs), and a better fit to the system solved than the
    cycle of ``L`` alone: fewer CG iterations on a consistent right-hand side."""
    from mpsjax import multigrid

    build, velocity, _ = disordered_tank
    op = build(mpsjax.Params().projection_stabilisation)  # the operator EC solves
    n = velocity.shape[0]
    scene = mpsjax.scenes.build("hydrostatic", dx=0.04)
    grids = multigrid.Hierarchy.build(scene.domain_lo, scene.domain_hi, scene.l0, 3.1 * scene.l0, coarsest=16)
    u = np.asarray(op.unknown)
    rhs = op(jnp.where(op.unknown, jnp.asarray(np.random.default_rng(2).normal(size=n)), 0.0))  # in A's range
    iterations = {}
    for name, smoother in (("L", None), ("D M D^T", op)):
        mg = multigrid.Multigrid.build(grids, op.laplacian, build.position, smoother=smoother)
        m = dense(mg, n)[np.ix_(u, u)]
        np.testing.assert_allclose(m, m.T, rtol=0, atol=1e-12 * np.abs(m).max())  # round-off
        assert np.linalg.eigvalsh(m).min() > 0
        _, info = pressure.solve(op, rhs, jnp.zeros(n), 1e-8, 500, "multigrid", mg)
        assert float(info.residual) <= 1e-8
        iterations[name] = int(info.iterations)
    # measured 116 against 155 (this tank's 0.1 l0 disorder is harsher than a flow's; the
    # standing wave at dx 0.01 m: 25 against 67)
    assert iterations["D M D^T"] < 0.85 * iterations["L"]
