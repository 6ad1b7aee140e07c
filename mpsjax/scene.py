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

from .kernels import HEX_SPACING, LATTICES, Lattice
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
        lattice: the start lattice (:class:`mpsjax.kernels.Lattice`, square by default):
            the reference values ``n0``, ``lambda`` ... are its lattice sums.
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
    lattice: Lattice = Lattice()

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
        columns = np.unique(np.round(fluid_x / self.l0, 6)) * self.l0
        norm = float(gauge_normalisation(columns, x, self.l0, column_spacing(self.lattice, self.l0)))
        if norm <= 0:
            raise ValueError(f"gauge at x={x} has no fluid column within reach")
        return Gauge(x=float(x), y_lo=float(y_lo), y_hi=float(y_hi), reference=float(reference),
                     quantity=quantity, normalisation=norm)


def gauge_normalisation(columns: np.ndarray, x, l0: float, spacing: float | None = None) -> np.ndarray:
    """``N_x = sum_c s W(x_c - x)`` over fluid column positions ``x_c`` (see :class:`Gauge`).

    ``s`` (default ``l0``) is the spacing of the columns, ``l0^2`` over the spacing of the
    particles along one: ``l0`` on the square lattice, half the row spacing ``a`` on the
    triangular one (columns ``a/2`` apart, each holding every other row)."""
    from .kernels import smoothing_kernel_1d

    x = np.asarray(x, float)
    s = l0 if spacing is None else spacing
    return np.sum(s * np.asarray(smoothing_kernel_1d(columns[None, :] - x.reshape(-1, 1), 1.2 * l0)), axis=1).reshape(x.shape)


def column_spacing(lat: Lattice, l0: float) -> float:
    """Distance between neighbouring particle columns of a tank-aligned lattice (m)."""
    return l0 if lat.kind == "square" else 0.5 * lat.basis(l0)[0, 0]


def tank_lattice(kind: str, width: float, l0: float) -> Lattice:
    """The start lattice of a tank ``width`` wide: square, or triangular with a whole number
    of columns (the nearest to ``width / (HEX_SPACING l0)``), stretched to fit."""
    if kind not in LATTICES:
        raise ValueError(f"invalid lattice: must be one of {LATTICES}, got {kind!r}")
    if kind == "square":
        return Lattice()
    columns = max(1, round(width / (HEX_SPACING * l0)))
    return Lattice("hex", stretch=width / (columns * HEX_SPACING * l0))


def row_spacing(lat: Lattice, l0: float) -> float:
    """Vertical distance between particle rows of the lattice (m)."""
    return float(lat.basis(l0)[1, 1])


def lattice_points(lat: Lattice, x0: float, x1: float, y0: float, y1: float, l0: float) -> np.ndarray:
    """Points of the tank-aligned lattice with centres in ``[x0, x1) x [y0, y1)``.

    Square: :func:`lattice` (cell centres from ``(x0, y0)``). Triangular: rows at
    ``y = (j + 1/2) h`` and ``x = (i + 1/4 + (j mod 2)/2) a`` (``a`` the row spacing, ``h``
    the row distance, ``j`` and ``i`` any integers): a wall at ``x = 0`` is a quarter and
    three quarters of ``a`` from the first particle of alternate rows, a floor at ``y = 0``
    half a row below the first; walls, floor and corners are the same lattice continued."""
    if lat.kind == "square":
        return lattice(x0, x1, y0, y1, l0)
    a, h = lat.basis(l0)[0, 0], row_spacing(lat, l0)
    rows = np.arange(math.floor(y0 / h) - 1, math.ceil(y1 / h) + 1)
    pts = []
    for j in rows:
        y = (j + 0.5) * h
        if not y0 <= y < y1:
            continue
        shift = 0.25 + 0.5 * (j % 2)
        i = np.arange(math.floor(x0 / a) - 1, math.ceil(x1 / a) + 1)
        x = (i + shift) * a
        x = x[(x >= x0) & (x < x1)]
        pts.append(np.stack([x, np.full_like(x, y)], axis=1))
    return np.concatenate(pts) if pts else np.zeros((0, 2))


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
    lattice: Lattice = Lattice(),
) -> tuple[np.ndarray, np.ndarray, tuple[float, float], tuple[float, float]]:
    """An open-topped tank ``[0, width] x [0, wall_height]`` around given fluid particles.

    The inner wall surfaces are at ``x = 0``, ``x = width`` and ``y = 0``; wall particle
    centres sit ``l0/2, 3 l0/2, ...`` behind them. The first ``wall_layers`` layers are
    wall particles (in the PPE), the next ``dummy_layers`` are dummies (in the PND
    only); together they must fill the largest radius (4 layers for 3.1 l0). On the
    triangular ``lattice`` (:func:`lattice_points`) the walls are the same lattice
    continued, a particle a wall one when it lies less than ``wall_layers l0`` behind the
    surface, and the fluid must be on that lattice too.

    Returns ``(position, kind, domain_lo, domain_hi)``.
    """
    layers = wall_layers + dummy_layers
    outer = layers * l0
    pts = lattice_points(lattice, -outer, width + outer, -outer, wall_height, l0)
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
