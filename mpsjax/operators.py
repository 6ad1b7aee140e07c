"""MPS particle operators on a dense neighbour list.

Conventions (docs/numerics.md section 5.0): pair vectors are ``j minus i``,
``r_ij = r_j - r_i``, ``u_ij = u_j - u_i``, ``p_ij = p_j - p_i``; every sum runs over the
neighbour slots of particle ``i`` that are real (not padding), not ``i`` itself and
closer than the operator's radius. ``d = 2`` throughout.

All masking happens here, *before* any division ("double where"): a padded slot or a
coincident pair gets a safe distance, and its contribution is zeroed afterwards, so
gradients through these operators stay finite.
"""

from __future__ import annotations

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, Bool, Float, Int

from . import kernels

DIM = 2

# particle kinds (HDF5 attribute ``kinds``)
FLUID, WALL, DUMMY, MOVING_WALL = 0, 1, 2, 3
KIND_CODES = {"fluid": FLUID, "wall": WALL, "dummy": DUMMY, "moving_wall": MOVING_WALL}


def is_wall(kind: Int[Array, " n"]) -> Bool[Array, " n"]:
    return (kind == WALL) | (kind == MOVING_WALL)


class Pairs(eqx.Module):
    """Geometry of every neighbour slot, computed once per set of positions.

    Attributes:
        j: neighbour index per slot, clamped into range for safe gathers.
        valid: the slot holds a real neighbour at a non-zero distance.
        dx: ``r_j - r_i``.
        r: ``|r_ij|`` where valid, else a harmless positive placeholder.
    """

    j: Int[Array, "n m"]
    valid: Bool[Array, "n m"]
    dx: Float[Array, "n m 2"]
    r: Float[Array, "n m"]

    def within(self, radius) -> Bool[Array, "n m"]:
        return self.valid & (self.r < radius)

    def gather(self, values: Array) -> Array:
        """``values[j]`` for every slot (padding slots read a real particle: mask them)."""
        return values[self.j]

    def kernel(self, kernel: str, radius, fn=kernels.weight, mask=None) -> Float[Array, "n m"]:
        """``fn(kernel, r, re)`` on the slots within ``radius`` (and ``mask``), 0 elsewhere."""
        inside = self.within(radius) if mask is None else self.within(radius) & mask
        r_safe = jnp.where(inside, self.r, radius)
        return jnp.where(inside, fn(kernel, r_safe, radius), 0.0)

    def compacted(self, radius, slots: int) -> tuple["Pairs", Bool[Array, ""]]:
        """The pairs closer than ``radius``, packed into the first ``slots`` slots of each
        row in their order here, and whether some row held more (then the rest are lost:
        the caller reports it as a neighbour-list overflow).

        The neighbour list reaches the largest operator radius plus a skin, so an operator
        of a shorter radius summed over it mostly sums zeros: with the default radii, 45
        slots hold the 12 lattice neighbours within ``re_pnd`` = 2.1 l0 and the 28 within
        ``re_lap`` = 3.1 l0. A packed copy made once per set of positions lets every pair
        sum of that radius, and every CG product, sweep only the slots that can be
        non-zero. The geometry is gathered from this one, so it stays differentiable in
        the positions. A sum over the packed slots is the same sum in the same order,
        grouped differently in :func:`slot_sum`: results change by rounding only.
        """
        n, m = self.j.shape
        if slots >= m:
            return self, jnp.asarray(False)
        source, crowded = first_true_columns(self.within(radius), slots)
        filled = source < m
        source = jnp.where(filled, source, 0)  # empty slots gather slot 0, masked out below
        packed = Pairs(
            j=jnp.where(filled, jnp.take_along_axis(self.j, source, axis=1), 0),
            valid=filled,
            dx=jnp.where(filled[..., None], jnp.take_along_axis(self.dx, source[..., None], axis=1), 0.0),
            r=jnp.where(filled, jnp.take_along_axis(self.r, source, axis=1), 1.0),
        )
        return packed, crowded


