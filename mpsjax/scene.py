"""Scene: a plain host-side description of one simulation set-up.

A scene holds particle positions, velocities and kinds, the fluid properties, the
domain the particles must stay in, and the probes to record. Scenes are built with
numpy on the host (``mpsjax.scenes`` ships the standard ones; :func:`tank` and
:func:`Scene.from_particles` make custom ones in a few lines).
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any

import numpy as np

from .operators import DUMMY, FLUID, KIND_CODES, MOVING_WALL, WALL


@dataclasses.dataclass(frozen=True)
class Gauge:
    """A free-surface gauge at ``x``, searching the surface in ``[y_lo, y_hi]``.

    The surface is where the smoothed fluid indicator
    ``c(y) = sum_i l0^2 W(x_i - x) W(y_i - y) / N_x`` crosses 1/2 (``W`` the normalised
    1-D Wendland kernel of :func:`mpsjax.kernels.smoothing_kernel_1d`, ``h = 1.2 l0``,
    ``N_x = sum_columns l0 W(x_c - x)`` so that walls next to the gauge do not bias it).
    On a lattice the crossing sits exactly ``l0/2`` above the top particle centre, i.e.
    at the continuum surface; a lone droplet reaches at most ``c = 0.39`` and is ignored.

    ``reference`` is subtracted: the still level gives an elevation (HDF5
    ``probes/elevation_x...``), the bottom a height (``probes/height_x...``).
    """

    x: float
    y_lo: float
    y_hi: float
    reference: float = 0.0
    quantity: str = "elevation"  # or "height"
    normalisation: float = 1.0

    @property
    def name(self) -> str:
        return f"{self.quantity}_x{self.x:.3f}"


@dataclasses.dataclass(frozen=True)
class PressureProbe:
    """A pressure probe: Shepard average (Wendland weights, radius 2 l0) of fluid and
    wall pressures around ``(x, y)``."""

    x: float
    y: float

    @property
    def name(self) -> str:
        return f"pressure_x{self.x:.3f}_y{self.y:.3f}"


@dataclasses.dataclass
class Scene:
    """Everything a run needs besides the :class:`~mpsjax.Config`.

    Attributes:
        name: scene name (recorded in HDF5).
        position: ``(n, 2)`` particle centres (m).
        velocity: ``(n, 2)`` initial velocities (m/s).
        kind: ``(n,)`` particle kinds (``fluid=0, wall=1, dummy=2``).
        l0: initial particle spacing (m).
        domain_lo, domain_hi: the box particles must stay in (m).
        rho: density (kg/m^3).
        g: gravity magnitude (m/s^2), acting along ``-y``; 0 switches it off.
        gauges, pressure_probes: what to record every step.
        velocity_scale: the largest speed the flow is expected to reach (m/s); the
            configuration is rejected if ``dt`` would break the CFL limit at this speed.
        options: the builder's arguments (to rebuild the scene on resume).
        defaults: configuration values this scene recommends (``dt``, ``t_end`` ...).
        info: scene-specific constants for reports (e.g. still depth).
        motion: a prescribed rigid motion (:mod:`mpsjax.motion`) of the particles
            flagged in ``moving``, or ``None`` (no moving walls).
        moving: ``(n,)`` bool, the particles that follow ``motion`` (moving walls and
            the dummies behind them); ``None`` without a motion.
    """

    name: str
    position: np.ndarray
    velocity: np.ndarray
    kind: np.ndarray
    l0: float
    domain_lo: tuple[float, float]
    domain_hi: tuple[float, float]
    rho: float = 1000.0
    g: float = 9.81
    gauges: tuple[Gauge, ...] = ()
    pressure_probes: tuple[PressureProbe, ...] = ()
    velocity_scale: float = 1.0
    options: dict[str, Any] = dataclasses.field(default_factory=dict)
    defaults: dict[str, Any] = dataclasses.field(default_factory=dict)
    info: dict[str, Any] = dataclasses.field(default_factory=dict)
    motion: Any = None
    moving: np.ndarray | None = None

    def __post_init__(self):
        self.position = np.asarray(self.position, float)
        self.velocity = np.asarray(self.velocity, float)
        self.kind = np.asarray(self.kind, np.int32)
        n = self.position.shape[0]
        if self.position.shape != (n, 2) or self.velocity.shape != (n, 2) or self.kind.shape != (n,):
            raise ValueError("scene arrays must be position (n,2), velocity (n,2), kind (n,)")
        if not (self.l0 > 0 and math.isfinite(self.l0)):
            raise ValueError(f"invalid dx: the particle spacing must be > 0, got {self.l0}")
        if not np.any(self.kind == FLUID):
            raise ValueError("scene has no fluid particles")
        unknown = set(np.unique(self.kind)) - set(KIND_CODES.values())
        if unknown:
            raise ValueError(f"unknown particle kinds {sorted(unknown)}")
        has_moving_walls = bool(np.any(self.kind == MOVING_WALL))
        if self.motion is None:
            if has_moving_walls or self.moving is not None:
                raise ValueError("scene has moving-wall particles (or a 'moving' mask) but no motion")
        else:
            self.moving = np.asarray(self.moving, bool)
            if self.moving.shape != (n,) or not np.any(self.moving & (self.kind == MOVING_WALL)):
                raise ValueError("a scene with a motion needs moving (n,) flagging its moving_wall particles")
            if np.any(self.moving & (self.kind == FLUID)):
                raise ValueError("moving flags fluid particles: only walls and dummies follow a motion")
        lo, hi = np.asarray(self.domain_lo), np.asarray(self.domain_hi)
        if np.any(self.position < lo) or np.any(self.position > hi):
            raise ValueError("particles start outside the scene domain")

    @classmethod
    def from_particles(
        cls,
        fluid,
        l0: float,
        velocity=None,
        wall=None,
        dummy=None,
        g: float = 9.81,
        rho: float = 1000.0,
        room: float | None = None,
        velocity_scale: float | None = None,
        name: str = "custom",
        pressure_probes: tuple[PressureProbe, ...] = (),
        **defaults: Any,
    ) -> "Scene":
        """A custom scene from particle positions, in one call.

        Args:
            fluid: ``(n_f, 2)`` fluid particle centres (m), e.g. from :func:`lattice`.
            l0: the particle spacing (m).
            velocity: ``(n_f, 2)`` initial fluid velocities (default at rest); walls and
                dummies start at rest.
            wall, dummy: ``(n_w, 2)`` and ``(n_d, 2)`` wall and dummy particle centres;
                ``None`` for none (e.g. the rotating patch). :func:`tank` makes both.
            g: gravity along ``-y`` (0 switches it off). rho: density.
            room: margin (m) added around the particles' bounding box to make the
                domain (default: half the largest extent of the box). A particle that
                leaves the domain stops the run.
            velocity_scale: largest expected speed (m/s) for the up-front CFL check;
                default ``max(max|u0|, sqrt(2 g h))``, ``h`` the height of the box (the
                free-fall speed over it).
            defaults: configuration values the scene recommends (``dt``, ``t_end`` ...).
        """
        fluid = np.asarray(fluid, float).reshape(-1, 2)
        parts = [fluid] + [np.asarray(a, float).reshape(-1, 2) for a in (wall, dummy) if a is not None]
        kinds = [np.full(len(fluid), FLUID)]
        if wall is not None:
            kinds.append(np.full(len(parts[1]), WALL))
        if dummy is not None:
            kinds.append(np.full(len(parts[-1]), DUMMY))
        position = np.concatenate(parts)
        kind = np.concatenate(kinds).astype(np.int32)
        u = np.zeros_like(position)
        if velocity is not None:
            u[: len(fluid)] = np.asarray(velocity, float).reshape(-1, 2)
        lo, hi = position.min(axis=0), position.max(axis=0)
        margin = 0.5 * float(np.max(hi - lo)) + l0 if room is None else float(room)
        if velocity_scale is None:
            velocity_scale = max(float(np.sqrt(np.max(np.sum(u**2, axis=1)))),
                                 math.sqrt(2.0 * abs(g) * float(hi[1] - lo[1])), 1e-6)
        return cls(name=name, position=position, velocity=u, kind=kind, l0=l0,
                   domain_lo=tuple(map(float, lo - margin)), domain_hi=tuple(map(float, hi + margin)), rho=rho, g=g,
                   pressure_probes=tuple(pressure_probes), velocity_scale=velocity_scale,
                   defaults=dict(defaults))

    @property
    def n(self) -> int:
        return int(self.position.shape[0])

    @property
    def n_fluid(self) -> int:
        return int(np.sum(self.kind == FLUID))

    @property
    def particle_mass(self) -> float:
        """Mass per unit width of one particle, ``rho l0^2`` (kg/m)."""
        return self.rho * self.l0**2

    def gauge(self, x: float, y_lo: float, y_hi: float, reference: float = 0.0,
              quantity: str = "elevation") -> Gauge:
        """A :class:`Gauge` at ``x`` normalised by the initial fluid columns."""
        fluid_x = self.position[self.kind == FLUID, 0]
        columns = np.unique(np.round(fluid_x / self.l0 * 2) / 2) * self.l0
        norm = float(gauge_normalisation(columns, x, self.l0))
        if norm <= 0:
            raise ValueError(f"gauge at x={x} has no fluid column within reach")
        return Gauge(x=float(x), y_lo=float(y_lo), y_hi=float(y_hi), reference=float(reference),
                     quantity=quantity, normalisation=norm)


def gauge_normalisation(columns: np.ndarray, x, l0: float) -> np.ndarray:
    """``N_x = sum_c l0 W(x_c - x)`` over fluid column positions ``x_c`` (see :class:`Gauge`)."""
    from .kernels import smoothing_kernel_1d

    x = np.asarray(x, float)
    return np.sum(l0 * np.asarray(smoothing_kernel_1d(columns[None, :] - x.reshape(-1, 1), 1.2 * l0)), axis=1).reshape(x.shape)


def lattice(x0: float, x1: float, y0: float, y1: float, l0: float) -> np.ndarray:
    """Cell centres of the square lattice of spacing ``l0`` filling ``[x0,x1]x[y0,y1]``."""
    nx = int(round((x1 - x0) / l0))
    ny = int(round((y1 - y0) / l0))
    x = x0 + (np.arange(nx) + 0.5) * l0
    y = y0 + (np.arange(ny) + 0.5) * l0
    xx, yy = np.meshgrid(x, y, indexing="ij")
    return np.stack([xx.ravel(), yy.ravel()], axis=1)


def tank(
    width: float,
    wall_height: float,
    l0: float,
    fluid: np.ndarray,
    wall_layers: int = 2,
    dummy_layers: int = 2,
    headroom: float | None = None,
) -> tuple[np.ndarray, np.ndarray, tuple[float, float], tuple[float, float]]:
    """An open-topped tank ``[0, width] x [0, wall_height]`` around given fluid particles.

    The inner wall surfaces are at ``x = 0``, ``x = width`` and ``y = 0``; wall particle
    centres sit ``l0/2, 3 l0/2, ...`` behind them. The first ``wall_layers`` layers are
    wall particles (in the PPE), the next ``dummy_layers`` are dummies (in the PND
    only); together they must fill the largest radius (4 layers for 3.1 l0).

    Returns ``(position, kind, domain_lo, domain_hi)``.
    """
    layers = wall_layers + dummy_layers
    outer = layers * l0
    pts = lattice(-outer, width + outer, -outer, wall_height, l0)
    x, y = pts[:, 0], pts[:, 1]
    inside = (x > 0) & (x < width) & (y > 0)
    pts = pts[~inside]
    x, y = pts[:, 0], pts[:, 1]
    depth_x = np.where(x < 0, -x, np.where(x > width, x - width, -1.0))
    depth_y = np.where(y < 0, -y, -1.0)
    layer = np.floor(np.maximum(depth_x, depth_y) / l0)
    wall_kind = np.where(layer < wall_layers, WALL, DUMMY)
    fluid = np.asarray(fluid, float).reshape(-1, 2)
    position = np.concatenate([fluid, pts])
    kind = np.concatenate([np.full(len(fluid), FLUID), wall_kind]).astype(np.int32)
    top = max(wall_height, float(fluid[:, 1].max()) + l0)
    room = headroom if headroom is not None else 0.5 * top
    return position, kind, (-outer, -outer), (width + outer, top + room)


def check_rows(depth: float, dx: float, rows: int) -> None:
    """``ValueError`` naming ``dx`` unless ``depth`` holds at least ``rows`` particle rows."""
    if depth < rows * dx * (1 - 1e-9):
        raise ValueError(f"invalid dx: the depth {depth} m holds {depth / dx:.3g} particle rows at dx = {dx} m, "
                         f"needs >= {rows} (dx <= {depth / rows:g} m)")
