"""Still water in a tank (MPS-Basic "hydrostatic"; docs/benchmarks.md section 4)."""

from __future__ import annotations

import math

import numpy as np

from ..scene import PressureProbe, Scene, lattice_points, tank, tank_lattice


def hydrostatic(width: float = 0.36, depth: float = 0.48, dx: float = 0.012, g: float = 9.81,
                rho: float = 1000.0, perturbation: float = 0.0, seed: int = 0, lattice: str = "square") -> Scene:
    """Fluid ``width x depth`` at rest in a tank of the same width.

    ``perturbation`` (in units of ``dx``) displaces every fluid particle from its lattice
    site by ``epsilon dx`` in each coordinate, ``epsilon`` uniform in
    ``[-perturbation, perturbation]`` (numpy generator seeded with ``seed``): the
    stability stress case starts from 0.05 (docs/benchmarks.md section 4: the noise must
    decay, not grow).

    ``lattice``: ``"square"`` or ``"hex"`` (the triangular lattice of the same area per
    particle, whole columns across the width: :func:`mpsjax.scene.tank_lattice`).

    Theory: ``p(y) = rho g (H - y)`` with ``H`` the centre of the top particle row (the
    MPS Dirichlet convention; the continuum column is ``dx/2`` higher). Pressure probes
    sit on the centre line at the bottom row and at mid-depth.
    """
    if dx <= 0:
        raise ValueError(f"invalid dx: must be > 0, got {dx}")
    if not 0 <= perturbation < 0.5:
        raise ValueError(f"invalid perturbation: must be in [0, 0.5) dx, got {perturbation}")
    lat = tank_lattice(lattice, width, dx)
    fluid = lattice_points(lat, 0.0, width, 0.0, depth, dx)
    top_centre = float(fluid[:, 1].max())
    if perturbation > 0:
        rng = np.random.default_rng(seed)
        fluid = fluid + perturbation * dx * rng.uniform(-1.0, 1.0, size=fluid.shape)
    position, kind, lo, hi = tank(width, depth + 4 * dx, dx, fluid, lattice=lat)
    probes = (PressureProbe(width / 2, 0.5 * dx), PressureProbe(width / 2, 0.5 * depth))
    return Scene(
        name="hydrostatic", position=position, velocity=0 * position, kind=kind, l0=dx,
        domain_lo=lo, domain_hi=hi, rho=rho, g=g, pressure_probes=probes,
        velocity_scale=math.sqrt(g * dx),
        options=dict(width=width, depth=depth, dx=dx, g=g, rho=rho, perturbation=perturbation, seed=seed,
                     lattice=lattice),
        defaults=dict(dt=min(2e-3, 0.17 * dx), t_end=2.0, output_every=0.1),
        info=dict(depth=depth, surface_height=top_centre, width=width, perturbation=perturbation),
        lattice=lat,
    )
