"""Pressure-gradient forms of the corrector ``u' = -(dt/rho) <grad p>``.

The pair forms share ``<grad p>_i = (d/n0) sum_j N_ij r_ij w(r_ij) / r_ij^2`` over the
non-dummy neighbours within ``re_grad`` (:func:`mpsjax.operators.gradient`) and differ in
the numerator ``N_ij``:

* ``pmin`` (Koshizuka, Nobe & Oka 1998): ``p_j - p_hat_i``, ``p_hat_i`` the smallest
  pressure of ``i`` and its neighbours: always repulsive, the seed presets' form;
* ``midpoint`` (Oochi et al. 2010): ``p_i + p_j``, antisymmetric pair forces, so linear
  momentum is conserved;
* ``difference``: ``p_j - p_i``, exact for a linear field, no repulsion;
* ``tic`` (tensile-instability control, Sun et al. 2018): ``midpoint`` except at interior
  particles in tension (``p_i < 0``), which take ``difference``;
* ``variational``: the adjoint of the HS divergence,
  ``-(1/(kappa n0)) sum_j (w'/r)(p_i + p_j) r_ij`` within ``re_pnd`` (Suzuki, Koshizuka
  & Oka 2007's Hamiltonian MPS; :mod:`mpsjax.schemes.projection`).

Any pair form can be GC-corrected (:mod:`mpsjax.schemes.gc`). With the clamp
(``Schemes.clamp_negative``) the corrector uses ``max(p, 0)``.
"""

from __future__ import annotations

import jax.numpy as jnp
from jaxtyping import Array, Bool, Float

from .. import operators


def numerator(pairs: operators.Pairs, p: Float[Array, " n"], w: Float[Array, "n m"], form: str,
              surface: Bool[Array, " n"], difference_only: bool = False) -> Float[Array, "n m"]:
    """``N_ij`` of a pair form on the slots where ``w > 0``; ``difference_only`` gives the
    ``p_j - p_i`` part of any form (the energy budget's split of ``pmin``)."""
    p_j = pairs.gather(p)
    if difference_only or form == "difference":
        diff = p_j - p[:, None]
    elif form == "pmin":
        p_hat = jnp.minimum(p, jnp.min(jnp.where(w > 0, p_j, jnp.inf), axis=1))
        diff = p_j - p_hat[:, None]
    else:
        # antisymmetric midpoint numerator p_i + p_j (Oochi 2010; OpenMps
        # PRESSURE_GRADIENT_MIDPOINT). The p_hat-subtracted CMPS numerator
        # (p_i + p_j) - (p_hat_i + p_hat_j) cancels a linear field in the interior
        # (p - p_hat is constant there): measured, a hydrostatic column free-falls.
        diff = p[:, None] + p_j
        if form == "tic":  # Sun et al. 2018: difference form for interior tension
            tension = (p < 0) & ~surface
            diff = jnp.where(tension[:, None], p_j - p[:, None], diff)
    return jnp.where(w > 0, diff, 0.0)
