"""Linear stability of a particle lattice held at ``n_i = n0`` by a positive pressure.

Under the exact projection (``EC``) incompressibility is the holonomic constraint
``n_i(x) = n0`` and the pressure is its Lagrange multiplier (Suzuki, Koshizuka & Oka 2007,
CMAME 196). With a uniform positive multiplier ``p`` the potential of the constrained
system is ``-p sum_i n_i`` plus gravity, so a displacement field ``x_i -> x_i + u_i``
that keeps every ``n_i`` to first order changes the energy at second order by
``-p/2 delta^2 sum_i n_i``: the lattice is stable where ``n`` has positive second
variation along every admissible mode (docs/numerics.md 2.1).

For a plane wave ``u_i = e exp(i k.x_i)`` on an infinite Bravais lattice with neighbour
vectors ``r_j`` (``w`` a radial kernel, ``hess w`` its Hessian)::

    first variation  (constraint):  c(k) . e = 0,      c(k) = sum_j sin(k.r_j) grad w(r_j)
    second variation (per particle): e . H(k) . e,     H(k) = sum_j (1 - cos k.r_j) hess w(r_j)

with ``hess w(r) = w''(r) rhat rhat + (w'(r)/r) (I - rhat rhat)``. In 2-D the admissible
polarisation is the one unit vector ``e`` perpendicular to ``c`` (all of them where
``c = 0``, e.g. at the zone corners); :func:`stability_minimum` returns the minimum of
``e . H(k) . e / n0`` over a grid of the reciprocal cell (``k = 0`` left out: a uniform
translation). Negative means an unstable lattice; near ``k = 0`` the admissible mode is the
transverse (shear) wave and the value falls like ``mu |k l0|^2``, ``mu`` the lattice's
shear stiffness under pressure (:func:`shear_stiffness`), so a positive minimum is set by
the grid's smallest ``k``.

Not in the argument: walls, the free surface, the depth variation of the pressure,
disorder. docs/numerics.md 2.4 tabulates the kernels and radii.
"""

from __future__ import annotations

import numpy as np

from ..kernels import Lattice, KernelName, lattice_reference, weight_derivative_over_r, weight_second_derivative


def _pair_terms(kernel: KernelName, radius: float, lattice: Lattice):
    """Neighbour vectors ``(m, 2)``, ``grad w`` ``(m, 2)`` and ``hess w`` ``(m, 2, 2)``, l0 = 1."""
    v = lattice.offsets(radius, 1.0)
    r = np.hypot(v[:, 0], v[:, 1])
    rhat = v / r[:, None]
    dw_over_r = np.asarray(weight_derivative_over_r(kernel, r, radius))
    d2w = np.asarray(weight_second_derivative(kernel, r, radius))
    outer = rhat[:, :, None] * rhat[:, None, :]
    hess = d2w[:, None, None] * outer + dw_over_r[:, None, None] * (np.eye(2) - outer)
    return v, dw_over_r[:, None] * v, hess


def constrained_curvature(kernel: KernelName, radius: float, lattice: Lattice, k: np.ndarray) -> np.ndarray:
    """``min_e e . H(k) . e / n0`` over unit ``e`` with ``c(k) . e = 0`` at each ``k`` (``(m, 2)``, 1/l0).

    ``radius`` is ``re / l0``. Where ``|c|`` is below ``1e-10 |H|`` every polarisation is
    admissible and the smaller eigenvalue of ``H`` is returned."""
    v, grad, hess = _pair_terms(kernel, radius, lattice)
    phase = np.asarray(k, float) @ v.T  # (nk, m)
    c = np.sin(phase) @ grad  # (nk, 2)
    h = np.einsum("km,mab->kab", 1.0 - np.cos(phase), hess)
    e = np.stack([-c[:, 1], c[:, 0]], axis=1)
    norm = np.hypot(e[:, 0], e[:, 1])
    along = np.einsum("ka,kab,kb->k", e, h, e) / np.where(norm > 0, norm, 1.0) ** 2
    free = np.linalg.eigvalsh(h)[:, 0]
    scale = np.abs(h).max(axis=(1, 2)) + 1e-300
    n0 = lattice_reference(kernel, radius, 1.0, lattice).n0
    return np.where(norm > 1e-10 * scale, along, free) / n0


def reciprocal_grid(lattice: Lattice, points: int = 48) -> np.ndarray:
    """``points^2`` wave vectors ``k = s b1 + t b2``, ``s, t`` in ``[0, 1)``, without ``k = 0``
    (``b`` the reciprocal basis of ``lattice`` at l0 = 1; ``H`` and ``c`` are periodic in it,
    so the cell covers the Brillouin zone)."""
    b = 2.0 * np.pi * np.linalg.inv(lattice.basis(1.0)).T
    s, t = np.meshgrid(np.arange(points) / points, np.arange(points) / points, indexing="ij")
    k = s.reshape(-1, 1) * b[0] + t.reshape(-1, 1) * b[1]
    return k[1:]


def stability_minimum(kernel: KernelName, radius: float, lattice: Lattice = Lattice(), points: int = 48) -> float:
    """Brillouin-zone minimum of the constrained second variation of ``n`` over ``n0``.

    ``radius`` is ``re / l0``; ``points`` the grid per reciprocal direction. Negative: the
    lattice is unstable under a positive pressure (the square lattice for every kernel
    tabulated in docs/numerics.md 2.4). A positive minimum sits at the grid's smallest
    ``k`` and scales like ``1/points^2`` (:func:`shear_stiffness` is its grid-free form);
    48 points reproduce the table of the stable-projection issue."""
    return float(constrained_curvature(kernel, radius, lattice, reciprocal_grid(lattice, points)).min())


def shear_stiffness(kernel: KernelName, radius: float, lattice: Lattice = Lattice(), angles: int = 36) -> float:
    """Long-wave limit ``min over directions of lim_{k->0} curvature / |k l0|^2``.

    The admissible mode at small ``k`` is the transverse wave; this is its stiffness (in units
    of the pressure) per unit ``|k|^2``: the spurious shear modulus a lattice held by pressure
    has. Evaluated at ``|k| = 1e-3 / l0``."""
    theta = np.linspace(0.0, np.pi, angles, endpoint=False)
    k = 1e-3 * np.stack([np.cos(theta), np.sin(theta)], axis=1)
    return float(constrained_curvature(kernel, radius, lattice, k).min() / 1e-6)
