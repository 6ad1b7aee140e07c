"""Pressure Poisson equation: matrix-free SPD operator and a jitted preconditioned CG.

The PPE of the semi-implicit step (Koshizuka & Oka 1996; compressibility after Ikeda
et al. 2001) is written for every unknown particle ``i`` (fluid or wall, not on the
free surface) as

    sum_j K_ij (p_i - p_j) + (rho alpha / dt^2) p_i = -S_i,

i.e. ``-(L[p] - rho alpha p / dt^2) = -S`` with the Laplacian ``L[p]_i = sum_j K_ij
(p_j - p_i)``. Free-surface neighbours hold the Dirichlet value ``p = 0`` and are
eliminated: they add to the diagonal only. Rows of particles that are not unknowns
(surface, dummy) are the identity with a zero right-hand side. The operator is then
symmetric (``K_ij = K_ji``) and positive definite (diagonally dominant; strictly so when
``alpha > 0`` or a Dirichlet neighbour exists), so CG applies, warm-started from the
previous pressure. Preconditioners: the aggregation multigrid V-cycle of
:mod:`mpsjax.multigrid` (default), Jacobi, or none. Measured on the hydrostatic tank
(``benchmarks/results/profile.md``): Jacobi-PCG takes ~N^0.5 iterations (98 at 2.5k
particles, 588 at 80k) and so costs ~N^1.5; the over-corrected V-cycle 11 at 2.5k and 16 at 40k.

Differentiation is implicit (:func:`solve`): the adjoint is a second CG solve of the
same (symmetric) system, from zero, accurate to the same relative tolerance.
"""

from __future__ import annotations

import functools

import equinox as eqx
import jax
import numpy as np
import jax.numpy as jnp
from jaxtyping import Array, Bool, Float, Int

from .operators import materialised, slot_sum


class PoissonOperator(eqx.Module):
    """The PPE matrix ``A`` in matrix-free form.

    Attributes:
        j: neighbour indices (n, m).
        coupling: ``K_ij`` for unknown neighbours ``j`` (0 for Dirichlet and padding).
        diagonal: ``sum_j K_ij + rho alpha / dt^2`` for unknowns, 1 elsewhere.
        unknown: rows that are PPE unknowns.
    """

    j: Int[Array, "n m"]
    coupling: Float[Array, "n m"]
    diagonal: Float[Array, " n"]
    unknown: Bool[Array, " n"]

    def __call__(self, p: Float[Array, " n"]) -> Float[Array, " n"]:
        # chunked, so the gather, product and sum fuse (operators.slot_sum); p materialised
        # first, or XLA fuses its producer (the V-cycle's smoothing, with its own product)
        # into the gather and recomputes it for every slot (measured: 3.6 ms, not 0.1 ms)
        off = slot_sum(self.coupling * materialised(p)[self.j])
        return self.diagonal * p - jnp.where(self.unknown, off, 0.0)


def assemble(
    j: Int[Array, "n m"],
    laplacian_coefficient: Float[Array, "n m"],
    unknown: Bool[Array, " n"],
    shift,
) -> PoissonOperator:
    """Build ``A`` from the pair coefficients ``K_ij`` (already zero beyond re and for
    neighbours that are not in the Laplacian, e.g. dummies).

    ``shift`` is ``rho alpha / dt^2`` (1/m^2 when K is in 1/m^2).
    """
    both = unknown[:, None] & unknown[j]
    coupling = jnp.where(both, laplacian_coefficient, 0.0)
    diag = jnp.sum(laplacian_coefficient, axis=1) + shift
    diagonal = jnp.where(unknown, diag, 1.0)
    return PoissonOperator(j=j, coupling=coupling, diagonal=diagonal, unknown=unknown)


class SolveInfo(eqx.Module):
    iterations: Int[Array, ""]
    residual: Float[Array, ""]  # relative: ||b - A x|| / ||b||


def preconditioned_cg(matvec, b, x0, precondition, tol: float, maxiter: int):
    """Preconditioned conjugate gradients (``z = precondition(r)``, a fixed SPD map),
    stopping at ``||r|| <= tol ||b||``.

    Written with ``lax.while_loop`` so that the iteration count and the residual are
    returned (``jax.scipy.sparse.linalg.cg`` returns neither). The inner products are
    sums of products, not ``jnp.vdot``: XLA's CPU dot kernel cost ~11 us each on 6,930
    values (three an iteration), where a sum fuses into the loop that makes its operands;
    ``r . r`` is carried, so the loop's test reads it. The dam break's ``MPS`` step ran
    1.10x / 1.20x faster (fastest / median, ``ab_step.py``, 2026-12-24)."""
    b_norm = jnp.sqrt(_dot(b, b))
    tiny = jnp.finfo(b.dtype).tiny
    threshold = tol * jnp.maximum(b_norm, tiny)

    r0 = b - matvec(x0)
    z0 = precondition(r0)
    init = (x0, r0, z0, _dot(r0, z0), _dot(r0, r0), jnp.asarray(0, jnp.int32))

    def cond(carry):
        *_, rr, k = carry
        return (jnp.sqrt(rr) > threshold) & (k < maxiter)

    def body(carry):
        x, r, d, rz, _, k = carry
        Ad = matvec(d)
        step = rz / _dot(d, Ad)
        x = x + step * d
        r = r - step * Ad
        z = precondition(r)
        rz_new = _dot(r, z)
        d = z + (rz_new / rz) * d
        return x, r, d, rz_new, _dot(r, r), k + 1

    x, _, _, _, rr, k = jax.lax.while_loop(cond, body, init)
    residual = jnp.sqrt(rr) / jnp.maximum(b_norm, tiny)
    return x, SolveInfo(iterations=k, residual=residual)


