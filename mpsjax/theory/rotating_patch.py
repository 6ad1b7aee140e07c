"""Rotating square patch: the initial pressure field (``docs/benchmarks.md`` section 5.3).

A fluid square of side ``L`` in rigid rotation ``u = omega y``, ``v = -omega x`` (about
its centre, no gravity, free surface on all sides). The incompressible Euler equations
give ``lap p = 2 rho omega^2`` with ``p = 0`` on the boundary, solved by the series
(``x', y'`` measured from a corner; Colagrossi 2005)::

    p(x', y') = -(32 rho omega^2 / pi^2) sum_{m,n odd} sin(m pi x'/L) sin(n pi y'/L)
                / [m n ((m pi/L)^2 + (n pi/L)^2)]

The pressure is negative (tensile) everywhere inside; at the centre
``p_c = -0.14734 rho omega^2 L^2``. Angular momentum of the rigid rotation, per unit
width, ``L_z = -omega rho L^4 / 6`` (clockwise, the sign of ``v = -omega x``).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

CENTRE_PRESSURE_COEFFICIENT = -0.14734  # p_c / (rho omega^2 L^2), docs/benchmarks.md section 5.3


def pressure(x: ArrayLike, y: ArrayLike, side: float = 1.0, omega: float = 1.0, rho: float = 1000.0,
             terms: int = 60) -> NDArray[np.float64]:
    """The series above at ``(x, y)`` measured from the patch centre (Pa).

    ``terms`` odd values of ``m`` and of ``n`` each; the series converges as
    ``1/(m n (m^2 + n^2))``, so 60 terms give the centre value to 1e-6 relative.
    """
    xp = np.asarray(x, float) / side + 0.5
    yp = np.asarray(y, float) / side + 0.5
    k = 2 * np.arange(terms) + 1.0
    m, n = k[:, None], k[None, :]
    coeff = 1.0 / (m * n * np.pi**2 * (m**2 + n**2))  # times L^2
    sx = np.sin(np.pi * xp[..., None] * k)  # (..., terms)
    sy = np.sin(np.pi * yp[..., None] * k)
    total = np.einsum("...m,mn,...n->...", sx, coeff, sy)
    return -(32.0 * rho * omega**2 * side**2 / np.pi**2) * total


def angular_momentum(side: float = 1.0, omega: float = 1.0, rho: float = 1000.0) -> float:
    """``L_z = sum m (x v - y u) = -omega rho L^4 / 6`` of the continuum patch (kg m^2/s per m)."""
    return -omega * rho * side**4 / 6.0
