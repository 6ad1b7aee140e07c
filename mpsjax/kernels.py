"""MPS weight functions and their lattice reference values.

Two kernels are offered, both written as functions of the pair distance ``r`` and the
effective radius ``re`` (zero for ``r >= re``):

* standard MPS (Koshizuka & Oka 1996, Nucl. Sci. Eng. 123):
  ``w(r) = re/r - 1``, ``w' = -re/r^2``, ``w'' = 2 re/r^3``;
* Wendland C2 in MPS form (Wendland 1995, Adv. Comput. Math. 4; the seed paper's
  eq. 2): with ``q = r/re``, ``w = (1-q)^4 (1+4q)``, ``w'/r = -20 (1-q)^3/re^2``,
  ``w'' = -(20/re^2) (1-q)^2 (1-4q)``.

The functions here are pure ``jax.numpy`` and expect ``r > 0``; callers mask padded
neighbour slots and ``r = 0`` *before* calling them ("double where"), so that neither
values nor gradients see a division by zero.

Lattice values (``n0``, ``lambda``, the neighbour count ``N0`` ...) are sums over a
square lattice of spacing ``l0`` around one interior particle, as every MPS code does
(MPS-Basic ``refvalues.cpp``, polymps ``setParameters``).
"""

from __future__ import annotations

import dataclasses
import math
from typing import Literal

import jax.numpy as jnp
import numpy as np

KernelName = Literal["standard", "wendland"]
KERNELS: tuple[str, ...] = ("standard", "wendland")


def weight(kernel: KernelName, r, re):
    """Weight ``w(r)`` for ``0 < r < re`` (the caller zeroes ``r >= re``)."""
    if kernel == "standard":
        return re / r - 1.0
    q = r / re
    return (1.0 - q) ** 4 * (1.0 + 4.0 * q)


def weight_derivative_over_r(kernel: KernelName, r, re):
    """``w'(r)/r``, the radial factor of the HS source and of the L2 Laplacian."""
    if kernel == "standard":
        return -re / r**3
    q = r / re
    return -20.0 * (1.0 - q) ** 3 / re**2


def weight_derivative(kernel: KernelName, r, re):
    """``w'(r) = dw/dr``."""
    return r * weight_derivative_over_r(kernel, r, re)


def weight_second_derivative(kernel: KernelName, r, re):
    """``w''(r) = d^2 w / dr^2``."""
    if kernel == "standard":
        return 2.0 * re / r**3
    q = r / re
    return -20.0 * (1.0 - q) ** 2 * (1.0 - 4.0 * q) / re**2


def higher_order_laplacian_kernel(kernel: KernelName, r, re):
    """2-D HL pair coefficient ``K(r) = w'' - w'/r`` (Khayyer & Gotoh 2010, AOR 32).

    ``3 re / r^3`` for the standard kernel; ``60 r (1-q)^2 / re^3`` for Wendland, which
    is exactly the seed paper's eq. (4).
    """
    return weight_second_derivative(kernel, r, re) - weight_derivative_over_r(kernel, r, re)


@dataclasses.dataclass(frozen=True)
class LatticeReference:
    """Reference values of one kernel at one radius on the initial square lattice.

    Attributes:
        kernel: kernel name.
        re: effective radius (m).
        l0: lattice spacing (m).
        n0: particle number density of an interior particle, ``sum_j w(r_j)``.
        lam: ``lambda = sum r_j^2 w_j / sum w_j`` (m^2), makes the standard Laplacian
            exact for ``x^2``.
        neighbours: number of lattice neighbours within ``re`` (``N0``).
        kappa: ``-sum w'(r_j) r_j / (d n0)``: the HS source on a lattice is
            ``kappa n0 (-div u)``, not ``n0 (-div u)`` (docs/numerics.md section 5.1).
        hl_sum: ``sum r_j^2 K(r_j)`` with the HL coefficient ``K``; the
            lattice-normalised HL multiplies ``(1/n0) sum K p_ij`` by
            ``2 d n0 / hl_sum``.
    """

    kernel: str
    re: float
    l0: float
    n0: float
    lam: float
    neighbours: int
    kappa: float
    hl_sum: float

    @property
    def hl_normalisation(self) -> float:
        """Factor ``c = 2 d n0 / sum r^2 K`` that makes the 2-D HL exact for ``x^2``."""
        return 4.0 * self.n0 / self.hl_sum

    @property
    def hl_lattice_ratio(self) -> float:
        """Published HL of ``x^2`` divided by the exact value 2 (2.126 std at 2.1 l0)."""
        return 1.0 / self.hl_normalisation


def lattice_distances(re: float, l0: float) -> np.ndarray:
    """Distances of the points of a 2-D square lattice of spacing ``l0`` within ``re`` of
    one of its points (itself excluded)."""
    m = int(math.ceil(re / l0)) + 1
    i, j = np.meshgrid(np.arange(-m, m + 1), np.arange(-m, m + 1), indexing="ij")
    r = l0 * np.hypot(i, j).ravel()
    return r[(r > 0) & (r < re)]


def lattice_reference(kernel: KernelName, re: float, l0: float) -> LatticeReference:
    """Sum the kernel over a 2-D square lattice of spacing ``l0`` around the origin."""
    if kernel not in KERNELS:
        raise ValueError(f"kernel must be one of {KERNELS}, got {kernel!r}")
    r = lattice_distances(re, l0)
    w = np.asarray(weight(kernel, r, re))
    dw = np.asarray(weight_derivative(kernel, r, re))
    k_hl = np.asarray(higher_order_laplacian_kernel(kernel, r, re))
    n0 = float(w.sum())
    return LatticeReference(
        kernel=kernel,
        re=float(re),
        l0=float(l0),
        n0=n0,
        lam=float((r**2 * w).sum() / w.sum()),
        neighbours=int(r.size),
        kappa=float(-(dw * r).sum() / (2 * n0)),
        hl_sum=float((r**2 * k_hl).sum()),
    )


def smoothing_kernel_1d(x, h):
    """Normalised 1-D Wendland C2 kernel, support ``|x| < 2h``, ``int W dx = 1``.

    Used by the free-surface gauges (``diagnostics.py``), not by the MPS operators.
    ``W(q) = (5 / (8h)) (1 - q/2)^3 (1.5 q + 1)``, ``q = |x|/h``.
    """
    q = jnp.abs(x) / h
    return jnp.where(q < 2.0, 0.625 / h * (1.0 - 0.5 * q) ** 3 * (1.5 * q + 1.0), 0.0)
