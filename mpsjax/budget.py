"""The energy budget: the mechanical energy each mechanism of a step adds (J/m).

The velocity update of a step is a sum of increments ``du = sum_m du_m``: gravity,
viscosity, collision, pressure (the gradient of the solved pressure with the numerator
``p_j - p_i``), p_min (the rest of the p_min numerator, ``p_i - p_hat_i``, a repulsion that
is zero for a linear field), clamp (the change of the correction when ``p < 0`` is set to
0), DS, shifting. Mechanism ``m`` does the work ``W_m = m_p sum_i u_bar_i . du_m,i`` with
``u_bar = (u^k + u^{k+1})/2``, so that ``sum_m W_m = Delta E_k`` exactly, whatever the
order of the updates. (Charging each increment at the velocity it was applied to instead
splits one step into large opposite transfers: in water at rest, gravity adds and the
pressure removes ``m_p g^2 dt^2 / 2`` per particle per step.) Every position update of
the step is the velocity update times ``dt`` (``r^{k+1} = r^k + dt u^{k+1}``), so
``Delta E_p = m_p g dt sum_i v_i^{k+1}`` and gravity is charged ``W_g + Delta E_p =
(m_p g dt / 2) sum_i (v_i^{k+1} - v_i^k)``: the energy error of the symplectic-Euler
exchange with the potential energy, which telescopes to ``g dt/2`` times the change of
vertical momentum (bounded). Shifting and the position form of DS break this (their
displacement has no velocity; shifting's Taylor velocity correction ``delta u`` moves
nothing): for each, the part of its displacement that is not ``dt`` times its velocity
change, ``displacements[m]``, lifts the water by ``m_p g sum_i delta y_i``, charged to
``m`` (so gravity keeps the form above).

Moving walls: ``wall_motion`` is the work the walls do on the water, ``-F . U_bar dt``
with ``F`` the pressure force on them and ``U_bar`` their mean velocity over the step
(zero for a wall at rest). The water receives it through the pressure correction, so it
is taken out of ``pressure`` (which keeps the rest: the numerical work of the pressure
inside the water) and the sum still closes. (Viscous and collision forces of the walls
are left in those terms.)
"""

from __future__ import annotations

import jax.numpy as jnp
from jaxtyping import Array, Float

from . import diagnostics
from .operators import FLUID


def mechanism_names(schemes, moving_walls: bool) -> tuple[str, ...]:
    """The mechanisms a step of ``schemes`` reports, in the order of ``StepInfo.budget``."""
    names = ["gravity", "viscosity"] + (["collision"] if schemes.collision else []) + ["pressure"]
    names += (["p_min"] if schemes.gradient == "pmin" else []) + (["clamp"] if schemes.clamp_negative else [])
    names += (["ds"] if schemes.ds else []) + (["shifting"] if schemes.shifting else [])
    return tuple(names) + (("wall_motion",) if moving_walls else ())


def energy_budget(names: tuple[str, ...], mass: float, g: float, old, new, increments: dict,
                  wall_force=None, displacements=None) -> Float[Array, " m"]:
    """The work of each mechanism in ``names`` over the step ``old -> new`` (states),
    summing exactly to ``Delta(E_k + E_p)``; ``increments`` the velocity increment of each
    mechanism, ``displacements`` the position changes that are not ``dt`` times one,
    ``wall_force`` the pressure force on the moving walls (or None)."""
    fluid = (new.kind == FLUID)[:, None]
    u_bar = jnp.where(fluid, 0.5 * (old.velocity + new.velocity), 0.0)
    work = {name: mass * jnp.sum(u_bar * du) for name, du in increments.items()}
    potential_change = (diagnostics.potential_energy(new.position, new.kind == FLUID, mass, g)
                        - diagnostics.potential_energy(old.position, old.kind == FLUID, mass, g))
    work["gravity"] = work["gravity"] + potential_change
    for name, displacement in (displacements or {}).items():
        lift = mass * g * jnp.sum(displacement[:, 1])
        work["gravity"] = work["gravity"] - lift
        work[name] = work[name] + lift
    if wall_force is not None:
        moving = old.moving[:, None]
        wall_velocity = jnp.sum(jnp.where(moving, 0.5 * (old.velocity + new.velocity), 0.0), axis=0) / jnp.sum(moving)
        work["wall_motion"] = -jnp.dot(wall_velocity, wall_force) * (new.time - old.time)
        work["pressure"] = work["pressure"] - work["wall_motion"]
    return jnp.stack([work[name] for name in names])
