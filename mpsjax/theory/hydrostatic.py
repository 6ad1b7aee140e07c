"""Hydrostatic pressure in a still tank (``docs/benchmarks.md`` section 4.2).

Equation
--------
::

    p(y) = rho g (H - y)

with ``y`` the height above the tank bottom, ``H`` the height where ``p = 0``,
``rho`` the density and ``g`` the gravitational acceleration.

MPS convention for ``H``
------------------------
In MPS the Dirichlet condition ``p = 0`` is applied at the **centres of the
free-surface particles**. The natural reference is therefore
``H = y`` of the top particle row's centre. A continuum column of ``N``
particle layers of spacing ``l0`` (bottom fluid row centred at ``l0/2``,
top row at ``(N - 1/2) l0``) has ``H_c = N l0``, i.e. ``l0/2`` higher; the
two differ by ``rho g l0 / 2`` (60 Pa for ``l0 = 0.012``, ``rho = 1000``,
``g = 10``: about 1.2 % of the bottom pressure of a 0.48 m column). Pass the
top-row centre height as ``surface_height`` to compare with an MPS pressure
field, and say so when reporting errors.

The formula is returned unclipped: above ``H`` it is negative.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

__all__ = ["pressure"]


def pressure(y: ArrayLike, surface_height: float, rho: float, g: float) -> NDArray[np.float64]:
    """Hydrostatic pressure ``rho g (H - y)`` [Pa] (float64, no clipping).

    Parameters
    ----------
    y : array_like, any shape
        Heights above the bottom [m].
    surface_height : float
        ``H``, the height where ``p = 0`` [m]. MPS convention: the centre of
        the top (surface) particle row, ``l0/2`` below the continuum surface
        ``N l0`` of an ``N``-layer column.
    rho : float
        Density [kg/m^3].
    g : float
        Gravitational acceleration [m/s^2] (positive).

    Returns
    -------
    ndarray of float64, shape of ``y``
    """
    y = np.asarray(y, dtype=np.float64)
    return (rho * g * (surface_height - y))[()]
