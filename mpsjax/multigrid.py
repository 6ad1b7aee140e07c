"""Aggregation multigrid preconditioner for the PPE on a background cell grid.

Jacobi-PCG needs ~sqrt(N) iterations (98 at 2.5k particles, 588 at 80k:
``benchmarks/results/profile.md``), so the solve costs ~N^1.5. This preconditioner is one
symmetric V-cycle of an aggregation multigrid whose coarse spaces are Cartesian grids:

* level 1: the particles are aggregated into square cells of side ``h = 2 l0``; the
  prolongation ``P`` is piecewise constant (``P_ic = 1`` for a PPE unknown ``i`` in cell
  ``c``, 0 for Dirichlet and dummy rows), and the coarse operator is the Galerkin product
  ``A_1 = P^T A P``. Because couplings reach at most the largest operator radius ``r``,
  ``A_1`` is a ``(2s+1)^2``-point stencil on the grid, ``s = ceil(r / h)`` (5x5 for
  ``r = 3.1 l0``). Where the domain is mostly empty (the dam break's tall tank: 28,832
  cells for 7,116 particles that can be unknowns) the level stores only its occupied cells,
  with a table of each stencil entry's row (:attr:`Hierarchy.active`);
* level ``l + 1``: 2x2 cells of level ``l`` aggregated, ``A_{l+1} = P_l^T A_l P_l`` (again a
  stencil, radius ``ceil(s/2)``), until at most ``COARSEST`` cells remain, where the
  system is solved exactly (dense Cholesky; empty cells get an identity row).

Each level smooths with damped Jacobi (``OMEGA = 0.9``; ``OTHER_OMEGA = 2/3`` for a particle-level
smoother that is not a Laplacian), the same number of sweeps before
and after the coarse correction, starting from zero, and scales the coarse correction by
``OVERCORRECTION = 1.6`` (over-correction by aggregation, Blaheta 1988: a piecewise-constant
coarse space under-corrects smooth errors). So the V-cycle is a fixed, symmetric,
positive-definite linear map (what CG requires) for any positive factor: the symmetrised
smoother is SPD and the scaled coarse term adds a positive semi-definite one, level by
level. With the factor 1 the cycle is a contraction in the energy norm (eigenvalues of
``M A`` in (0, 1]); over-correcting gives that up (1.62 at the top on the test problem of
``tests/test_multigrid.py``) to lift the bottom of the spectrum, which CG needs more. The solution does not depend on the preconditioner, only the iteration
count does; it is built from the operator's values with the gradient stopped (the adjoint
solve reuses it).

Unsmoothed aggregation as a CG preconditioner follows Notay & Vassilevski (2008) and
Braess (1995); the grid-aligned aggregates are our choice, so that every coarse level is a
structured stencil with static shapes.
"""

from __future__ import annotations

import dataclasses
import math

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, Float, Int

from .operators import materialised
from .pressure import PoissonOperator

