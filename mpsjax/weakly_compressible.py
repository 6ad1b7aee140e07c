"""The explicit weakly compressible step (preset ``WC``): a second implementation of
:class:`mpsjax.state.Step`, beside the semi-implicit :class:`mpsjax.step.Model`.

Kick-drift-kick (velocity Verlet, symplectic for the conservative part) on the equations
of :mod:`mpsjax.schemes.wc`, with ``a = -(1/rho) G p + nu L[u] + g``:

1. kick: ``u^{k+1/2} = u^k + (dt/2) a^k`` (fluid; ``a^k`` carried in the state);
2. at ``r^{k+1/2} = r^k + (dt/2) u^{k+1/2}``: walls' pressure (Adami) and
   ``p^{k+1} = p^k + dt (-rho c0^2 D u^{k+1/2} + nu_p L_psi p^k)``;
3. drift: ``r^{k+1} = r^k + dt u^{k+1/2}``; moving walls take their prescribed position
   and velocity;
4. at ``r^{k+1}``: walls' pressure, ``a^{k+1}``, and the kick
   ``u^{k+1} = u^{k+1/2} + (dt/2) a^{k+1}``.

The divergence is taken at the drift's midpoint so the exchange between kinetic and
elastic energy is time-symmetric. No pressure solve: ``StepInfo.cg_iterations`` is 0.
The step is limited by the acoustic CFL (:func:`mpsjax.schemes.wc.time_step_limit`,
applied with the current speed in :meth:`WeaklyCompressible.stable_dt`).
"""

from __future__ import annotations

import dataclasses
import math

import equinox as eqx
import jax
import jax.numpy as jnp
from jaxtyping import Array, Float

from . import kernels, neighbours, operators, pressure
from .budget import energy_budget
from .config import X64_OFF, Config, ConfigError, Params
from .operators import DUMMY, FLUID
from .scene import Scene
from .schemes import wc
from .slots import PackedPairs
from .state import SceneConstants, State, StepInfo, step_info


