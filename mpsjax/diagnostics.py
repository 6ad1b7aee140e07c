"""Per-step diagnostics: energy, free-surface gauges, pressure probes.

Energies are per unit width (J/m), fluid particles only, with mass ``m = rho l0^2``:
``E_k = 1/2 sum m |u|^2`` and ``E_p = sum m g y`` (``y_ref = 0``, the tank bottom).
"""

from __future__ import annotations

import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, Bool, Float

from . import kernels


def kinetic_energy(velocity: Float[Array, "n 2"], fluid: Bool[Array, " n"], mass) -> Float[Array, ""]:
    """``E_k = 1/2 sum_fluid m |u|^2`` (J/m)."""
    return 0.5 * mass * jnp.sum(jnp.where(fluid, jnp.sum(velocity**2, axis=1), 0.0))


def potential_energy(position: Float[Array, "n 2"], fluid: Bool[Array, " n"], mass, g) -> Float[Array, ""]:
    """``E_p = sum_fluid m g y`` (J/m), ``y`` up, reference at ``y = 0``."""
    return mass * g * jnp.sum(jnp.where(fluid, position[:, 1], 0.0))


def surface_height(
    position: Float[Array, "n 2"], fluid: Bool[Array, " n"], l0, x, y_grid: Float[Array, " k"],
    normalisation,
) -> Float[Array, ""]:
    """Height where the smoothed fluid indicator crosses 1/2 above gauge position ``x``.

    ``c(y) = sum_i l0^2 W(x_i - x) W(y_i - y) / normalisation`` on ``y_grid``; the result
    is the highest crossing, linearly interpolated between grid points (see
    :class:`mpsjax.scene.Gauge`). Returns ``y_grid[0]`` if the gauge is dry and
    ``y_grid[-1]`` if it is submerged.
    """
    h = 1.2 * l0
    wx = jnp.where(fluid, kernels.smoothing_kernel_1d(position[:, 0] - x, h), 0.0)
    wy = kernels.smoothing_kernel_1d(position[:, 1][None, :] - y_grid[:, None], h)
    c = (l0**2 / normalisation) * (wy @ wx)  # (k,)
    above = c >= 0.5
    k = y_grid.shape[0]
    index = jnp.arange(k)
    top = jnp.max(jnp.where(above, index, -1))
    nxt = jnp.minimum(top + 1, k - 1)
    c_top, c_next = c[jnp.maximum(top, 0)], c[nxt]
    dy = y_grid[1] - y_grid[0]
    frac = jnp.clip((c_top - 0.5) / jnp.where(c_top > c_next, c_top - c_next, 1.0), 0.0, 1.0)
    y = y_grid[jnp.maximum(top, 0)] + frac * dy
    return jnp.where(top < 0, y_grid[0], jnp.where(top == k - 1, y_grid[-1], y))


def probe_pressure(
    position: Float[Array, "n 2"], pressure: Float[Array, " n"], mask: Bool[Array, " n"], point, l0
) -> Float[Array, ""]:
    """Shepard average of ``pressure`` over ``mask`` particles within ``2 l0`` of ``point``."""
    re = 2.0 * l0
    r = jnp.sqrt(jnp.sum((position - point) ** 2, axis=1))
    inside = mask & (r < re)
    w = jnp.where(inside, kernels.weight("wendland", jnp.where(inside, r, re), re), 0.0)
    total = jnp.sum(w)
    return jnp.where(total > 0, jnp.sum(w * pressure) / jnp.where(total > 0, total, 1.0), 0.0)


# --------------------------------------------------------------------------- stability


def angular_momentum(position: Float[Array, "n 2"], velocity: Float[Array, "n 2"], fluid: Bool[Array, " n"],
                     mass, centre=(0.0, 0.0)) -> Float[Array, ""]:
    """``L_z = sum_fluid m ((x - x_c) v - (y - y_c) u)`` (kg m^2/s per m).

    Conserved exactly by central pair forces (``F_ij`` parallel to ``r_ij``): the
    antisymmetric ``p_i + p_j`` gradient, the collision model and DS are central; the
    ``p_min`` gradient, GC and the viscous Laplacian are not. With zero total linear
    momentum the value does not depend on ``centre``.
    """
    rel = position - jnp.asarray(centre, position.dtype)
    torque_arm = rel[:, 0] * velocity[:, 1] - rel[:, 1] * velocity[:, 0]
    return mass * jnp.sum(jnp.where(fluid, torque_arm, 0.0))


def _pair_distances(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    return np.sqrt(np.sum((a[:, None, :] - b[None, :, :]) ** 2, axis=-1))


def detached_fraction(position, fluid, l0: float, radius: float = 2.1, min_neighbours: int = 3) -> float:
    """Fraction of fluid particles with fewer than ``min_neighbours`` fluid neighbours
    within ``radius l0`` (host-side, all pairs).

    A fragmentation measure: on the square lattice a corner particle has 5 neighbours
    within 2.1 l0 and a particle in a one-particle-thick filament 4, so a count below 3
    marks droplets of one to three particles torn off the body.
    """
    pos = np.asarray(position)[np.asarray(fluid, bool)]
    r = _pair_distances(pos, pos)
    count = np.sum((r < radius * l0) & (r > 0), axis=1)
    return float(np.mean(count < min_neighbours))


def number_density_spread(position, kind, l0: float, radius: float = 2.1, kernel: str = "standard") -> float:
    """Standard deviation of ``n_i / n0 - 1`` over fluid particles not at the free surface.

    ``n_i = sum_j w(|r_ij|)`` over all other particles (walls and dummies included),
    ``n0`` the lattice value; particles with ``n_i < 0.97 n0`` (the free-surface test of
    :class:`~mpsjax.Config`) are left out. Zero on the initial lattice; a position noise of
    ``epsilon l0`` gives ``O(epsilon)``. The PPE drives ``n_i -> n0``, so a stable scheme
    makes it decay.
    """
    kind = np.asarray(kind)
    pos = np.asarray(position)
    fluid = kind == 0
    re = radius * l0
    r = _pair_distances(pos[fluid], pos)
    w = np.where((r > 0) & (r < re), np.asarray(kernels.weight(kernel, np.where(r > 0, r, re), re)), 0.0)
    n = w.sum(axis=1)
    n0 = kernels.lattice_reference(kernel, re, l0).n0
    interior = n >= 0.97 * n0
    return float(np.std(n[interior] / n0 - 1.0)) if np.any(interior) else float("nan")
