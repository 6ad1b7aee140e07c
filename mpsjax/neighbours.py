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
* Overflow is reported through ``did_buffer_overflow`` (sticky inside a scan): the
  driver reallocates (at least 1.15x the capacity) and redoes the chunk.
"""

from __future__ import annotations

import dataclasses
import importlib
import importlib.util
import sys
import types

import jax.numpy as jnp
import numpy as np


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
        """Jittable update at the static capacity of ``nbrs``."""
        return nbrs.update(position - jnp.asarray(self.origin, dtype=position.dtype))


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


def rebuilt(old: partition.NeighborList, new: partition.NeighborList):
    """Whether ``update`` rebuilt the list (its reference positions changed)."""
    return jnp.any(old.reference_position != new.reference_position)


def flag_overflow(nbrs: partition.NeighborList, overflow) -> partition.NeighborList:
    """``nbrs`` with its (sticky) overflow bit also set where ``overflow`` holds: a packed
    copy of the list (:meth:`mpsjax.operators.Pairs.compacted`) ran out of slots, so the
    driver reallocates, and the packed copies grow with the list."""
    code = partition.PartitionErrorCode.NEIGHBOR_LIST_OVERFLOW
    return dataclasses.replace(nbrs, error=nbrs.error.update(code, overflow))
