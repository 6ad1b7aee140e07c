"""Gradient calibration of scheme coefficients against a loss of the trajectory (optax).

The loss is any ``loss(trajectory) -> scalar`` of a :class:`~mpsjax.Trajectory` (its
per-step ``info.time``, ``info.gauges``, ``info.kinetic`` ..., its final ``state``), or
a built-in one by name (:data:`LOSSES`), made for the rollout being calibrated. The
built-in loss of the standing wave is the RMS error of the centre elevation against the
second-order theory over a horizon, in units of the amplitude:

``L(theta) = sqrt( mean_k (eta_c(t_k; theta) - eta_th(t_k))^2 ) / a``,

with ``eta_c`` the in-run gauge at ``x = L/2`` after each of the rollout's fixed steps
and ``eta_th`` :meth:`mpsjax.theory.StandingWave.elevation`. The coefficients are
optimised in log space (``theta = log p``: every calibrated coefficient is positive,
and one learning rate suits coefficients of different magnitudes, e.g. DS strength
O(1) and compressibility O(1e-9)); the gradient is ``jax.grad`` through the whole
rollout (:class:`mpsjax.Rollout`).
"""

from __future__ import annotations

import dataclasses
import math
from typing import Callable

import jax
import jax.numpy as jnp
import numpy as np
import optax

from .config import Config, ConfigError, PARAM_NAMES, Params
from .rollouts import Rollout, Trajectory, perturbed_states
from .scene import Scene
from .theory import StandingWave


def _standing_wave(scene: Scene) -> StandingWave:
    info = scene.info
    return StandingWave(length=info["length"], depth=info["depth"], amplitude=info["amplitude"],
                        mode=info["mode"], g=scene.g)


def standing_wave_error(roll: Rollout, scene: Scene) -> Callable[[Trajectory], jax.Array]:
    """``trajectory -> RMS(eta_centre - eta_theory) / a`` over the rollout's steps."""
    if scene.name != "standing-wave":
        raise ConfigError("scene", f"the calibration loss is defined for the standing wave, not {scene.name!r}")
    wave = _standing_wave(scene)
    length = scene.info["length"]
    theory = jnp.asarray(wave.elevation(0.5 * length, roll.times))
    name = f"elevation_x{0.5 * length:.3f}"

    def error(trajectory: Trajectory) -> jax.Array:
        centre = roll.gauge(trajectory, name)
        return jnp.sqrt(jnp.mean((centre - theory) ** 2)) / wave.amplitude

    return error


def solitary_crest_error(roll: Rollout, scene: Scene, gauge: str | None = None) -> Callable[[Trajectory], jax.Array]:
    """``trajectory -> (max_t eta(x_g) - H_K(x_g)) / H``: the crest height at a gauge
    against Keulegan's (1948) laminar decay from the target height ``H`` at the 1 m gauge
    (:func:`mpsjax.theory.keulegan_ratio`); ``gauge`` defaults to the farthest gauge the
    crest reaches within the rollout (``x <= c t_end``). The maximum over the steps makes
    the loss piecewise smooth: its gradient is that of the crest's step."""
    from .theory import keulegan_ratio

    if scene.name != "solitary-wave":
        raise ConfigError("loss", f"the crest loss is defined for the solitary wave, not {scene.name!r}")
    info = scene.info
    h, H, c = info["depth"], info["height"], info["celerity"]
    reached = [x for x in info["gauges"] if x <= c * float(roll.times[-1]) - 3.0 * h]
    if gauge is None:
        if not reached:
            raise ConfigError("horizon", f"the crest reaches no gauge in {float(roll.times[-1]):.3g} s")
        gauge = f"height_x{reached[-1]:.3f}"
    x = float(gauge.split("_x")[1])
    target = H * float(keulegan_ratio(H / h, max(x - 1.0, 0.0), h, g=scene.g))

    def error(trajectory: Trajectory) -> jax.Array:
        crest = jnp.max(roll.gauge(trajectory, gauge)) - h
        return (crest - target) / H

    return error


LOSSES: dict[str, Callable[[Rollout, Scene], Callable[[Trajectory], jax.Array]]] = {
    "standing-wave-rms": standing_wave_error,
    "solitary-crest": solitary_crest_error,
}
"""Built-in losses by name: each makes ``trajectory -> scalar`` for a rollout and scene."""

DEFAULT_LOSS = {"standing-wave": "standing-wave-rms", "solitary-wave": "solitary-crest"}


