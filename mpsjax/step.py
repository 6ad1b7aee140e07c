"""One semi-implicit MPS time step, composed from the operators and the schemes.

The step (Koshizuka & Oka 1996, with the schemes of Khayyer & Gotoh and Tsuruta et al.
as static switches; equations in docs/numerics.md section 5):

1. at ``r^k, u^k``: PND ``n^k`` and, for ECS, ``Dn/Dt^k`` and ``e^k = (n^k - n0)/n0``;
2. predictor (fluid only): ``u* = u^k + dt (nu L[u] + g)``, ``r* = r^k + dt u*``;
   optional collision model;
3. at ``r*``: PND, neighbour count, free-surface flags;
4. PPE ``L[p] - (rho alpha/dt^2) p = S`` with the source ``S`` =
   ``-gamma (rho/dt^2)(n* - n0)/n0`` (standard) or ``-(rho/(n0 dt)) Dn/Dt*`` (HS; with
   ``mixed_source`` plus the standard term with ``gamma_m``), plus ECS; solved by
   preconditioned CG (multigrid V-cycle or Jacobi); optional clamp ``p >= 0``;
   or, with ``Schemes.ppe = "projection"``, the exact projection ``D G p = (rho/dt) D u*``
   of :mod:`mpsjax.schemes.projection`;
5. corrector: ``u' = -(dt/rho) grad p``, ``u = u* + u'``, ``r = r* + dt u'``
   (p_min, midpoint or plain-difference gradient, optionally GC-corrected);
6. DS: antisymmetric pair correction of too-close pairs;
7. shifting (optional): Fickian shift of the positions, tangential at the surface.

Moving walls (a scene with a ``motion``): the moving particles take their prescribed
position and velocity at ``t^{k+1}`` before the quantities at ``r*``, so the PND, the
HS source (through ``u_ij``), viscosity and collision see the wall where it will be.

Everything is a pure function of ``(state, neighbours, params, dt)``; switches that
are off are never traced. Each stage is a method of :class:`Model` (``_ecs_at_start``,
``_predictor``, ``_pairs_at_star``, ``_solve_pressure``, ``_correct``,
``_after_correction``), each scheme a module of :mod:`mpsjax.schemes` with its equation,
the energy budget :mod:`mpsjax.budget`; what the driver needs from a kind of step is
:class:`mpsjax.state.Step`.
"""

from __future__ import annotations

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, Bool, Float

from . import kernels, multigrid, neighbours, operators, pressure
from .budget import energy_budget, mechanism_names
from .schemes import collision, ecs, gc, gradients, hl, hs, projection, shifting, stabilisation
from .config import X64_OFF, Config, ConfigError, Params
from .operators import DUMMY, FLUID
from .scene import Scene
from .slots import PackedPairs
from .state import SceneConstants, State, StepInfo, step_info


