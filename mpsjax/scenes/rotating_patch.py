"""Rotating square patch (Colagrossi 2005; docs/benchmarks.md section 5.3).

A hard case for tensile stability: no gravity, no walls, free surface on all four sides
and a negative (tensile) pressure everywhere inside.
"""

from __future__ import annotations

import numpy as np

from ..scene import Scene, lattice
from ..theory import rotating_patch as theory


def rotating_patch(side: float = 1.0, omega: float = 1.0, dx: float = 0.05, rho: float = 1000.0,
                   room: float = 1.0) -> Scene:
    """A fluid square ``side x side`` centred at the origin in rigid rotation.

    Initial velocity ``u = omega y``, ``v = -omega x`` (clockwise), ``g = 0``. The domain
    is the square ``[-(side/2 + room), side/2 + room]^2``: the arms that grow from the
    corners stay well inside it to ``t omega = 5`` (Colagrossi 2005: the tips reach about
    ``0.8 side`` from the centre). The run needs ``Schemes(clamp_negative=False)``: with
    the clamp the tensile pressure that holds the patch together is cut to zero.

    Theory (:mod:`mpsjax.theory.rotating_patch`): initial pressure series, centre value
    ``-0.14734 rho omega^2 side^2``; angular momentum ``-omega rho side^4 / 6`` (exactly
    conserved by a central-force pressure gradient, e.g. ``Schemes(gradient="midpoint")``).
    """
    if dx <= 0:
        raise ValueError(f"invalid dx: must be > 0, got {dx}")
    if omega <= 0:
        raise ValueError(f"invalid omega: must be > 0, got {omega}")
    half = 0.5 * side
    position = lattice(-half, half, -half, half, dx)
    velocity = omega * np.stack([position[:, 1], -position[:, 0]], axis=1)
    kind = np.zeros(len(position), np.int32)
    edge = half + room
    speed = omega * side  # above the corner speed omega side / sqrt(2): room for the arm tips
    return Scene(
        name="rotating-patch", position=position, velocity=velocity, kind=kind, l0=dx,
        domain_lo=(-edge, -edge), domain_hi=(edge, edge), rho=rho, g=0.0,
        velocity_scale=speed,
        options=dict(side=side, omega=omega, dx=dx, rho=rho, room=room),
        defaults=dict(dt=0.1 * dx / speed, t_end=5.0 / omega, output_every=0.25 / omega),
        info=dict(side=side, omega=omega,
                  centre_pressure=theory.CENTRE_PRESSURE_COEFFICIENT * rho * omega**2 * side**2,
                  angular_momentum=theory.angular_momentum(side, omega, rho)),
    )
