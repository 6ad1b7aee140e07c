"""MPS weight functions and their lattice reference values.

Four kernels are offered, all written as functions of the pair distance ``r`` and the
effective radius ``re`` (zero for ``r >= re``); with ``q = r/re``:

* standard MPS (Koshizuka & Oka 1996, Nucl. Sci. Eng. 123):
  ``w(r) = re/r - 1``, ``w' = -re/r^2``, ``w'' = 2 re/r^3``;
* Wendland C2 in MPS form (Wendland 1995, Adv. Comput. Math. 4; the seed paper's
  eq. 2), ``"wendland"``: ``w = (1-q)^4 (1+4q)``, ``w'/r = -20 (1-q)^3/re^2``,
  ``w'' = -(20/re^2) (1-q)^2 (1-4q)``;
* Wendland C4, ``"wendland4"``: ``w = (1-q)^6 (1 + 6q + 35/3 q^2)``,
  ``w'/r = -(56/3) (1-q)^5 (1+5q)/re^2``, ``w'' = -(56/3) (1-q)^4 (1 + 4q - 35q^2)/re^2``;
* Wendland C6, ``"wendland6"``: ``w = (1-q)^8 (1 + 8q + 25q^2 + 32q^3)``,
  ``w'/r = -22 (1-q)^7 (1 + 7q + 16q^2)/re^2``,
  ``w'' = -22 (1-q)^6 (1 + 6q - 15q^2 - 160q^3)/re^2``.

C4 and C6 are Wendland's (1995) functions of smoothness 4 and 6 for ``d <= 3`` (the forms
of Dehnen & Aly 2012, MNRAS 425, table 1, without the normalisation, which MPS divides out
through ``n0``). They are free of the pairing instability for any neighbour number (Dehnen
& Aly), and on a triangular lattice under a positive pressure they are stable where the
square lattice is not (:mod:`mpsjax.theory.lattice_stability`, docs/numerics.md 2.4).

The functions here are pure ``jax.numpy`` and expect ``r > 0``; callers mask padded
neighbour slots and ``r = 0`` *before* calling them ("double where"), so that neither
values nor gradients see a division by zero.

Lattice values (``n0``, ``lambda``, the neighbour count ``N0`` ...) are sums over the
start lattice around one interior particle, as every MPS code does (MPS-Basic
``refvalues.cpp``, polymps ``setParameters``): the square lattice of spacing ``l0``, or the
triangular (hexagonal) lattice of the same area ``l0^2`` per particle (:class:`Lattice`).
"""

from __future__ import annotations

import dataclasses
import math
from typing import Literal

import jax.numpy as jnp
import numpy as np

KernelName = Literal["standard", "wendland", "wendland4", "wendland6"]
KERNELS: tuple[str, ...] = ("standard", "wendland", "wendland4", "wendland6")
WENDLAND_KERNELS: tuple[str, ...] = ("wendland", "wendland4", "wendland6")


def weight(kernel: KernelName, r, re):
    """Weight ``w(r)`` for ``0 < r < re`` (the caller zeroes ``r >= re``)."""
    if kernel == "standard":
        return re / r - 1.0
    q = r / re
    if kernel == "wendland4":
        return (1.0 - q) ** 6 * (1.0 + q * (6.0 + q * 35.0 / 3.0))
    if kernel == "wendland6":
        return (1.0 - q) ** 8 * (1.0 + q * (8.0 + q * (25.0 + 32.0 * q)))
    return (1.0 - q) ** 4 * (1.0 + 4.0 * q)


def weight_derivative_over_r(kernel: KernelName, r, re):
    """``w'(r)/r``, the radial factor of the HS source and of the L2 Laplacian."""
    if kernel == "standard":
        return -re / r**3
    q = r / re
    if kernel == "wendland4":
        return -(56.0 / 3.0) * (1.0 - q) ** 5 * (1.0 + 5.0 * q) / re**2
    if kernel == "wendland6":
        return -22.0 * (1.0 - q) ** 7 * (1.0 + q * (7.0 + 16.0 * q)) / re**2
    return -20.0 * (1.0 - q) ** 3 / re**2


def weight_derivative(kernel: KernelName, r, re):
    """``w'(r) = dw/dr``."""
    return r * weight_derivative_over_r(kernel, r, re)


