"""Weakly compressible MPS (preset ``WC``): the pressure equation, its diffusion, the walls'
pressure, the sound speed and the time step; composed by :mod:`mpsjax.weakly_compressible`.

Pressure is a field of its own, evolved by the artificial-compressibility equation with a
diffusion term (the EDAC form of Ramachandran & Puri 2019, Comput. Fluids 179, where it
replaces density and the equation of state; without the diffusion it is the linear-EOS
WC-MPS of Shakibaeinia & Jin 2010, Int. J. Numer. Meth. Fluids 63):

    dp_i/dt = (rho c0^2 / (kappa n0)) sum_j (w'/r) r_ij . u_ij  +  nu_p (2d/(lambda n0)) sum_j psi_ij w_ij

The first term is ``-rho c0^2 div u`` with the MPS divergence of the HS rate
(:func:`mpsjax.operators.density_rate`; ``kappa n0 (-div u)`` on a lattice), so the free
surface needs no number-density test. The second diffuses the pressure with the
difference less its linear part,

    psi_ij = p_j - p_i - (g_i + g_j)/2 . r_ij,   g = B^-1 <grad p>  (the moment-corrected gradient),

the renormalised density-diffusion term of delta-SPH (Antuono et al. 2010, Comput. Phys.
Commun. 181, 532; Antuono, Colagrossi & Marrone 2012, 183, 2570) applied to pressure, as in
the MPS form of Jandaghian & Shakibaeinia 2020 (Comput. Methods Appl. Mech. Engrg. 360):
a linear field, the hydrostatic one included, is not diffused, next to walls and at the
free surface as inside, so the term damps the particle-scale (acoustic) noise and leaves a
smooth pressure alone. ``nu_p = delta l0 c0`` (``Params.pressure_diffusion`` is
``delta``; Antuono et al. use ``delta h c0`` with ``delta = 0.1``).

The momentum equation uses the adjoint of that divergence (Hamiltonian MPS's pair force,
:func:`mpsjax.operators.variational_gradient`),

    du_i/dt = -(1/rho) G p + nu L[u] + g,   (G p)_i = -(1/(kappa n0)) sum_j (w'/r)(p_i + p_j) r_ij,

so that without diffusion and walls the semi-discrete system conserves
``E_k + E_p + E_el`` with the elastic energy ``E_el = sum_i V0 p_i^2 / (2 rho c0^2)``.

Walls and dummies carry the pressure extrapolated from the fluid with the hydrostatic and
wall-acceleration terms (Adami, Hu & Adams 2012, J. Comput. Phys. 231, 7057, eq. 27):

    p_w = (sum_f p_f w_wf + rho (g - a_w) . sum_f (r_w - r_f) w_wf) / sum_f w_wf,

0 where no fluid is near.
"""

from __future__ import annotations

import math

import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, Bool, Float

from .. import operators
from ..operators import DIM, FLUID


def pressure_rate(pairs: operators.Pairs, velocity: Float[Array, "n 2"], dw_over_r: Float[Array, "n m"],
                  bulk_modulus, kappa_n0) -> Float[Array, " n"]:
    """``-rho c0^2 div u`` in the MPS form: ``(rho c0^2/(kappa n0)) sum_j (w'/r) r_ij . u_ij``."""
    return (bulk_modulus / kappa_n0) * operators.density_rate(pairs, velocity, dw_over_r)


def corrected_gradient(pairs: operators.Pairs, p: Float[Array, " n"], w: Float[Array, "n m"], n0,
                       min_det: float = 1e-3) -> Float[Array, "n 2"]:
    """``B_i^-1 (1/n0) sum_j (p_j - p_i) r_ij w_ij / r^2`` with the moment matrix ``B``
    (:func:`mpsjax.operators.moment_matrix`): exact for a linear field on any arrangement
    with ``det(B) d^2 > min_det`` (a half neighbourhood, the flat free surface, has 1/4);
    0 where the neighbourhood is too sparse."""
    b = operators.moment_matrix(pairs, w, n0)
    det = b[:, 0, 0] * b[:, 1, 1] - b[:, 0, 1] * b[:, 1, 0]
    ok = det * DIM**2 > min_det
    safe = jnp.where(ok, det, 1.0)
    diff = jnp.where(w > 0, pairs.gather(p) - p[:, None], 0.0)
    raw = operators.gradient(pairs, diff, w, n0) / DIM  # (1/n0) sum (p_j - p_i) r_ij w / r^2
    gx = (b[:, 1, 1] * raw[:, 0] - b[:, 0, 1] * raw[:, 1]) / safe
    gy = (-b[:, 1, 0] * raw[:, 0] + b[:, 0, 0] * raw[:, 1]) / safe
    return jnp.where(ok[:, None], jnp.stack([gx, gy], -1), 0.0)


