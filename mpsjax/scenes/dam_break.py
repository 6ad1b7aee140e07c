"""Dam break (Koshizuka & Oka 1996; Martin & Moyce 1952; docs/benchmarks.md section 3)."""

from __future__ import annotations

import math

from ..scene import PressureProbe, Scene, lattice, tank


def dam_break(column_width: float = 0.146, column_height: float = 0.292, tank_width: float = 0.584,
              wall_height: float = 1.2, dx: float = 0.0073, g: float = 9.81,
              rho: float = 1000.0) -> Scene:
    """A water column ``a x 2a`` at the left of a tank ``4a`` wide (KO96: a = 0.146 m).

    Scale-free time ``T = t sqrt(2 g / a)``; the surge front cannot outrun the
    shallow-water bound ``2 sqrt(g H0)``. A pressure probe sits on the right wall at
    ``y = dx/2`` (the first fluid row). The walls are 1.2 m tall: MPS spray after the
    impact reached 0.96 m at dx = 7.3 mm and flew over 0.584 m walls (measured).
    """
    if dx <= 0:
        raise ValueError(f"invalid dx: must be > 0, got {dx}")
    fluid = lattice(0.0, column_width, 0.0, column_height, dx)
    position, kind, lo, hi = tank(tank_width, wall_height, dx, fluid, headroom=0.3 * wall_height)
    probes = (PressureProbe(tank_width, 0.5 * dx),)
    return Scene(
        name="dam-break", position=position, velocity=0 * position, kind=kind, l0=dx,
        domain_lo=lo, domain_hi=hi, rho=rho, g=g, pressure_probes=probes,
        velocity_scale=2.0 * math.sqrt(g * column_height),
        options=dict(column_width=column_width, column_height=column_height, tank_width=tank_width,
                     wall_height=wall_height, dx=dx, g=g, rho=rho),
        defaults=dict(dt=min(1e-3, 0.1 * dx / math.sqrt(g * column_height)), t_end=1.0, output_every=0.02),
        info=dict(column_width=column_width, column_height=column_height, tank_width=tank_width),
    )