def wave_energy_retention(trajectory: Trajectory, scene: Scene, dt: float) -> float:
    """``E_w / E_w(0)`` averaged over the last period, ``E_w = E_k + E_p - E_p,still``
    (as ``energy_retention`` of :func:`mpsjax.report.standing_wave`)."""
    period = scene.info["period"]
    fluid = scene.kind == 0
    initial = scene.particle_mass * scene.g * float(np.sum(scene.position[fluid, 1])) - scene.info["potential_still"]
    ew = np.asarray(trajectory.info.kinetic + trajectory.info.potential) - scene.info["potential_still"]
    last = max(1, int(round(period / dt)))
    return float(ew[..., -last:].mean(axis=-1) / initial)


@dataclasses.dataclass
class Calibration:
    """The result of :func:`calibrate` (``to_dict`` is the CLI's JSON)."""

    names: tuple[str, ...]
    initial_params: dict[str, float]
    params: dict[str, float]
    loss_history: list[float]
    gradient_history: list[dict[str, float]]
    horizon: float
    members: int = 1
    perturbation: float = 0.0
    validation: dict | None = None

    def to_dict(self) -> dict:
        return dataclasses.asdict(self)


def calibrate(
    scene: Scene,
    config: Config,
    names: tuple[str, ...] = ("ds_strength",),
    *,
    loss: str | Callable[[Trajectory], jax.Array] | None = None,
    params: Params | None = None,
    horizon: float,
    iters: int = 20,
    learning_rate: float = 0.05,
    validate_horizon: float | None = None,
    checkpoint: int | None = 1,
    capacity: int | None = None,
    members: int = 1,
    perturbation: float = 0.0,
    seed: int = 0,
    log: Callable[[str], None] | None = print,
) -> Calibration:
    """Minimise ``loss`` over ``horizon`` seconds in the coefficients ``names`` with Adam
    (``learning_rate`` in log space: 0.05 is a 5 % step).

    ``loss``: a user's ``trajectory -> scalar`` (it must be traceable: ``jax.numpy``
    only), the name of a built-in (:data:`LOSSES`), or ``None`` for the scene's own
    (the standing wave's RMS error, the solitary wave's crest against Keulegan). The
    rollout uses ``config.dt`` as a fixed step. The calibrated coefficients are those of
    the lowest loss seen (``loss_history[k]`` is the loss of the coefficients before
    the ``k``-th update). After the last iteration both the initial and the calibrated
    coefficients are run (forward only) to ``validate_horizon`` (default ``3 horizon``)
    and reported in ``validation``: their loss there (a built-in loss is made anew for
    the longer rollout) and, for the standing wave, the error and the energy retention.

    ``members > 1`` makes the loss an ensemble mean, ``L = (1/M) sum_m loss(traj_m)``, over
    ``M`` rollouts from initial states whose fluid particles are displaced by Gaussian
    noise of ``perturbation`` particle spacings (:func:`mpsjax.rollouts.perturbed_states`,
    ``seed``): the gradient of a long horizon is dominated by the particular particle
    arrangement, and the mean over arrangements is meant to keep what is common to all.
    The members run one after the other through one compiled gradient (memory of one
    member); validation is on the unperturbed scene.

    Raises:
        ConfigError: an unknown name or loss, or a non-positive coefficient to calibrate.
        SimulationError: a rollout failed (NaN, CFL, overflow ...) during calibration.
    """
    params = params or Params()
    names = tuple(names)
    unknown = [n for n in names if n not in PARAM_NAMES]
    if unknown or not names:
        raise ConfigError("param", f"unknown parameter(s) {unknown or '(none)'}; choose from {list(PARAM_NAMES)}")
    for n in names:
        if not float(getattr(params, n)) > 0:
            raise ConfigError(f"params.{n}", "must be > 0 to be calibrated (it is optimised in log space)")
    if not iters >= 1:
        raise ConfigError("iters", f"must be >= 1, got {iters}")
    if members < 1:
        raise ConfigError("members", f"must be >= 1, got {members}")
    if members > 1 and not perturbation > 0:
        raise ConfigError("perturbation", "must be > 0 for an ensemble loss (members > 1): identical members "
                                          "average to the single-member loss")
    roll = Rollout.build(scene, config, horizon=horizon, capacity=capacity, checkpoint=checkpoint)
    error = make_loss(loss, roll, scene)
    base = params.to_dict()
    starts = [roll.initial]
    if members > 1:
        states = perturbed_states(roll, members, perturbation, seed)
        starts = [jax.tree_util.tree_map(lambda a: a[m], states) for m in range(members)]

    def with_theta(theta: dict) -> Params:
        return Params(**{**base, **{n: jnp.exp(theta[n]) for n in names}})

    def objective(theta, start):
        trajectory = roll(with_theta(theta), start)
        return error(trajectory), trajectory.failed | trajectory.overflow

    member_value_and_grad = jax.jit(jax.value_and_grad(objective, has_aux=True))

    def value_and_grad(theta):
        results = [member_value_and_grad(theta, start) for start in starts]
        value = sum(r[0][0] for r in results) / len(starts)
        failed = [bool(r[0][1]) for r in results]
        grads = jax.tree_util.tree_map(lambda *g: sum(g) / len(starts), *[r[1] for r in results])
        return (value, failed), grads

    theta = {n: jnp.asarray(math.log(float(getattr(params, n)))) for n in names}
    optimiser = optax.adam(learning_rate)
    opt_state = optimiser.init(theta)
    losses, grads_log, thetas = [], [], []
    for it in range(iters):
        (value, failed), grads = value_and_grad(theta)
        if any(failed) or not np.isfinite(float(value)):
            for start in starts:  # raises with the first failed member's reason
                roll(with_theta(theta), start).check()
        losses.append(float(value))
        thetas.append(theta)
        # d loss / d p = (d loss / d log p) / p
        grads_log.append({n: float(grads[n]) / math.exp(float(theta[n])) for n in names})
        if log:
            values = ", ".join(f"{n} = {math.exp(float(theta[n])):.6g}" for n in names)
            log(f"iter {it:3d}  loss {float(value):.6f}  {values}")
        updates, opt_state = optimiser.update(grads, opt_state)
        theta = optax.apply_updates(theta, updates)
    best_params = with_theta(thetas[int(np.argmin(losses))])
    result = Calibration(names=names, initial_params={n: float(getattr(params, n)) for n in names},
                         params={n: float(getattr(best_params, n)) for n in names}, loss_history=losses,
                         gradient_history=grads_log, horizon=horizon, members=members,
                         perturbation=perturbation if members > 1 else 0.0)
    result.validation = validate(scene, config, params, best_params, horizon, validate_horizon or 3 * horizon,
                                 capacity, loss)
    if log:
        v = result.validation
        line = f"validation to {v['horizon']:.3g} s: loss {v['initial']['loss']:.4f} -> {v['calibrated']['loss']:.4f}"
        if "energy_retention" in v["initial"]:
            line += (f", energy retention {v['initial']['energy_retention']:.4f} -> "
                     f"{v['calibrated']['energy_retention']:.4f}")
        log(line)
    return result


