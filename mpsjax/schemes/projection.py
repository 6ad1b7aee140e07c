"""Exact (energy-orthogonal) pressure projection: one divergence ``D``, its adjoint as
the gradient, and ``D G`` as the PPE operator.

The divergence is the rate of the particle number density (the HS source of Khayyer &
Gotoh 2009), up to the lattice factor ``-kappa n0``:

    (D u)_i = sum_j c_ij r_ij . (u_j - u_i),        c_ij = w'(r_ij) / r_ij,

over every neighbour within ``re_pnd`` (dummies included, with their prescribed velocity).
Its transpose in the particles' inner product (all particles have the mass
``rho l0^2``) is the pair-symmetric sum

    (D^T p)_i = -sum_j c_ij r_ij (p_i + p_j),

the variational pressure force of Hamiltonian MPS (Suzuki, Koshizuka & Oka 2007, CMAME
196: the pair force ``(p_i + p_j) dn/dr``, antisymmetric, so momentum is conserved). On
the lattice ``sum_j c_ij r_ij (x) r_ij = -kappa n0 I`` (``kappa``:
:attr:`mpsjax.kernels.LatticeReference.kappa`), so

    div u ~ -(D u) / (kappa n0),        grad p ~ G p = (D^T p) / (kappa n0),

and the corrector ``u = u* - (dt/rho) M G p`` (``M``: the particles that move, i.e. fluid)
with the PPE

    A p = (D M D^T p) / (kappa n0)^2 = (rho / (kappa n0 dt)) D u*      on the unknowns

leaves ``D u = 0`` on every unknown row to the CG tolerance. ``A`` is symmetric positive
semi-definite (``A ~ -nabla^2``), and the corrector is an orthogonal projection in the
kinetic-energy norm: ``E_k(u) = E_k(u*) - (m/2) |u* - u|^2``, it only removes energy, by
exactly the divergent part of ``u*`` (docs/numerics.md section 2). The standard
``L p = (rho/dt) D u*`` with an unrelated Laplacian ``L`` does not: each step leaves or
removes energy whatever ``dt`` is.

``A`` couples particles two hops apart (up to ``2 re_pnd``), so it is applied matrix-free
as two passes over the pairs (``D^T`` then ``D``); its diagonal is exact (Jacobi). The
multigrid preconditioner takes its coarse levels from the compact MPS Laplacian, which is
spectrally close, and smooths with ``A`` itself (:meth:`mpsjax.multigrid.Multigrid.build`).
"""

from __future__ import annotations

import equinox as eqx
import jax.numpy as jnp
from jaxtyping import Array, Bool, Float

from .. import operators, pressure


class ProjectionOperator(eqx.Module):
    """``A = D M D^T / (kappa n0)^2 + shift I`` on the PPE unknowns, identity elsewhere.

    Attributes:
        pairs: the pair geometry at ``r*``.
        coefficient: ``c_ij = w'/r`` on the slots within ``re_pnd`` (0 elsewhere), 1/m^2.
        moves: particles the pressure moves (fluid).
        unknown: rows that are PPE unknowns (p = 0 on the others).
        scale: ``1 / (kappa n0)``.
        laplacian: the compact MPS Laplacian ``L`` on the same unknowns (the multigrid
            preconditioner's coarse levels are built on it).
        stabilisation: ``epsilon`` of the stabilised operator ``(1 - epsilon) A + epsilon L``.
        shift: added to the unknowns' diagonal (0 for the projection).
        diagonal: the exact diagonal of the operator (Jacobi).
    """

    pairs: operators.Pairs
    coefficient: Float[Array, "n m"]
    moves: Bool[Array, " n"]
    unknown: Bool[Array, " n"]
    scale: float = eqx.field(static=True)
    laplacian: pressure.PoissonOperator
    stabilisation: Float[Array, ""]
    shift: Float[Array, ""]
    diagonal: Float[Array, " n"]

    def divergence(self, velocity: Float[Array, "n 2"]) -> Float[Array, " n"]:
        """``(D u)_i = sum_j c_ij r_ij . (u_j - u_i)``, the HS rate of the PND (compression positive)."""
        return operators.density_rate(self.pairs, velocity, self.coefficient)

    def gradient(self, p: Float[Array, " n"]) -> Float[Array, "n 2"]:
        """``G p = (D^T p) / (kappa n0)`` on the particles that move (0 on the others);
        ``p`` is taken as 0 off the unknowns."""
        q = jnp.where(self.unknown, p, 0.0)
        grad = operators.variational_gradient(self.pairs, q, self.coefficient, 1.0 / self.scale)
        return jnp.where(self.moves[:, None], grad, 0.0)

    def exact(self, p: Float[Array, " n"]) -> Float[Array, " n"]:
        """``D M D^T p / (kappa n0)^2`` on the unknowns (0 elsewhere): the projection's own operator."""
        # each field materialised before the pairs gather it (see mpsjax.pressure.PoissonOperator)
        velocity = operators.materialised(self.gradient(operators.materialised(p)))
        return jnp.where(self.unknown, self.scale * self.divergence(velocity), 0.0)

    def __call__(self, p: Float[Array, " n"]) -> Float[Array, " n"]:
        """The stabilised operator ``(1 - epsilon) A + epsilon L + shift`` (identity off the unknowns)."""
        ap = (1 - self.stabilisation) * self.exact(p) + self.stabilisation * self.laplacian(p) + self.shift * p
        return jnp.where(self.unknown, ap, p)


def assemble(
    pairs: operators.Pairs,
    coefficient: Float[Array, "n m"],
    moves: Bool[Array, " n"],
    unknown: Bool[Array, " n"],
    kappa_n0: float,
    laplacian_coefficient: Float[Array, "n m"],
    stabilisation=0.0,
    shift=0.0,
    laplacian_j=None,
) -> ProjectionOperator:
    """Build :class:`ProjectionOperator` from the pair geometry, ``c_ij = w'/r`` and the
    pair coefficients ``K_ij`` of the compact Laplacian, on the neighbour slots
    ``laplacian_j`` (default: those of ``pairs``).

    Diagonal (row ``k`` of ``D`` is ``-s_k`` at ``u_k``, ``s_k = sum_j c_kj r_kj``, and
    ``-c_kj r_kj`` at each neighbour ``u_j``):
    ``A_kk = (M_k |s_k|^2 + sum_j M_j c_kj^2 |r_kj|^2) / (kappa n0)^2 + shift``.
    """
    scale = 1.0 / kappa_n0
    s = jnp.sum(coefficient[..., None] * pairs.dx, axis=1)
    own = jnp.where(moves, jnp.sum(s * s, axis=1), 0.0)
    others = jnp.sum(jnp.where(moves[pairs.j], coefficient**2 * jnp.sum(pairs.dx**2, axis=-1), 0.0), axis=1)
    coupled = own + others
    # an unknown with no moving particle within re (a wall deep in a corner) has an empty row
    # and column: its pressure acts on nothing; it is not solved for (p = 0)
    unknown = unknown & (coupled > 0)
    laplacian = pressure.assemble(pairs.j if laplacian_j is None else laplacian_j, laplacian_coefficient, unknown, 0.0)
    stabilisation = jnp.asarray(stabilisation, coefficient.dtype)
    return ProjectionOperator(
        pairs=pairs, coefficient=coefficient, moves=moves, unknown=unknown, scale=scale,
        laplacian=laplacian, stabilisation=stabilisation, shift=jnp.asarray(shift, coefficient.dtype),
        diagonal=jnp.where(unknown, (1 - stabilisation) * scale**2 * coupled + stabilisation * laplacian.diagonal
                           + shift, 1.0),
    )