def _dot(a, b):
    return jnp.sum(a * b)


PRECONDITIONERS = ("jacobi", "multigrid", "none")


def solve(
    operator, rhs: Float[Array, " n"], guess: Float[Array, " n"],
    tol: float, maxiter: int, preconditioner: str = "jacobi", multigrid=None,
) -> tuple[Float[Array, " n"], SolveInfo]:
    """Solve ``A p = rhs`` by PCG warm-started from ``guess``; reverse-differentiable.

    ``operator``: a symmetric positive (semi-)definite operator module with a matrix-free
    ``__call__`` and the fields ``diagonal`` (Jacobi) and ``unknown`` (rows solved for):
    :class:`PoissonOperator` or :class:`mpsjax.schemes.projection.ProjectionOperator`.

    ``preconditioner``: ``"jacobi"`` (``M = diag(A)``), ``"multigrid"`` (one V-cycle of
    :class:`mpsjax.multigrid.Multigrid`, passed as ``multigrid``) or ``"none"`` (plain CG,
    kept to measure what a preconditioner buys: ``benchmarks/profile.py``).

    The gradient is implicit (adjoint method): with ``lambda = A^{-1} p_bar`` (one more
    PCG solve, from zero, to the same relative tolerance and with the same
    preconditioner), ``rhs_bar = lambda`` and ``A_bar = -lambda p^T`` (carried back to the
    coefficients of ``A``); ``guess`` and the preconditioner get no gradient (the solution
    depends on neither).

    Why not ``lax.custom_linear_solve``: it requires ``solve`` to be linear in the
    right-hand side, and a warm start is not (``x0 = guess`` is an affine offset). It
    then reuses the warm-started solve for the adjoint right-hand side, whose solution
    has nothing to do with the pressure: measured on the standing wave, the adjoint
    CG stopped with 0.1-0.2 % error in the gradient at any ``cg_tol``. Only reverse
    mode is defined here (``jax.grad``/``jax.vjp``, also under ``vmap``), not ``jax.jvp``.
    """
    if preconditioner not in PRECONDITIONERS:
        raise ValueError(f"preconditioner must be one of {PRECONDITIONERS}, got {preconditioner!r}")
    if (preconditioner == "multigrid") != (multigrid is not None):
        raise ValueError("pass a Multigrid exactly when preconditioner='multigrid'")
    p, info = _solve((tol, maxiter, preconditioner), operator, rhs, guess, multigrid)
    return p, info


def _pcg(operator, rhs, guess, settings, multigrid):
    tol, maxiter, preconditioner = settings
    if preconditioner == "multigrid":
        precondition = multigrid
    elif preconditioner == "jacobi":
        inverse_diagonal = 1.0 / operator.diagonal
        precondition = lambda r: inverse_diagonal * r  # noqa: E731
    else:
        precondition = lambda r: r  # noqa: E731
    return preconditioned_cg(operator, rhs, guess, precondition, tol, maxiter)


@functools.partial(jax.custom_vjp, nondiff_argnums=(0,))
def _solve(settings, operator, rhs, guess, multigrid):
    return _pcg(operator, rhs, jnp.where(operator.unknown, guess, 0.0), settings, multigrid)


def _solve_fwd(settings, operator, rhs, guess, multigrid):
    p, info = _solve(settings, operator, rhs, guess, multigrid)
    return (p, info), (operator, p, guess, multigrid)


def _solve_bwd(settings, residuals, cotangents):
    operator, p, guess, multigrid = residuals
    p_bar = cotangents[0]
    adjoint, _ = _pcg(operator, p_bar, jnp.zeros_like(p_bar), settings, multigrid)  # A symmetric: A^T = A
    # A_bar = -adjoint p^T, carried back to the operator's floating-point leaves (any
    # operator module: PoissonOperator, schemes.projection.ProjectionOperator)
    floats, rest = eqx.partition(operator, eqx.is_inexact_array)
    _, pullback = jax.vjp(lambda f: eqx.combine(f, rest)(p), floats)
    (floats_bar,) = pullback(-adjoint)
    operator_bar = eqx.combine(floats_bar, jax.tree_util.tree_map(_zero_cotangent, rest))
    multigrid_bar = jax.tree_util.tree_map(
        lambda x: jnp.zeros_like(x) if jnp.issubdtype(x.dtype, jnp.inexact) else _zero_cotangent(x), multigrid)
    return operator_bar, adjoint, jnp.zeros_like(guess), multigrid_bar


def _zero_cotangent(x):
    return np.zeros(x.shape, dtype=jax.dtypes.float0)


_solve.defvjp(_solve_fwd, _solve_bwd)
