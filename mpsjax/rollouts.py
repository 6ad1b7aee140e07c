"""A differentiable rollout: ``n`` fixed-``dt`` steps under ``lax.scan``.

:func:`simulate` is the production driver (adaptive dt, host checks between chunks,
HDF5 as it goes). A :class:`Rollout` is its pure counterpart for gradients and
ensembles: no host callbacks, a fixed time step and a neighbour capacity fixed before
the trace, so ``jax.grad``, ``jax.jit`` and ``jax.vmap`` apply to the whole run::

    roll = mpsjax.Rollout.build(scene, config, n_steps=500)
    def loss(params):
        traj = roll(params)
        return jnp.mean((traj.gauge(scene, "elevation_x0.500") - target) ** 2)
    grads = jax.grad(loss)(mpsjax.Params())

What is differentiable: every :class:`~mpsjax.Params` field (DS strength and threshold,
ECS scale, PPE relaxation, compressibility, viscosity), and the initial state. The
pressure solve differentiates implicitly (``lax.custom_linear_solve``: the adjoint is
one more CG solve with the same operator, run to the same ``Config.cg_tol``). The
discrete decisions (free-surface flags, the neighbour lists, the collision trigger,
``p_min``, the clamp's active set) are piecewise constant: their gradient is zero, and
a finite difference whose step makes a pair cross a radius or a particle change its
surface flag disagrees with the gradient. A too-small neighbour capacity or a failed
check is never ignored: :attr:`Trajectory.overflow` and :attr:`Trajectory.failed` say
so, and :meth:`Trajectory.check` raises :class:`~mpsjax.SimulationError`.
"""

from __future__ import annotations

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, Bool, Int

from .config import Config, ConfigError, Params
from .operators import FLUID
from .scene import Scene
from .simulation import CFL, CG_FAILED, NONFINITE, OK, OUT_OF_DOMAIN, OVERFLOW, REASONS, SimulationError, validate
from .state import State, Step, StepInfo
from .steps import build as build_step


class Trajectory(eqx.Module):
    """What a rollout returns: the final state and every step's :class:`StepInfo`
    (leading axis ``n_steps``: ``info.gauges`` is ``(n_steps, g)``, ``info.kinetic``
    ``(n_steps,)`` ...), and whether (and where first) a check failed."""

    state: State
    info: StepInfo
    overflow: Bool[Array, ""]
    failed: Bool[Array, ""]
    first_failure: Int[Array, ""]  # index of the first failed step (n_steps if none)
    reason: Int[Array, ""]  # a status code of mpsjax.simulation (OK = 0)

    def check(self) -> "Trajectory":
        """Raise :class:`~mpsjax.SimulationError` (host side) if a step failed; for an
        ensemble, the first failed member's reason is given."""
        if not bool(jnp.any(self.failed)):
            return self
        k = int(jnp.min(jnp.where(self.failed, self.first_failure, np.iinfo(np.int32).max)))
        code = int(jnp.max(jnp.where(self.failed & (self.first_failure == k), self.reason, 0)))
        reason = REASONS.get(code, "neighbour list overflow: build the Rollout with a larger capacity")
        time = float(np.max(np.asarray(self.info.time)[..., k]))
        raise SimulationError(reason, k + 1, time)


def _status(info: StepInfo, config: Config) -> Int[Array, " n"]:
    """Per-step status code, as in :func:`mpsjax.simulate` (overflow first)."""
    not_converged = (info.cg_residual > config.cg_tol) & (info.cg_iterations >= config.cg_maxiter)
    return jnp.select(
        [info.out_of_slots, info.nonfinite, info.out_of_domain,
         info.courant > config.courant_max, not_converged],
        [OVERFLOW, NONFINITE, OUT_OF_DOMAIN, CFL, CG_FAILED], OK).astype(jnp.int32)


