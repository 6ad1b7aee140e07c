"""The collision model of the Koshizuka-type MPS codes (a short-range velocity
correction that keeps particles from interpenetrating).

Fluid particle ``i`` and a neighbour ``j`` (fluid or wall, not dummy) closer than
``d_c = collision_distance l0`` and approaching (``u_ij . n < 0``, ``u_ij = u_j - u_i``,
``n = r_ij / r_ij``) exchange the impulse

    du_i = (1 + e) mu (u_ij . n) n,    mu = 1/2 (fluid pair) or 1 (wall: infinite mass),

with ``e`` the coefficient of restitution; all pairs at once, from the same velocities.
"""

from __future__ import annotations

import jax.numpy as jnp
from jaxtyping import Array, Float, Int

from .. import operators
from ..operators import DUMMY, FLUID


def collision_velocity(pairs: operators.Pairs, velocity: Float[Array, "n 2"], kind: Int[Array, " n"],
                       distance: float, restitution: float) -> Float[Array, "n 2"]:
    """``du_i`` summed over the colliding pairs (fluid only; 0 elsewhere)."""
    du = pairs.gather(velocity) - velocity[:, None, :]
    vn = jnp.sum(du * pairs.dx, axis=-1) / pairs.r
    kind_j = pairs.gather(kind)
    close = pairs.within(distance) & (kind_j != DUMMY) & (vn < 0)
    mu = jnp.where(kind_j == FLUID, 0.5, 1.0)
    impulse = jnp.where(close, (1 + restitution) * mu * vn / pairs.r, 0.0)
    dv = jnp.sum(impulse[..., None] * pairs.dx, axis=1)
    return jnp.where((kind == FLUID)[:, None], dv, 0.0)
