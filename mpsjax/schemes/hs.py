"""Sources of the PPE: the standard PND source, HS and the mixed source.

Standard (Koshizuka & Oka 1996, Nucl. Sci. Eng. 123), the PND deviation at ``r*``:

    S_i = -gamma (rho / dt^2) (n*_i - n0) / n0

HS, the higher-order source (Khayyer & Gotoh 2009, Coastal Eng. 56): the exact rate of
the PND at ``r*`` with the predicted velocities,

    S_i = -(rho / (n0 dt)) Dn_i/Dt,   Dn_i/Dt = sum_j (w'(r_ij)/r_ij) r_ij . (u*_j - u*_i)

(:func:`mpsjax.operators.density_rate`); the mixed source adds the standard term with
its own ``gamma_m`` (``Schemes.mixed_source``), which pulls the PND back towards ``n0``.
Symbols: ``rho`` density, ``dt`` the step, ``n0`` the lattice PND, ``gamma`` the
relaxation coefficient (``Params.relaxation``).
"""

from __future__ import annotations

from jaxtyping import Array, Float

from .. import operators


def pnd_source(n_star: Float[Array, " n"], n0: float, rho: float, dt, relaxation) -> Float[Array, " n"]:
    """``-gamma (rho/dt^2)(n* - n0)/n0``."""
    return -relaxation * (rho / dt**2) * (n_star - n0) / n0


def hs_source(pairs: operators.Pairs, velocity_star: Float[Array, "n 2"], dw_over_r: Float[Array, "n m"],
              n0: float, rho: float, dt) -> tuple[Float[Array, " n"], Float[Array, " n"]]:
    """``-(rho/(n0 dt)) Dn/Dt`` and the rate ``Dn/Dt`` itself (at ``r*``, ``u*``)."""
    rate = operators.density_rate(pairs, velocity_star, dw_over_r)
    return -(rho / (n0 * dt)) * rate, rate