def pressure_diffusion(pairs: operators.Pairs, p: Float[Array, " n"], gradient: Float[Array, "n 2"],
                       w: Float[Array, "n m"], fluid: Bool[Array, " n"], n0, lam) -> Float[Array, " n"]:
    """``(2d/(lambda n0)) sum_j psi_ij w_ij`` with ``psi_ij = p_j - p_i - (g_i + g_j)/2 . r_ij``
    (a wall or dummy neighbour ``j`` takes ``g_j = g_i``; its ``p_j`` is Adami's)."""
    g_j = jnp.where(fluid[pairs.j][..., None], pairs.gather(gradient), gradient[:, None, :])
    linear = 0.5 * jnp.sum((gradient[:, None, :] + g_j) * pairs.dx, axis=-1)
    psi = pairs.gather(p) - p[:, None] - linear
    return (2 * DIM / (lam * n0)) * operators.slot_sum(jnp.where(w > 0, psi, 0.0) * w)


def wall_pressure(pairs: operators.Pairs, p: Float[Array, " n"], w: Float[Array, "n m"], fluid: Bool[Array, " n"],
                  rho: float, body_force: Float[Array, "n 2"]) -> Float[Array, " n"]:
    """Adami's extrapolated pressure on every wall and dummy particle (``p`` kept on the
    fluid); ``body_force`` is ``g - a_w`` per particle (m/s^2)."""
    wf = jnp.where(fluid[pairs.j], w, 0.0)
    total = operators.slot_sum(wf)
    pressure_sum = operators.slot_sum(wf * pairs.gather(p))
    lever = operators.slot_sum(wf[..., None] * (-pairs.dx))  # sum_f (r_w - r_f) w_wf
    extrapolated = (pressure_sum + rho * jnp.sum(body_force * lever, axis=-1)) / jnp.where(total > 0, total, 1.0)
    return jnp.where(fluid, p, jnp.where(total > 0, extrapolated, 0.0))


def elastic_energy(p: Float[Array, " n"], fluid: Bool[Array, " n"], volume: float, bulk_modulus) -> Float[Array, ""]:
    """``E_el = sum_fluid V0 p^2 / (2 rho c0^2)`` (J/m)."""
    return jnp.sum(jnp.where(fluid, p**2, 0.0)) * volume / (2 * bulk_modulus)


# --------------------------------------------------------------------------- set-up (host)


def fluid_height(scene) -> float:
    """Height of the fluid at the start: the highest minus the lowest fluid centre, plus l0 (m)."""
    y = np.asarray(scene.position)[np.asarray(scene.kind) == FLUID, 1]
    return float(y.max() - y.min() + scene.l0)


def sound_speed(scene, factor: float) -> float:
    """``c0 = factor max(sqrt(g H), U)`` with the fluid height ``H`` and the scene's
    velocity scale ``U`` (a Mach number ``<= 1/factor``: density varies by ``~1/factor^2``)."""
    return factor * max(math.sqrt(scene.g * fluid_height(scene)), scene.velocity_scale)


def time_step_limit(l0: float, c0: float, viscosity: float, g: float, acoustic_courant: float) -> float:
    """The largest stable step: the acoustic CFL ``C l0 / c0``, the viscous limit
    ``0.125 l0^2 / nu`` and the body-force limit ``0.25 sqrt(l0 / g)`` (Monaghan 1992;
    Morris et al. 1997); the advective part ``C l0 / (c0 + |u|)`` is applied per step."""
    limits = [acoustic_courant * l0 / c0]
    if g > 0:
        limits.append(0.25 * math.sqrt(l0 / g))
    if viscosity > 0:
        limits.append(0.125 * l0**2 / viscosity)
    return min(limits)


def hydrostatic_pressure(scene) -> np.ndarray:
    """``rho g (y_top + l0/2 - y)`` on each fluid particle, ``y_top`` the highest fluid
    centre of its column (within ``l0/2`` in ``x``): the start of a water body at rest, so
    a run does not begin with an acoustic shock. 0 on walls and dummies (they take Adami's
    pressure in the step)."""
    pos = np.asarray(scene.position)
    fluid = np.asarray(scene.kind) == FLUID
    x, y = pos[fluid, 0], pos[fluid, 1]
    order = np.argsort(x)
    xs, ys = x[order], y[order]
    top = np.empty_like(y)
    lo = np.searchsorted(xs, x - 0.5 * scene.l0 - 1e-12, side="left")
    hi = np.searchsorted(xs, x + 0.5 * scene.l0 + 1e-12, side="right")
    for k in range(x.size):  # a column is a short range of the x-sorted particles
        top[k] = ys[lo[k]:hi[k]].max()
    p = np.zeros(scene.n)
    p[fluid] = scene.rho * scene.g * (top + 0.5 * scene.l0 - y)
    return p