def first_true_columns(inside: Bool[Array, "n m"] | list, slots: int,
                       unroll: int | None = None) -> tuple[Int[Array, "n k"], Bool[Array, ""]]:
    """Per row, the indices of the first ``slots`` true entries of ``inside`` in order,
    then ``>= m`` (none left); and whether some row has true entries left over.
    ``inside`` may also be given as a list of its column blocks, each at most a word
    wide, in order: each block's bits are then summed in a pass of its own, from
    whatever computes the block, without the whole mask in memory.

    Each row's mask is held as the bits of one unsigned word (64 bits with
    ``jax_enable_x64``, else 32; several words past that) and the lowest set bit is taken
    off ``slots`` times: its index is the population count below it, ``word & (word - 1)``
    clears it, and an empty word gives the word's width (``>= m``: no slot). Every
    operation is element-wise on rows, so XLA fuses it into one pass: about 0.5 ms for 36
    slots of 45 at 5,920 particles, against 3.0 ms for a cumulative sum and a scatter and
    2.4 ms for a sort (2-core EPYC, 2026-12-22). With two 32-bit words the fused kernel
    added 1-2 s of compile time and 145 MB of peak memory; a ``lax.scan`` of 6 bits per
    iteration cut that to 60 MB but made the step 10 % slower.

    ``unroll``: take the bits in a ``lax.scan`` over the slots (``unroll`` per iteration)
    instead: what the neighbour-list rebuild uses (:mod:`mpsjax.neighbours`, 180
    candidates in three words), where the fused form compiled in 3.9 s against 0.3 s.
    """
    dtype, width = (jnp.uint64, 64) if jax.config.jax_enable_x64 else (jnp.uint32, 32)
    if isinstance(inside, (list, tuple)):
        pieces = list(inside)
    else:
        pieces = [inside[:, start:start + width] for start in range(0, inside.shape[1], width)]
    n = pieces[0].shape[0]
    widths = [piece.shape[1] for piece in pieces]
    if max(widths) > width:
        raise ValueError(f"a piece of the mask is wider ({max(widths)}) than a word ({width} bits)")
    offsets = np.cumsum([0] + widths)
    m = int(offsets[-1])
    one = jnp.asarray(1, dtype)
    words = []
    for piece in pieces:
        bit = jnp.left_shift(one, jnp.arange(piece.shape[1], dtype=dtype))
        words.append(jnp.sum(jnp.where(piece, bit, jnp.asarray(0, dtype)), axis=1, dtype=dtype))

    def take_lowest(words):
        if len(words) == 1:  # the common case: an empty word gives width >= m
            word = words[0]
            return [word & (word - one)], jax.lax.population_count((word & (~word + one)) - one).astype(jnp.int32)
        source = jnp.full((n,), m, jnp.int32)
        taken = jnp.zeros((n,), bool)
        words = list(words)
        for w, word in enumerate(words):
            use = ~taken & (word != 0)
            lowest = word & (~word + one)
            source = jnp.where(use, jax.lax.population_count(lowest - one).astype(jnp.int32) + int(offsets[w]), source)
            words[w] = jnp.where(use, word & (word - one), word)
            taken = taken | use
        return words, source

    if unroll is None:
        columns = []
        for _ in range(slots):
            words, column = take_lowest(words)
            columns.append(column)
        columns = jnp.stack(columns, axis=1)
    else:
        words, columns = jax.lax.scan(lambda w, _: take_lowest(w), words, None, length=slots, unroll=unroll)
        columns = columns.T
    left_over = jnp.any(jnp.stack([word != 0 for word in words]))
    return columns, left_over


def pairs(position: Float[Array, "n 2"], idx: Int[Array, "n m"]) -> Pairs:
    """Pair geometry from a jax-md ``Dense`` neighbour index (padding = ``n``)."""
    n = position.shape[0]
    present = idx < n
    j = jnp.where(present, idx, 0)
    dx = position[j] - position[:, None, :]
    r2 = jnp.sum(dx * dx, axis=-1)
    valid = present & (r2 > 0)
    r = jnp.sqrt(jnp.where(valid, r2, 1.0))
    return Pairs(j=j, valid=valid, dx=jnp.where(valid[..., None], dx, 0.0), r=r)


