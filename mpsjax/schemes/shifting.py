"""Fickian particle shifting (Lind et al. 2012, J. Comput. Phys. 231; Skillen et al.
2013, Comput. Methods Appl. Mech. Engrg. 265), in MPS form.

    delta r_i = -D grad C_i,   C_i = n_i / n0,   grad C_i = -(1/n0) sum_j (w'(r_ij)/r_ij) r_ij,

(every neighbour, dummies included, within ``re_pnd``) with ``D = A l0 |u_i| dt``
(``A = Params.shifting_coefficient``). On the free surface and within ``re_lap`` of it
only the tangential part ``(I - n (x) n) grad C`` is applied, ``n`` the unit vector from
the particle to the centroid of its ``re_lap`` neighbourhood (the surface normal up to
sign; the particle's own ``grad C`` would give zero). A shift longer than
``shifting_max l0`` is scaled down to it. The velocity is carried to the new position by
the Taylor correction ``delta u_i = (delta r_i . grad) u_i`` (the MPS gradient of
``u_j - u_i`` over the non-dummy neighbours within ``re_grad``).
"""

from __future__ import annotations

import jax.numpy as jnp
from jaxtyping import Array, Bool, Float, Int

from .. import kernels, operators
from ..operators import DIM, DUMMY, FLUID


def shift(pairs: operators.Pairs, velocity: Float[Array, "n 2"], kind: Int[Array, " n"], surface: Bool[Array, " n"],
          coefficient, dt, *, kernel: str, l0: float, re_pnd: float, re_lap: float, re_grad: float,
          n0_pnd: float, n0_grad: float, shifting_max: float) -> tuple[Float[Array, "n 2"], Float[Array, "n 2"]]:
    """``(delta r, delta u)`` of the fluid particles (0 elsewhere); ``pairs`` at the end of
    the step, radii absolute (m)."""
    fluid = kind == FLUID
    dw_over_r = pairs.kernel(kernel, re_pnd, kernels.weight_derivative_over_r)
    grad_c = -jnp.sum(dw_over_r[..., None] * pairs.dx, axis=1) / n0_pnd
    w_big = pairs.kernel(kernel, re_lap)
    centroid = jnp.sum(w_big[..., None] * pairs.dx, axis=1)
    normal = centroid / jnp.sqrt(jnp.sum(centroid**2, axis=1, keepdims=True) + (1e-6 * l0) ** 2)
    near_surface = surface | jnp.any((w_big > 0) & pairs.gather(surface & fluid), axis=1)
    tangential = grad_c - jnp.sum(grad_c * normal, axis=1, keepdims=True) * normal
    grad_c = jnp.where(near_surface[:, None], tangential, grad_c)
    speed = jnp.sqrt(jnp.sum(velocity**2, axis=1) + 1e-30)
    displacement = -(coefficient * l0 * dt * speed)[:, None] * grad_c
    length = jnp.sqrt(jnp.sum(displacement**2, axis=1) + 1e-30)
    displacement = displacement * jnp.minimum(1.0, shifting_max * l0 / length)[:, None]
    displacement = jnp.where(fluid[:, None], displacement, 0.0)
    w = pairs.kernel(kernel, re_grad, mask=pairs.gather(kind != DUMMY))
    du = pairs.gather(velocity) - velocity[:, None, :]
    grad_u = jnp.stack([operators.gradient(pairs, du[..., a], w, n0_grad) for a in range(DIM)], axis=1)
    return displacement, jnp.sum(grad_u * displacement[:, None, :], axis=-1)
