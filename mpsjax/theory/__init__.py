"""Analytical reference solutions for the mpsjax benchmarks (pure numpy, float64).

Submodules: :mod:`~mpsjax.theory.standing_wave` (Wu & Eatock Taylor 1994
second-order standing wave), :mod:`~mpsjax.theory.solitary` (Boussinesq/KdV
solitary wave, Goring 1978 piston paddle, Keulegan 1948 damping) and
:mod:`~mpsjax.theory.hydrostatic`. Importing this package does not import jax;
:mod:`~mpsjax.theory.lattice_stability` (the lattice's stability under pressure, for
any kernel) uses :mod:`mpsjax.kernels` and is imported on its own.
"""

from mpsjax.theory.hydrostatic import pressure
from mpsjax.theory.solitary import (
    NEWTON_ITERATIONS,
    THETA0,
    GoringPaddle,
    celerity,
    energy,
    keulegan_ratio,
    profile,
    wavenumber,
)
from mpsjax.theory.standing_wave import StandingWave

__all__ = [
    "StandingWave",
    "celerity",
    "energy",
    "wavenumber",
    "profile",
    "GoringPaddle",
    "keulegan_ratio",
    "THETA0",
    "NEWTON_ITERATIONS",
    "pressure",
]
