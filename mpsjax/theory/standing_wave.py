"""Second-order standing wave in a closed rectangular tank (initial-value problem).

Reference solution for the standing-wave benchmark (``docs/benchmarks.md``
sections 1.2-1.4). A 2-D tank of length ``L`` with vertical walls at ``x = 0`` and
``x = L`` and a flat bottom holds water of still depth ``d``. At ``t = 0`` the
fluid is at rest and the free surface is ``y = d + a cos(k x)`` with
``k = m pi / L``.

Equations
---------
With ``th = tanh(k d)``:

* linear dispersion relation          ``omega**2   = g k tanh(k d)``
* free second-harmonic mode           ``omega_2**2 = 2 g k tanh(2 k d) = 4 omega**2 / (1 + th**2)``
* first-order elevation               ``eta_1(x, t) = a cos(k x) cos(omega t)``
* second-order elevation::

      eta_2(x, t) = (a**2 k / (8 th**3)) cos(2 k x)
                    * [th**2 + th**4 + (3 - th**2) cos(2 omega t) - (3 + th**4) cos(omega_2 t)]

* elevation about the still level     ``eta = eta_1 + eta_2``

``eta_2(x, 0) = 0`` (the initial shape is exactly ``a cos(k x)``) and the tank
mean of ``eta_2`` is zero (mass conservation). The three terms are a steady
set-up, a forced response at ``2 omega`` and a free transient mode at
``omega_2`` that is not a multiple of ``omega``; the latter makes the motion
non-periodic and is the signature of the initial-value solution of
Wu & Eatock Taylor (1994), "Finite element analysis of two-dimensional
non-linear transient water waves", Appl. Ocean Res. 16, as opposed to the
periodic Penney-Price / Tadjbakhsh-Keller standing wave. (The formula was
derived for this project by a Stokes expansion, ``docs/benchmarks.md`` section
1.2; it is not yet checked term by term against the paper.)

Deep-water limit (``th -> 1``)::

    eta_2 = (a**2 k / 8) cos(2 k x) [2 + 2 cos(2 omega t) - 4 cos(sqrt(2) omega t)]

Validity: small steepness ``k a`` (<~ 0.2-0.3); third-order amplitude
dispersion shifts the phase by O((k a)**2 omega t) over long runs.

Symbols
-------
L : tank length [m];  d : still depth [m];  a : first-order amplitude [m];
m : mode number (m = 1 puts half a wavelength in the tank; the tank centre is
then a first-order node);  g : gravity [m/s^2];  x : horizontal coordinate
from the left wall [m];  t : time [s].

All functions are pure numpy, float64.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

__all__ = ["StandingWave"]


@dataclass(frozen=True)
class StandingWave:
    """Second-order standing wave of mode ``mode`` in a tank (Wu & Eatock Taylor 1994).

    Parameters
    ----------
    length : float
        Tank length ``L`` [m].
    depth : float
        Still-water depth ``d`` [m].
    amplitude : float
        First-order amplitude ``a`` [m]; initial surface ``d + a cos(k x)``.
    mode : int, default 1
        Mode number ``m``; ``k = m pi / L``.
    g : float, default 9.81
        Gravitational acceleration [m/s^2].

    Examples
    --------
    >>> w = StandingWave(length=1.0, depth=0.5, amplitude=0.05)
    >>> round(w.omega, 4), round(w.period, 4)
    (5.3166, 1.1818)
    """

    length: float
    depth: float
    amplitude: float
    mode: int = 1
    g: float = 9.81

    # ------------------------------------------------------------------ constants
    @property
    def k(self) -> float:
        """Wavenumber ``k = m pi / L`` [1/m]."""
        return self.mode * math.pi / self.length

    @property
    def th(self) -> float:
        """``tanh(k d)``."""
        return math.tanh(self.k * self.depth)

    @property
    def omega(self) -> float:
        """Linear angular frequency, ``omega**2 = g k tanh(k d)`` [rad/s]."""
        return math.sqrt(self.g * self.k * self.th)

    @property
    def omega2(self) -> float:
        """Free second-harmonic frequency, ``omega_2**2 = 2 g k tanh(2 k d)`` [rad/s]."""
        return math.sqrt(2.0 * self.g * self.k * math.tanh(2.0 * self.k * self.depth))

    @property
    def period(self) -> float:
        """Linear period ``T = 2 pi / omega`` [s]."""
        return 2.0 * math.pi / self.omega

    @property
    def eta2_coefficient(self) -> float:
        """Second-order amplitude factor ``a**2 k / (8 th**3)`` [m]."""
        return self.amplitude**2 * self.k / (8.0 * self.th**3)

    def wave_energy(self, rho: float) -> float:
        """Initial (and, inviscidly, constant) wave energy per unit width [J/m].

        ``E_w = rho g a**2 L / 4`` (linear theory: potential energy of the
        initial surface ``a cos(k x)`` over the still level, fluid at rest).

        Parameters
        ----------
        rho : float
            Fluid density [kg/m^3].
        """
        return rho * self.g * self.amplitude**2 * self.length / 4.0

    # ------------------------------------------------------------------ elevation
    def eta1(self, x: ArrayLike, t: ArrayLike) -> NDArray[np.float64]:
        """First-order elevation ``a cos(k x) cos(omega t)`` [m].

        Parameters
        ----------
        x, t : array_like
            Positions [m] and times [s]; broadcast against each other
            (e.g. ``x[:, None]`` with ``t[None, :]`` gives shape ``(nx, nt)``).

        Returns
        -------
        ndarray of float64, shape ``broadcast(x, t)``
        """
        x = np.asarray(x, dtype=np.float64)
        t = np.asarray(t, dtype=np.float64)
        return self.amplitude * np.cos(self.k * x) * np.cos(self.omega * t)

    def eta2(self, x: ArrayLike, t: ArrayLike) -> NDArray[np.float64]:
        """Second-order elevation [m].

        ``(a**2 k / (8 th**3)) cos(2kx) [th**2 + th**4 + (3 - th**2) cos(2 omega t)
        - (3 + th**4) cos(omega_2 t)]``.

        Parameters
        ----------
        x, t : array_like
            Positions [m] and times [s]; broadcast against each other.

        Returns
        -------
        ndarray of float64, shape ``broadcast(x, t)``
        """
        x = np.asarray(x, dtype=np.float64)
        t = np.asarray(t, dtype=np.float64)
        th = self.th
        bracket = (
            th**2
            + th**4
            + (3.0 - th**2) * np.cos(2.0 * self.omega * t)
            - (3.0 + th**4) * np.cos(self.omega2 * t)
        )
        return self.eta2_coefficient * np.cos(2.0 * self.k * x) * bracket

    def elevation(self, x: ArrayLike, t: ArrayLike) -> NDArray[np.float64]:
        """Elevation about the still level, ``eta_1 + eta_2`` [m].

        Parameters
        ----------
        x, t : array_like
            Positions [m] and times [s]; broadcast against each other.

        Returns
        -------
        ndarray of float64, shape ``broadcast(x, t)``
        """
        return self.eta1(x, t) + self.eta2(x, t)
