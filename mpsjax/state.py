"""What a step carries and reports: :class:`State`, :class:`StepInfo`, and :class:`Step`,
the interface the driver (:func:`mpsjax.simulate`, :class:`mpsjax.Rollout`, resume, the
HDF5 writer and the energy budget) needs from a kind of step.

:class:`mpsjax.step.Model` (the semi-implicit step) implements :class:`Step`; a second
kind of step (an explicit, weakly compressible one) is a new module beside it that
implements the same methods, not a branch in it.
"""

from __future__ import annotations

from typing import Protocol

import equinox as eqx
import jax.numpy as jnp
from jaxtyping import Array, Bool, Float, Int

from . import diagnostics, multigrid
from .operators import DUMMY, FLUID


class State(eqx.Module):
    """Particle state at the start of a step."""

    position: Float[Array, "n 2"]
    velocity: Float[Array, "n 2"]
    pressure: Float[Array, " n"]
    kind: Int[Array, " n"]
    time: Float[Array, ""]
    step: Int[Array, ""]
    moving: Bool[Array, " n"] | None = None  # particles following Model.motion (None: no motion)
    coarse_levels: multigrid.CoarseLevels | None = None  # the multigrid's, kept between steps (None: not kept)
    solved_pressure: Float[Array, " n"] | None = None  # CG's solution before the clamp: the next solve's start
    acceleration: Float[Array, "n 2 2"] | None = None  # the explicit step's viscous (per unit nu) and pressure parts


class StepInfo(eqx.Module):
    """What one step reports (scalars unless noted); checked on the host per chunk."""

    time: Float[Array, ""]
    dt: Float[Array, ""]
    kinetic: Float[Array, ""]
    potential: Float[Array, ""]
    cg_iterations: Int[Array, ""]
    cg_residual: Float[Array, ""]
    courant: Float[Array, ""]
    max_speed: Float[Array, ""]
    surface_particles: Int[Array, ""]
    rebuilt: Bool[Array, ""]
    overflow: Bool[Array, ""]  # the neighbour list ran out of slots
    crowded: Bool[Array, " 2"]  # its packed copies (near, Laplacian) ran out of slots
    nonfinite: Bool[Array, ""]
    out_of_domain: Bool[Array, ""]
    gauges: Float[Array, " g"]
    probes: Float[Array, " q"]
    budget: Float[Array, " m"]  # energy added per mechanism (Model.budget_names), or empty

    @property
    def out_of_slots(self) -> Bool[Array, "..."]:
        """The list or a packed copy ran out of slots: the step summed over truncated pairs
        and is void (batched infos, e.g. a scan's, give one flag per step)."""
        return self.overflow | jnp.any(self.crowded, axis=-1)


def step_info(st: State, dt, mass: float, g: float, l0: float, domain_lo, domain_hi, gauges, probes, solve_info,
              surface, rebuilt, overflow, crowded, budget=None) -> StepInfo:
    """The :class:`StepInfo` of the state ``st`` after a step (``gauges``, ``probes``: the
    scene's; ``solve_info``: the pressure solve's, or zeros for a step without one)."""
    fluid = st.kind == FLUID
    speed = jnp.sqrt(jnp.max(jnp.where(fluid, jnp.sum(st.velocity**2, axis=1), 0.0)))
    finite = jnp.all(jnp.isfinite(st.position)) & jnp.all(jnp.isfinite(st.velocity)) & jnp.all(jnp.isfinite(st.pressure))
    lo = jnp.asarray(domain_lo, st.position.dtype)
    hi = jnp.asarray(domain_hi, st.position.dtype)
    outside = jnp.any((st.position < lo) | (st.position > hi))
    heights = [
        diagnostics.surface_height(st.position, fluid, l0, gg.x,
                                   jnp.arange(gg.y_lo, gg.y_hi + 1e-12, 0.5 * l0, dtype=st.position.dtype),
                                   gg.normalisation) - gg.reference
        for gg in gauges
    ]
    in_ppe = st.kind != DUMMY
    pressures = [diagnostics.probe_pressure(st.position, st.pressure, in_ppe,
                                            jnp.asarray([pp.x, pp.y], st.position.dtype), l0)
                 for pp in probes]
    return StepInfo(
        time=st.time, dt=dt,
        kinetic=diagnostics.kinetic_energy(st.velocity, fluid, mass),
        potential=diagnostics.potential_energy(st.position, fluid, mass, g),
        cg_iterations=solve_info.iterations, cg_residual=solve_info.residual,
        courant=speed * dt / l0, max_speed=speed,
        surface_particles=jnp.sum(surface & fluid),
        rebuilt=rebuilt, overflow=overflow, crowded=crowded,
        nonfinite=~finite, out_of_domain=outside,
        gauges=jnp.stack(heights) if heights else jnp.zeros((0,), st.position.dtype),
        probes=jnp.stack(pressures) if pressures else jnp.zeros((0,), st.position.dtype),
        budget=budget if budget is not None else jnp.zeros((0,), st.position.dtype),
    )


class SceneConstants:
    """What each kind of step derives from its ``config``, ``rho`` and ``l0`` (a mixin of
    :class:`mpsjax.step.Model` and :class:`mpsjax.weakly_compressible.WeaklyCompressible`)."""

    @property
    def dtype(self):
        return jnp.float64 if self.config.dtype == "float64" else jnp.float32

    @property
    def mass(self) -> float:
        """The mass of a particle per unit depth, ``rho l0^2`` (kg/m)."""
        return self.rho * self.l0**2


class Step(Protocol):
    """What the driver needs from a kind of step (all static: hashable, jit-closed).

    ``config`` (the resolved :class:`mpsjax.Config`), ``dtype``, ``l0``, ``gauges`` and
    ``probes`` (the scene's), ``motion`` (or None), ``packed`` (slots of the packed pair
    lists, or None) are attributes.
    """

    def initial_state(self, scene, keep_coarse_levels: bool = True) -> State:
        """The state at t = 0."""

    def refresh(self, state: State) -> State:
        """``state`` with what the step derives from its positions, velocities and pressures
        recomputed (a run resumed from a file's frame starts from it)."""

    def allocate(self, state: State, capacity: int | None = None):
        """A neighbour list for ``state`` (jax-md), with ``capacity`` slots per particle."""

    def step(self, state: State, nbrs, params, dt) -> tuple[State, object, StepInfo]:
        """One step of length ``dt`` (traced): the new state, the list, the step's report."""

    def stable_dt(self, state: State) -> Float[Array, ""]:
        """The largest step the method allows from ``state`` (capped by ``config.dt``)."""

    @property
    def budget_names(self) -> tuple[str, ...]:
        """The mechanisms of :attr:`StepInfo.budget`, in order."""

    def lattice_capacity(self) -> int:
        """Neighbour slots for the start lattice."""

    def packed_slots(self, capacity: int) -> tuple[int, int]:
        """Slots of the packed pair lists for a list of ``capacity`` slots."""

    def pair_counts(self, position, nbrs) -> tuple[int, int]:
        """The most pairs any particle has within the step's radii."""
