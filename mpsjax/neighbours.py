"""jax-md neighbour lists for a bounded 2-D domain.

* ``Dense`` format (idx of shape ``(n, capacity)``, padded with ``n``): on the 10k-particle
  tank a PND pair sum takes 0.69 ms against 2.10 ms with ``Sparse``, a rebuild 44 against
  53 ms (2-core CPU, 2026-12-19; ``benchmarks/results/profile.md``).
* The list cutoff is the largest operator radius plus a skin; ``update`` rebuilds only
  when some particle moved more than half the skin since the last build, otherwise it
  costs one displacement check.
* jax-md uses a cell list only when every side of the box exceeds 3 cutoffs and
  otherwise silently tests all ``n^2`` pairs; :func:`make` asserts the box is large
  enough. Its cell grid wraps periodically, so the box is padded by one cutoff on every
  side of the scene's domain (free-space displacements are used, so wrapped cells only
  add candidates, never pairs).
* A rebuild (:func:`rebuild`) is jax-md's cell-list search with mpsjax's own packing of
  each row's candidates: the same list, in the same order, in 4.6-5.4 ms at 6,930
  particles (jax-md's own: 10.2-12.1; the dam break rebuilds every 3-5 steps).
* Overflow is reported through ``did_buffer_overflow`` (sticky inside a scan): the
  driver reallocates (at least 1.15x the capacity) and redoes the chunk.
"""

from __future__ import annotations

import dataclasses
import importlib
import importlib.util
import sys
import types

import jax
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, Float

from .operators import first_true_columns


def _import_jax_md_partition() -> tuple[types.ModuleType, types.ModuleType]:
    """``jax_md.partition`` and ``jax_md.space`` without running ``jax_md/__init__.py``.

    That file imports all of jax-md, and ``jax_md.rigid_body`` runs jitted code at import
    time: measured 12 of the 15 s that ``import mpsjax`` took on the 2-core CI machine (3.5 s
    without it), paid again by every ``mpsjax`` process. The two submodules are loaded under a
    stand-in package that is dropped again at once, so a later ``import jax_md`` runs the real
    ``__init__``, which then reuses these submodules.
    """
    if "jax_md" in sys.modules:
        from jax_md import partition, space

        return partition, space
    spec = importlib.util.find_spec("jax_md")
    if spec is None or spec.submodule_search_locations is None:
        raise ImportError("mpsjax needs jax-md (pip install jax-md)")
    stand_in = types.ModuleType("jax_md")
    stand_in.__path__ = list(spec.submodule_search_locations)
    sys.modules["jax_md"] = stand_in
    try:
        partition = importlib.import_module("jax_md.partition")
        space = importlib.import_module("jax_md.space")
    finally:
        del sys.modules["jax_md"]
    return partition, space


partition, space = _import_jax_md_partition()


@dataclasses.dataclass(frozen=True)
class NeighbourSearch:
    """A jax-md neighbour-list factory bound to one domain.

    Attributes:
        origin: lower-left corner of the padded box (positions are shifted by it).
        box: side lengths of the padded box.
        radius: the largest operator radius (m).
        skin: ``dr_threshold`` (m).
        capacity_multiplier: capacity over the count at allocation.
    """

    origin: tuple[float, float]
    box: tuple[float, float]
    radius: float
    skin: float
    capacity_multiplier: float

    @property
    def cutoff(self) -> float:
        return self.radius + self.skin

    def _fns(self):
        displacement, _ = space.free()
        return partition.neighbor_list(
            displacement,
            jnp.asarray(self.box),
            self.radius,
            dr_threshold=self.skin,
            capacity_multiplier=self.capacity_multiplier,
            format=partition.Dense,
        )

    def allocate(self, position, capacity: int | None = None) -> partition.NeighborList:
        """Build a list on the host; ``capacity`` forces at least that many slots."""
        fns = self._fns()
        shifted = jnp.asarray(position) - jnp.asarray(self.origin, dtype=position.dtype)
        nbrs = fns.allocate(shifted)
        if capacity is not None and nbrs.max_occupancy < capacity:
            nbrs = fns.allocate(shifted, extra_capacity=capacity - nbrs.max_occupancy)
        return nbrs

    def update(self, position, nbrs: partition.NeighborList) -> partition.NeighborList:
        """Jittable update at the static capacity of ``nbrs``: rebuilt (:func:`rebuild`)
        when some particle moved more than half the skin since the last build, as jax-md's
        ``update`` decides it (its threshold, in its float32)."""
        shifted = position - jnp.asarray(self.origin, dtype=position.dtype)
        moved = jnp.sum((shifted - nbrs.reference_position) ** 2, axis=1)
        threshold = jnp.float32(self.skin / 2) ** 2
        return jax.lax.cond(jnp.any(moved > threshold), lambda: rebuild(shifted, nbrs, self.cutoff), lambda: nbrs)


