"""Ensemble throughput on this CPU: a Python loop of lone rollouts, one vmap, one device's
``lax.map``, and the members sharded over 2 forced host devices (issue 27 item 4).

Each mode runs in its own process (the device count is fixed when JAX starts; forced host
devices come from ``XLA_FLAGS=--xla_force_host_platform_device_count=2``, optionally with
one XLA thread each). The members are DS strengths on the standing wave, the same
rollout (fixed dt, no checkpointing); the time is that of the compiled call, the compile
apart. ``members_per_second`` = members / run time, ``particle_steps_per_second`` =
members x particles x steps / run time.

    python benchmarks/ensembles.py --dx 0.02 --steps 200 --members 4
    python benchmarks/ensembles.py --dx 0.01 --steps 100 --members 4
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time

HERE = os.path.dirname(os.path.abspath(__file__))
OUT = os.path.join(HERE, "results", "ensembles.json")
ONE_THREAD = "--xla_cpu_multi_thread_eigen=false intra_op_parallelism_threads=1"
MODES = {  # name: (forced host devices, one XLA thread per device)
    "loop": (1, False), "vmap": (1, False), "map": (1, False),
    "sharded-2": (2, False), "sharded-2-one-thread": (2, True),
}


def child(mode: str, dx: float, steps: int, members: int) -> dict:
    import jax
    import numpy as np

    import mpsjax
    from mpsjax import Config, Params, Rollout, Schemes, ensemble, scenes, stack_params

    mpsjax.configure_jax()
    scene = scenes.build("standing-wave", dx=dx)
    config = Config(schemes=Schemes.parse("MPS-HS-HL-ECS-GC-DS"), dt=scene.defaults["dt"], adaptive_dt=False)
    roll = Rollout.build(scene, config, steps, checkpoint=None)
    params = [Params(ds_strength=s) for s in np.linspace(0.2, 1.0, members)]
    stacked = stack_params(params)
    t0 = time.perf_counter()
    if mode == "loop":
        fn = jax.jit(lambda p: roll(p)).lower(params[0]).compile()
        compile_s = time.perf_counter() - t0
        t0 = time.perf_counter()
        cg = [float(np.mean(jax.block_until_ready(fn(p)).info.cg_iterations)) for p in params]
    else:
        devices = {"vmap": None, "map": jax.devices()[:1]}.get(mode, jax.devices())
        fn = jax.jit(lambda p: ensemble(roll, p, devices=devices, per_device="vmap" if mode == "vmap" else "map")
                     ).lower(stacked).compile()
        compile_s = time.perf_counter() - t0
        t0 = time.perf_counter()
        out = jax.block_until_ready(fn(stacked))
        cg = np.mean(np.asarray(out.info.cg_iterations), axis=-1).tolist()
    run_s = time.perf_counter() - t0
    return {"mode": mode, "dx": dx, "steps": steps, "members": members, "particles": scene.n,
            "devices": len(jax.devices()), "compile_time_s": compile_s, "run_time_s": run_s,
            "members_per_second": members / run_s, "particle_steps_per_second": members * scene.n * steps / run_s,
            "cg_iterations_mean_per_member": cg, "jax": jax.__version__}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--dx", type=float, default=0.02)
    ap.add_argument("--steps", type=int, default=200)
    ap.add_argument("--members", type=int, default=4)
    ap.add_argument("--modes", default=",".join(MODES))
    ap.add_argument("--out", default=OUT)
    ap.add_argument("--child", default=None, help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    if args.child:
        print(json.dumps(child(args.child, args.dx, args.steps, args.members)))
        return 0
    sys.path.insert(0, HERE)
    from speed_vs_error import cpu_counters, machine_info, steal_fraction

    previous = []
    if os.path.exists(args.out):
        with open(args.out) as f:
            previous = json.load(f)["runs"]
    rows = []
    for mode in args.modes.split(","):
        count, one_thread = MODES[mode]
        env = dict(os.environ)
        flags = [env.get("XLA_FLAGS", "")] + ([f"--xla_force_host_platform_device_count={count}"] if count > 1 else [])
        flags += [ONE_THREAD] if one_thread else []
        env["XLA_FLAGS"] = " ".join(f for f in flags if f)
        start = cpu_counters()
        proc = subprocess.run([sys.executable, __file__, "--child", mode, "--dx", str(args.dx), "--steps",
                               str(args.steps), "--members", str(args.members)], capture_output=True, text=True,
                              env=env)
        if proc.returncode:
            row = {"mode": mode, "dx": args.dx, "error": proc.stderr.strip().splitlines()[-1:]}
        else:
            row = json.loads(proc.stdout.strip().splitlines()[-1])
        row.update(cpu_steal=steal_fraction(start), date=time.strftime("%Y-%m-%d"))
        rows.append(row)
        print(json.dumps({k: row.get(k) for k in ("mode", "dx", "members_per_second", "run_time_s",
                                                    "compile_time_s", "error")}), flush=True)
    done = {(r["mode"], r["dx"]) for r in rows}
    machine, _ = machine_info()
    with open(args.out, "w") as f:
        json.dump({"machine": machine, "runs": [r for r in previous if (r["mode"], r["dx"]) not in done] + rows},
                  f, indent=1)
    print("wrote", args.out)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
