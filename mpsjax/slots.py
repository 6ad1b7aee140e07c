"""Sizing of the neighbour list and of its packed pair copies, shared by the kinds of step.

A step sums over two packed copies of the jax-md list at ``r*``: the pairs within
``max(re_pnd, re_grad)`` and within ``re_lap`` (docs/numerics.md section 1, "Neighbour
slots"). :class:`PackedPairs` holds how many slots they get and builds them; a step class
(:class:`mpsjax.step.Model`) mixes it in, and needs ``config``, ``l0``, ``lattice``,
``search`` and ``packed`` attributes.
"""

from __future__ import annotations

import math

import jax.numpy as jnp
from jaxtyping import Array, Float, Int

from . import kernels, operators


class PackedPairs:
    """The packed pair lists of a step (a mixin: see the module docstring)."""

    @property
    def lattice_capacity(self) -> int:
        """The neighbour slots a square lattice gets: its count within the cutoff times
        ``capacity_multiplier`` (36 x 1.25 = 45 with the default radii)."""
        full = kernels.lattice_distances(self.search.cutoff, self.l0, self.lattice).size
        return int(math.ceil(self.config.capacity_multiplier * full))

    def packed_slots(self, capacity: int) -> tuple[int, int]:
        """Slots of the packed pair lists within ``max(re_pnd, re_grad)`` and within
        ``re_lap``: :attr:`packed` where set, else sized from a list of ``capacity`` slots.

        :func:`mpsjax.simulate` sets :attr:`packed` from :attr:`lattice_capacity` and
        from the counts it measures (:meth:`pair_counts`), so neither a list reallocated
        for one crowded row nor a run resumed from a crowded state widens every pair sum
        (the dx 0.005 m solitary wave: 45 slots reallocated to 56 made them 24 and 46;
        resumed at 4 s, 58 slots made them 25 and 48, where 19 and 36 pairs were the most
        any particle had). A :class:`~mpsjax.Rollout`, which cannot reallocate, sizes
        them from its own capacity.

        From a capacity: the lattice count ``N(r)`` within each radius plus the list's
        own spare slots over its lattice count ``N_c`` scaled by ``sqrt(N(r) / N_c)``: the
        count within a radius of a disordered flow scatters like ``sqrt(N)`` about the
        lattice's. Measured maxima on the standing wave (dx 0.02 m, 300 steps): 17 within
        2.1 l0 (lattice 12), 34 within 3.1 l0 (28), and 44 within the 3.6 l0 cutoff (36)
        on the dx 0.01 m settling wave. Default radii, 45 slots: 18 and 36."""
        if self.packed is not None:
            return self.packed
        c, l0 = self.config, self.l0
        full = kernels.lattice_distances(self.search.cutoff, l0, self.lattice).size
        spare = max(capacity - full, 0)

        def slots(radius: float) -> int:
            count = kernels.lattice_distances(radius, l0, self.lattice).size
            return min(capacity, int(math.ceil(count + spare * math.sqrt(count / full))))

        return slots(max(c.re_pnd, c.re_grad) * l0), slots(c.re_lap * l0)

    def pair_counts(self, position: Float[Array, "n 2"], nbrs) -> tuple[int, int]:
        """The most pairs any particle has within ``max(re_pnd, re_grad)`` and within
        ``re_lap`` at ``position`` (host integers): what the packed copies must hold."""
        c = self.config
        pr = operators.pairs(position, nbrs.idx)
        return tuple(int(jnp.max(jnp.sum(pr.within(radius * self.l0), axis=1)))
                     for radius in (max(c.re_pnd, c.re_grad), c.re_lap))

    def _packed_pairs(self, position: Float[Array, "n 2"], idx: Int[Array, "n m"]):
        """The pairs of ``idx`` at ``position`` packed within ``max(re_pnd, re_grad)`` and
        within ``re_lap`` (:func:`mpsjax.operators.packed_pairs`, the shorter radius from
        the longer one's copy: sums over them sweep only the slots that can be non-zero),
        and whether each ran out of slots."""
        c = self.config
        near_slots, lap_slots = self.packed_slots(idx.shape[1])
        near, lap = max(c.re_pnd, c.re_grad) * self.l0, c.re_lap * self.l0
        if near <= lap:
            pr_lap, crowded_lap = operators.packed_pairs(position, idx, lap, lap_slots)
            pr_near, crowded_near = pr_lap.compacted(near, near_slots)
        else:
            pr_near, crowded_near = operators.packed_pairs(position, idx, near, near_slots)
            pr_lap, crowded_lap = pr_near.compacted(lap, lap_slots)
        return pr_near, pr_lap, jnp.stack([crowded_near, crowded_lap])
