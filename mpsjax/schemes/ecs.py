"""ECS: the error-compensating source with dynamic coefficients (Khayyer & Gotoh 2011,
J. Comput. Phys. 230).

Subtracted from the HS source (``S = S_HS - C_ECS``), from the PND error and its rate
at ``r^k`` (not at ``r*``):

    C_ECS,i = alpha (rho / (n0 dt)) (|e_i| (Dn/Dt)_i + |(Dn/Dt)_i| e_i),   e_i = (n^k_i - n0)/n0

with ``e_i = 0`` on the free surface and ``alpha = Params.ecs_scale``; the two terms are
the paper's dynamic coefficients ``|e|`` (on the rate) and ``|Dn/Dt|`` (on the error).
"""

from __future__ import annotations

import jax.numpy as jnp
from jaxtyping import Array, Float


def ecs_compensation(error: Float[Array, " n"], rate: Float[Array, " n"], n0: float, rho: float, dt,
                     scale) -> Float[Array, " n"]:
    """``C_ECS = alpha (rho/(n0 dt)) (|e| Dn/Dt + |Dn/Dt| e)`` (``error`` already 0 on the surface)."""
    return scale * (rho / (n0 * dt)) * (jnp.abs(error) * rate + jnp.abs(rate) * error)

