"""Operator tests on square lattices (docs/numerics.md section 5)."""

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from mpsjax import Config, Model, Params, Scene, Schemes, kernels, operators, pressure
from mpsjax.schemes import shifting

L0 = 0.01


def lattice_pairs(n=15, jitter=0.0, seed=0):
    g = (np.arange(n) - n // 2) * L0
    xx, yy = np.meshgrid(g, g, indexing="ij")
    pos = np.stack([xx.ravel(), yy.ravel()], 1)
    if jitter:
        pos = pos + jitter * L0 * np.random.default_rng(seed).uniform(-1, 1, pos.shape)
    d = np.linalg.norm(pos[:, None] - pos[None], axis=-1)
    np.fill_diagonal(d, np.inf)
    m = int((d < 4.0 * L0).sum(1).max())
    idx = np.full((len(pos), m), len(pos))
    for i in range(len(pos)):
        nb = np.nonzero(d[i] < 4.0 * L0)[0]
        idx[i, : len(nb)] = nb
    centre = int(np.argmin(np.linalg.norm(pos, axis=1)))
    return jnp.asarray(pos), operators.pairs(jnp.asarray(pos), jnp.asarray(idx)), centre, jnp.asarray(idx)


@pytest.mark.parametrize("kernel", kernels.KERNELS)
def test_gradient_of_linear_field_is_exact(kernel):
    pos, pr, c, idx = lattice_pairs()
    re = 2.1 * L0
    w = pr.kernel(kernel, re)
    f = 3.0 * pos[:, 0] - 2.0 * pos[:, 1]
    diff = jnp.where(w > 0, pr.gather(f) - f[:, None], 0.0)
    g = operators.gradient(pr, diff, w, kernels.lattice_reference(kernel, re, L0).n0)
    np.testing.assert_allclose(np.asarray(g[c]), [3.0, -2.0], rtol=1e-12)


@pytest.mark.parametrize("kernel", kernels.KERNELS)
def test_laplacian_of_x_squared_is_two(kernel):
    pos, pr, c, idx = lattice_pairs()
    ref = kernels.lattice_reference(kernel, 3.1 * L0, L0)
    w = pr.kernel(kernel, 3.1 * L0)
    lap = operators.laplacian(pr, pos[:, 0] ** 2, w, ref.n0, ref.lam)
    assert float(lap[c]) == pytest.approx(2.0, rel=1e-12)


def test_divergence_of_linear_velocity_is_exact():
    pos, pr, c, idx = lattice_pairs()
    ref = kernels.lattice_reference("standard", 2.1 * L0, L0)
    u = jnp.stack([0.5 * pos[:, 0], -1.5 * pos[:, 1]], 1)
    div = operators.divergence(pr, u, pr.kernel("standard", 2.1 * L0), ref.n0)
    assert float(div[c]) == pytest.approx(-1.0, rel=1e-12)


@pytest.mark.parametrize("kernel", kernels.KERNELS)
def test_density_rate_is_exact_derivative_of_pnd(kernel):
    pos, pr, c, idx = lattice_pairs(jitter=0.1)
    re = 2.1 * L0
    u = jnp.asarray(np.random.default_rng(1).normal(size=pos.shape))
    rate = operators.density_rate(pr, u, pr.kernel(kernel, re, kernels.weight_derivative_over_r))
    h = 1e-7

    def pnd(p):
        return operators.number_density(operators.pairs(p, idx).kernel(kernel, re))

    fd = (pnd(pos + h * u) - pnd(pos - h * u)) / (2 * h)
    np.testing.assert_allclose(np.asarray(rate), np.asarray(fd), rtol=1e-6, atol=1e-6)  # O(h^2) FD error


def test_packed_pairs_give_the_sums_and_gradients_of_the_full_list():
    """A packed copy holds the same pairs in the same order: the PND, the Laplacian and the
    PND's gradient in the positions agree with the full list's to rounding (1e-12); the
    jittered lattice moves the counts off the lattice's, so the packing is exercised."""
    pos, pr, c, idx = lattice_pairs(jitter=0.3, seed=3)
    re_pnd, re_lap = 2.1 * L0, 3.1 * L0
    counts = np.asarray(jnp.sum(pr.within(re_lap), axis=1))
    packed, crowded = pr.compacted(re_lap, int(counts.max()))
    assert packed.j.shape[1] < pr.j.shape[1] and not bool(crowded)
    for radius in (re_pnd, re_lap):
        np.testing.assert_allclose(np.asarray(operators.number_density(packed.kernel("standard", radius))),
                                   np.asarray(operators.number_density(pr.kernel("standard", radius))), rtol=1e-12)
    field = jnp.sin(50 * pos[:, 0]) * pos[:, 1]
    ref = kernels.lattice_reference("standard", re_lap, L0)
    np.testing.assert_allclose(
        np.asarray(operators.laplacian(packed, field, packed.kernel("standard", re_lap), ref.n0, ref.lam)),
        np.asarray(operators.laplacian(pr, field, pr.kernel("standard", re_lap), ref.n0, ref.lam)), rtol=1e-12, atol=1e-9)

    def total_pnd(p, pack):
        full = operators.pairs(p, idx)
        pairs = full.compacted(re_pnd, int(counts.max()))[0] if pack else full
        return jnp.sum(operators.number_density(pairs.kernel("standard", re_pnd)) ** 2)

    np.testing.assert_allclose(np.asarray(jax.grad(total_pnd)(pos, True)), np.asarray(jax.grad(total_pnd)(pos, False)),
                               rtol=1e-10, atol=1e-12)


def test_packed_pairs_from_positions_are_the_compacted_full_list_to_the_bit():
    """``packed_pairs`` skips the full list's geometry; what it returns (indices, mask,
    offsets, distances) and whether a row was left over must be ``compacted``'s exactly:
    op by op, the same numbers."""
    pos, pr, c, idx = lattice_pairs(jitter=0.3, seed=3)
    for radius in (2.1 * L0, 3.1 * L0):
        most = int(np.asarray(jnp.sum(pr.within(radius), axis=1)).max())
        for slots in (most, most - 1):
            expected, expected_crowded = pr.compacted(radius, slots)
            packed, crowded = operators.packed_pairs(pos, idx, radius, slots)
            for field in ("j", "valid", "dx", "r"):
                np.testing.assert_array_equal(np.asarray(getattr(packed, field)), np.asarray(getattr(expected, field)))
            assert bool(crowded) == bool(expected_crowded) == (slots < most)


@pytest.mark.parametrize("unroll", [None, 3], ids=["fused", "scan"])
@pytest.mark.parametrize("m", [45, 70, 180], ids=["one-word", "two-words", "three-words"])
def test_first_true_columns_takes_each_rows_true_entries_in_order(m, unroll):
    inside = np.random.default_rng(m).random((200, m)) < 0.6
    slots = int(inside.sum(1).max())
    source, left_over = operators.first_true_columns(jnp.asarray(inside), slots, unroll)
    expected = np.full((200, slots), m)
    for i, row in enumerate(inside):
        expected[i, :row.sum()] = np.nonzero(row)[0]
    np.testing.assert_array_equal(np.minimum(np.asarray(source), m), expected)  # >= m: no entry
    assert not bool(left_over) and bool(operators.first_true_columns(jnp.asarray(inside), slots - 1, unroll)[1])


def test_packed_pairs_report_a_row_that_does_not_fit():
    pos, pr, c, idx = lattice_pairs(jitter=0.3, seed=3)
    most = int(np.asarray(jnp.sum(pr.within(2.1 * L0), axis=1)).max())
    assert not bool(pr.compacted(2.1 * L0, most)[1])
    assert bool(pr.compacted(2.1 * L0, most - 1)[1])


def _still_block_model(schemes):
    """A fluid block in free space (no gravity) for one-step PPE checks."""
    g = (np.arange(21) - 10) * L0
    xx, yy = np.meshgrid(g, g, indexing="ij")
    pos = np.stack([xx.ravel(), yy.ravel()], 1)
    scene = Scene(name="block", position=pos, velocity=0 * pos, kind=np.zeros(len(pos), int), l0=L0,
                  domain_lo=(-0.2, -0.2), domain_hi=(0.2, 0.2), g=0.0)
    model = Model.build(scene, Config(dt=1e-3, schemes=schemes))
    return scene, model


@pytest.mark.parametrize("schemes", [Schemes(), Schemes(hs=True), Schemes(hs=True, kernel="wendland")],
                         ids=["pnd", "hs", "hs-wendland"])
def test_compressive_velocity_gives_positive_pressure(schemes):
    scene, model = _still_block_model(schemes)
    state = model.initial_state(scene)
    # uniform compression u = -c x: r_ij . u_ij < 0 for every pair
    state = dataclasses.replace(state, velocity=-0.5 * state.position)
    nbrs = model.allocate(state)
    new, _, info = model.step(state, nbrs, Params(), 1e-3)
    centre = int(np.argmin(np.linalg.norm(scene.position, axis=1)))
    assert float(new.pressure[centre]) > 0.0
    assert float(info.cg_residual) <= 1e-8
    if schemes == Schemes(hs=True):
        # magnitude: on the lattice Dn/Dt = kappa n0 (-div u) = 2 kappa n0 c, so the PPE is
        # lap p = -2 kappa rho c / dt with p = 0 on the block's edge (side 0.2 m); the series
        # solution of the square's Poisson problem gives p_c = 0.07367 (2 kappa rho c/dt) L^2
        # = 4177 Pa (kappa 1.4175, c 0.5 1/s). Measured 4509 Pa (+8 %: the surface ring and the
        # cut-off stencil next to it); bound 15 %. A source off by kappa is off by 42 %.
        kappa = model.ref_pnd.kappa
        series = 0.07367 * (2 * kappa * 1000.0 * 0.5 / 1e-3) * 0.2**2
        assert float(new.pressure[centre]) == pytest.approx(series, rel=0.15)


def test_gc_gradient_is_exact_for_linear_field_on_perturbed_lattice():
    """The step's own GC (adjugate inverse, determinant guard, 1/d): exact for a linear
    field on a jittered lattice (round-off, rtol 1e-10), where the plain gradient is not."""
    pos, pr, c, idx = lattice_pairs(jitter=0.2, seed=3)
    f = 3.0 * pos[:, 0] - 2.0 * pos[:, 1]
    kind = jnp.zeros(pos.shape[0], jnp.int32)
    surface = jnp.zeros(pos.shape[0], bool)
    gradients = {}
    for gc in (False, True):
        _, model = _still_block_model(Schemes(gradient="difference", gc=gc))
        gradients[gc] = np.asarray(model._pressure_gradient(pr, f, kind, surface)[c])
    assert np.abs(gradients[False] - [3, -2]).max() > 1e-3  # the perturbation matters ...
    np.testing.assert_allclose(gradients[True], [3.0, -2.0], rtol=1e-10)  # ... and GC removes it


def ppe_problem(n: int, unknown_radius: float, seed: int = 0):
    """A jittered n x n lattice, the standard-kernel PPE Laplacian at 3.1 l0, unknowns inside
    a disc of ``unknown_radius`` (Dirichlet outside), alpha term 7 /m^2."""
    pos, pr, _, _ = lattice_pairs(n=n, jitter=0.1, seed=seed)
    ref = kernels.lattice_reference("standard", 3.1 * L0, L0)
    k = (4 / (ref.lam * ref.n0)) * pr.kernel("standard", 3.1 * L0)
    unknown = jnp.asarray(np.linalg.norm(np.asarray(pos), axis=1) < unknown_radius)
    return pos, pressure.assemble(pr.j, k, unknown, 7.0), unknown


def test_poisson_operator_is_symmetric_and_cg_matches_dense_solve():
    pos, op, unknown = ppe_problem(9, 3.5 * L0)
    n = pos.shape[0]
    dense = np.stack([np.asarray(op(jnp.eye(n)[i])) for i in range(n)], 1)
    np.testing.assert_allclose(dense, dense.T, rtol=1e-12, atol=1e-6)
    assert np.linalg.eigvalsh(dense).min() > 0
    b = jnp.where(unknown, jnp.asarray(np.random.default_rng(0).normal(size=n)), 0.0)
    exact = np.linalg.solve(dense, np.asarray(b))
    for preconditioner in ("jacobi", "none"):  # multigrid: tests/test_multigrid.py
        x, info = pressure.solve(op, b, jnp.zeros(n), 1e-10, 500, preconditioner)
        np.testing.assert_allclose(np.asarray(x), exact, rtol=1e-8, atol=1e-12)
        assert float(info.residual) <= 1e-10


def test_warm_start_from_the_solution_needs_no_iteration():
    pos, op, unknown = ppe_problem(9, 3.5 * L0)
    b = jnp.where(unknown, 1.0, 0.0)
    x, cold = pressure.solve(op, b, jnp.zeros(pos.shape[0]), 1e-10, 500)
    _, warm = pressure.solve(op, b, x, 1e-8, 500)
    assert int(cold.iterations) > 3 and int(warm.iterations) == 0


def _shift_of_block(displace_centre: float = 0.0):
    """Shift and velocity correction of one shifting pass on the 21 x 21 block moving
    uniformly at 1 m/s (the centre particle optionally displaced by a ratio of l0 in x)."""
    scene, model = _still_block_model(Schemes(shifting=True))
    pos = np.array(scene.position)
    centre = int(np.argmin(np.linalg.norm(pos, axis=1)))
    pos[centre, 0] += displace_centre * L0
    position = jnp.asarray(pos)
    velocity = jnp.ones_like(position) * jnp.asarray([1.0, 0.0])
    kind = jnp.asarray(scene.kind)
    nbrs = model.search.allocate(position)
    pr = operators.pairs(position, nbrs.idx)
    n = operators.number_density(model._weights(pr, model.config.re_pnd * L0))
    surface = model._surface(pr, n, kind)
    c = model.config
    shift, du = shifting.shift(pr, velocity, kind, surface, Params().shifting_coefficient, 1e-3,
                               kernel=c.schemes.kernel, l0=L0, re_pnd=c.re_pnd * L0, re_lap=c.re_lap * L0,
                               re_grad=c.re_grad * L0, n0_pnd=model.ref_pnd.n0, n0_grad=model.ref_grad.n0,
                               shifting_max=c.shifting_max)
    return np.asarray(shift), np.asarray(du), centre


def test_shifting_leaves_a_lattice_block_in_place_away_from_its_corners():
    """A full lattice has zero concentration gradient inside; on and near a flat free
    surface the gradient is normal to it and the tangential projection removes it: the
    block does not shift (round-off only), so shifting does not expand a flat surface.
    Within ~3 l0 of a corner the surface normal (from the re_lap centroid) and the
    re_pnd gradient are not parallel and a tangential remainder of up to 0.02 l0 per
    step is left (measured; documented in the README)."""
    shift, du, _ = _shift_of_block()
    scene, _ = _still_block_model(Schemes())
    to_edge = 10 * L0 - np.abs(np.asarray(scene.position))
    corner = np.all(to_edge < 3.5 * L0, axis=1)
    assert np.abs(shift[~corner]).max() < 1e-12 * L0
    assert np.abs(shift[corner]).max() < 0.03 * L0
    assert np.abs(du).max() < 1e-12  # a uniform velocity has no gradient to carry


def test_shifting_moves_a_displaced_particle_back():
    """The centre particle pushed 0.3 l0 towards its right neighbour is shifted back
    (-x): D = A l0 |u| dt = 2e-5 m^2 and grad C ~ 1/l0 give a shift of ~0.1 l0, so the cap
    (shifting_max = 0.1 l0) is reached and the shift is exactly its length."""
    shift, _, c = _shift_of_block(displace_centre=0.3)
    assert shift[c, 0] < 0
    assert abs(shift[c, 1]) < 1e-12 * L0  # the displacement is along x: so is the gradient
    assert np.linalg.norm(shift, axis=1).max() <= 0.1 * L0 * (1 + 1e-12)
    assert np.linalg.norm(shift[c]) == pytest.approx(0.1 * L0, rel=1e-12)  # a D 10x too small fails


@pytest.mark.parametrize("mixed", [False, True], ids=["hs", "hs-mixed"])
def test_mixed_source_corrects_a_compression_at_rest(mixed):
    """A block at rest compressed to 0.97 l0 spacing (n > n0 inside): the HS source sees
    no motion (Dn/Dt = 0) and leaves p = 0; the mixed source's PND term pushes it apart
    (p > 0 at the centre)."""
    scene, model = _still_block_model(Schemes(hs=True, mixed_source=mixed, collision=False))
    state = model.initial_state(scene)
    state = dataclasses.replace(state, position=0.97 * state.position)
    new, _, _ = model.step(state, model.allocate(state), Params(), 1e-3)
    centre = int(np.argmin(np.linalg.norm(scene.position, axis=1)))
    if mixed:
        assert float(new.pressure[centre]) > 0.0
    else:
        assert abs(float(new.pressure[centre])) < 1e-9


def _gradient_in_uniform_tension(gradient: str):
    """grad p on the 21 x 21 block with positions jittered by 0.1 l0, p = -1 kPa on every
    particle but the outer ring (the free surface, p = 0), at the particles 3 l0 or more
    inside (beyond re_grad = 2.1 l0 of the ring)."""
    scene, model = _still_block_model(Schemes(gradient=gradient, clamp_negative=False))
    pos = np.asarray(scene.position) + 0.1 * L0 * np.random.default_rng(1).uniform(-1, 1, scene.position.shape)
    position = jnp.asarray(pos)
    kind = jnp.asarray(scene.kind)
    pr = operators.pairs(position, model.search.allocate(position).idx)
    surface = jnp.asarray(np.any(np.abs(np.asarray(scene.position)) > 9.5 * L0, axis=1))  # the outer ring
    p = jnp.where(surface, 0.0, -1000.0)
    grad = np.asarray(model._pressure_gradient(pr, p, kind, surface))
    inside = np.all(np.abs(np.asarray(scene.position)) <= 7 * L0, axis=1)
    return grad[inside], pos, inside


def test_tensile_instability_control_exerts_no_force_in_uniform_tension():
    """Sun et al. 2018: in uniform tension the midpoint numerator 2p sum r_ij w/r^2 of a
    disordered lattice pulls each particle towards its closest neighbours (the tensile
    instability that clumps the rotating patch); the difference form that TIC uses for
    interior particles in tension gives no force at all (round-off)."""
    tic, _, _ = _gradient_in_uniform_tension("tic")
    midpoint, pos, inside = _gradient_in_uniform_tension("midpoint")
    assert np.abs(tic).max() < 1e-9 * 1000 / L0
    # the midpoint force -grad p points towards the nearest neighbour for most particles
    d = np.linalg.norm(pos[:, None] - pos[None], axis=-1)
    np.fill_diagonal(d, np.inf)
    towards = pos[np.argmin(d, axis=1)][inside] - pos[inside]
    assert np.mean(np.sum(-midpoint * towards, axis=1) > 0) > 0.8
    assert np.abs(midpoint).max() > 1e3 * np.abs(tic).max()