OMEGA = 0.9
"""Damping of the Jacobi sweeps on every level whose operator is a PPE Laplacian
(:class:`mpsjax.pressure.PoissonOperator`) or its Galerkin product. A cycle is SPD when
each smoother converges, ``OMEGA lambda_max(D^-1 A) < 2`` (sufficient): those operators
have non-negative pair couplings and a diagonal of at least their sum (weakly
diagonally dominant M-matrices, and so are the sums over aggregates), so
``lambda_max(D^-1 A) <= 2`` and any ``OMEGA < 1`` will do."""
OTHER_OMEGA = 2.0 / 3.0
"""Damping of the particle level's sweeps with any other smoother: the projection's
``D M D^T`` (``EC``), whose couplings have either sign. Its ``lambda_max(D^-1 A)``: 1.89
on the standing wave and the dam break (1.26 at 2/3), 3.84 on the 0.1 l0-disordered tank
of ``tests/schemes/test_projection.py``, where the cycle measured SPD at 2/3 and not at 0.9
(smallest eigenvalue -3.5e-5), though ``EC`` would gain from it (every level at 0.9 /
1.6: standing wave 23.25 -> 21.99 CG iterations, solitary wave dx 0.01 m 15.83 -> 14.88)."""
OTHER_OVERCORRECTION = 1.4
"""Scale of every level's coarse correction with such a smoother."""
COARSEST = 256  # default: cells at most on the level solved exactly
OVERCORRECTION = 1.6
"""Scale of every level's coarse correction (with a Laplacian smoother; else
:data:`OTHER_OVERCORRECTION`). Tuned with :data:`OMEGA` (2026-12-24, CG iterations per
step over the first 100-200 steps, tolerance 1e-8; ``OMEGA`` / ``OVERCORRECTION`` 2/3 /
1.4, the settings from 2026-12-17 to 2026-12-24 -> 0.9 / 1.6): dam break dx 0.0035 m (6,930
particles) ``MPS`` 15.38 -> 11.84, default preset 18.19 -> 13.90; dx 0.0017 m (21,848)
``MPS`` 18.02 -> 13.85, default 20.68 -> 15.76; standing wave dx 0.01 m default 14.41 ->
11.71; solitary wave dx 0.01 m default 11.47 -> 10.12. Also measured on the dam break at
6,930 (``MPS`` / default): 0.8 / 1.4 13.73 / 16.28, 0.8 / 1.6 12.77 / 14.94, 0.9 / 1.4
12.97 / 15.42, 0.9 / 1.8 11.78 / 13.68, 0.95 / 1.6 11.72 / 13.64; 0.9 / 1.8 on the standing
wave 12.32. ``EC`` (the projection smoother at :data:`OTHER_OMEGA`): 1.6 on every level
made it worse (solitary wave 15.83 -> 17.80), so it keeps 1.4 (15.75; standing wave 23.25 ->
23.08, the coarse levels at 0.9). Before (2026-12-17, ``OMEGA`` 2/3), factor 1 -> 1.4, full
preset: dam break 2,464 particles 19.9 -> 16.1, 9,198 30.0 -> 20.1, 38,500 39.0 -> 23.6;
standing wave 5,920 17.0 -> 13.4; tank 12,184 18.8 -> 12.7; solitary-wave flume 16,992 14.4
-> 13.8. Any factor > 0 keeps the cycle SPD; the recursion compounds it (top eigenvalue of
``M A`` 2.9 at 1.8 on the 3-level test problem), so the two-grid bound of 2 does not apply."""
MAX_AGE = 16
"""Steps after which ``Model.step`` rebuilds the coarse levels (:class:`CoarseLevels`: 16
steps cost no CG iterations where measured). Until 2026-12-22 they were also rebuilt with
the neighbour list; without that, ``ab_step.py`` (12 rounds, 2026-12-23): dam break dx
0.0035 m ``MPS`` 1.03x / 1.03x (fastest / median), CG 17.70 -> 17.55; standing wave dx
0.01 m dt 1e-3 default preset 1.06x / 1.04x, CG 15.15 -> 15.45."""
ACTIVE_FRACTION = 0.3
"""Level 1 stores only its occupied cells when the particles that can be PPE unknowns are
at most this fraction of its cells (:attr:`Hierarchy.active`). Measured per step (dam
break, full preset, A/B in one process, each variant twice, 2026-12-17): 0.82-0.91x at
38,500 particles (0.25 of the cells), 0.89-0.97x at 9,198 (0.25), 1.05-1.08x at 2,464
(0.33, where building the occupied-cell table costs more than it saves); the standing wave
(1.6) and the solitary flume (1.04) have fewer cells than particles."""


CELLS_PER_PARTICLE = 0.35
"""Rows of the occupied-cell level 1 per particle that can be a PPE unknown
(:attr:`Hierarchy.active`). The unknowns are interior particles (full PND), about 4 to a
cell of 2 l0 on a lattice. Measured (dam break, default preset, to 2 s, impact and
splash included, 2026-12-24): at most 0.260 occupied cells per non-dummy particle at dx
0.005 m (749 of 2,884) and at 0.0035 m (1,354 of 5,200), at least 2.97 unknowns per
occupied cell; 0.35 leaves 35 % over that. Every V-cycle sweeps all the rows, so fewer
rows are faster: 0.5 -> 0.35 (2,600 -> 1,820 rows at 0.0035 m) ran the dam break
``MPS`` step 1.06x / 1.03x faster (``ab_step.py``, same positions to the bit). Until
2026-12-23 a row per particle was stored, 4x the cells in use."""


@dataclasses.dataclass(frozen=True)
class _Level:
    """A structured level: grid shape (cells per axis) and stencil radius (in cells)."""

    shape: tuple[int, int]
    radius: int

    @property
    def cells(self) -> int:
        return self.shape[0] * self.shape[1]

    @property
    def width(self) -> int:
        return 2 * self.radius + 1


def _offsets(radius: int) -> np.ndarray:
    r = np.arange(-radius, radius + 1)
    return np.stack(np.meshgrid(r, r, indexing="ij"), -1).reshape(-1, 2)  # (width^2, 2), row-major


