"""Standing wave in a closed tank (HMPS test; docs/benchmarks.md section 1)."""

from __future__ import annotations

import math

import numpy as np

from ..operators import FLUID
from ..scene import Scene, check_rows, tank
from ..theory.standing_wave import StandingWave


SEED_DT = 2.5e-4
"""The default time step at dx = 0.01 m (s), scaled with dx and capped at 1e-3 s: the seed
study's. 4x it keeps the default preset's 3-period error (rms_error_3T 0.154 against 0.144
at dx 0.01 m) in a third of the wall time, but at dx 0.02 m over 10 s it keeps 0.003 of the
wave energy, makes ``MPS-HS`` fail (a particle leaves at 1.24 s) and the presets without GC
worse (docs/benchmarks.md, "solver_settings.py"); so the default stays, and ``--dt`` is the
faster choice for the default preset at dx <= 0.01 m only: there 4x makes ``MPS-HS`` worse
(rms_error_3T 0.58 -> 0.91) and 8x stops four presets on a CFL violation (2026-12-22). It is
also ``info["seed_dt"]``, the step of ``mpsjax run --seed-settings``."""

MIN_ROWS = 10
"""Particle rows the depth must hold. The wall's and the free surface's kernel supports
(re_lap = 3.1 l0 each) must leave interior rows with a full particle number density;
10 rows (dx 0.05 m at d = 0.5 m) is also the coarsest resolution the tests run."""


def flat_potential_energy(n_fluid: int, width: float, dx: float, rho: float, g: float) -> float:
    """E_p (J/m) of the same ``n_fluid`` particles stacked flat on the square lattice.

    Rows of ``width/dx`` particles at ``y = (j + 1/2) dx``, the remainder in a top row.
    Used for the wave energy ``E_w = E_k + E_p - E_p,still`` (docs/benchmarks.md section 1.5).
    """
    cols = int(round(width / dx))
    full, rest = divmod(n_fluid, cols)
    y = (np.arange(full) + 0.5) * dx
    return float(rho * dx**2 * g * (cols * y.sum() + rest * (full + 0.5) * dx))


def standing_wave(length: float = 1.0, depth: float = 0.5, amplitude: float = 0.05, mode: int = 2,
                  dx: float = 0.01, g: float = 9.81, rho: float = 1000.0) -> Scene:
    """Fluid at rest with surface ``d + a cos(k x)``, ``k = m pi / L``, in a tank of length L.

    Each lattice column ``x_i`` holds ``round(h(x_i)/dx)`` particles (volume-conserving).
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
    rows = np.rint(heights / dx).astype(int)
    fluid = np.concatenate([np.stack([np.full(r, xi), (np.arange(r) + 0.5) * dx], 1) for xi, r in zip(x, rows)])
    top = depth + amplitude
    position, kind, lo, hi = tank(length, top + 6 * dx, dx, fluid, headroom=top)
    n_fluid = int(np.sum(kind == FLUID))
    still = n_fluid * dx**2 / length
    seed_dt = min(SEED_DT * dx / 0.01, 1e-3)
    scene = Scene(
        name="standing-wave", position=position, velocity=0 * position, kind=kind, l0=dx,
        domain_lo=lo, domain_hi=hi, rho=rho, g=g,
        velocity_scale=3.0 * amplitude * wave.omega,
        options=dict(length=length, depth=depth, amplitude=amplitude, mode=mode, dx=dx, g=g, rho=rho),
        defaults=dict(dt=seed_dt, t_end=10.0, output_every=0.02),
        info=dict(length=length, depth=depth, amplitude=amplitude, mode=mode, still_level=still,
                  period=wave.period, seed_dt=seed_dt,
                  potential_still=flat_potential_energy(n_fluid, length, dx, rho, g)),
    )
    span = (still - 2 * amplitude - 4 * dx, still + 2 * amplitude + 4 * dx)
    scene.gauges = (scene.gauge(0.5 * length, *span, reference=still),
                    scene.gauge(0.0, *span, reference=still))
    return scene
