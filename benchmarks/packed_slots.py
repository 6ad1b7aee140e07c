"""One step's time against the slots of its packed pair lists, on a run's own state.

Loads the last frame of an HDF5 run (for example the dx 0.005 m solitary wave at 4.0 s,
where one crowded row near the piston had reallocated the list), allocates the neighbour
list there as ``mpsjax.simulate`` does on a resume, and times ``--steps``-step
``lax.scan`` calls of the default step with each ``--packed`` pair of slot counts (near
``max(re_pnd, re_grad)``, Laplacian ``re_lap``) in turn, ``--rounds`` rounds, in one
process: a slow spell of the VM hits every variant. ``capacity`` stands for the sizing from
the list's capacity (the rule up to 2026-12-22, and a Rollout's).

    python benchmarks/packed_slots.py --run benchmarks/results/runs/solitary_..._dx0.005_L10.5.h5 \\
        --packed capacity,21:42,18:36

Writes ``--out`` (default ``benchmarks/results/packed_slots.json``; rows appended).
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import sys
import time

import jax
import numpy as np

jax.config.update("jax_enable_x64", True)

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)
from ab_step import append_row, timing  # noqa: E402
from speed_vs_error import machine_info  # noqa: E402


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--run", required=True, help="HDF5 run file; its last frame is the state timed")
    ap.add_argument("--packed", default="capacity,18:36", help="comma-separated NEAR:LAP slot pairs, or 'capacity'")
    ap.add_argument("--steps", type=int, default=10)
    ap.add_argument("--rounds", type=int, default=5)
    ap.add_argument("--out", default=os.path.join(HERE, "results", "packed_slots.json"))
    args = ap.parse_args()
    import h5py

    from mpsjax import Config, Params, io, scenes, simulation
    from mpsjax.step import Model

    with h5py.File(args.run, "r", locking=False) as f:
        scene_name = f.attrs["scene"]
    frame = io.last_frame(args.run, scene_name)  # as `mpsjax run --resume` rebuilds a run
    scene = scenes.build(scene_name, **frame["scene_options"])
    config, params = Config.from_dict(frame["config"]), Params(**frame["params"])
    base = Model.build(scene, dataclasses.replace(config, adaptive_dt=False))
    state = simulation.state_at_frame(base.initial_state(scene), frame, base.dtype)
    nbrs = base.allocate(state)
    capacity = int(nbrs.max_occupancy)
    variants, skipped = {}, []
    for spec in args.packed.split(","):
        model = base if spec == "capacity" else dataclasses.replace(base, packed=tuple(int(k) for k in spec.split(":")))
        slots = model.packed_slots(capacity)

        def one(carry, _, model=model):
            st, nb = carry
            st, nb, info = model.step(st, nb, params, config.dt)
            return (st, nb), (info.cg_iterations, info.out_of_slots)

        run = jax.jit(lambda st, nb, one=one: jax.lax.scan(one, (st, nb), None, length=args.steps))
        t0 = time.perf_counter()
        _, (_, crowded) = jax.block_until_ready(run(state, nbrs))
        if np.any(np.asarray(crowded)):  # simulate would widen them and redo: not timed
            print(f"{spec}: slots {slots} overflow within {args.steps} steps of this state; not timed", file=sys.stderr)
            skipped.append({"packed": spec, "slots": list(slots)})
            continue
        variants[spec] = {"slots": slots, "run": run, "times": [], "compile_s": time.perf_counter() - t0}
    for _ in range(args.rounds):
        for v in variants.values():
            t0 = time.perf_counter()
            _, (iterations, _) = jax.block_until_ready(v["run"](state, nbrs))
            v["times"].append((time.perf_counter() - t0) / args.steps)
            v["cg"] = float(np.mean(np.asarray(iterations)))
    machine, device = machine_info()
    row = {"date": time.strftime("%Y-%m-%d %H:%M"), "machine": machine, "device": device, "run": os.path.basename(args.run),
           "time": float(frame["time"]), "particles": scene.n, "capacity": capacity, "schemes": config.schemes.label,
           "dt": config.dt, "steps_per_call": args.steps, "rounds": args.rounds, "variants": [],
           "overflowed": skipped}
    for spec, v in variants.items():
        row["variants"].append({"packed": spec, "slots": list(v["slots"]), **timing(v)})
    append_row(args.out, row)


if __name__ == "__main__":
    main()