class Hierarchy(eqx.Module):
    """Static description of the grids (hashable, no arrays traced)."""

    origin: tuple[float, float] = eqx.field(static=True)
    spacing: float = eqx.field(static=True)
    levels: tuple[_Level, ...] = eqx.field(static=True)
    sweeps: int = eqx.field(static=True)
    active: int | None = eqx.field(static=True, default=None)
    """Rows of the level-1 stencil when only the occupied cells are stored (None: the
    whole grid): :data:`CELLS_PER_PARTICLE` times the particles that can be unknowns. A
    level with more occupied cells leaves the unknowns of the cells past its rows out of
    the coarse levels (still an SPD cycle; only CG's iteration count can suffer)."""

    @classmethod
    def build(cls, domain_lo, domain_hi, l0: float, radius: float, sweeps: int = 1,
              coarsest: int = COARSEST, particles: int | None = None) -> "Hierarchy":
        """Grids over ``[domain_lo, domain_hi]`` for spacing ``l0`` and couplings that reach
        ``radius``; coarsen until at most ``coarsest`` cells remain; ``sweeps`` >= 1 smoothing
        sweeps before and after each coarse correction. With ``particles`` (the PPE rows
        that can be unknowns) and fewer than ``ACTIVE_FRACTION`` of the level-1 cells, level
        1 stores only its occupied cells (at most ``particles``, which must bound the
        unknowns: ``Model`` passes the non-dummy count)."""
        if sweeps < 1:
            raise ValueError(f"sweeps must be >= 1, got {sweeps}")
        h = 2.0 * l0
        shape = tuple(int(math.ceil((hi - lo) / h)) + 1 for lo, hi in zip(domain_lo, domain_hi))
        levels = [_Level(shape, int(math.ceil(radius / h)))]
        while levels[-1].cells > coarsest:
            last = levels[-1]
            levels.append(_Level(tuple((g + 1) // 2 for g in last.shape), max(1, (last.radius + 1) // 2)))
        active = None
        if particles is not None and len(levels) > 1 and particles <= ACTIVE_FRACTION * levels[0].cells:
            active = int(math.ceil(CELLS_PER_PARTICLE * particles))
        return cls(origin=tuple(float(v) for v in domain_lo), spacing=h, levels=tuple(levels), sweeps=sweeps,
                   active=active)

    def cell_of(self, position: Float[Array, "n 2"]) -> Int[Array, " n"]:
        """Flat level-1 cell index of each position (clamped into the grid)."""
        gx, gy = self.levels[0].shape
        ij = jnp.floor((position - jnp.asarray(self.origin, position.dtype)) / self.spacing).astype(jnp.int32)
        ix = jnp.clip(ij[:, 0], 0, gx - 1)
        iy = jnp.clip(ij[:, 1], 0, gy - 1)
        return ix * gy + iy


def _stencil_targets(level: _Level, cells):
    """For the flat cells ``cells`` of ``level``: their grid coordinates (cells, 1, 2), the
    coordinates of every stencil entry's target cell (cells, w^2, 2), and whether it lies in
    the grid. numpy for a static cell list (constants of the trace), jnp for a traced one."""
    xp = np if isinstance(cells, np.ndarray) else jnp
    gy = level.shape[1]
    cell = xp.stack([cells // gy, cells % gy], -1)[:, None, :]
    target = cell + _offsets(level.radius)[None]
    inside = xp.all((target >= 0) & (target < np.asarray(level.shape)), -1)
    return cell, target, inside


def _coarsening_map(fine: _Level, coarse: _Level, cells):
    """For every (fine cell in ``cells``, flat indices, stencil entry): the segment (coarse
    cell, coarse entry) it adds to in the Galerkin product, and whether the entry's target
    cell lies in the grid."""
    cell, target, inside = _stencil_targets(fine, cells)
    big = cell // 2
    offset = target // 2 - big  # in [-radius', radius']
    r = coarse.radius
    entry = (offset[..., 0] + r) * coarse.width + (offset[..., 1] + r)
    segment = (big[..., 0] * coarse.shape[1] + big[..., 1]) * coarse.width**2 + entry
    return segment.ravel(), inside.ravel()


def _parent(fine: _Level, coarse: _Level, cells) -> Array:
    """Flat index of the coarse cell holding each fine cell of ``cells`` (2x2 aggregation)."""
    gy = fine.shape[1]
    return (cells // gy // 2) * coarse.shape[1] + (cells % gy) // 2


def _stencil_matvec(level: _Level, stencil: Float[Array, "c w2"], x: Float[Array, " c"]) -> Float[Array, " c"]:
    gx, gy = level.shape
    s = level.radius
    padded = jnp.pad(x.reshape(gx, gy), s)
    out = jnp.zeros((gx, gy), x.dtype)
    for k, (ox, oy) in enumerate(_offsets(s)):
        out = out + stencil[:, k].reshape(gx, gy) * padded[s + ox:s + ox + gx, s + oy:s + oy + gy]
    return out.ravel()


def _active_matvec(stencil: Float[Array, "a w2"], neighbours: Int[Array, "a w2"], x: Float[Array, " a"]) -> Float[Array, " a"]:
    """Stencil product on the occupied cells; ``neighbours`` points at ``a`` (a zero) for
    stencil entries on unoccupied cells."""
    return jnp.sum(stencil * materialised(jnp.append(x, 0.0))[neighbours], axis=1)


class CoarseLevels(eqx.Module):
    """The coarse part of the V-cycle: the aggregates and the Galerkin levels of one PPE
    operator, built at one step (:meth:`build`) and kept while the particles stay near
    where they were (:data:`MAX_AGE`, ``Model.step``).

    Any fixed coarse levels give an SPD cycle (each ``P^T A P`` is SPD, the smoother
    comes from the current operator), so CG's solution does not depend on their age, only
    its iteration count does. Measured (2026-12-22, first 200-300 steps, CG tolerance 1e-8,
    levels rebuilt every step / kept 4 steps / kept 16 steps): standing wave dx 0.01 m,
    default preset 14.52 / 14.52 / 14.53 iterations; ``EC`` 22.9 / 22.8 / 22.5; dam break
    dx 0.005 m 17.44 / 17.46 / 17.53. Kept for all 275 steps from the start of the standing
    wave: 18.9 against 15.1, so they do age.
    """

    row: Int[Array, " n"]  # level-1 row of each particle: its cell, or its cell's slot among the occupied
    prolongation: Float[Array, " n"]  # 1 on the PPE unknowns of the build, 0 elsewhere
    stencils: tuple  # per structured level except the coarsest: (rows, width^2)
    inverse_diagonals: tuple  # damped Jacobi smoother of each stencil level, OMEGA / diag
    coarse_cholesky: Float[Array, "c c"]
    active_cells: Int[Array, " a"] | None  # flat cell of each occupied-cell row (hierarchy.active)
    active_neighbours: Int[Array, "a w2"] | None  # row of each stencil entry's cell (a: unoccupied)
    built_step: Int[Array, ""]  # the step they were built at

    @classmethod
    def build(cls, hierarchy: Hierarchy, operator, position: Float[Array, "n 2"], step=0) -> "CoarseLevels":
        """The levels of ``operator`` (a :class:`mpsjax.pressure.PoissonOperator`, whose pair
        coefficients give the Galerkin products) at ``position``, built at ``step``."""
        operator = jax.lax.stop_gradient(operator)
        position = jax.lax.stop_gradient(position)
        first = hierarchy.levels[0]
        cell = hierarchy.cell_of(position)
        coarsened = operator.unknown
        row, rows, active_cells, active_neighbours = cell, first.cells, None, None
        if hierarchy.active is not None:
            # rows: the first `rows` occupied cells in flat order (empty rows past the last:
            # inert); the unknowns of occupied cells past them are left out of the coarse
            # levels (their prolongation is 0: the cycle stays SPD, CG converges, slower)
            rows = hierarchy.active
            occupied = jnp.zeros(first.cells, bool).at[cell].max(operator.unknown)
            slot = jnp.cumsum(occupied) - 1
            stored = occupied & (slot < rows)
            active_cells = jnp.nonzero(occupied, size=rows, fill_value=first.cells)[0]
            coarsened = operator.unknown & stored[cell]
            row = jnp.where(coarsened, slot[cell], 0)
            _, target, inside = _stencil_targets(first, active_cells)
            flat = jnp.where(inside, target[..., 0] * first.shape[1] + target[..., 1], 0)
            active_neighbours = jnp.where(inside & stored[flat], slot[flat], rows)
        weight = coarsened.astype(operator.diagonal.dtype)
        # A_1 = P^T A P: off-diagonal -K_ij at (cell_i, cell_j - cell_i), diagonal at (cell_i, 0)
        gy = first.shape[1]
        cj = cell[operator.j]
        dx = jnp.clip(cj // gy - (cell // gy)[:, None], -first.radius, first.radius)
        dy = jnp.clip(cj % gy - (cell % gy)[:, None], -first.radius, first.radius)
        entry = (dx + first.radius) * first.width + (dy + first.radius)
        segment = row[:, None] * first.width**2 + entry
        # zero unless both ends are unknowns (pressure.assemble) and both are coarsened
        off = -operator.coupling
        if hierarchy.active is not None:
            off = off * (weight[:, None] * weight[operator.j])
        centre = first.radius * first.width + first.radius
        values = jnp.concatenate([off.ravel(), weight * operator.diagonal])
        segments = jnp.concatenate([segment.ravel(), row * first.width**2 + centre])
        stencil = jax.ops.segment_sum(values, segments, num_segments=rows * first.width**2)
        stencils = [stencil.reshape(rows, first.width**2)]
        for index, (fine, coarse) in enumerate(zip(hierarchy.levels[:-1], hierarchy.levels[1:])):
            cells = active_cells if index == 0 and active_cells is not None else np.arange(fine.cells)
            seg, inside = _coarsening_map(fine, coarse, cells)
            flat = jnp.where(inside, stencils[-1].ravel(), 0.0)
            stencils.append(jax.ops.segment_sum(flat, seg, num_segments=coarse.cells * coarse.width**2)
                            .reshape(coarse.cells, coarse.width**2))
        coarse_cholesky = _dense_cholesky(hierarchy.levels[-1], stencils[-1])
        inverse_diagonals = []
        for level, st in zip(hierarchy.levels[:-1], stencils[:-1]):
            centre = st[:, level.radius * level.width + level.radius]
            inverse_diagonals.append(jnp.where(centre > 0, OMEGA / jnp.where(centre > 0, centre, 1.0), 0.0))
        return cls(row=row, prolongation=weight, stencils=tuple(stencils[:-1]),
                   inverse_diagonals=tuple(inverse_diagonals), coarse_cholesky=coarse_cholesky,
                   active_cells=active_cells, active_neighbours=active_neighbours,
                   built_step=jnp.asarray(step, jnp.int32))

    @classmethod
    def unbuilt(cls, hierarchy: Hierarchy, particles: int, dtype) -> "CoarseLevels":
        """Zeros of the levels' shapes, marked as too old to use: what a run starts from
        (the first step builds them)."""
        operator = PoissonOperator(j=jnp.zeros((particles, 1), jnp.int32), coupling=jnp.zeros((particles, 1), dtype),
                                   diagonal=jnp.ones(particles, dtype), unknown=jnp.zeros(particles, bool))
        shapes = jax.eval_shape(lambda: cls.build(hierarchy, operator, jnp.zeros((particles, 2), dtype)))
        zeros = jax.tree_util.tree_map(lambda s: jnp.zeros(s.shape, s.dtype), shapes)
        return eqx.tree_at(lambda c: c.built_step, zeros, jnp.asarray(-MAX_AGE, jnp.int32))


class Multigrid(eqx.Module):
    """The V-cycle preconditioner ``z = M r`` for one PPE operator: :class:`CoarseLevels`
    (built now or kept from an earlier step) and the particle level's smoother."""

    hierarchy: Hierarchy
    operator: object  # the particle level's smoothing operator (pressure.PoissonOperator by default)
    inverse_diagonal: Float[Array, " n"]  # its damped Jacobi smoother, omega / diag
    prolongation: Float[Array, " n"]  # 1 on PPE unknowns (of both the levels' build and now), 0 elsewhere
    coarse: CoarseLevels
    overcorrection: float = eqx.field(static=True)  # of every level's coarse correction (set by build)

    @classmethod
    def build(cls, hierarchy: Hierarchy, operator, position: Float[Array, "n 2"], smoother=None,
              coarse: CoarseLevels | None = None) -> "Multigrid":
        """The V-cycle for ``operator`` (a :class:`mpsjax.pressure.PoissonOperator`, whose
        pair coefficients give the Galerkin coarse levels) at ``position``; with ``coarse``,
        those levels instead (built at an earlier step), restricted to today's unknowns.

        ``smoother``: the operator the particle level smooths with (default ``operator``),
        an SPD operator module with a ``diagonal``, on the same unknowns. The projection
        (``EC``) solves ``D M D^T``, whose pairs reach two hops and have no coefficient
        table, so its coarse levels come from the compact Laplacian ``L``, while smoothing
        with ``D M D^T`` itself makes the cycle fit the system CG solves: CG iterations
        66.7 -> 25.3 on the standing wave (dx 0.01 m, first 50 steps). The smoother stays
        a contraction: ``lambda_max(D^-1 A)`` 1.89 by power iteration there and on the dam
        break (:data:`OTHER_OMEGA` times it 1.26 < 2), so the cycle stays SPD.
        """
        smoother = jax.lax.stop_gradient(operator if smoother is None else smoother)
        if coarse is None:
            coarse = CoarseLevels.build(hierarchy, operator, position)
        prolongation = coarse.prolongation * jax.lax.stop_gradient(operator.unknown)
        laplacian = isinstance(smoother, PoissonOperator)
        omega, overcorrection = (OMEGA, OVERCORRECTION) if laplacian else (OTHER_OMEGA, OTHER_OVERCORRECTION)
        return cls(hierarchy=hierarchy, operator=smoother, inverse_diagonal=omega / smoother.diagonal,
                   prolongation=prolongation, coarse=coarse, overcorrection=overcorrection)

    def __call__(self, r: Float[Array, " n"]) -> Float[Array, " n"]:
        h, row = self.hierarchy, self.coarse.row
        rows = h.active if h.active is not None else h.levels[0].cells

        def restrict(v):
            return jax.ops.segment_sum(self.prolongation * v, row, num_segments=rows)

        def prolong(e):  # e materialised: else XLA recomputes the coarse cycle's last product per particle
            return self.prolongation * materialised(e)[row]

        return _vcycle(self.operator, self.inverse_diagonal, restrict, prolong, r, h.sweeps,
                       lambda rc: self._coarse(0, rc), self.overcorrection)

    def _coarse(self, index: int, r: Float[Array, " c"]) -> Float[Array, " c"]:
        levels, c = self.hierarchy.levels, self.coarse
        if index == len(levels) - 1:
            return jax.scipy.linalg.cho_solve((c.coarse_cholesky, True), r)
        level, stencil = levels[index], c.stencils[index]
        active = index == 0 and c.active_cells is not None
        if active:
            # empty rows (past the last occupied): zero residual, and no particle or stencil entry reads them
            parent = _parent(level, levels[1], c.active_cells)
            matvec = lambda x: _active_matvec(stencil, c.active_neighbours, x)  # noqa: E731
        else:
            parent = _parent(level, levels[index + 1], np.arange(level.cells))
            matvec = lambda x: _stencil_matvec(level, stencil, x)  # noqa: E731

        def restrict(v):
            return jax.ops.segment_sum(v, parent, num_segments=levels[index + 1].cells)

        def prolong(e):  # materialised, as above: the step 1.05-1.10x on the dam break (2026-12-24)
            return materialised(e)[parent]

        return _vcycle(matvec, c.inverse_diagonals[index], restrict, prolong, r, self.hierarchy.sweeps,
                       lambda rc: self._coarse(index + 1, rc), self.overcorrection)


def _vcycle(matvec, inverse_diagonal, restrict, prolong, r, sweeps, coarse_solve, overcorrection):
    """``sweeps`` damped-Jacobi sweeps from zero, the over-corrected coarse correction,
    ``sweeps`` sweeps. The first sweep from zero needs no product (``A 0 = 0``): skipping
    it saved 3 % of the step at 2,464 and 8 % at 9,198 particles (dam break, full preset,
    A/B in one process, same iterations and pressure to the bit)."""
    x = inverse_diagonal * r  # inverse_diagonal: omega / diag, the damping folded in
    for _ in range(sweeps - 1):
        x = x + inverse_diagonal * (r - matvec(x))
    x = x + overcorrection * prolong(coarse_solve(restrict(r - matvec(x))))
    for _ in range(sweeps):
        x = x + inverse_diagonal * (r - matvec(x))
    return x


def _dense_cholesky(level: _Level, stencil: Float[Array, "c w2"]) -> Float[Array, "c c"]:
    gy = level.shape[1]
    _, target, inside = _stencil_targets(level, np.arange(level.cells))
    cell_index, entry_index = np.nonzero(inside)
    cols = target[cell_index, entry_index, 0] * gy + target[cell_index, entry_index, 1]
    dense = jnp.zeros((level.cells, level.cells), stencil.dtype).at[cell_index, cols].add(
        stencil[cell_index, entry_index])
    empty = jnp.diagonal(dense) <= 0
    dense = dense + jnp.diag(jnp.where(empty, 1.0, 0.0).astype(stencil.dtype))
    return jnp.linalg.cholesky(dense)
