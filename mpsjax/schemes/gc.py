"""GC: the corrected pressure gradient (Khayyer & Gotoh 2011, J. Comput. Phys. 230).

The gradient ``<grad p>_i`` of any pair form is multiplied by the inverse of the
moment matrix

    B_i = (1/n0) sum_j w(r_ij) r_ij (x) r_ij / r_ij^2      (``B = I/d`` on a full lattice),

``<grad p>^GC_i = (B_i^{-1} / d) <grad p>_i``, which makes the gradient exact for linear
fields on any particle arrangement. Where ``B`` is nearly singular (``det(B) d^2`` below
``gc_min_det``: a sparse neighbourhood) and on the free surface the plain gradient is
kept.
"""

from __future__ import annotations

import jax.numpy as jnp
from jaxtyping import Array, Bool, Float

from .. import operators
from ..operators import DIM


def corrected(pairs: operators.Pairs, gradient: Float[Array, "n 2"], w: Float[Array, "n m"], n0: float,
              surface: Bool[Array, " n"], min_det: float) -> Float[Array, "n 2"]:
    """``(B^{-1}/d) grad`` where ``det(B) d^2 > min_det`` off the surface, ``grad`` elsewhere."""
    b = operators.moment_matrix(pairs, w, n0)
    det = b[:, 0, 0] * b[:, 1, 1] - b[:, 0, 1] * b[:, 1, 0]
    ok = (det * DIM**2 > min_det) & ~surface
    safe_det = jnp.where(ok, det, 1.0)
    inv = jnp.stack([
        jnp.stack([b[:, 1, 1], -b[:, 0, 1]], -1),
        jnp.stack([-b[:, 1, 0], b[:, 0, 0]], -1),
    ], -2) / safe_det[:, None, None]
    eye = DIM * jnp.eye(DIM, dtype=gradient.dtype)
    correction = jnp.where(ok[:, None, None], inv, eye) / DIM
    return jnp.sum(correction * gradient[:, None, :], axis=-1)  # not einsum: a dot kernel per call on CPU