@dataclasses.dataclass(frozen=True)
class WeaklyCompressible(PackedPairs, SceneConstants):
    """Static constants of one (scene, config) pair and the explicit step built from them."""

    config: Config
    l0: float
    rho: float
    g: float
    sound_speed: float
    domain_lo: tuple[float, float]
    domain_hi: tuple[float, float]
    search: neighbours.NeighbourSearch
    reference: kernels.LatticeReference  # of the one radius, Config.re_wc
    gauges: tuple
    probes: tuple
    motion: object = None
    packed: tuple[int, int] | None = None
    lattice: kernels.Lattice = kernels.Lattice()

    @classmethod
    def build(cls, scene: Scene, config: Config) -> "WeaklyCompressible":
        config = config.for_scene(scene)
        if config.dtype == "float64" and not jax.config.jax_enable_x64:
            raise ConfigError("dtype", X64_OFF)
        l0 = scene.l0
        radius = config.re_wc * l0
        search = neighbours.make(scene.domain_lo, scene.domain_hi, radius, config.skin * l0, config.capacity_multiplier)
        return cls(
            config=config, l0=l0, rho=scene.rho, g=scene.g,
            sound_speed=wc.sound_speed(scene, config.sound_speed_factor),
            domain_lo=tuple(scene.domain_lo), domain_hi=tuple(scene.domain_hi), search=search,
            reference=kernels.lattice_reference(config.schemes.kernel, radius, l0, scene.lattice), lattice=scene.lattice,
            gauges=tuple(scene.gauges), probes=tuple(scene.pressure_probes), motion=scene.motion,
        )

    @property
    def bulk_modulus(self) -> float:
        """``rho c0^2`` (Pa)."""
        return self.rho * self.sound_speed**2

    @property
    def budget_names(self) -> tuple[str, ...]:
        """gravity, viscosity, pressure (the pressure force's work plus the elastic energy
        its compression stored: the integrator's error, 0 as dt -> 0), elastic (the elastic
        energy released, ``-Delta E_el``), pressure_diffusion (the elastic energy the
        diffusion removed), and wall_motion with moving walls. They sum to
        ``Delta (E_k + E_p)``; ``Delta (E_k + E_p + E_el)`` is the sum without elastic."""
        return ("gravity", "viscosity", "pressure", "elastic", "pressure_diffusion") + (
            ("wall_motion",) if self.motion is not None else ())

    # ------------------------------------------------------------------ state

    def initial_state(self, scene: Scene, keep_coarse_levels: bool = True) -> State:
        """The state at t = 0: the scene's positions and velocities, the hydrostatic
        pressure of each fluid column (:func:`mpsjax.schemes.wc.hydrostatic_pressure`) and
        the acceleration there. (``keep_coarse_levels`` is the semi-implicit step's; no
        multigrid here.)"""
        dt = self.dtype
        velocity = jnp.asarray(scene.velocity, dt)
        moving = None
        if self.motion is not None:
            moving = jnp.asarray(scene.moving)
            velocity = jnp.where(moving[:, None], self.motion.velocity(0.0).astype(dt), velocity)
        state = State(position=jnp.asarray(scene.position, dt), velocity=velocity,
                      pressure=jnp.asarray(wc.hydrostatic_pressure(scene), dt),
                      kind=jnp.asarray(scene.kind, jnp.int32),
                      time=jnp.asarray(0.0, jnp.float64 if jax.config.jax_enable_x64 else jnp.float32),
                      step=jnp.asarray(0, jnp.int32), moving=moving)
        if self._dynamic_walls:  # the walls start from Adami's extrapolation of that field
            pairs, _ = self._pairs(state.position, self.search.allocate(state.position).idx)
            start = wc.wall_pressure(pairs.pairs, state.pressure, pairs.w, state.kind == FLUID, self.rho,
                                     self._body_force(state.kind, state.moving, state.time))
            state = dataclasses.replace(state, pressure=start)
        return self.refresh(state)

    def refresh(self, state: State) -> State:
        """``state`` with its acceleration recomputed at its positions, velocities and
        pressures (the start, and a run resumed from a file's frame)."""
        nbrs = self.search.allocate(state.position)
        pairs, _ = self._pairs(state.position, nbrs.idx)
        acceleration, _ = self._acceleration(pairs, state, state.pressure, state.velocity, state.time)
        return dataclasses.replace(state, acceleration=acceleration)

    def allocate(self, state: State, capacity: int | None = None):
        return self.search.allocate(state.position, capacity)

    # ------------------------------------------------------------------ pairs

    def packed_slots(self, capacity: int) -> tuple[int, int]:
        """Slots of the one packed copy, within ``re_wc`` (both entries): :attr:`packed`
        where set, else the lattice count within ``re_wc`` plus the list's spare slots
        scaled as in :meth:`mpsjax.slots.PackedPairs.packed_slots` (48 + 12 of 80 at 4.0 l0)."""
        if self.packed is not None:
            return self.packed
        full = kernels.lattice_distances(self.search.cutoff, self.l0, self.lattice).size
        count = kernels.lattice_distances(self.config.re_wc * self.l0, self.l0, self.lattice).size
        slots = min(capacity, int(math.ceil(count + max(capacity - full, 0) * math.sqrt(count / full))))
        return slots, slots

    def pair_counts(self, position: Float[Array, "n 2"], nbrs) -> tuple[int, int]:
        count = int(jnp.max(jnp.sum(operators.pairs(position, nbrs.idx).within(self.config.re_wc * self.l0), axis=1)))
        return count, count

    def _pairs(self, position, idx) -> tuple["_Weighted", Array]:
        """The pairs within ``re_wc`` packed (:func:`mpsjax.operators.packed_pairs`), with
        the kernel ``w`` and ``w'/r`` on them, and whether the copy ran out of slots."""
        radius = self.config.re_wc * self.l0
        pairs, crowded = operators.packed_pairs(position, idx, radius, self.packed_slots(idx.shape[1])[0])
        kernel = self.config.schemes.kernel
        return _Weighted(pairs, pairs.kernel(kernel, radius),
                         pairs.kernel(kernel, radius, kernels.weight_derivative_over_r)), crowded

    # ------------------------------------------------------------------ pieces

    def _body_force(self, kind, moving, time) -> Float[Array, "n 2"]:
        """``g - a_w`` per particle for Adami's wall pressure (``a_w`` of the moving walls)."""
        gravity = jnp.broadcast_to(jnp.asarray([0.0, -self.g], self.dtype), (kind.shape[0], 2))
        if self.motion is None:
            return gravity
        wall_acceleration = jax.jacfwd(self.motion.velocity)(time).astype(self.dtype)
        return jnp.where(moving[:, None], gravity - wall_acceleration, gravity)

    @property
    def _dynamic_walls(self) -> bool:
        return self.config.wc_walls == "dynamic"

    def _evolved(self, kind) -> Array:
        """The particles whose pressure the pressure equation evolves: the fluid, and the
        walls and dummies with ``wc_walls="dynamic"``."""
        return jnp.ones(kind.shape, bool) if self._dynamic_walls else kind == FLUID

    def _with_walls(self, wp: "_Weighted", state: State, pressure, time) -> Float[Array, " n"]:
        """The pressure with the walls' and dummies' at ``wp``'s positions: Adami's
        extrapolation, or (``wc_walls="dynamic"``) their own evolved pressure."""
        if self._dynamic_walls:
            return pressure
        return wc.wall_pressure(wp.pairs, pressure, wp.w, state.kind == FLUID, self.rho,
                                self._body_force(state.kind, state.moving, time))

    def _acceleration(self, wp: "_Weighted", state: State, pressure, velocity, time):
        """``(a, p_all)``: the viscous (per unit nu) and pressure accelerations ``(n, 2, 2)``
        of the fluid at ``wp``'s positions, and the pressure with the walls'."""
        fluid2 = (state.kind == FLUID)[:, None]
        p_all = self._with_walls(wp, state, pressure, time)
        ref = self.reference
        grad = operators.variational_gradient(wp.pairs, p_all, wp.dw_over_r, ref.kappa * ref.n0)
        w_visc = jnp.where((state.kind != DUMMY)[wp.pairs.j], wp.w, 0.0)
        visc = operators.laplacian(wp.pairs, velocity, w_visc, ref.n0, ref.lam)
        return jnp.where(fluid2[..., None], jnp.stack([visc, -grad / self.rho], axis=1), 0.0), p_all

    def _pressure_change(self, wp: "_Weighted", state: State, velocity, params: Params, time, dt):
        """``dt`` times the compression and the diffusion rates of the pressure (of the
        particles it evolves, :meth:`_evolved`)."""
        fluid = state.kind == FLUID
        evolved = self._evolved(state.kind)
        ref = self.reference
        compression = dt * wc.pressure_rate(wp.pairs, velocity, wp.dw_over_r, self.bulk_modulus, ref.kappa * ref.n0)
        diffusion = jnp.zeros_like(compression)
        if self.config.schemes.pressure_diffusion:
            p_all = self._with_walls(wp, state, state.pressure, time)
            gradient = wc.corrected_gradient(wp.pairs, p_all, wp.w, ref.n0)
            nu_p = params.pressure_diffusion * self.l0 * self.sound_speed
            diffusion = dt * nu_p * wc.pressure_diffusion(wp.pairs, p_all, gradient, wp.w, fluid, ref.n0, ref.lam)
        return jnp.where(evolved, compression, 0.0), jnp.where(fluid, diffusion, 0.0)  # diffused in the fluid

    def _walls_at(self, position, velocity, state: State, time):
        """Positions and velocities with the moving walls' prescribed ones at ``time``."""
        if self.motion is None:
            return position, velocity
        moving2 = state.moving[:, None]
        shift = (self.motion.displacement(time) - self.motion.displacement(state.time)).astype(self.dtype)
        return (jnp.where(moving2, state.position + shift, position),
                jnp.where(moving2, self.motion.velocity(time).astype(self.dtype), velocity))

    # ------------------------------------------------------------------ step

    def step(self, state: State, nbrs, params: Params, dt) -> tuple[State, object, StepInfo]:
        """One kick-drift-kick step of length ``dt`` (module docstring)."""
        c = self.config
        params = params.astype(self.dtype)
        time_half = state.time + 0.5 * jnp.asarray(dt, state.time.dtype)
        time_next = state.time + jnp.asarray(dt, state.time.dtype)
        dt = jnp.asarray(dt, self.dtype)
        fluid2 = (state.kind == FLUID)[:, None]
        gravity = jnp.where(fluid2, jnp.asarray([0.0, -self.g], self.dtype), 0.0)
        start_nbrs = nbrs

        def total(acceleration):
            return gravity + params.viscosity * acceleration[:, 0] + acceleration[:, 1]

        # 1. kick, and the drift's midpoint
        velocity_half = jnp.where(fluid2, state.velocity + 0.5 * dt * total(state.acceleration), state.velocity)
        position_mid = jnp.where(fluid2, state.position + 0.5 * dt * velocity_half, state.position)
        position_mid, velocity_half = self._walls_at(position_mid, velocity_half, state, time_half)
        # 2. the pressure, with the divergence at the midpoint
        nbrs = self.search.update(position_mid, nbrs)
        mid, crowded_mid = self._pairs(position_mid, nbrs.idx)
        compression, diffusion = self._pressure_change(mid, dataclasses.replace(state, position=position_mid),
                                                       velocity_half, params, time_half, dt)
        pressure_new = state.pressure + compression + diffusion
        # 3. drift
        position_new = jnp.where(fluid2, state.position + dt * velocity_half, state.position)
        position_new, velocity_new = self._walls_at(position_new, velocity_half, state, time_next)
        # 4. the acceleration at r^{k+1}, the second kick
        nbrs = self.search.update(position_new, nbrs)
        end, crowded_end = self._pairs(position_new, nbrs.idx)
        acceleration, p_all = self._acceleration(end, state, pressure_new, velocity_half, time_next)
        velocity_new = jnp.where(fluid2, velocity_half + 0.5 * dt * total(acceleration), velocity_new)
        crowded = jnp.stack([crowded_mid | crowded_end] * 2)  # the one copy (StepInfo has two flags)
        list_overflow = nbrs.did_buffer_overflow
        nbrs = neighbours.flag_overflow(nbrs, jnp.any(crowded))
        new_state = State(position=position_new, velocity=velocity_new, pressure=pressure_new, kind=state.kind,
                          time=time_next, step=state.step + 1, moving=state.moving, acceleration=acceleration)
        budget = (self._budget(state, new_state, params, compression, diffusion, end, p_all, gravity, dt)
                  if c.budget else None)
        surface = (operators.number_density(end.w) < c.surface_beta * self.reference.n0) & (state.kind == FLUID)
        no_solve = pressure.SolveInfo(iterations=jnp.asarray(0, jnp.int32), residual=jnp.asarray(0.0, self.dtype))
        info = step_info(new_state, dt, self.mass, self.g, self.l0, self.domain_lo, self.domain_hi, self.gauges,
                         self.probes, no_solve, surface, neighbours.rebuilt(start_nbrs, nbrs), list_overflow,
                         crowded, budget)
        return new_state, nbrs, info

    def _budget(self, old: State, new: State, params: Params, compression, diffusion, end: "_Weighted", p_all,
                gravity, dt) -> Float[Array, " m"]:
        """The mechanisms of :attr:`budget_names` over the step (:mod:`mpsjax.budget` for
        the work of each velocity increment; the elastic energy split exactly by
        ``Delta E_el = sum V0 p_bar (Delta p_compression + Delta p_diffusion) / (rho c0^2)``)."""
        increments = {"gravity": dt * gravity,
                      "viscosity": 0.5 * dt * params.viscosity * (old.acceleration[:, 0] + new.acceleration[:, 0]),
                      "pressure": 0.5 * dt * (old.acceleration[:, 1] + new.acceleration[:, 1])}
        wall_force = None
        if self.motion is not None:  # the fluid's pressure force on the moving walls
            ref = self.reference
            from_fluid = jnp.where((old.kind == FLUID)[end.pairs.j], end.dw_over_r, 0.0)
            grad = operators.variational_gradient(end.pairs, p_all, from_fluid, ref.kappa * ref.n0)
            wall_force = -self.l0**2 * jnp.sum(jnp.where(old.moving[:, None], grad, 0.0), axis=0)
        names = ("gravity", "viscosity", "pressure") + (("wall_motion",) if wall_force is not None else ())
        work = dict(zip(names, energy_budget(names, self.mass, self.g, old, new, increments, wall_force)))
        evolved = self._evolved(old.kind)
        p_bar = 0.5 * (old.pressure + new.pressure)
        stored = {name: self.l0**2 * jnp.sum(jnp.where(evolved, p_bar * dp, 0.0)) / self.bulk_modulus
                  for name, dp in (("compression", compression), ("diffusion", diffusion))}
        work["pressure"] = work["pressure"] + stored["compression"]
        work["elastic"] = -(stored["compression"] + stored["diffusion"])
        work["pressure_diffusion"] = stored["diffusion"]
        return jnp.stack([work[name] for name in self.budget_names])

    # ------------------------------------------------------------------ time step

    def stable_dt(self, state: State) -> Float[Array, ""]:
        """``min(dt, C l0 / (c0 + max|u|))`` over fluid particles (``C`` =
        ``Config.acoustic_courant``; ``Config.dt`` is at most the scene's limit,
        :meth:`mpsjax.Config.for_scene`)."""
        c = self.config
        speed = jnp.sqrt(jnp.max(jnp.where(state.kind == FLUID, jnp.sum(state.velocity**2, axis=1), 0.0)))
        limit = c.acoustic_courant * self.l0 / (self.sound_speed + speed)
        return jnp.minimum(jnp.asarray(c.dt, state.time.dtype), limit.astype(state.time.dtype))


class _Weighted(eqx.Module):
    """One set of packed pairs and the kernel ``w`` and ``w'/r`` on its slots."""

    pairs: operators.Pairs
    w: Float[Array, "n m"]
    dw_over_r: Float[Array, "n m"]
