"""Solitary wave: first-order profile, Goring piston paddle, Keulegan damping.

Reference solutions for the solitary-wave benchmark (``docs/benchmarks.md``
sections 2.2-2.4). Still depth ``h``, target wave height ``H``, gravity ``g``.

Profile (Boussinesq / KdV, first order)
---------------------------------------
::

    eta(x, t) = H sech**2(kappa (x - c t - x0)),   kappa = sqrt(3 H / (4 h**3)),
    c = sqrt(g (h + H))          (Rayleigh/Boussinesq celerity, as used by Goring)

(The KdV first-order expansion ``c = sqrt(g h)(1 + H/(2h))`` and Rayleigh's
``kappa = sqrt(3H/(4 h**2 (h+H)))`` are common variants; they are not used
here.) Depth-averaged velocity under the wave: ``u = c eta / (h + eta)``.

Goring (1978) piston paddle
---------------------------
Goring, D. G. (1978), "Tsunamis - the propagation of long waves onto a
shelf", Report KH-R-38, Caltech. The piston velocity equals the depth-averaged
velocity of the target wave at the piston face, ``dX/dt = c eta(X,t)/(h + eta(X,t))``
with ``eta = H sech**2(kappa (c t - X) - theta0)``. This integrates exactly to
the implicit trajectory::

    X(t) = (S/2) tanh(kappa (c t - X(t)) - theta0) + S/2,
    S    = 2 H / (kappa h) = h sqrt(16 H / (3 h))              (stroke)
    T_p  = (2 / (kappa c)) (theta0 + H/h)                     (duration)
    u_p(t) = c eta / (h + eta),  eta = H sech**2(chi),  chi = kappa (c t - X(t)) - theta0

The phase shift ``theta0 = arccosh(1/sqrt(0.002)) = 3.79995 (~3.80)`` starts the
motion where ``eta/H = 0.002``; Goring's duration formula writes it as 3.8.
The paddle moves from ``X(0) ~ 5e-4 S`` to ``X(T_p) ~ (1 - 5e-4) S``.

The implicit equation is solved by Newton's method on
``f(X) = X - (S/2) tanh(kappa (c t - X) - theta0) - S/2`` with
``f'(X) = 1 + (H/h) sech**2(chi)`` (always in ``[1, 1 + H/h]``), started from the
explicit guess ``X = (S/2)(tanh(kappa c t - theta0) + 1)``.

Keulegan (1948) laminar boundary-layer damping
----------------------------------------------
Keulegan, G. H. (1948), "Gradual damping of solitary waves", J. Res. Natl.
Bur. Stand. 40, 487-498::

    (H/h)**(-1/4) - (H0/h)**(-1/4) = (1/12) (1 + 2h/b) sqrt(nu) / (g**(1/4) h**(3/4)) * (x - x0)/h

with ``b`` the flume width (side-wall factor ``1 + 2h/b``; factor 1 for a 2-D
simulation with a no-slip bed only).

All numpy functions are float64. ``GoringPaddle.position_jax`` /
``velocity_jax`` use ``jax.numpy`` (imported lazily) for use inside jitted
solver steps.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

__all__ = [
    "THETA0",
    "NEWTON_ITERATIONS",
    "celerity",
    "wavenumber",
    "profile",
    "GoringPaddle",
    "keulegan_ratio",
]

#: Goring's start phase: ``sech**2(theta0) = 0.002``, ``theta0 = 3.79995...``.
THETA0: float = math.acosh(1.0 / math.sqrt(0.002))

#: Fixed Newton iteration count for the paddle trajectory.
#: Measured (float64, 2e5 instants over [0, T_p], h = 0.1, from the explicit
#: guess X = (S/2)(tanh(kappa c t - theta0) + 1)): max |f(X)|/S after
#: 1, 2, 3, 4, 5 iterations is 3.5e-1 (initial), 5.8e-3, 2.7e-6, 7.4e-13, 7.6e-16
#: for H/h = 0.5 and 5.6e-1, 4.6e-2, 1.5e-4, 2.4e-9, 9.5e-16 for H/h = 0.78
#: (breaking limit); after 8 iterations max |f(X)|/S <= 5.5e-16 (round-off) for
#: every H/h in [0.01, 1.0]. In float32 (position_jax, jit) the residual,
#: evaluated in float64, is <= 5.1e-7 S for H/h in [0.05, 0.78] (float32 round-off).
NEWTON_ITERATIONS: int = 8


def celerity(H: ArrayLike, h: ArrayLike, g: float = 9.81) -> Any:
    """Solitary-wave celerity ``c = sqrt(g (h + H))`` [m/s] (Rayleigh/Boussinesq).

    Parameters
    ----------
    H : float or array_like
        Wave height [m].
    h : float or array_like
        Still depth [m].
    g : float, default 9.81
        Gravity [m/s^2].
    """
    return np.sqrt(g * (np.asarray(h, dtype=np.float64) + np.asarray(H, dtype=np.float64)))


def wavenumber(H: ArrayLike, h: ArrayLike) -> Any:
    """First-order (Boussinesq/KdV) solitary-wave decay rate ``kappa = sqrt(3H/(4h**3))`` [1/m].

    Parameters
    ----------
    H : float or array_like
        Wave height [m].
    h : float or array_like
        Still depth [m].
    """
    H = np.asarray(H, dtype=np.float64)
    h = np.asarray(h, dtype=np.float64)
    return np.sqrt(3.0 * H / (4.0 * h**3))


def energy(H: float, h: float, rho: float = 1000.0, g: float = 9.81) -> float:
    """Mechanical energy of the first-order solitary wave per unit width [J/m],
    ``E = (8 / (3 sqrt 3)) rho g H**(3/2) h**(3/2)``, half potential and half kinetic
    (first order: ``E_p = (rho g / 2) int eta**2 dx = 2 rho g H**2 / (3 kappa)``).

    A piston that makes it in a flume of still depth ``h`` works against the still
    water's hydrostatic force too: ``W = rho g h**2 S / 2 + E`` with the stroke ``S``
    (:attr:`GoringPaddle.stroke`); the first term ends up as potential energy (the
    volume ``S h`` the wave carries is lifted from the piston's side), so at the end of
    the stroke ``E_p - E_p(0) = rho g h**2 S / 2 + E / 2`` and ``E_k = E / 2``.
    """
    return 8.0 / (3.0 * math.sqrt(3.0)) * rho * g * (H * h) ** 1.5


def profile(
    x: ArrayLike,
    t: ArrayLike,
    H: float,
    h: float,
    x0: float = 0.0,
    g: float = 9.81,
) -> NDArray[np.float64]:
    """First-order solitary-wave elevation ``H sech**2(kappa (x - c t - x0))`` [m].

    Parameters
    ----------
    x, t : array_like
        Positions [m] and times [s]; broadcast against each other.
    H : float
        Wave height [m].
    h : float
        Still depth [m].
    x0 : float, default 0
        Crest position at ``t = 0`` [m].
    g : float, default 9.81
        Gravity [m/s^2].

    Returns
    -------
    ndarray of float64, shape ``broadcast(x, t)``
    """
    x = np.asarray(x, dtype=np.float64)
    t = np.asarray(t, dtype=np.float64)
    kappa = wavenumber(H, h)
    c = celerity(H, h, g)
    return H / np.cosh(kappa * (x - c * t - x0)) ** 2


def _goring_newton(xp: Any, tc: Any, S: float, kappa: float, c: float, theta0: float, n: int) -> Any:
    """Fixed-count Newton solve of ``X = (S/2) tanh(kappa (c t - X) - theta0) + S/2``.

    ``xp`` is ``numpy`` or ``jax.numpy``; no data-dependent control flow.
    """
    half = 0.5 * S
    X = half * (xp.tanh(kappa * c * tc - theta0) + 1.0)
    for _ in range(n):
        chi = kappa * (c * tc - X) - theta0
        sech2 = 1.0 / xp.cosh(chi) ** 2
        f = X - half * xp.tanh(chi) - half
        fprime = 1.0 + half * kappa * sech2
        X = X - f / fprime
    return X


@dataclass(frozen=True)
class GoringPaddle:
    """Goring (1978) piston trajectory generating a first-order solitary wave.

    Parameters
    ----------
    height : float
        Target wave height ``H`` [m].
    depth : float
        Still depth ``h`` [m].
    g : float, default 9.81
        Gravity [m/s^2].
    theta0 : float, default ``THETA0`` = arccosh(1/sqrt(0.002)) = 3.79995
        Start phase; the paddle starts where ``eta/H = sech**2(theta0)``.
    newton_iterations : int, default ``NEWTON_ITERATIONS`` (8)
        Fixed Newton iteration count for ``X(t)``.

    Notes
    -----
    Displacement ``X`` is measured from the paddle's rest position, in the
    wave-propagation direction. ``position`` clips ``t`` to ``[0, duration]``
    (so ``X`` stays at ``X(0) ~ 5e-4 S`` before and at ``X(T_p)`` after);
    ``velocity`` is zero outside ``[0, duration]`` (at the ends it is
    ``~ c 0.002 H/h``, so the switch-off is a small jump).

    Examples
    --------
    >>> p = GoringPaddle(height=0.01, depth=0.1)
    >>> round(p.stroke, 4), round(p.duration, 2)
    (0.073, 2.74)
    """

    height: float
    depth: float
    g: float = 9.81
    theta0: float = THETA0
    newton_iterations: int = NEWTON_ITERATIONS

    # ------------------------------------------------------------------ constants
    @property
    def kappa(self) -> float:
        """``kappa = sqrt(3H/(4h**3))`` [1/m]."""
        return math.sqrt(3.0 * self.height / (4.0 * self.depth**3))

    @property
    def celerity(self) -> float:
        """``c = sqrt(g (h + H))`` [m/s]."""
        return math.sqrt(self.g * (self.depth + self.height))

    @property
    def stroke(self) -> float:
        """Stroke ``S = 2H/(kappa h) = h sqrt(16H/(3h))`` [m]."""
        return 2.0 * self.height / (self.kappa * self.depth)

    @property
    def duration(self) -> float:
        """Duration ``T_p = (2/(kappa c)) (theta0 + H/h)`` [s] (Goring: theta0 = 3.8)."""
        return 2.0 / (self.kappa * self.celerity) * (self.theta0 + self.height / self.depth)

    def passed_time(self, x: float) -> float:
        """Time [s] by which the theoretical wave has passed a gauge at ``x`` [m].

        The crest leaves the paddle at about ``T_p/2`` and travels at ``c``; ``3/kappa``
        behind it the elevation is below 1 % of ``H`` (``sech^2(3) = 0.0099``):
        ``t = T_p/2 + (x + 3/kappa)/c``.
        """
        return 0.5 * self.duration + (x + 3.0 / self.kappa) / self.celerity

    def front_time(self, x: float) -> float:
        """Time [s] at which the theoretical wave reaches 1 % of ``H`` at ``x`` [m]:
        ``t = T_p/2 + (x - 3/kappa)/c`` (see :meth:`passed_time`)."""
        return 0.5 * self.duration + (x - 3.0 / self.kappa) / self.celerity

    @property
    def max_velocity(self) -> float:
        """Peak paddle velocity ``c H/(h + H)`` [m/s] (at ``chi = 0``)."""
        return self.celerity * self.height / (self.depth + self.height)

    # ------------------------------------------------------------------ numpy
    def position(self, t: ArrayLike) -> NDArray[np.float64]:
        """Paddle displacement ``X(t)`` [m] (numpy, float64, vectorised).

        Parameters
        ----------
        t : array_like, any shape
            Times [s]; clipped to ``[0, duration]``.

        Returns
        -------
        ndarray of float64, shape of ``t`` (a numpy scalar for scalar ``t``)
        """
        tc = np.clip(np.asarray(t, dtype=np.float64), 0.0, self.duration)
        X = _goring_newton(
            np, tc, self.stroke, self.kappa, self.celerity, self.theta0, self.newton_iterations
        )
        return X[()]

    def velocity(self, t: ArrayLike) -> NDArray[np.float64]:
        """Paddle velocity ``dX/dt = c eta/(h + eta)`` [m/s] (numpy, float64).

        ``eta = H sech**2(chi)``, ``chi = kappa (c t - X(t)) - theta0``; zero for
        ``t`` outside ``[0, duration]``.

        Parameters
        ----------
        t : array_like, any shape
            Times [s].

        Returns
        -------
        ndarray of float64, shape of ``t``
        """
        return self._velocity(np, np.asarray(t, dtype=np.float64))[()]

    def _velocity(self, xp, t):
        """``c eta/(h + eta)`` at the paddle, ``eta = H sech^2(chi)``; ``xp`` is np or jnp."""
        tc = xp.clip(t, 0.0, self.duration)
        X = _goring_newton(
            xp, tc, self.stroke, self.kappa, self.celerity, self.theta0, self.newton_iterations
        )
        chi = self.kappa * (self.celerity * tc - X) - self.theta0
        eta = self.height / xp.cosh(chi) ** 2
        u = self.celerity * eta / (self.depth + eta)
        return xp.where((t >= 0.0) & (t <= self.duration), u, xp.zeros_like(u))

    # ------------------------------------------------------------------ jax
    def position_jax(self, t: Any) -> Any:
        """``X(t)`` in ``jax.numpy``: jit-safe, fixed Newton count, dtype follows ``t``.

        The paddle constants are Python floats (weakly typed), so a float32
        ``t`` gives a float32 result and a float64 ``t`` (with x64 enabled) a
        float64 one. Differentiable in ``t``.

        Parameters
        ----------
        t : jax or numpy array / scalar, any shape
            Times [s]; clipped to ``[0, duration]``.
        """
        import jax.numpy as jnp

        tc = jnp.clip(jnp.asarray(t), 0.0, self.duration)
        return _goring_newton(
            jnp, tc, self.stroke, self.kappa, self.celerity, self.theta0, self.newton_iterations
        )

    def velocity_jax(self, t: Any) -> Any:
        """Paddle velocity in ``jax.numpy`` (jit-safe); zero outside ``[0, duration]``.

        Parameters
        ----------
        t : jax or numpy array / scalar, any shape
            Times [s].
        """
        import jax.numpy as jnp

        return self._velocity(jnp, jnp.asarray(t))


def keulegan_ratio(
    H0_over_h: ArrayLike,
    distance: ArrayLike,
    h: float,
    nu: float = 1e-6,
    g: float = 9.81,
    width: float | None = None,
) -> NDArray[np.float64]:
    """Keulegan (1948) laminar damping ratio ``H(x)/H0`` of a solitary wave.

    Solves ``(H/h)**(-1/4) - (H0/h)**(-1/4) = C (x - x0)/h`` with
    ``C = (1/12) (1 + 2h/b) sqrt(nu) / (g**(1/4) h**(3/4))``.

    Parameters
    ----------
    H0_over_h : float or array_like
        Relative wave height ``H0/h`` at the reference gauge ``x0``.
    distance : float or array_like
        Distance travelled ``x - x0`` [m]; broadcast with ``H0_over_h``.
    h : float
        Still depth [m].
    nu : float, default 1e-6
        Kinematic viscosity [m^2/s].
    g : float, default 9.81
        Gravity [m/s^2].
    width : float or None, default None
        Flume width ``b`` [m] (side-wall factor ``1 + 2h/b``). ``None``: 2-D,
        bottom boundary layer only (factor 1).

    Returns
    -------
    ndarray of float64, shape ``broadcast(H0_over_h, distance)``
    """
    r0 = np.asarray(H0_over_h, dtype=np.float64)
    dist = np.asarray(distance, dtype=np.float64)
    wall = 1.0 if width is None else 1.0 + 2.0 * h / width
    coef = wall * math.sqrt(nu) / (12.0 * g**0.25 * h**0.75)
    r = (r0**-0.25 + coef * dist / h) ** -4.0
    return (r / r0)[()]
