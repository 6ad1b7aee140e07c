"""Standing wave in a closed tank (HMPS test; docs/benchmarks.md section 1)."""

from __future__ import annotations


import numpy as np

from ..operators import FLUID
from ..kernels import Lattice
from ..scene import Scene, check_rows, lattice_points, row_spacing, tank, tank_lattice
from ..theory.standing_wave import StandingWave


SEED_DT = 2.5e-4
"""The seed study's time step at dx = 0.01 m (s), scaled with dx and capped at 1e-3 s:
``info["seed_dt"]``, the step of ``mpsjax run --seed-settings`` and the default at dx > ``FINE_DX``."""

FINE_DX = 0.01
"""Resolution (m) at and below which the default step is ``4 SEED_DT dx / 0.01`` (capped at
1e-3 s; 1e-3 s at dx 0.01 m) instead of the seed's. Measured with the default preset at dx 0.01 m
(docs/benchmarks.md, "solver_settings.py", 2026-12-22/23): 4x the seed's step keeps the
3-period error (rms_error_3T 0.146-0.154 against 0.142-0.150 at the seed's step, a spread of
about 0.01 between runs that differ by round-off) and the wave energy at 10 s (0.133-0.138
against 0.137) in 3.5x less wall time; the mean level moves more (0.32-0.36 l0 over 10 s against
0.23). 8x does not (0.184, and four presets stop on a CFL violation). At dx 0.02 m, 2x the
seed's step already halves the energy kept at 10 s (0.033 against 0.061), so coarser
resolutions keep the seed's. The same step is the default for every preset, so presets are
compared at one dt; without GC they are less accurate at it (``MPS-HS``: 0.91 against 0.58),
and ``--seed-settings`` runs them, as the seed's Fig. 2 (benchmarks/standing_wave.py) does."""

MIN_ROWS = 10
"""Particle rows the depth must hold. The wall's and the free surface's kernel supports
(re_lap = 3.1 l0 each) must leave interior rows with a full particle number density;
10 rows (dx 0.05 m at d = 0.5 m) is also the coarsest resolution the tests run."""


def flat_potential_energy(n_fluid: int, width: float, dx: float, rho: float, g: float,
                          lattice: Lattice = Lattice()) -> float:
    """E_p (J/m) of the same ``n_fluid`` particles stacked flat on the start lattice.

    Rows of ``width/dx`` particles (square; the lattice's columns on the triangular one) at
    ``y = (j + 1/2) h`` (``h`` the row distance: ``dx`` on the square lattice), the remainder
    in a top row. Used for the wave energy ``E_w = E_k + E_p - E_p,still``
    (docs/benchmarks.md section 1.5).
    """
    h = row_spacing(lattice, dx)
    cols = int(round(width / dx)) if lattice.kind == "square" else int(round(width * h / dx**2))
    full, rest = divmod(n_fluid, cols)
    y = (np.arange(full) + 0.5) * h
    return float(rho * dx**2 * g * (cols * y.sum() + rest * (full + 0.5) * h))


def standing_wave(length: float = 1.0, depth: float = 0.5, amplitude: float = 0.05, mode: int = 2,
                  dx: float = 0.01, g: float = 9.81, rho: float = 1000.0, lattice: str = "square") -> Scene:
    """Fluid at rest with surface ``d + a cos(k x)``, ``k = m pi / L``, in a tank of length L.

    Each lattice column ``x_i`` holds ``round(h(x_i)/dx)`` particles (volume-conserving).
    ``lattice="hex"``: the triangular lattice of the same area per particle
    (:func:`mpsjax.scene.tank_lattice`), a particle fluid where its centre is below
    ``h(x)`` (the same rule, row by row), walls and floor the lattice continued.
    The resolution must represent the wave: ``depth >= MIN_ROWS dx`` and
    ``amplitude >= dx`` (the initial surface is quantised to rows) or ``amplitude = 0``
    (a flat surface: the settling baseline of ``benchmarks/energy_budget.py``); else
    ``ValueError`` naming the field.
    Gauges at the centre and at the left wall (both antinodes for m = 2) record the
    elevation above the still level ``V / L`` (V the particle volume ``N dx^2``).
    Theory: :class:`mpsjax.theory.StandingWave` (second-order initial-value solution).
    """
    if dx <= 0:
        raise ValueError(f"invalid dx: must be > 0, got {dx}")
    if amplitude >= depth:
        raise ValueError(f"invalid amplitude: must be below the depth {depth}, got {amplitude}")
    check_rows(depth, dx, MIN_ROWS)
    if 0 < amplitude < dx * (1 - 1e-9):
        raise ValueError(f"invalid amplitude: {amplitude} m is below the particle spacing dx = {dx} m; the initial "
                         f"surface is quantised to whole rows, so the amplitude needs >= dx (or a smaller dx)")
    wave = StandingWave(length=length, depth=depth, amplitude=amplitude, mode=mode, g=g)
    cols = int(round(length / dx))
    x = (np.arange(cols) + 0.5) * dx
    heights = depth + amplitude * np.cos(wave.k * x)
    top = depth + amplitude
    lat = tank_lattice(lattice, length, dx)
    if lat.kind == "square":
        rows = np.rint(heights / dx).astype(int)
        fluid = np.concatenate([np.stack([np.full(r, xi), (np.arange(r) + 0.5) * dx], 1) for xi, r in zip(x, rows)])
    else:
        pts = lattice_points(lat, 0.0, length, 0.0, top + dx, dx)
        fluid = pts[pts[:, 1] < depth + amplitude * np.cos(wave.k * pts[:, 0])]
    position, kind, lo, hi = tank(length, top + 6 * dx, dx, fluid, headroom=top, lattice=lat)
    n_fluid = int(np.sum(kind == FLUID))
    still = n_fluid * dx**2 / length
    seed_dt = min(SEED_DT * dx / 0.01, 1e-3)
    dt = min(4 * seed_dt, 1e-3) if dx <= FINE_DX * (1 + 1e-9) else seed_dt
    scene = Scene(
        name="standing-wave", position=position, velocity=0 * position, kind=kind, l0=dx,
        domain_lo=lo, domain_hi=hi, rho=rho, g=g,
        velocity_scale=3.0 * amplitude * wave.omega,
        options=dict(length=length, depth=depth, amplitude=amplitude, mode=mode, dx=dx, g=g, rho=rho,
                     lattice=lattice),
        defaults=dict(dt=dt, t_end=10.0, output_every=0.02),
        info=dict(length=length, depth=depth, amplitude=amplitude, mode=mode, still_level=still,
                  period=wave.period, seed_dt=seed_dt,
                  potential_still=flat_potential_energy(n_fluid, length, dx, rho, g, lat)),
        lattice=lat,
    )
    span = (still - 2 * amplitude - 4 * dx, still + 2 * amplitude + 4 * dx)
    scene.gauges = (scene.gauge(0.5 * length, *span, reference=still),
                    scene.gauge(0.0, *span, reference=still))
    return scene