def make(domain_lo, domain_hi, radius: float, skin: float, capacity_multiplier: float) -> NeighbourSearch:
    """A :class:`NeighbourSearch` for particles that stay inside ``[lo, hi]``."""
    cutoff = radius + skin
    lo = np.asarray(domain_lo, float) - cutoff
    hi = np.asarray(domain_hi, float) + cutoff
    box = hi - lo
    if not np.all(box > 3.0 * cutoff):
        raise ValueError(
            f"domain {box.tolist()} m is not larger than 3 neighbour cutoffs ({cutoff:.4g} m) "
            "in every direction; jax-md would silently fall back to all pairs"
        )
    return NeighbourSearch(
        origin=(float(lo[0]), float(lo[1])),
        box=(float(box[0]), float(box[1])),
        radius=float(radius),
        skin=float(skin),
        capacity_multiplier=float(capacity_multiplier),
    )


REBUILD_UNROLL = 3
"""Slots taken per iteration of the rebuild's compaction scan (:func:`rebuild`): 2.26 / 1.56 /
1.77 ms with 1 / 3 / 5 at 6,930 particles, 180 candidates, 45 slots (2-core EPYC, 2026-12-23)."""


def rebuild(position: Float[Array, "n 2"], nbrs: partition.NeighborList, cutoff: float) -> partition.NeighborList:
    """``nbrs`` rebuilt at ``position`` (in the padded box), at its static capacity.

    jax-md's cell list (cells of one cutoff) gives each particle the ids of the 3 x 3 cells
    around it, 9 x the cell capacity candidates (180 at 6,930 particles). jax-md masks them
    by distance, then recomputes every candidate's distance and packs the row with a
    cumulative sum and a scatter: 8 of the 10.7 ms of its rebuild on the 2-core EPYC. Here
    the distances are computed once, cell by cell, the mask summed into the bits of one
    word per block of whole cells (3 cells of 20 in a 64-bit word), and the row packed from
    the bits with :func:`mpsjax.operators.first_true_columns`; only the kept slots' ids are
    gathered, so the ``(n, 180)`` candidate ids, positions and mask are not kept (8.0-9.7
    -> 4.6-5.4 ms against the whole mask, 2026-12-24). The same ids in the same order, so
    the list, and every result, are bit-for-bit jax-md's (``tests/test_neighbours.py``).
    A row with more neighbours than slots, or a cell with more particles than its capacity,
    sets jax-md's (sticky) overflow bits, and the driver reallocates.
    """
    n = position.shape[0]
    cells = nbrs.cell_list_fn.update(position, nbrs.cell_list_capacity)
    grid, cell_capacity = cells.id_buffer.shape[:2], cells.id_buffer.shape[2]
    around = np.array([(a, b) for a in (-1, 0, 1) for b in (-1, 0, 1)], np.int32)  # jax-md's order
    cell = jnp.mod(cells.particle_cell_id[:, None, :] + around[None], jnp.array(grid[::-1], jnp.int32))
    flat = cell[..., 0] + cell[..., 1] * grid[1]  # (n, 9): the cells around each particle
    ids = cells.id_buffer.reshape(-1, cell_capacity)
    positions = cells.position_buffer.reshape(-1, cell_capacity, 2)

    def inside(k):  # (n, cell capacity): the candidates of cell k closer than the cutoff
        candidate = ids[flat[:, k]]
        distance_sq = jnp.sum((position[:, None, :] - positions[flat[:, k]]) ** 2, axis=-1)
        return (distance_sq < cutoff**2) & (candidate < n) & (candidate != jnp.arange(n)[:, None])

    # the mask in blocks of whole cells a word wide, each summed into its bits in its own pass
    width = 64 if jax.config.jax_enable_x64 else 32
    per_word = max(1, width // cell_capacity) if cell_capacity <= width else None
    if per_word is None:
        blocks = jnp.concatenate([inside(k) for k in range(9)], axis=1)
    else:
        blocks = [jnp.concatenate([inside(k) for k in range(start, min(start + per_word, 9))], axis=1)
                  for start in range(0, 9, per_word)]
    source, left_over = first_true_columns(blocks, nbrs.idx.shape[1], unroll=REBUILD_UNROLL)
    m = 9 * cell_capacity
    column = jnp.minimum(source, m - 1)
    candidate = ids[jnp.take_along_axis(flat, column // cell_capacity, axis=1), column % cell_capacity]
    idx = jnp.where(source < m, candidate, n)
    error = nbrs.error.update(partition.PartitionErrorCode.CELL_LIST_OVERFLOW, cells.did_buffer_overflow)
    error = error.update(partition.PartitionErrorCode.NEIGHBOR_LIST_OVERFLOW, left_over)
    return dataclasses.replace(nbrs, idx=idx, reference_position=position, error=error)


def rebuilt(old: partition.NeighborList, new: partition.NeighborList):
    """Whether ``update`` rebuilt the list (its reference positions changed)."""
    return jnp.any(old.reference_position != new.reference_position)


def flag_overflow(nbrs: partition.NeighborList, overflow) -> partition.NeighborList:
    """``nbrs`` with its (sticky) overflow bit also set where ``overflow`` holds: a packed
    copy of the list (:meth:`mpsjax.operators.Pairs.compacted`) ran out of slots, so the
    driver reallocates, and the packed copies grow with the list."""
    code = partition.PartitionErrorCode.NEIGHBOR_LIST_OVERFLOW
    return dataclasses.replace(nbrs, error=nbrs.error.update(code, overflow))
