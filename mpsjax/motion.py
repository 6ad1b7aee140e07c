"""Prescribed wall motion: rigid translations evaluated inside the jitted step.

A motion is a frozen (hashable, static) object with ``displacement(t)`` and
``velocity(t)``, both ``jax.numpy`` functions of the time returning ``(2,)`` vectors.
A :class:`~mpsjax.Scene` with a ``motion`` names the particles that follow it
(``Scene.moving``: the moving wall particles, kind ``moving_wall``, which enter the PPE
with the prescribed velocity, and the dummy particles behind them). A scene without a
motion carries none of this code (the switch is static).
"""

from __future__ import annotations

import dataclasses

import jax.numpy as jnp

from .theory.solitary import GoringPaddle


@dataclasses.dataclass(frozen=True)
class GoringPiston:
    """A piston moving along ``+x`` on Goring's (1978) trajectory ``X(t)``
    (:class:`mpsjax.theory.solitary.GoringPaddle`): displacement ``X(t) - X(0)``,
    velocity ``dX/dt = c eta / (h + eta)`` (zero outside ``[0, T_p]``)."""

    paddle: GoringPaddle

    def displacement(self, t):
        x = self.paddle.position_jax(t) - self.paddle.position(0.0)
        return jnp.stack([x, jnp.zeros_like(x)])

    def velocity(self, t):
        u = self.paddle.velocity_jax(t)
        return jnp.stack([u, jnp.zeros_like(u)])

    @property
    def max_speed(self) -> float:
        return self.paddle.max_velocity
