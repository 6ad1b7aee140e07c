"""Solitary wave made by a Goring piston in a flume (the seed's second benchmark;
docs/benchmarks.md section 2)."""

from __future__ import annotations


import numpy as np

from ..motion import GoringPiston
from ..operators import FLUID, MOVING_WALL, WALL
from ..scene import Scene, check_rows, lattice, tank
from ..theory.solitary import GoringPaddle


SEED_DT = 2.5e-4
"""The seed study's time step at dx = 0.005 m (s); ``info["seed_dt"]`` scales it with dx
(capped at 1e-3 s) for ``mpsjax run --seed-settings``. The default step, ``0.1 dx`` capped at
1e-3 s, is twice it: the Courant number stays below 0.04 at dx 0.005 m (measured to 4 s, default
preset, 2026-12-22)."""

PRECISION = dict(dtype="float32", cg_tol=1e-6)
"""The scene's default precision and CG tolerance (``Config.dtype``, ``Config.cg_tol``; the
solver's own defaults are float64 and 1e-8, which ``mpsjax run --seed-settings`` restores and
``mpsjax calibrate`` keeps). At the seed's dx 0.005 m (50,720 particles) the step is bound by
memory traffic over the neighbour slots: float32 with CG to 1e-6 ran 1.64x faster than float64
to 1e-8 (``benchmarks/ab_step.py``, one process, 2026-12-24), and the seed's run to 9 m took
2,289 s with a crest inside or at the edge of two float64 runs' spread (docs/benchmarks.md,
``solitary_wave.py``)."""

MIN_ROWS = 5
"""Particle rows the still depth must hold. A solitary wave is a shallow-water wave (its
horizontal velocity is nearly uniform over the depth, Boussinesq), so fewer rows than
the standing wave's suffice; 5 (dx 0.02 m at h = 0.1 m) is the coarsest the tests run."""


def solitary_wave(height_ratio: float = 0.3, depth: float = 0.1, length: float = 12.0, dx: float = 0.005,
                  gauge_spacing: float = 1.0, g: float = 9.81, rho: float = 1000.0) -> Scene:
    """Still water of ``depth`` h in a flume of ``length``; the left wall is a piston
    that makes a solitary wave of height ``H = height_ratio h`` (Goring 1978).

    * The piston (2 moving-wall layers in the PPE, 2 dummy layers behind) starts with
      its face at ``x = 0`` and moves by the stroke ``S = 2H/(kappa h)`` (0.127 m for
      H/h = 0.3) in ``T_p = (2/(kappa c))(3.8 + H/h)``; the bed and the far wall are
      fixed.
    * Gauges every ``gauge_spacing`` m from the piston's rest face (``probes/height_x...``:
      the surface height above the bed, every step) up to ``length - 0.5`` m.
    * ``length``: the default 12 m keeps the reflection from the far wall out of the 9 m
      record: the crest reaches 9 m at about ``T_p/2 + 9/c`` and its reflection is back
      at 9 m ``2 (12 - 9)/c = 5.3 s`` later (c = 1.13 m/s), while the wave (``|eta| > 1 %``
      of H within ``3/kappa = 0.63 m`` of the crest) passes a gauge in about 1.1 s.
    * ``t_end`` (default): the crest passes the last gauge plus ``3/kappa`` behind it.
    * Resolution: ``depth >= MIN_ROWS dx`` and ``H >= dx``; else ``ValueError`` naming
      the field.
    """
    if dx <= 0:
        raise ValueError(f"invalid dx: must be > 0, got {dx}")
    if not 0 < height_ratio < 0.78:
        raise ValueError(f"invalid height_ratio: must be in (0, 0.78) (breaking limit), got {height_ratio}")
    if length < gauge_spacing + 0.5:
        raise ValueError(f"invalid length: needs room for a gauge at {gauge_spacing} m, 0.5 m from the far wall, "
                         f"got {length}")
    H = height_ratio * depth
    check_rows(depth, dx, MIN_ROWS)
    if H < dx * (1 - 1e-9):
        raise ValueError(f"invalid dx: the wave height H = height_ratio * depth = {H:g} m is below the particle "
                         f"spacing {dx} m; the crest must rise at least one row above still water")
    paddle = GoringPaddle(height=H, depth=depth, g=g)
    fluid = lattice(0.0, length, 0.0, depth, dx)
    top = depth + 2 * H + 4 * dx
    position, kind, lo, hi = tank(length, top, dx, fluid, headroom=top)
    x, y = position[:, 0], position[:, 1]
    moving = (x < 0) & (y > 0) & (kind != FLUID)
    kind = np.where(moving & (kind == WALL), MOVING_WALL, kind).astype(np.int32)
    lo = (lo[0], lo[1])
    c = paddle.celerity
    xs = np.arange(gauge_spacing, length - 0.5 + 1e-9, gauge_spacing)
    t_end = paddle.passed_time(float(xs[-1]))
    scene = Scene(
        name="solitary-wave", position=position, velocity=0 * position, kind=kind, l0=dx,
        domain_lo=lo, domain_hi=hi, rho=rho, g=g, motion=GoringPiston(paddle), moving=moving,
        velocity_scale=1.5 * paddle.max_velocity,
        options=dict(height_ratio=height_ratio, depth=depth, length=length, dx=dx, gauge_spacing=gauge_spacing,
                     g=g, rho=rho),
        defaults=dict(dt=min(1e-3, 0.1 * dx), t_end=round(t_end, 3), output_every=0.05, **PRECISION),
        info=dict(depth=depth, height=H, height_ratio=height_ratio, length=length, celerity=c,
                  seed_dt=min(SEED_DT * dx / 0.005, 1e-3),
                  kappa=paddle.kappa, stroke=paddle.stroke, paddle_duration=paddle.duration,
                  gauges=xs.tolist()),
    )
    span = (depth - 4 * dx, depth + 2 * H + 4 * dx)
    scene.gauges = tuple(scene.gauge(float(xg), *span, reference=0.0, quantity="height") for xg in xs)
    return scene