def packed_pairs(position: Float[Array, "n 2"], idx: Int[Array, "n m"], radius,
                 slots: int) -> tuple[Pairs, Bool[Array, ""]]:
    """``pairs(position, idx).compacted(radius, slots)`` without the full list's geometry:
    the mask of the pairs closer than ``radius`` is computed from the positions and summed
    into its bits directly, and the geometry is gathered afresh for the packed slots only,
    so the full list's ``(n, m, 2)`` offsets and ``(n, m)`` distances are not kept. The
    packed copy within ``re_lap`` of the 6,930-particle dam break (36 of 45 slots), with
    the one within ``re_pnd`` packed from it, took 1.7-1.8 ms instead of 2.8 (2-core EPYC,
    2026-12-24; the step 1.12x / 1.04x, fastest / median, ``ab_step.py``).
    The packed geometry is the same arithmetic on the same positions and stays
    differentiable in them: the same numbers as ``compacted``'s op by op
    (``tests/test_operators.py``); compiled into other fusions, ``dx^2 + dy^2`` may be
    contracted into a fused multiply-add differently, so a step's positions can differ by
    rounding (4e-10 l0 after 320 steps of the dam break, 7e-11 l0 on the standing wave)."""
    n, m = idx.shape
    full = pairs(position, idx)  # only its mask is used: XLA keeps none of its geometry
    if slots >= m:
        return full, jnp.asarray(False)
    source, crowded = first_true_columns(full.within(radius), slots)
    filled = source < m
    idx = jnp.where(filled, jnp.take_along_axis(idx, jnp.where(filled, source, 0), axis=1), n)
    return pairs(position, idx), crowded  # padding n: the same masks and placeholders as compacted's


def materialised(v: Array) -> Array:
    """``v``, computed once into memory before it is gathered from.

    XLA fuses a producer into the gather that reads it and then recomputes it for every
    index read: the multigrid's occupied-cell level's post-smoothed values, with the
    coarser level's stencil product inside, were recomputed 25 times per cell and once per
    particle (the V-cycle took 1.2-1.5x longer than on the whole grid); the CG's search
    direction, with the V-cycle's last smoothing product inside, once per neighbour slot
    (3.6 ms per PPE product instead of 0.1 ms, once the product's sum was chunked). A
    conditional is a fusion boundary that XLA keeps when its branches differ
    (``lax.optimization_barrier`` did not stop the fusion, and identical branches are
    folded away); the other branch only turns a non-finite first entry into NaN
    everywhere, which the run reports anyway."""
    return jax.lax.cond(jnp.isfinite(v.ravel()[0]), lambda u: u, lambda u: jnp.full_like(u, jnp.nan), v)


REDUCTION_CHUNK = 32
"""Longest run of neighbour slots one reduction sums (:func:`slot_sum`)."""


def slot_sum(values: Array) -> Array:
    """``sum over the neighbour slots`` (axis 1) of ``values`` ``(n, m, ...)``, as sums of
    at most :data:`REDUCTION_CHUNK` slots added together.

    XLA:CPU rewrites a reduction over more than 32 elements into a reduce-window over
    chunks of 32 and a second reduction, and then no longer fuses the product being
    summed into it: a ``(n, m)`` product is written to memory and read back. Summed in
    chunks of <= 32 the gather, product and sum fuse into one pass. Measured on the PPE
    product ``sum_j K_ij p_j`` of a real step (45 slots, 2-core EPYC, 2026-12-21,
    ``benchmarks/profile.py --only layout``): 0.210 -> 0.150 ms at 5,920 particles,
    0.359 -> 0.267 ms at 10k, 1.98 -> 1.47 ms at 40k; a slot-major ``(m, n)`` layout
    took 0.131, 0.300 and 2.40 ms. Where the summand is costly (kernels of
    the distance) it gains little, but every sum over slots uses it, so the operators
    have one form. Fused into one pass, a gather would also recompute whatever produced
    the gathered field for every slot: fields that come out of other pair sums inside
    the CG are :func:`materialised` first. The order of the additions differs from one
    ``jnp.sum``, so results change by rounding.
    """
    m = values.shape[1]
    if m <= REDUCTION_CHUNK:
        return jnp.sum(values, axis=1)
    total = jnp.sum(values[:, :REDUCTION_CHUNK], axis=1)
    for start in range(REDUCTION_CHUNK, m, REDUCTION_CHUNK):
        total = total + jnp.sum(values[:, start:start + REDUCTION_CHUNK], axis=1)
    return total