@dataclasses.dataclass(frozen=True)
class Model(PackedPairs, SceneConstants):
    """Static constants of one (scene, config) pair and the step built from them."""

    config: Config
    l0: float
    rho: float
    g: float
    domain_lo: tuple[float, float]
    domain_hi: tuple[float, float]
    search: neighbours.NeighbourSearch
    ref_pnd: kernels.LatticeReference
    ref_grad: kernels.LatticeReference
    ref_lap: kernels.LatticeReference
    gauges: tuple
    probes: tuple
    motion: object = None  # mpsjax.motion object of the moving walls, or None
    coarse_grids: multigrid.Hierarchy | None = None  # grids of the multigrid preconditioner, if used
    packed: tuple[int, int] | None = None  # slots of the packed pair lists; None: from the list's capacity
    lattice: kernels.Lattice = kernels.Lattice()  # the scene's start lattice (reference values, slot counts)

    @classmethod
    def build(cls, scene: Scene, config: Config) -> "Model":
        config = config.for_scene(scene)
        if config.dtype == "float64" and not jax.config.jax_enable_x64:
            raise ConfigError("dtype", X64_OFF)
        s = config.schemes
        l0 = scene.l0
        re_pnd, re_grad, re_lap = config.re_pnd * l0, config.re_grad * l0, config.re_lap * l0
        search = neighbours.make(scene.domain_lo, scene.domain_hi, max(re_pnd, re_grad, re_lap),
                                 config.skin * l0, config.capacity_multiplier)
        return cls(
            config=config, l0=l0, rho=scene.rho, g=scene.g,
            domain_lo=tuple(scene.domain_lo), domain_hi=tuple(scene.domain_hi), search=search,
            ref_pnd=kernels.lattice_reference(s.kernel, re_pnd, l0, scene.lattice),
            ref_grad=kernels.lattice_reference(s.kernel, re_grad, l0, scene.lattice),
            ref_lap=kernels.lattice_reference(s.kernel, re_lap, l0, scene.lattice), lattice=scene.lattice,
            gauges=tuple(scene.gauges), probes=tuple(scene.pressure_probes), motion=scene.motion,
            coarse_grids=multigrid.Hierarchy.build(scene.domain_lo, scene.domain_hi, l0, search.radius,
                                                   particles=int(np.sum(scene.kind != DUMMY)))
            if config.cg_preconditioner == "multigrid" else None,
        )

    # ------------------------------------------------------------------ state

    def initial_state(self, scene: Scene, keep_coarse_levels: bool = True) -> State:
        """The state of ``scene`` at t = 0. ``keep_coarse_levels`` (with the multigrid
        preconditioner): the state carries the V-cycle's coarse levels from step to step
        (:class:`mpsjax.multigrid.CoarseLevels`), rebuilt every
        :data:`mpsjax.multigrid.MAX_AGE` steps: 1.2-1.5x faster steps, the same CG
        counts (docs/numerics.md section 1, where the memory a gradient then stores is
        measured too; a :class:`~mpsjax.Rollout` does not keep them unless asked)."""
        dt = self.dtype
        velocity = jnp.asarray(scene.velocity, dt)
        moving = None
        if self.motion is not None:
            moving = jnp.asarray(scene.moving)
            velocity = jnp.where(moving[:, None], self.motion.velocity(0.0).astype(dt), velocity)
        return State(
            moving=moving,
            position=jnp.asarray(scene.position, dt),
            velocity=velocity,
            pressure=jnp.zeros(scene.n, dt),
            kind=jnp.asarray(scene.kind, jnp.int32),
            time=jnp.asarray(0.0, jnp.float64 if jax.config.jax_enable_x64 else jnp.float32),
            step=jnp.asarray(0, jnp.int32),
            coarse_levels=multigrid.CoarseLevels.unbuilt(self.coarse_grids, scene.n, dt)
            if keep_coarse_levels and self.coarse_grids is not None else None,
            solved_pressure=jnp.zeros(scene.n, dt) if self._keeps_solved_pressure else None,
        )

    @property
    def _keeps_solved_pressure(self) -> bool:
        """Whether the state carries CG's unclamped solution as the next solve's start:
        when the step clamps and warm-starts the standard PPE. The clamp is a jump the
        next solve would otherwise have to undo; measured (dam break, 6,930 particles, 200
        steps of its default dt, multigrid): CG 17.26 -> 15.38 iterations a step with
        ``MPS``, 18.51 -> 18.19 with the default preset; the C++ reference's Jacobi-CG
        136.3 -> 125.7 (benchmarks/cpp/mps_reference.cpp, which starts the same way)."""
        c = self.config
        return c.schemes.clamp_negative and c.cg_warm_start and c.schemes.ppe != "projection"

    def refresh(self, state: State) -> State:
        """``state`` as it is: the semi-implicit step derives nothing it carries from the
        positions (the multigrid's coarse levels rebuild by age)."""
        return state

    def allocate(self, state: State, capacity: int | None = None):
        return self.search.allocate(state.position, capacity)

    # ------------------------------------------------------------------ pieces

    def _weights(self, pr: operators.Pairs, radius, fn=kernels.weight, mask=None):
        return pr.kernel(self.config.schemes.kernel, radius, fn, mask)

    def _surface(self, pr: operators.Pairs, n: Array, kind: Array) -> Bool[Array, " n"]:
        """Free surface: ``n < beta n0`` and neighbour count ``N < beta_N N0`` (polymps)."""
        c = self.config
        count = jnp.sum(pr.within(c.re_lap * self.l0), axis=1)
        low_density = n < c.surface_beta * self.ref_pnd.n0
        few = count < c.surface_count_beta * self.ref_lap.neighbours
        return low_density & few & (kind != DUMMY)

    def _laplacian_coefficient(self, pr: operators.Pairs, mask_j) -> Array:
        """PPE pair coefficients ``K_ij`` (1/m^2), standard or HL (:mod:`mpsjax.schemes.hl`)."""
        s = self.config.schemes
        return hl.laplacian_coefficient(pr, s.kernel, self.config.re_lap * self.l0, self.ref_lap, s.hl, s.hl_form,
                                        mask_j)

    def _pressure_force_on_walls(self, pr, p, moving) -> Float[Array, "2"]:
        """Pressure force of the surroundings on the moving walls (N/m),
        ``F = -sum_w l0^2 grad p_w`` over the moving-wall particles, with
        ``grad p_w = (d/n0) sum_j (p_j - p_w) r_wj/r^2 w`` over every neighbour (dummies
        behind the wall at ``p = 0``): by the divergence theorem the surface integral
        ``-oint p n dA`` over the wall body."""
        w = self._weights(pr, self.config.re_grad * self.l0)
        diff = jnp.where(w > 0, pr.gather(p) - p[:, None], 0.0)
        grad = operators.gradient(pr, diff, w, self.ref_grad.n0)
        return -self.l0**2 * jnp.sum(jnp.where(moving[:, None], grad, 0.0), axis=0)

    def _pressure_gradient(self, pr, p, kind, surface, difference_only: bool = False) -> Float[Array, "n 2"]:
        """``<grad p>`` in the form of ``Schemes.gradient`` (:mod:`mpsjax.schemes.gradients`),
        GC-corrected with ``Schemes.gc`` (:mod:`mpsjax.schemes.gc`); ``difference_only``
        keeps ``p_j - p_i`` of the numerator (the energy budget's split of p_min)."""
        c, s = self.config, self.config.schemes
        if s.gradient == "variational" and not difference_only:
            # the adjoint of the HS divergence (p is 0 on dummies and the free surface)
            coefficient = self._weights(pr, c.re_pnd * self.l0, kernels.weight_derivative_over_r)
            return operators.variational_gradient(pr, p, coefficient, self.ref_pnd.kappa * self.ref_pnd.n0)
        w = self._weights(pr, c.re_grad * self.l0, mask=(kind != DUMMY)[pr.j])
        diff = gradients.numerator(pr, p, w, s.gradient, surface, difference_only)
        grad = operators.gradient(pr, diff, w, self.ref_grad.n0)
        if s.gc:
            grad = gc.corrected(pr, grad, w, self.ref_grad.n0, surface, c.gc_min_det)
        return grad

    # ------------------------------------------------------------------ step

    def step(self, state: State, nbrs, params: Params, dt) -> tuple[State, object, StepInfo]:
        """Advance one step of length ``dt`` (a traced scalar): the stages of the module
        docstring, each a method below; ``increments`` collects every mechanism's velocity
        increment (fluid only) for the energy budget."""
        c, s = self.config, self.config.schemes
        params = params.astype(self.dtype)
        # time advances in the clock's precision: with float32 particles a float32 dt would
        # leave the chunk a sliver step (~1e-11 s) short of its target, and the 1/dt terms
        # (HS source, DS) of that sliver step blew the run up (measured, standing wave)
        time_next = state.time + jnp.asarray(dt, state.time.dtype)
        dt = jnp.asarray(dt, self.dtype)
        start_nbrs = nbrs
        nbrs = self.search.update(state.position, nbrs)  # 1. at r^k
        pr = operators.pairs(state.position, nbrs.idx)
        ecs_error = self._ecs_at_start(pr, state) if s.ecs else None
        velocity_star, position_star, increments = self._predictor(state, pr, params, dt, time_next)  # 2.
        nbrs, (ps, ps_lap, crowded), velocity_star, position_star = self._pairs_at_star(  # 3. at r*
            state, nbrs, velocity_star, position_star, increments, dt)
        list_overflow = nbrs.did_buffer_overflow
        nbrs = neighbours.flag_overflow(nbrs, jnp.any(crowded))  # a rollout's one overflow flag
        n_star = operators.number_density(self._weights(ps, c.re_pnd * self.l0))
        surface = self._surface(ps_lap, n_star, state.kind)
        p, p_solved, solve_info, coarse_levels = self._solve_pressure(  # 4. PPE
            state, ps, ps_lap, velocity_star, position_star, n_star, surface, ecs_error, params, dt)
        velocity_new, position_new, wall_force = self._correct(  # 5. corrector
            state, ps, p, p_solved, surface, velocity_star, position_star, increments, dt)
        velocity_new, position_new, displacements = self._after_correction(  # 6-7. DS, shifting
            state, ps, nbrs, velocity_new, position_new, surface, increments, params, dt)
        new_state = State(position=position_new, velocity=velocity_new, pressure=p, kind=state.kind,
                          time=time_next, step=state.step + 1, moving=state.moving, coarse_levels=coarse_levels,
                          solved_pressure=p_solved if self._keeps_solved_pressure else None)
        budget = (energy_budget(self.budget_names, self.mass, self.g, state, new_state, increments, wall_force,
                                displacements) if c.budget else None)
        rebuilt = neighbours.rebuilt(start_nbrs, nbrs)  # at r^k or at r*
        info = self._info(new_state, dt, solve_info, surface, rebuilt, list_overflow, crowded, budget)
        return new_state, nbrs, info

    def _ecs_at_start(self, pr: operators.Pairs, state: State):
        """ECS's PND error ``e^k`` (0 on the free surface) and rate ``Dn/Dt^k`` at ``r^k``."""
        re_pnd, n0 = self.config.re_pnd * self.l0, self.ref_pnd.n0
        n_k = operators.number_density(self._weights(pr, re_pnd))
        rate_k = operators.density_rate(pr, state.velocity,
                                        self._weights(pr, re_pnd, kernels.weight_derivative_over_r))
        return jnp.where(self._surface(pr, n_k, state.kind), 0.0, (n_k - n0) / n0), rate_k

    def _predictor(self, state: State, pr: operators.Pairs, params: Params, dt, time_next):
        """``u* = u^k + dt (nu L[u] + g)``, ``r* = r^k + dt u*`` (fluid); moving walls take
        their prescribed position and velocity at ``t^{k+1}``."""
        fluid2 = (state.kind == FLUID)[:, None]
        non_dummy_j = (state.kind != DUMMY)[pr.j]
        gravity = jnp.asarray([0.0, -self.g], self.dtype)
        w_visc = self._weights(pr, self.config.re_lap * self.l0, mask=non_dummy_j)
        acceleration = params.viscosity * operators.laplacian(pr, state.velocity, w_visc, self.ref_lap.n0,
                                                              self.ref_lap.lam)
        increments = {
            "gravity": jnp.where(fluid2, dt * gravity, 0.0),
            "viscosity": jnp.where(fluid2, dt * acceleration, 0.0),
        }
        velocity_star = state.velocity + increments["gravity"] + increments["viscosity"]
        position_star = jnp.where(fluid2, state.position + dt * velocity_star, state.position)
        if self.motion is not None:  # moving walls: prescribed position and velocity at t^{k+1}
            moving2 = state.moving[:, None]
            shift = (self.motion.displacement(time_next) - self.motion.displacement(state.time)).astype(self.dtype)
            position_star = jnp.where(moving2, state.position + shift, position_star)
            velocity_star = jnp.where(moving2, self.motion.velocity(time_next).astype(self.dtype), velocity_star)
        return velocity_star, position_star, increments

    def _pairs_at_star(self, state: State, nbrs, velocity_star, position_star, increments: dict, dt):
        """The neighbour list at ``r*`` and its packed pairs, after the collision model
        (:mod:`mpsjax.schemes.collision`) where it is on."""
        c = self.config
        if not c.schemes.collision:
            nbrs = self.search.update(position_star, nbrs)
            return nbrs, self._packed_pairs(position_star, nbrs.idx), velocity_star, position_star
        # the collision acts only on pairs closer than collision_distance l0 (all of them
        # in the packed copies), which a settled flow has none of (the dam break: one
        # step in its first 200), so it runs, and the pairs at r* are packed again, only
        # when one is there or the list is rebuilt at the moved positions
        packed = self._packed_pairs(position_star, nbrs.idx)
        pr_col = packed[0]  # within max(re_pnd, re_grad) >= 1.5 l0 > collision_distance l0 (Config)
        close = jnp.any(pr_col.within(c.collision_distance * self.l0))
        dv = increments["collision"] = jax.lax.cond(
            close, lambda: collision.collision_velocity(pr_col, velocity_star, state.kind,
                                                         c.collision_distance * self.l0, c.restitution),
            lambda: jnp.zeros_like(velocity_star))
        velocity_star = velocity_star + dv
        position_star = position_star + dt * dv
        nbrs_star = self.search.update(position_star, nbrs)
        packed = jax.lax.cond(close | neighbours.rebuilt(nbrs, nbrs_star),
                              lambda: self._packed_pairs(position_star, nbrs_star.idx), lambda: packed)
        return nbrs_star, packed, velocity_star, position_star

    def _solve_pressure(self, state: State, ps, ps_lap, velocity_star, position_star, n_star, surface, ecs_error,
                        params: Params, dt):
        """The PPE's source (:mod:`~mpsjax.schemes.hs`, :mod:`~mpsjax.schemes.ecs`), its
        operator (the Laplacian of :mod:`~mpsjax.schemes.hl`, or the projection's
        ``D M D^T`` of :mod:`~mpsjax.schemes.projection`) and the preconditioned CG solve.
        Returns ``(p, p_solved, solve_info, coarse_levels)``: ``p`` clamped where the
        clamp is on, ``p_solved`` CG's own solution."""
        c, s = self.config, self.config.schemes
        rho, n0 = self.rho, self.ref_pnd.n0
        re_pnd = c.re_pnd * self.l0
        non_dummy = state.kind != DUMMY
        unknown = non_dummy & ~surface
        if s.hs:
            dw_over_r = self._weights(ps, re_pnd, kernels.weight_derivative_over_r)
            source, _ = hs.hs_source(ps, velocity_star, dw_over_r, n0, rho, dt)
            if s.mixed_source:
                source = source + hs.pnd_source(n_star, n0, rho, dt, params.mixed_relaxation)
        else:
            source = hs.pnd_source(n_star, n0, rho, dt, params.relaxation)
        if s.ecs:
            source = source - ecs.ecs_compensation(*ecs_error, n0, rho, dt, params.ecs_scale)
        if s.ppe == "projection":
            # D M D^T p / (kappa n0)^2 = (rho/(kappa n0 dt)) D u* = -S/kappa with the HS source S;
            # no compressibility term (it would make the projection inexact); the compact
            # Laplacian, spectrally close, gives the multigrid its coarse levels. Dummies are in
            # D (they are in the PND), so they carry a pressure too: with p = 0 there, the
            # gradient of a hydrostatic field is wrong next to the walls and gravity is not
            # in the range of G (measured: a tank at rest held at 0.70 rho g H); the multigrid
            # smooths with the operator solved (multigrid.Multigrid.build)
            kappa = self.ref_pnd.kappa
            operator = projection.assemble(ps, dw_over_r, state.kind == FLUID, ~surface, kappa * n0,
                                           self._laplacian_coefficient(ps_lap, None),
                                           params.projection_stabilisation, laplacian_j=ps_lap.j)
            laplacian_operator, unknown = operator.laplacian, operator.unknown
            # incremental: solve the stabilised operator for the change of pressure, p = p^k + dp,
            # with the defect of the exact system, so the stabilisation acts on dp only (a
            # hydrostatic state is then held exactly; with epsilon L on p itself the corners of
            # a tank at rest stirred up 0.06 m/s)
            offset = jnp.where(unknown, state.pressure, 0.0)
            rhs = jnp.where(unknown, -source / kappa - operator.exact(offset), 0.0)
            guess = jnp.zeros_like(offset)
        else:
            coefficient = self._laplacian_coefficient(ps_lap, non_dummy[ps_lap.j])
            operator = laplacian_operator = pressure.assemble(
                ps_lap.j, coefficient, unknown, rho * params.compressibility / dt**2)
            rhs = jnp.where(unknown, -source, 0.0)
            offset = 0.0
            guess = (state.solved_pressure if self._keeps_solved_pressure
                     else state.pressure if c.cg_warm_start else jnp.zeros_like(state.pressure))
        mg, coarse_levels = None, state.coarse_levels
        if self.coarse_grids is not None:
            if coarse_levels is not None:
                # carried: rebuilt when MAX_AGE steps old (not with the neighbour list, which the
                # dam break rebuilds every 3-5 steps: 1.03-1.06x faster steps, CG +-2 %)
                age = state.step - coarse_levels.built_step
                coarse_levels = jax.lax.cond(
                    (age < 0) | (age >= multigrid.MAX_AGE),
                    lambda: multigrid.CoarseLevels.build(self.coarse_grids, laplacian_operator, position_star,
                                                         state.step),
                    lambda: coarse_levels)
            mg = multigrid.Multigrid.build(self.coarse_grids, laplacian_operator, position_star, smoother=operator,
                                           coarse=coarse_levels)  # None: built for this step alone
        p, solve_info = pressure.solve(operator, rhs, guess, c.cg_tol, c.cg_maxiter, c.cg_preconditioner, mg)
        p_solved = jnp.where(unknown, offset + p, 0.0)
        p = jnp.maximum(p_solved, 0.0) if s.clamp_negative else p_solved
        return p, p_solved, solve_info, coarse_levels

    def _correct(self, state: State, ps, p, p_solved, surface, velocity_star, position_star, increments: dict, dt):
        """``u = u* - (dt/rho) <grad p>``, ``r = r* + dt (u - u*)`` (fluid); the budget's
        split of the correction (p_j - p_i part, p_min's rest, the clamp's change) and the
        pressure force on the moving walls. Returns ``(u, r, wall_force or None)``."""
        c, s = self.config, self.config.schemes

        def correction(p, difference_only=False):
            grad = self._pressure_gradient(ps, p, state.kind, surface, difference_only)
            return jnp.where((state.kind == FLUID)[:, None], -(dt / self.rho) * grad, 0.0)

        du = increments["pressure"] = correction(p)
        wall_force = None
        if c.budget:
            solved = correction(p_solved) if s.clamp_negative else du
            if s.gradient == "pmin":
                increments["pressure"] = correction(p_solved, difference_only=True)
                increments["p_min"] = solved - increments["pressure"]
            else:
                increments["pressure"] = solved
            if s.clamp_negative:
                increments["clamp"] = du - solved
            if self.motion is not None:
                wall_force = self._pressure_force_on_walls(ps, p, state.moving)
        return velocity_star + du, position_star + dt * du, wall_force

    def _after_correction(self, state: State, ps, nbrs, velocity, position, surface, increments: dict,
                          params: Params, dt):
        """DS (:mod:`~mpsjax.schemes.stabilisation`: a displacement, with the velocity
        ``delta r / dt`` for ``ds_form="velocity"`` or with the close pairs' approach
        velocity removed for ``"position"``, dt-consistent) and shifting
        (:mod:`~mpsjax.schemes.shifting`). Returns ``(u, r, displacements)``, the last the
        position changes that are not ``dt`` times a velocity change (for the budget)."""
        c, s = self.config, self.config.schemes
        l0, kind = self.l0, state.kind
        displacements = {}
        if s.ds:
            delta = stabilisation.ds_displacement(ps, position, kind, params.ds_strength, params.ds_threshold * l0,
                                                  self.ref_pnd.n0)
            if s.ds_form == "velocity":
                increments["ds"] = delta / dt
                velocity = velocity + delta / dt
            else:
                dv = increments["ds"] = stabilisation.ds_contact_velocity(ps, position, velocity, kind,
                                                                          params.ds_threshold * l0)
                velocity = velocity + dv
                displacements["ds"] = delta - dt * dv
            position = position + delta
        if s.shifting:
            move, dv = shifting.shift(operators.pairs(position, nbrs.idx), velocity, kind, surface,
                                      params.shifting_coefficient, dt, kernel=s.kernel, l0=l0,
                                      re_pnd=c.re_pnd * l0, re_lap=c.re_lap * l0, re_grad=c.re_grad * l0,
                                      n0_pnd=self.ref_pnd.n0, n0_grad=self.ref_grad.n0,
                                      shifting_max=c.shifting_max)
            increments["shifting"] = dv
            displacements["shifting"] = move - dt * dv
            velocity = velocity + dv
            position = position + move
        return velocity, position, displacements

    @property
    def budget_names(self) -> tuple[str, ...]:
        """The mechanisms of the energy budget, in the order of :attr:`StepInfo.budget`."""
        return mechanism_names(self.config.schemes, self.motion is not None)

    def _info(self, st: State, dt, solve_info, surface, rebuilt, overflow, crowded, budget=None) -> StepInfo:
        return step_info(st, dt, self.mass, self.g, self.l0, self.domain_lo, self.domain_hi, self.gauges,
                         self.probes, solve_info, surface, rebuilt, overflow, crowded, budget)

    # ------------------------------------------------------------------ time step

    def stable_dt(self, state: State) -> Float[Array, ""]:
        """``min(dt_max, courant l0 / max|u|)`` over fluid particles."""
        c = self.config
        fluid = state.kind == FLUID
        speed = jnp.sqrt(jnp.max(jnp.where(fluid, jnp.sum(state.velocity**2, axis=1), 0.0)))
        if not c.adaptive_dt:
            return jnp.asarray(c.dt, state.time.dtype)
        limit = c.courant * self.l0 / jnp.maximum(speed, 1e-30)
        return jnp.minimum(jnp.asarray(c.dt, state.time.dtype), limit.astype(state.time.dtype))