class Rollout(eqx.Module):
    """``n_steps`` steps of ``dt`` from a fixed initial state, as a pure function of
    :class:`~mpsjax.Params` (and optionally of the initial state).

    ``checkpoint`` (rematerialisation of the backward pass): ``None`` stores every
    step's intermediates; ``1`` checkpoints each step (stores only the state between
    steps); ``k > 1`` nests two levels: the state is stored at every ``k``-th step
    and, while a chunk is recomputed in the backward pass, at each of its ``k`` steps,
    so ``n_steps / k + k`` states are held instead of ``n_steps`` (``k ~ sqrt(n_steps)``),
    for one more forward recomputation. The value and the gradient are the same in
    every mode (measured: ``benchmarks/results/gradients.json``).
    """

    model: Step = eqx.field(static=True)
    initial: State
    neighbours: object
    n_steps: int = eqx.field(static=True)
    dt: float = eqx.field(static=True)
    checkpoint: int | None = eqx.field(static=True)

    @classmethod
    def build(cls, scene: Scene, config: Config, n_steps: int | None = None, *, horizon: float | None = None,
              dt: float | None = None, capacity: int | None = None, checkpoint: int | None = 1,
              keep_coarse_levels: bool = False) -> "Rollout":
        """A rollout of ``scene`` with ``config`` for ``n_steps`` (or to ``horizon`` s).

        ``dt`` defaults to ``config.dt``, the scene's step when that is ``None`` (fixed: the
        adaptive step of :func:`simulate` is not used here). ``capacity`` is the number of neighbour slots per particle;
        the default is jax-md's initial count times ``config.capacity_multiplier``.
        ``keep_coarse_levels``: carry the multigrid's coarse levels between steps, as
        :func:`simulate` does (:meth:`Step.initial_state`): 1.2-1.5x faster steps, but
        a gradient stores them at every checkpoint (5,920 particles: 1.2 MB a state), so
        the default rebuilds them every step.
        """
        config = config.for_scene(scene)
        dt = float(config.dt if dt is None else dt)
        validate(scene, config.replace(dt=dt))
        if (n_steps is None) == (horizon is None):
            raise ConfigError("n_steps", "give exactly one of n_steps and horizon")
        if n_steps is None:
            n_steps = int(round(horizon / dt))
        if n_steps < 1:
            raise ConfigError("n_steps", f"must be >= 1, got {n_steps}")
        if checkpoint is not None and (checkpoint < 1 or n_steps % checkpoint):
            raise ConfigError("checkpoint", f"must be None or a divisor of n_steps = {n_steps}, got {checkpoint}")
        model = build_step(scene, config)
        initial = model.initial_state(scene, keep_coarse_levels)
        return cls(model=model, initial=initial, neighbours=model.allocate(initial, capacity),
                   n_steps=n_steps, dt=dt, checkpoint=checkpoint)

    @property
    def times(self) -> np.ndarray:
        """Time at the end of each step (s), ``(n_steps,)``."""
        return float(self.initial.time) + self.dt * np.arange(1, self.n_steps + 1)

    def __call__(self, params: Params, initial: State | None = None) -> Trajectory:
        model, dt = self.model, self.dt
        state = self.initial if initial is None else initial

        def one(carry, _):
            st, nb = carry
            st, nb, info = model.step(st, nb, params, dt)
            return (st, nb), info

        carry = (state, self.neighbours)
        if self.checkpoint is None:
            carry, info = jax.lax.scan(one, carry, None, length=self.n_steps)
        elif self.checkpoint == 1:
            carry, info = jax.lax.scan(jax.checkpoint(one), carry, None, length=self.n_steps)
        else:
            k = self.checkpoint

            @jax.checkpoint
            def chunk(carry, _):
                return jax.lax.scan(jax.checkpoint(one), carry, None, length=k)

            carry, info = jax.lax.scan(chunk, carry, None, length=self.n_steps // k)
            info = jax.tree_util.tree_map(lambda a: a.reshape((self.n_steps,) + a.shape[2:]), info)
        final, nbrs = carry
        status = _status(info, model.config)
        bad = status != OK
        first = jnp.where(jnp.any(bad), jnp.argmax(bad), self.n_steps)
        return Trajectory(state=final, info=info, overflow=nbrs.did_buffer_overflow, failed=jnp.any(bad),
                          first_failure=first, reason=jnp.max(jnp.where(jnp.arange(self.n_steps) == first, status, 0)))

    def gauge(self, trajectory: Trajectory, name: str) -> Array:
        """One gauge's record ``(n_steps,)`` by its HDF5 name (e.g. ``elevation_x0.500``)."""
        names = [g.name for g in self.model.gauges]
        if name not in names:
            raise KeyError(f"no gauge {name!r}; the scene has {names}")
        return trajectory.info.gauges[..., names.index(name)]


def rollout(scene: Scene, config: Config, params: Params, n_steps: int, **options) -> Trajectory:
    """:meth:`Rollout.build` then call: ``n_steps`` fixed-dt steps of ``scene``."""
    return Rollout.build(scene, config, n_steps, **options)(params)


def stack_params(members: list[Params]) -> Params:
    """An ensemble of :class:`Params` stacked along a leading axis (for ``jax.vmap``)."""
    return jax.tree_util.tree_map(lambda *v: jnp.stack([jnp.asarray(x, float) for x in v]), *members)


def perturbed_states(roll: Rollout, members: int, perturbation: float, seed: int = 0) -> State:
    """``members`` copies of the rollout's initial state, stacked, whose fluid particles
    are displaced by independent Gaussian noise of standard deviation ``perturbation``
    particle spacings per coordinate (walls and velocities unchanged): the perturbed
    initial states of an ensemble-averaged loss (:func:`mpsjax.calibrate` ``members``).
    Host-side (numpy ``default_rng(seed)``), so the same seed gives the same members."""
    if members < 1:
        raise ConfigError("members", f"must be >= 1, got {members}")
    if not perturbation >= 0:
        raise ConfigError("perturbation", f"must be >= 0 (particle spacings), got {perturbation}")
    state = roll.initial
    l0 = roll.model.l0
    fluid = np.asarray(state.kind) == FLUID
    rng = np.random.default_rng(seed)
    noise = rng.normal(0.0, perturbation * l0, (members,) + state.position.shape) * fluid[None, :, None]
    stacked = jax.tree_util.tree_map(lambda a: jnp.broadcast_to(a, (members,) + a.shape), state)
    return eqx.tree_at(lambda s: s.position, stacked, stacked.position + jnp.asarray(noise, state.position.dtype))


def ensemble(roll: Rollout, members: Params, devices=None, per_device: str = "map",
             initial: State | None = None) -> Trajectory:
    """Run every member of a stacked :class:`Params` ensemble (leading axis ``M``; all
    members share the rollout's initial state and neighbour capacity).

    Args:
        roll: the rollout every member runs.
        members: :func:`stack_params` of the members.
        devices: the devices to spread the members over (``jax.devices()`` or a list of
            them). ``None``: one ``jax.vmap`` on the default device, as before; one
            device: its members run as ``per_device`` says. With ``D > 1`` devices, the member axis is split over a one-axis ``Mesh``
            (``shard_map``; ``M`` must be a multiple of ``D``), each device running its
            ``M / D`` members.
        per_device: how a device runs its members: ``"map"`` (one after the other,
            ``lax.map``: each member keeps its own ``cond`` for the neighbour rebuild and
            its own CG iteration count) or ``"vmap"`` (batched: conds become selects and
            CG runs to the slowest member; measured 2x slower on CPU, the better choice on
            a GPU with members to fill it).
        initial: a stacked :class:`State` per member to start from (default: the
            rollout's initial state for all), e.g. the previous chunk's final states.

    Inside ``jax.jit`` the result's arrays carry the member sharding; ``jax.device_get``
    or any host read gathers them.
    """
    if per_device not in ("map", "vmap"):
        raise ConfigError("per_device", f"must be 'map' or 'vmap', got {per_device!r}")
    count = jax.tree_util.tree_leaves(members)[0].shape[0]
    if initial is None:
        initial = jax.tree_util.tree_map(lambda a: jnp.broadcast_to(a, (count,) + a.shape), roll.initial)
    if per_device == "vmap" or devices is None:  # None: one vmap on the default device, as before
        run_members = jax.vmap(roll)
    else:
        def run_members(params, states):
            return jax.lax.map(lambda member: roll(*member), (params, states))
    devices = list(devices or [])
    if len(devices) <= 1:
        return run_members(members, initial)
    if count % len(devices):
        raise ConfigError("members", f"{count} members do not split evenly over {len(devices)} devices")
    from jax.sharding import Mesh, PartitionSpec

    mesh = Mesh(np.asarray(devices), ("members",))
    spec = PartitionSpec("members")
    return jax.shard_map(run_members, mesh=mesh, in_specs=(spec, spec), out_specs=spec,
                         check_vma=False)(members, initial)


__all__ = ["Rollout", "Trajectory", "ensemble", "perturbed_states", "rollout", "stack_params"]