def make_loss(loss, roll: Rollout, scene: Scene) -> Callable[[Trajectory], jax.Array]:
    """The ``trajectory -> scalar`` of ``loss`` (a callable, a :data:`LOSSES` name, or
    ``None``: the scene's default) for ``roll``."""
    if callable(loss):
        return loss
    name = DEFAULT_LOSS.get(scene.name) if loss is None else loss
    if name not in LOSSES:
        raise ConfigError("loss", f"{loss!r} is not a built-in loss {sorted(LOSSES)}; scene {scene.name!r} has "
                                  f"{'no default: pass a loss(trajectory) function' if loss is None else 'none'}")
    return LOSSES[name](roll, scene)


def validate(scene: Scene, config: Config, initial: Params, calibrated: Params, train_horizon: float,
             horizon: float, capacity: int | None = None, loss=None) -> dict:
    """The loss of both coefficient sets on a longer horizon and, for the standing wave,
    the error on the training horizon and the energy retention (forward only, one
    compiled rollout for both sets via ``vmap``)."""
    from .rollouts import ensemble, stack_params

    roll = Rollout.build(scene, config, horizon=horizon, capacity=capacity, checkpoint=None)
    trajectories = jax.jit(lambda p: ensemble(roll, p))(stack_params([initial, calibrated]))
    trajectories.check()
    error = make_loss(loss, roll, scene)
    out = {"horizon": horizon, "train_horizon": train_horizon}
    for i, key in enumerate(("initial", "calibrated")):
        out[key] = {"loss": float(error(jax.tree_util.tree_map(lambda x: x[i], trajectories)))}
    if scene.name != "standing-wave":
        return out
    theory = _standing_wave(scene).elevation(0.5 * scene.info["length"], roll.times)
    centre = np.asarray(roll.gauge(trajectories, f"elevation_x{0.5 * scene.info['length']:.3f}"))
    a = scene.info["amplitude"]
    train = roll.times <= train_horizon + 1e-12
    for i, key in enumerate(("initial", "calibrated")):
        err = centre[i] - theory
        one = jax.tree_util.tree_map(lambda x: x[i], trajectories)
        out[key].update(error=float(np.sqrt(np.mean(err**2)) / a),
                        error_train_horizon=float(np.sqrt(np.mean(err[train] ** 2)) / a),
                        energy_retention=wave_energy_retention(one, scene, roll.dt))
    return out