def number_density(weights: Float[Array, "n m"]) -> Float[Array, " n"]:
    """Particle number density ``n_i = sum_j w(|r_ij|)`` (Koshizuka & Oka 1996)."""
    return slot_sum(weights)


def gradient(
    pairs: Pairs, differences: Float[Array, "n m"], weights: Float[Array, "n m"], n0
) -> Float[Array, "n 2"]:
    """MPS gradient ``(d/n0) sum_j D_ij r_ij w_ij / r^2`` of pair differences ``D_ij``.

    With ``D_ij = phi_j - phi_i`` this is exact for linear fields on a full lattice.
    The pressure gradient passes ``p_j - p_min,i`` or the CMPS numerator instead.
    """
    coef = differences * weights / pairs.r**2
    return (DIM / n0) * slot_sum(coef[..., None] * pairs.dx)


def divergence(
    pairs: Pairs, velocity: Float[Array, "n 2"], weights: Float[Array, "n m"], n0
) -> Float[Array, " n"]:
    """MPS divergence ``(d/n0) sum_j (u_ij . r_ij) w_ij / r^2``."""
    du = pairs.gather(velocity) - velocity[:, None, :]
    return (DIM / n0) * slot_sum(jnp.sum(du * pairs.dx, axis=-1) * weights / pairs.r**2)


def laplacian(
    pairs: Pairs, field: Array, weights: Float[Array, "n m"], n0, lam
) -> Array:
    """Standard MPS Laplacian ``(2d/(lambda n0)) sum_j (phi_j - phi_i) w_ij``.

    ``lambda`` makes it exact for ``nabla^2 x^2 = 2`` on the lattice. ``field`` may be
    ``(n,)`` or ``(n, k)`` (e.g. a velocity, for viscosity).
    """
    diff = pairs.gather(field) - field[:, None, ...]
    w = weights if field.ndim == 1 else weights[..., None]
    return (2 * DIM / (lam * n0)) * slot_sum(diff * w)


def density_rate(
    pairs: Pairs, velocity: Float[Array, "n 2"], dw_over_r: Float[Array, "n m"]
) -> Float[Array, " n"]:
    """Exact rate of the discrete PND, ``Dn_i/Dt = sum_j (w'/r) (r_ij . u_ij)``.

    Khayyer & Gotoh 2009 (HS); ``dw_over_r`` is ``w'(r)/r`` on the slots (0 elsewhere).
    A compressing field (``r_ij . u_ij < 0``, ``w' < 0``) gives ``Dn/Dt > 0``.
    """
    du = pairs.gather(velocity) - velocity[:, None, :]
    return slot_sum(dw_over_r * jnp.sum(pairs.dx * du, axis=-1))


def variational_gradient(
    pairs: Pairs, pressure: Float[Array, " n"], dw_over_r: Float[Array, "n m"], kappa_n0
) -> Float[Array, "n 2"]:
    """``-(1/(kappa n0)) sum_j (w'/r)(p_i + p_j) r_ij``: minus the adjoint of
    :func:`density_rate` over ``kappa n0`` (Hamiltonian MPS's pair force; the gradient
    of the exact projection, :mod:`mpsjax.schemes.projection`). Antisymmetric pair
    terms: conserves linear and angular momentum.
    """
    pair = dw_over_r * (pressure[:, None] + pairs.gather(pressure))
    return -slot_sum(pair[..., None] * pairs.dx) / kappa_n0


def moment_matrix(pairs: Pairs, weights: Float[Array, "n m"], n0) -> Float[Array, "n 2 2"]:
    """GC moment matrix ``B_i = (1/n0) sum_j w_ij r_ij (x) r_ij / r^2`` (= I/d on a lattice)."""
    outer = pairs.dx[..., :, None] * pairs.dx[..., None, :]
    return slot_sum((weights / pairs.r**2)[..., None, None] * outer) / n0
