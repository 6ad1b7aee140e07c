"""Where `EC` loses the standing wave's energy: the projection's removal split by particle class.

The exact projection removes ``(m/2) |u* - u|^2`` a step (docs/numerics.md 2). Of ``u* =
u^k + dt g + ...`` the gravity part is the hydrostatic balance (removed every step at rest
too); what dissipates the wave is the divergence of ``u^k`` at the moved positions: with
``Q = I - P`` the projection, ``E(u^k) - E(u^{k+1}) = (m/2)|P u^k|^2 - dt m <Q u^k, g> -
O(dt^2)``, the second term being gravity's work. This instrument runs the step a second
time (the twin) from the fluid at ``r^k + dt u^k`` at rest, which has the same ``r*``, the
same surface set and the same pressure offset, so its correction is ``-P(dt g)`` and the
difference of the two corrections is ``P u^k`` (the solve is linear in its right-hand
side). It books ``(m/2) |P u^k|_i^2`` to the fluid particle ``i`` that loses it, by class:

- ``switched``: the particle entered or left the free-surface set since the last step;
- ``surface``: in the set (p = 0 there, moved by its neighbours' pressure);
- ``wall``: a wall or dummy particle within ``re_pnd`` (not in the two above);
- ``interior``: the rest.

A class whose removal per unit time does not fall with ``dt`` is the dt-independent loss
(events); one that halves with ``dt`` is the smooth constraint's curvature. The main step
runs with the energy budget, so the twin's total can be read against the pressure and
gravity work.

    python benchmarks/ec_loss_split.py --dt 1e-3,5e-4,2.5e-4 --t-end 1.5
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import time

from common import RESULTS, started, write_result

OUT = os.path.join(RESULTS, "ec_loss_split.json")
CLASSES = ("switched", "surface", "wall", "interior")


def run(dx: float, dt: float, t_end: float, kernel: str, lattice: str, preset: str, eps: float) -> dict:
    import jax
    import jax.numpy as jnp
    import numpy as np

    import mpsjax
    from mpsjax import operators
    from mpsjax.step import FLUID, Model

    scene = mpsjax.scenes.build("standing-wave", dx=dx, lattice=lattice)
    schemes = mpsjax.Schemes.parse(preset, kernel=kernel)
    config = mpsjax.Config(schemes=schemes, dt=dt, t_end=t_end, dtype="float64", budget=True)
    params = mpsjax.Params(projection_stabilisation=eps)
    model = Model.build(scene, config)
    state = model.initial_state(scene, keep_coarse_levels=False)
    nbrs = model.allocate(state)
    re_pnd = config.re_pnd * model.l0
    half_m = 0.5 * model.mass

    @jax.jit
    def advance(state, nbrs, surface_before):
        new, nbrs_new, info = model.step(state, nbrs, params, dt)
        fluid = state.kind == FLUID
        at_rest = dataclasses.replace(state, position=jnp.where(fluid[:, None], state.position + dt * state.velocity,
                                                                  state.position),
                                      velocity=jnp.where(fluid[:, None], 0.0, state.velocity))
        twin, _, _ = model.step(at_rest, nbrs, params, dt)
        pr = operators.pairs(state.position, nbrs.idx)
        n = operators.number_density(model._weights(pr, re_pnd))
        surface = model._surface(pr, n, state.kind)
        near_wall = jnp.any(pr.within(re_pnd) & (state.kind[pr.j] != FLUID), axis=1)
        du = (new.velocity - state.velocity) - twin.velocity  # P u^k (with the viscous increment)
        removal = half_m * jnp.sum(du**2, axis=1) * fluid
        switched = surface != surface_before
        cls = jnp.where(switched, 0, jnp.where(surface, 1, jnp.where(near_wall, 2, 3)))
        # the twin's own kinetic energy, (m/2)|Q dt g|^2: gravity that the pressure does not
        # balance (free-surface particles); E_k + E_p of symplectic Euler loses it a step
        unbalanced = half_m * jnp.sum(jnp.where(fluid[:, None], twin.velocity, 0.0) ** 2, axis=1)
        removal = jnp.stack([removal, unbalanced])
        split = jnp.stack([jnp.sum(jnp.where(cls == k, removal, 0.0), axis=-1) for k in range(4)])
        counts = jnp.stack([jnp.sum((cls == k) & fluid) for k in range(4)])
        return new, nbrs_new, info, surface, split, counts

    steps = int(round(t_end / dt))
    pr = operators.pairs(state.position, nbrs.idx)
    surface = model._surface(pr, operators.number_density(model._weights(pr, re_pnd)), state.kind)
    split = np.zeros((4, 2))
    counts = np.zeros(4)
    budget = np.zeros(len(model.budget_names))
    e0 = None
    start = time.perf_counter()
    for k in range(steps):
        state, nbrs, info, surface, s, c = advance(state, nbrs, surface)
        if k == 0:
            e0 = float(info.kinetic + info.potential)
        split += np.asarray(s)
        counts += np.asarray(c)
        budget += np.asarray(info.budget)
        if bool(info.nonfinite) or bool(info.out_of_slots):
            raise SystemExit(f"step {k}: nonfinite or out of slots")
    wall = time.perf_counter() - start
    return dict(dx=dx, dt=dt, t_end=t_end, kernel=kernel, lattice=lattice, preset=preset, eps=eps,
                particles=int(scene.n), wall_s=wall,
                mechanical_energy_change_J_per_m=float(info.kinetic + info.potential) - e0,
                removal_J_per_m={k: float(v) for k, v in zip(CLASSES, split[:, 0])},
                unbalanced_gravity_J_per_m={k: float(v) for k, v in zip(CLASSES, split[:, 1])},
                mean_particles={k: float(v) / steps for k, v in zip(CLASSES, counts)},
                budget_J_per_m={k: float(v) for k, v in zip(model.budget_names, budget)})


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--dx", type=float, default=0.02)
    ap.add_argument("--dt", default="1e-3,5e-4,2.5e-4")
    ap.add_argument("--t-end", type=float, default=1.5)
    ap.add_argument("--kernel", default="wendland")
    ap.add_argument("--lattice", default="square")
    ap.add_argument("--preset", default="EC")
    ap.add_argument("--eps", type=float, default=0.05)
    ap.add_argument("--out", default=OUT)
    args = ap.parse_args()
    started()
    from mpsjax.runtime import configure_jax

    configure_jax()
    rows = []
    for dt in (float(x) for x in args.dt.split(",")):
        rows.append(run(args.dx, dt, args.t_end, args.kernel, args.lattice, args.preset, args.eps))
        print(rows[-1], flush=True)
        write_result(args.out, {"rows": rows})


if __name__ == "__main__":
    main()