def weight_second_derivative(kernel: KernelName, r, re):
    """``w''(r) = d^2 w / dr^2``."""
    if kernel == "standard":
        return 2.0 * re / r**3
    q = r / re
    if kernel == "wendland4":
        return -(56.0 / 3.0) * (1.0 - q) ** 4 * (1.0 + q * (4.0 - 35.0 * q)) / re**2
    if kernel == "wendland6":
        return -22.0 * (1.0 - q) ** 6 * (1.0 + q * (6.0 - q * (15.0 + 160.0 * q))) / re**2
    return -20.0 * (1.0 - q) ** 2 * (1.0 - 4.0 * q) / re**2


def higher_order_laplacian_kernel(kernel: KernelName, r, re):
    """2-D HL pair coefficient ``K(r) = w'' - w'/r`` (Khayyer & Gotoh 2010, AOR 32).

    ``3 re / r^3`` for the standard kernel; ``60 r (1-q)^2 / re^3`` for Wendland, which
    is exactly the seed paper's eq. (4).
    """
    return weight_second_derivative(kernel, r, re) - weight_derivative_over_r(kernel, r, re)


@dataclasses.dataclass(frozen=True)
class LatticeReference:
    """Reference values of one kernel at one radius on the start lattice.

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


LATTICES: tuple[str, ...] = ("square", "hex")

HEX_SPACING = math.sqrt(2.0 / math.sqrt(3.0))
"""Nearest-neighbour distance of the equilateral triangular lattice with area ``l0^2`` per
particle, over ``l0`` (1.0746); its rows are ``sqrt(3)/2`` of it apart (0.9306 l0)."""


@dataclasses.dataclass(frozen=True)
class Lattice:
    """A 2-D Bravais lattice with area ``l0^2`` per particle, in units of ``l0``.

    ``kind="square"``: basis ``(1, 0), (0, 1)``. ``kind="hex"``: the triangular lattice of
    horizontal rows, basis ``(a, 0), (a/2, 1/a)`` with ``a = stretch * HEX_SPACING``: rows
    ``1/a`` apart, each shifted by half a spacing from the one below. ``stretch = 1`` is
    equilateral; a tank whose width is not a whole number of spacings uses the nearest
    whole number of columns and stretches the rows to it (``stretch`` within 1 +- 1/(2
    columns)), keeping the area per particle, so the particle mass stays ``rho l0^2``.
    """

    kind: str = "square"
    stretch: float = 1.0

    def __post_init__(self):
        if self.kind not in LATTICES:
            raise ValueError(f"invalid lattice: must be one of {LATTICES}, got {self.kind!r}")
        if not (self.stretch > 0 and math.isfinite(self.stretch)):
            raise ValueError(f"invalid lattice stretch: must be > 0, got {self.stretch}")

    def basis(self, l0: float = 1.0) -> np.ndarray:
        """``(2, 2)`` basis vectors (rows), scaled by ``l0``."""
        if self.kind == "square":
            return l0 * np.eye(2)
        a = self.stretch * HEX_SPACING
        return l0 * np.array([[a, 0.0], [0.5 * a, 1.0 / a]])

    def offsets(self, radius: float, l0: float) -> np.ndarray:
        """``(m, 2)`` vectors from one lattice point to the others within ``radius``."""
        b = self.basis(l0)
        shortest = min(np.linalg.svd(b, compute_uv=False))
        m = int(math.ceil(radius / shortest)) + 2
        i, j = np.meshgrid(np.arange(-m, m + 1), np.arange(-m, m + 1), indexing="ij")
        v = i.reshape(-1, 1) * b[0] + j.reshape(-1, 1) * b[1]
        r = np.hypot(v[:, 0], v[:, 1])
        return v[(r > 1e-12 * l0) & (r < radius)]


def lattice_distances(re: float, l0: float, lattice: Lattice = Lattice()) -> np.ndarray:
    """Distances of the points of ``lattice`` (default square) of spacing ``l0`` within
    ``re`` of one of its points (itself excluded)."""
    v = lattice.offsets(re, l0)
    return np.hypot(v[:, 0], v[:, 1])


def lattice_reference(kernel: KernelName, re: float, l0: float, lattice: Lattice = Lattice()) -> LatticeReference:
    """Sum the kernel over ``lattice`` (default: square of spacing ``l0``) around the origin."""
    if kernel not in KERNELS:
        raise ValueError(f"kernel must be one of {KERNELS}, got {kernel!r}")
    r = lattice_distances(re, l0, lattice)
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
