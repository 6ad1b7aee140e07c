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
are off are never traced.
"""

from __future__ import annotations

import dataclasses
import math

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, Bool, Float, Int

from . import diagnostics, kernels, multigrid, neighbours, operators, pressure
from .schemes import projection, stabilisation
from .config import X64_OFF, Config, ConfigError, Params
from .operators import DIM, DUMMY, FLUID
from .scene import Scene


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


@dataclasses.dataclass(frozen=True)
class Model:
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

    @property
    def dtype(self):
        return jnp.float64 if self.config.dtype == "float64" else jnp.float32

    @property
    def mass(self) -> float:
        return self.rho * self.l0**2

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

    def allocate(self, state: State, capacity: int | None = None):
        return self.search.allocate(state.position, capacity)

    # ------------------------------------------------------------------ pieces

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

    def _weights(self, pr: operators.Pairs, radius, fn=kernels.weight, mask=None):
        return pr.kernel(self.config.schemes.kernel, radius, fn, mask)

    def _surface(self, pr: operators.Pairs, n: Array, kind: Array) -> Bool[Array, " n"]:
        """Free surface: ``n < beta n0`` and neighbour count ``N < beta_N N0`` (polymps)."""
        c = self.config
        count = jnp.sum(pr.within(c.re_lap * self.l0), axis=1)
        low_density = n < c.surface_beta * self.ref_pnd.n0
        few = count < c.surface_count_beta * self.ref_lap.neighbours
        return low_density & few & (kind != DUMMY)

    def _laplacian_coefficient(self, pr: operators.Pairs, non_dummy_j: Array) -> Array:
        """PPE pair coefficients ``K_ij`` (1/m^2): standard, or HL (published/normalised)."""
        s = self.config.schemes
        re = self.config.re_lap * self.l0
        ref = self.ref_lap
        if not s.hl:
            w = self._weights(pr, re, mask=non_dummy_j)
            return (2 * DIM / (ref.lam * ref.n0)) * w
        k = self._weights(pr, re, kernels.higher_order_laplacian_kernel, mask=non_dummy_j)
        scale = ref.hl_normalisation if s.hl_form == "normalised" else 1.0
        return (scale / ref.n0) * k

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
        """``grad p``: p_min form ``(d/n0) sum (p_j - p_hat_i) r_ij/r^2 w``, the
        midpoint form (numerator ``p_i + p_j``), the plain difference ``p_j - p_i`` or the
        tensile-instability-controlled midpoint form (``tic``);
        ``difference_only`` keeps ``p_j - p_i`` of the p_min numerator
        (the energy budget's split of the p_min term ``p_i - p_hat_i``)."""
        s = self.config.schemes
        if s.gradient == "variational" and not difference_only:
            # -(1/(kappa n0)) sum_j (w'/r)(p_i + p_j) r_ij: the adjoint of the HS divergence
            # (mpsjax.schemes.projection); p is 0 on dummies and the free surface
            c = self._weights(pr, self.config.re_pnd * self.l0, kernels.weight_derivative_over_r)
            return operators.variational_gradient(pr, p, c, self.ref_pnd.kappa * self.ref_pnd.n0)
        re = self.config.re_grad * self.l0
        n0 = self.ref_grad.n0
        in_grad = kind != DUMMY
        mask_j = in_grad[pr.j]
        w = self._weights(pr, re, mask=mask_j)
        p_j = pr.gather(p)
        if difference_only or s.gradient == "difference":
            diff = p_j - p[:, None]
        elif s.gradient == "pmin":
            p_hat = jnp.minimum(p, jnp.min(jnp.where(w > 0, p_j, jnp.inf), axis=1))
            diff = p_j - p_hat[:, None]
        else:
            # antisymmetric midpoint numerator p_i + p_j (Oochi 2010; OpenMps
            # PRESSURE_GRADIENT_MIDPOINT). The p_hat-subtracted CMPS numerator
            # (p_i + p_j) - (p_hat_i + p_hat_j) cancels a linear field in the interior
            # (p - p_hat is constant there): measured, a hydrostatic column free-falls.
            diff = p[:, None] + p_j
            if s.gradient == "tic":  # Sun et al. 2018: difference form for interior tension
                tension = (p < 0) & ~surface
                diff = jnp.where(tension[:, None], p_j - p[:, None], diff)
        diff = jnp.where(w > 0, diff, 0.0)
        grad = operators.gradient(pr, diff, w, n0)
        if s.gc:
            b = operators.moment_matrix(pr, w, n0)
            det = b[:, 0, 0] * b[:, 1, 1] - b[:, 0, 1] * b[:, 1, 0]
            ok = (det * DIM**2 > self.config.gc_min_det) & ~surface
            safe_det = jnp.where(ok, det, 1.0)
            inv = jnp.stack([
                jnp.stack([b[:, 1, 1], -b[:, 0, 1]], -1),
                jnp.stack([-b[:, 1, 0], b[:, 0, 0]], -1),
            ], -2) / safe_det[:, None, None]
            eye = DIM * jnp.eye(DIM, dtype=p.dtype)
            correction = jnp.where(ok[:, None, None], inv, eye) / DIM
            grad = jnp.sum(correction * grad[:, None, :], axis=-1)  # not einsum: a dot kernel per call on CPU
        return grad

    def _collision(self, pr, velocity, kind) -> Float[Array, "n 2"]:
        """Koshizuka-type collision: approaching pairs closer than ``collision_distance l0``.

        ``du_i = (1+e) mu (u_ij . n) n`` with ``n = r_ij/r`` and ``mu = 1/2`` (fluid pair)
        or 1 (wall: infinite mass), applied to fluid ``i`` only, all pairs at once.
        """
        c = self.config
        du = pr.gather(velocity) - velocity[:, None, :]
        vn = jnp.sum(du * pr.dx, axis=-1) / pr.r
        kind_j = pr.gather(kind)
        close = pr.within(c.collision_distance * self.l0) & (kind_j != DUMMY) & (vn < 0)
        mu = jnp.where(kind_j == FLUID, 0.5, 1.0)
        impulse = jnp.where(close, (1 + c.restitution) * mu * vn / pr.r, 0.0)
        dv = jnp.sum(impulse[..., None] * pr.dx, axis=1)
        return jnp.where((kind == FLUID)[:, None], dv, 0.0)

    def _shifting(self, pr, velocity, kind, surface, params, dt):
        """Fickian particle shifting (Lind et al. 2012; Skillen et al. 2013), MPS form.

        ``delta r_i = -D grad C_i`` with the concentration ``C_i = n_i/n0`` and its exact
        gradient ``grad C_i = -(1/n0) sum_j (w'/r) r_ij`` (every neighbour, dummies
        included, radius ``re_pnd``), and ``D = A l0 |u_i| dt`` (``A`` =
        ``params.shifting_coefficient``). On the free surface and within ``re_lap`` of it
        only the tangential part ``(I - n (x) n) grad C`` is applied, with ``n`` the unit
        vector from the particle to the centroid of its ``re_lap`` neighbourhood (the
        surface normal, up to sign; the particle's own ``grad C`` would give zero). A
        shift longer than ``shifting_max l0`` is scaled down to it. The velocity is
        carried to the new position by the Taylor correction
        ``delta u_i = (delta r_i . grad) u_i`` (MPS gradient of ``u_j - u_i`` over the
        non-dummy neighbours within ``re_grad``). ``pr`` is the pair geometry at the end
        of the step; fluid particles only. Returns ``(delta r, delta u)``.
        """
        c = self.config
        fluid = kind == FLUID
        re_pnd, re_lap = c.re_pnd * self.l0, c.re_lap * self.l0
        dw_over_r = self._weights(pr, re_pnd, kernels.weight_derivative_over_r)
        grad_c = -jnp.sum(dw_over_r[..., None] * pr.dx, axis=1) / self.ref_pnd.n0
        w_big = self._weights(pr, re_lap)
        centroid = jnp.sum(w_big[..., None] * pr.dx, axis=1)
        normal = centroid / jnp.sqrt(jnp.sum(centroid**2, axis=1, keepdims=True) + (1e-6 * self.l0) ** 2)
        near_surface = surface | jnp.any((w_big > 0) & pr.gather(surface & fluid), axis=1)
        tangential = grad_c - jnp.sum(grad_c * normal, axis=1, keepdims=True) * normal
        grad_c = jnp.where(near_surface[:, None], tangential, grad_c)
        speed = jnp.sqrt(jnp.sum(velocity**2, axis=1) + 1e-30)
        shift = -(params.shifting_coefficient * self.l0 * dt * speed)[:, None] * grad_c
        length = jnp.sqrt(jnp.sum(shift**2, axis=1) + 1e-30)
        shift = shift * jnp.minimum(1.0, c.shifting_max * self.l0 / length)[:, None]
        shift = jnp.where(fluid[:, None], shift, 0.0)
        w = self._weights(pr, c.re_grad * self.l0, mask=pr.gather(kind != DUMMY))
        du = pr.gather(velocity) - velocity[:, None, :]
        grad_u = jnp.stack([operators.gradient(pr, du[..., a], w, self.ref_grad.n0) for a in range(DIM)], axis=1)
        return shift, jnp.sum(grad_u * shift[:, None, :], axis=-1)

    # ------------------------------------------------------------------ step

    def step(self, state: State, nbrs, params: Params, dt) -> tuple[State, object, StepInfo]:
        """Advance one step of length ``dt`` (a traced scalar)."""
        c, s = self.config, self.config.schemes
        params = params.astype(self.dtype)
        # time advances in the clock's precision: with float32 particles a float32 dt would
        # leave the chunk a sliver step (~1e-11 s) short of its target, and the 1/dt terms
        # (HS source, DS) of that sliver step blew the run up (measured, standing wave)
        time_next = state.time + jnp.asarray(dt, state.time.dtype)
        dt = jnp.asarray(dt, self.dtype)
        rho, l0 = self.rho, self.l0
        re_pnd, re_lap = c.re_pnd * l0, c.re_lap * l0
        n0 = self.ref_pnd.n0
        kind = state.kind
        fluid = kind == FLUID
        fluid2 = fluid[:, None]
        non_dummy = kind != DUMMY
        gravity = jnp.asarray([0.0, -self.g], self.dtype)

        velocity = state.velocity

        # 1. neighbours and quantities at r^k
        start_nbrs = nbrs
        nbrs = self.search.update(state.position, nbrs)
        pr = operators.pairs(state.position, nbrs.idx)
        non_dummy_j = non_dummy[pr.j]

        if s.ecs:
            w_k = self._weights(pr, re_pnd)
            n_k = operators.number_density(w_k)
            rate_k = operators.density_rate(pr, velocity, self._weights(pr, re_pnd, kernels.weight_derivative_over_r))
            error_k = jnp.where(self._surface(pr, n_k, kind), 0.0, (n_k - n0) / n0)

        # 2. predictor
        w_visc = self._weights(pr, re_lap, mask=non_dummy_j)
        acceleration = params.viscosity * operators.laplacian(pr, velocity, w_visc, self.ref_lap.n0, self.ref_lap.lam)
        increments = {  # velocity increment of each mechanism (fluid only), for the budget
            "gravity": jnp.where(fluid2, dt * gravity, 0.0),
            "viscosity": jnp.where(fluid2, dt * acceleration, 0.0),
        }
        velocity_star = velocity + increments["gravity"] + increments["viscosity"]
        position_star = jnp.where(fluid2, state.position + dt * velocity_star, state.position)
        if self.motion is not None:  # moving walls: prescribed position and velocity at t^{k+1}
            moving2 = state.moving[:, None]
            shift = (self.motion.displacement(time_next) - self.motion.displacement(state.time)).astype(self.dtype)
            position_star = jnp.where(moving2, state.position + shift, position_star)
            velocity_star = jnp.where(moving2, self.motion.velocity(time_next).astype(self.dtype), velocity_star)

        if s.collision:
            # the collision acts only on pairs closer than collision_distance l0 (all of them
            # in the packed copies), which a settled flow has none of (the dam break: one
            # step in its first 200), so it runs, and the pairs at r* are packed again, only
            # when one is there or the list is rebuilt at the moved positions
            packed = self._packed_pairs(position_star, nbrs.idx)
            pr_col = packed[0]  # within max(re_pnd, re_grad) >= 1.5 l0 > collision_distance l0 (Config)
            close = jnp.any(pr_col.within(c.collision_distance * l0))
            dv = increments["collision"] = jax.lax.cond(
                close, lambda: self._collision(pr_col, velocity_star, kind), lambda: jnp.zeros_like(velocity_star))
            velocity_star = velocity_star + dv
            position_star = position_star + dt * dv
            nbrs_star = self.search.update(position_star, nbrs)
            packed = jax.lax.cond(close | neighbours.rebuilt(nbrs, nbrs_star),
                                  lambda: self._packed_pairs(position_star, nbrs_star.idx), lambda: packed)
            nbrs = nbrs_star
        else:
            nbrs = self.search.update(position_star, nbrs)
            packed = self._packed_pairs(position_star, nbrs.idx)

        # 3. at r*: the pairs within re_pnd/re_grad (ps) and within re_lap (ps_lap), packed
        ps, ps_lap, crowded = packed
        list_overflow = nbrs.did_buffer_overflow
        nbrs = neighbours.flag_overflow(nbrs, jnp.any(crowded))  # a rollout's one overflow flag
        n_star = operators.number_density(self._weights(ps, re_pnd))
        surface = self._surface(ps_lap, n_star, kind)
        unknown = non_dummy & ~surface

        # 4. PPE
        def pnd_source(relaxation):  # the standard source, -gamma (rho/dt^2)(n* - n0)/n0
            return -relaxation * (rho / dt**2) * (n_star - n0) / n0

        if s.hs:
            dw_over_r = self._weights(ps, re_pnd, kernels.weight_derivative_over_r)
            rate = operators.density_rate(ps, velocity_star, dw_over_r)
            source = -(rho / (n0 * dt)) * rate
            if s.mixed_source:
                source = source + pnd_source(params.mixed_relaxation)
        else:
            source = pnd_source(params.relaxation)
        if s.ecs:
            ecs = jnp.abs(error_k) * rate_k + jnp.abs(rate_k) * error_k
            source = source - params.ecs_scale * (rho / (n0 * dt)) * ecs
        if s.ppe == "projection":
            # D M D^T p / (kappa n0)^2 = (rho/(kappa n0 dt)) D u* = -S/kappa with the HS source S;
            # no compressibility term (it would make the projection inexact); the compact
            # Laplacian, spectrally close, gives the multigrid its coarse levels. Dummies are in
            # D (they are in the PND), so they carry a pressure too: with p = 0 there, the
            # gradient of a hydrostatic field is wrong next to the walls and gravity is not
            # in the range of G (measured: a tank at rest held at 0.70 rho g H); the multigrid
            # smooths with the operator solved (multigrid.Multigrid.build)
            kappa = self.ref_pnd.kappa
            unknown = ~surface
            coefficient = self._laplacian_coefficient(ps_lap, None)
            operator = projection.assemble(ps, dw_over_r, fluid, unknown, kappa * n0, coefficient,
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
        p = jnp.where(unknown, offset + p, 0.0)

        # 5. corrector (with the clamped pressure)
        def correction(p, difference_only=False):
            grad = self._pressure_gradient(ps, p, kind, surface, difference_only)
            return jnp.where(fluid2, -(dt / rho) * grad, 0.0)

        p_solved = p
        if s.clamp_negative:
            p = jnp.maximum(p, 0.0)
        du = correction(p)
        increments["pressure"] = du
        if c.budget:  # split: p_j - p_i part, p_min part p_i - p_hat_i, clamp's change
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
        velocity_new = velocity_star + du
        position_new = position_star + dt * du

        # 6. DS (stabilisation.py): a displacement, with the velocity delta r / dt (ds_form
        # "velocity") or with the close pairs' approach velocity removed ("position", dt-consistent)
        displacements = {}  # mechanisms whose position change is not dt x their velocity change
        if s.ds:
            delta = stabilisation.ds_displacement(ps, position_new, kind, params.ds_strength,
                                                  params.ds_threshold * l0, self.ref_pnd.n0)
            if s.ds_form == "velocity":
                increments["ds"] = delta / dt
                velocity_new = velocity_new + delta / dt
            else:
                dv = increments["ds"] = stabilisation.ds_contact_velocity(ps, position_new, velocity_new, kind,
                                                                          params.ds_threshold * l0)
                velocity_new = velocity_new + dv
                displacements["ds"] = delta - dt * dv
            position_new = position_new + delta

        # 7. shifting
        if s.shifting:
            shift, dv = self._shifting(operators.pairs(position_new, nbrs.idx), velocity_new, kind, surface, params, dt)
            increments["shifting"] = dv
            displacements["shifting"] = shift - dt * dv
            velocity_new = velocity_new + dv
            position_new = position_new + shift

        new_state = State(position=position_new, velocity=velocity_new, pressure=p, kind=kind,
                          time=time_next, step=state.step + 1, moving=state.moving, coarse_levels=coarse_levels,
                          solved_pressure=p_solved if self._keeps_solved_pressure else None)
        budget = None
        if c.budget:
            budget = self._budget(state, new_state, increments, wall_force if self.motion is not None else None,
                                  displacements)
        rebuilt = neighbours.rebuilt(start_nbrs, nbrs)  # at r^k or at r*
        info = self._info(new_state, dt, solve_info, surface, rebuilt, list_overflow,
                          crowded, budget)
        return new_state, nbrs, info

    @property
    def budget_names(self) -> tuple[str, ...]:
        """The mechanisms of the energy budget, in the order of :attr:`StepInfo.budget`."""
        s = self.config.schemes
        return (("gravity", "viscosity") + (("collision",) if s.collision else ()) + ("pressure",)
                + (("p_min",) if s.gradient == "pmin" else ()) + (("clamp",) if s.clamp_negative else ())
                + (("ds",) if s.ds else ()) + (("shifting",) if s.shifting else ())
                + (("wall_motion",) if self.motion is not None else ()))

    def _budget(self, old: State, new: State, increments: dict, wall_force=None,
                displacements=None) -> Float[Array, " m"]:
        """Mechanical energy each mechanism adds in this step (J/m), summing exactly to
        ``Delta(E_k + E_p)``.

        The velocity update is a sum of increments ``du = sum_m du_m``: gravity,
        viscosity, collision, pressure (the gradient of the solved pressure with the
        numerator ``p_j - p_i``), p_min (the rest of the p_min numerator,
        ``p_i - p_hat_i``, a repulsion that is zero for a linear field), clamp (the
        change of the correction when ``p < 0`` is set to 0), DS. Mechanism ``m`` does the work
        ``W_m = m_p sum_i u_bar_i . du_m,i`` with ``u_bar = (u^k + u^{k+1})/2``, so that
        ``sum_m W_m = Delta E_k`` exactly, whatever the order of the updates. (Charging
        each increment at the velocity it was applied to instead splits one step into
        large opposite transfers: in water at rest, gravity adds and the pressure
        removes ``m_p g^2 dt^2 / 2`` per particle per step.) Every position update of
        the step is the velocity update times ``dt`` (``r^{k+1} = r^k + dt u^{k+1}``),
        so ``Delta E_p = m_p g dt sum_i v_i^{k+1}`` and gravity is charged
        ``W_g + Delta E_p = (m_p g dt / 2) sum_i (v_i^{k+1} - v_i^k)``: the energy error
        of the symplectic-Euler exchange with the potential energy, which telescopes to
        ``g dt/2`` times the change of vertical momentum (bounded). Shifting and the
        position form of DS break this (their displacement has no velocity; shifting's
        Taylor velocity correction ``delta u`` moves nothing): for each, the part of its
        displacement that is not ``dt`` times its velocity change, ``displacements[m]``,
        lifts the water by ``m_p g sum_i delta y_i``, charged to ``m`` (so gravity keeps
        the form above).

        Moving walls: ``wall_motion`` is the work the walls do on the water,
        ``-F . U_bar dt`` with ``F`` the pressure force on them
        (:meth:`_pressure_force_on_walls`) and ``U_bar`` their mean velocity over the
        step (zero for a wall at rest). The water receives it through the pressure
        correction, so it is taken out of ``pressure`` (which keeps the rest: the
        numerical work of the pressure inside the water) and the sum still closes.
        (Viscous and collision forces of the walls are left in those terms.)
        """
        fluid = (new.kind == FLUID)[:, None]
        u_bar = jnp.where(fluid, 0.5 * (old.velocity + new.velocity), 0.0)
        work = {name: self.mass * jnp.sum(u_bar * du) for name, du in increments.items()}
        potential_change = (diagnostics.potential_energy(new.position, new.kind == FLUID, self.mass, self.g)
                            - diagnostics.potential_energy(old.position, old.kind == FLUID, self.mass, self.g))
        work["gravity"] = work["gravity"] + potential_change
        for name, displacement in (displacements or {}).items():
            lift = self.mass * self.g * jnp.sum(displacement[:, 1])
            work["gravity"] = work["gravity"] - lift
            work[name] = work[name] + lift
        if wall_force is not None:
            moving = old.moving[:, None]
            wall_velocity = jnp.sum(jnp.where(moving, 0.5 * (old.velocity + new.velocity), 0.0), axis=0) / jnp.sum(moving)
            work["wall_motion"] = -jnp.dot(wall_velocity, wall_force) * (new.time - old.time)
            work["pressure"] = work["pressure"] - work["wall_motion"]
        return jnp.stack([work[name] for name in self.budget_names])

    def _info(self, st: State, dt, solve_info, surface, rebuilt, overflow, crowded, budget=None) -> StepInfo:
        fluid = st.kind == FLUID
        speed = jnp.sqrt(jnp.max(jnp.where(fluid, jnp.sum(st.velocity**2, axis=1), 0.0)))
        finite = jnp.all(jnp.isfinite(st.position)) & jnp.all(jnp.isfinite(st.velocity)) & jnp.all(jnp.isfinite(st.pressure))
        lo = jnp.asarray(self.domain_lo, st.position.dtype)
        hi = jnp.asarray(self.domain_hi, st.position.dtype)
        outside = jnp.any((st.position < lo) | (st.position > hi))
        gauges = [
            diagnostics.surface_height(st.position, fluid, self.l0, gg.x,
                                       jnp.arange(gg.y_lo, gg.y_hi + 1e-12, 0.5 * self.l0, dtype=st.position.dtype),
                                       gg.normalisation) - gg.reference
            for gg in self.gauges
        ]
        in_ppe = st.kind != DUMMY
        probes = [diagnostics.probe_pressure(st.position, st.pressure, in_ppe,
                                             jnp.asarray([pp.x, pp.y], st.position.dtype), self.l0)
                  for pp in self.probes]
        return StepInfo(
            time=st.time, dt=dt,
            kinetic=diagnostics.kinetic_energy(st.velocity, fluid, self.mass),
            potential=diagnostics.potential_energy(st.position, fluid, self.mass, self.g),
            cg_iterations=solve_info.iterations, cg_residual=solve_info.residual,
            courant=speed * dt / self.l0, max_speed=speed,
            surface_particles=jnp.sum(surface & fluid),
            rebuilt=rebuilt, overflow=overflow, crowded=crowded,
            nonfinite=~finite, out_of_domain=outside,
            gauges=jnp.stack(gauges) if gauges else jnp.zeros((0,), st.position.dtype),
            probes=jnp.stack(probes) if probes else jnp.zeros((0,), st.position.dtype),
            budget=budget if budget is not None else jnp.zeros((0,), st.position.dtype),
        )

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
