"""Dynamic stabilisation (DS) of too-close particle pairs.

Tsuruta, Khayyer & Gotoh (2013, Computers & Fluids 82) restore the distance of pairs
that approach closer than a threshold with a pair-wise, antisymmetric correction sized
by the over-approach itself (no stiffness to tune). The form here follows OpenMps
(``DynamicStabilize``): for fluid ``i`` and a non-dummy neighbour ``j`` with
``|r_ij| < d = ds_threshold l0``, with ``e_ij`` the pair direction at ``r*`` and
``r_par = r_ij . e``, ``r_perp = r_ij - r_par e`` at the corrected positions,

    delta r_i = -(s / n0) sum_j (sqrt(d^2 - |r_perp|^2) - r_par) e_ij,

``s = ds_strength`` (1/2 splits the gap between the pair). The paper's own equation was
not available to us; ``docs/numerics.md`` lists what is unverified.

How the displacement is applied is :attr:`mpsjax.Schemes.ds_form`:

* ``"velocity"`` (OpenMps): ``u_i += delta r_i / dt`` and ``r_i += delta r_i``. The gap
  is a length, so the velocity kick grows as ``1/dt``: refining dt injects more energy
  and scatters particles (docs/numerics.md section 3, measured in
  ``benchmarks/results/convergence.json``).
* ``"position"`` (default): ``r_i += delta r_i``, and the pair's approach velocity is
  removed instead of adding ``delta r / dt``: for the same close pairs that approach
  (``u_ij . e < 0``), ``u_i += mu (u_ij . e) e`` (``mu = 1/2`` for a fluid pair, 1 for
  a wall), a perfectly inelastic contact as in the collision model. The velocity change
  is bounded by the approach speed, so nothing grows as dt shrinks. (The displacement
  alone, with no velocity change, let the default preset blow up: a dam-break front at
  1.4x the shallow-water bound, a tank at rest at 5.5x its kinetic-energy limit.)
"""

from __future__ import annotations

import jax.numpy as jnp
from jaxtyping import Array, Float, Int

from .. import operators
from ..operators import DUMMY, FLUID


def _close_pairs(pairs_star: operators.Pairs, position, kind, threshold):
    """Directions ``e_ij`` at ``r*``, pair vectors at ``position`` and the DS pairs: closer
    than ``threshold`` there, dummies excluded."""
    e = pairs_star.dx / pairs_star.r[..., None]
    dx = position[pairs_star.j] - position[:, None, :]
    close = pairs_star.valid & (jnp.sum(dx * dx, axis=-1) < threshold**2) & (pairs_star.gather(kind) != DUMMY)
    return e, dx, close


def ds_displacement(
    pairs_star: operators.Pairs, position: Float[Array, "n 2"], kind: Int[Array, " n"],
    strength, threshold, n0: float,
) -> Float[Array, "n 2"]:
    """``delta r_i`` of the DS correction (fluid only; 0 elsewhere).

    ``pairs_star``: pair geometry at ``r*`` (directions ``e_ij``); ``position``: the
    positions after the pressure correction; ``threshold``: ``d`` in metres. The
    correction vanishes continuously at ``|r_ij| = d``, so it is differentiable in both
    the strength and the threshold.
    """
    e, dx, close = _close_pairs(pairs_star, position, kind, threshold)
    r_par = jnp.sum(dx * e, axis=-1)
    r_perp2 = jnp.maximum(jnp.sum(dx * dx, axis=-1) - r_par**2, 0.0)
    gap = jnp.sqrt(jnp.where(close, threshold**2 - r_perp2, 1.0)) - r_par
    gap = jnp.where(close, gap, 0.0)
    shift = -(strength / n0) * jnp.sum(gap[..., None] * e, axis=1)
    return jnp.where((kind == FLUID)[:, None], shift, 0.0)


def ds_contact_velocity(
    pairs_star: operators.Pairs, position: Float[Array, "n 2"], velocity: Float[Array, "n 2"],
    kind: Int[Array, " n"], threshold,
) -> Float[Array, "n 2"]:
    """``delta u_i = sum_j mu_ij min(u_ij . e_ij, 0) e_ij`` over the DS pairs (closer than
    ``threshold`` at ``position``), ``mu`` 1/2 for fluid neighbours and 1 for walls: the
    approach velocity of each close pair removed (fluid only)."""
    e, _, close = _close_pairs(pairs_star, position, kind, threshold)
    kind_j = pairs_star.gather(kind)
    approach = jnp.sum((pairs_star.gather(velocity) - velocity[:, None, :]) * e, axis=-1)
    mu = jnp.where(kind_j == FLUID, 0.5, 1.0)
    impulse = jnp.where(close, mu * jnp.minimum(approach, 0.0), 0.0)
    dv = jnp.sum(impulse[..., None] * e, axis=1)
    return jnp.where((kind == FLUID)[:, None], dv, 0.0)
