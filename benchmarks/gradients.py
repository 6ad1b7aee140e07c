"""Cost of gradients through a whole rollout, and ensemble throughput.

For the standing wave (full preset, fixed dt) and the calibration loss (RMS centre
elevation error against theory), per checkpoint mode (none, every step, nested chunks
of ~sqrt(n) steps):

* forward time, forward+backward (``jax.value_and_grad``) time, their ratio;
* XLA's memory analysis of the compiled gradient (argument + output + temporary
  buffers: the peak the executable allocates), before running it; a mode whose
  analysis exceeds ``--memory-limit-gb`` is reported but not run;
* compile times.

Then the ensemble: ``--members`` DS strengths run as one vmapped call against the same
members one after another (members per second).

    python benchmarks/gradients.py --dx 0.01 --steps 2000    # the issue's case
    python benchmarks/gradients.py --dx 0.02 --steps 500     # what fits beside other work
"""

from __future__ import annotations

import argparse
import json
import math
import os
import platform
import time

import jax


jax.config.update("jax_enable_x64", True)  # the float64 default needs it; mpsjax leaves it to the program

import mpsjax
from mpsjax import Config, Params, Rollout, Schemes, scenes
from mpsjax.calibration import standing_wave_error

from common import begin, write_result  # noqa: E402

HERE = os.path.dirname(os.path.abspath(__file__))


def timed(fn, *args):
    t0 = time.perf_counter()
    out = jax.block_until_ready(fn(*args))
    return out, time.perf_counter() - t0


def memory_bytes(compiled) -> int | None:
    m = compiled.memory_analysis()
    if m is None:
        return None
    return int(m.argument_size_in_bytes + m.output_size_in_bytes + m.temp_size_in_bytes - m.alias_size_in_bytes)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--dx", type=float, default=0.01)
    ap.add_argument("--steps", type=int, default=2000)
    ap.add_argument("--members", type=int, default=8)
    ap.add_argument("--ensemble-steps", type=int, default=200)
    ap.add_argument("--memory-limit-gb", type=float, default=12.0)
    ap.add_argument("--fd", action="store_true",
                    help="also central differences of the loss in ds_strength (h = 1e-6, 1e-4, 1e-2)")
    ap.add_argument("--memory-only", action="store_true",
                    help="compile and record XLA's memory analysis, run nothing (no ensemble)")
    ap.add_argument("--schemes", default="MPS-HS-HL-ECS-GC-DS",
                    help="the preset (WC: the gradient is taken in its pressure diffusion, at its own step)")
    ap.add_argument("--out", default=os.path.join(HERE, "results", "gradients.json"))
    args = ap.parse_args()
    begin(args.out)

    scene = scenes.build("standing-wave", dx=args.dx)
    schemes = Schemes.parse(args.schemes)
    wc = schemes.method == "weakly-compressible"
    dt = Config(schemes=schemes).for_scene(scene).dt if wc else scene.defaults["dt"]
    config = Config(schemes=schemes, dt=dt, adaptive_dt=False)
    params = Params()
    name, value0 = ("pressure_diffusion", 0.1) if wc else ("ds_strength", 0.5)
    nested = max(d for d in range(1, int(math.isqrt(args.steps)) + 1) if args.steps % d == 0)
    rows = []
    for checkpoint in (1, nested, None):
        roll = Rollout.build(scene, config, args.steps, checkpoint=checkpoint)
        error = standing_wave_error(roll, scene)
        forward = jax.jit(lambda p, roll=roll, error=error: error(roll(p)))
        gradient = jax.jit(jax.value_and_grad(lambda p, roll=roll, error=error: error(roll(p))))
        row = {"checkpoint": checkpoint, "particles": scene.n, "steps": args.steps, "dt": dt}
        t0 = time.perf_counter()
        fwd = forward.lower(params).compile()
        row["forward_compile_s"] = time.perf_counter() - t0
        t0 = time.perf_counter()
        grad = gradient.lower(params).compile()
        row["gradient_compile_s"] = time.perf_counter() - t0
        row["forward_memory_bytes"] = memory_bytes(fwd)
        row["gradient_memory_bytes"] = memory_bytes(grad)
        if args.memory_only:
            row["skipped"] = "--memory-only"
        elif row["gradient_memory_bytes"] and row["gradient_memory_bytes"] > args.memory_limit_gb * 2**30:
            row["skipped"] = f"memory analysis {row['gradient_memory_bytes'] / 2**30:.1f} GiB > limit"
        else:
            value, row["forward_s"] = timed(fwd, params)
            (gvalue, g), row["gradient_s"] = timed(grad, params)
            row["gradient_over_forward"] = row["gradient_s"] / row["forward_s"]
            row["loss"] = float(value)
            row[f"d_loss_d_{name}"] = float(getattr(g, name))
            if checkpoint == 1 and args.fd:  # is the long-horizon loss smooth enough to descend?
                row[f"central_differences_{name}"] = {
                    f"{h:g}": float((fwd(Params(**{name: value0 + h})) - fwd(Params(**{name: value0 - h}))) / (2 * h))
                    for h in (1e-6, 1e-4, 1e-2)}
        rows.append(row)
        print(json.dumps(row), flush=True)

    machine = {"platform": platform.platform(), "cpus": os.cpu_count(), "python": platform.python_version(),
               "jax": jax.__version__}
    result = {"machine": machine, "device": str(jax.devices()[0].platform), "dx": args.dx,
              "schemes": config.schemes.label, "gradient": rows}
    if args.memory_only:
        write_result(args.out, result)
        print("wrote", args.out)
        return

    # ensemble: vmapped vs sequential
    roll = Rollout.build(scene, config, args.ensemble_steps, checkpoint=None)
    strengths = [0.1 + 0.9 * i / max(args.members - 1, 1) for i in range(args.members)]
    members = mpsjax.stack_params([Params(**{name: s}) for s in strengths])
    together = jax.jit(lambda p: mpsjax.ensemble(roll, p)).lower(members).compile()
    alone = jax.jit(lambda p: roll(p)).lower(params).compile()
    _, t_vmap = timed(together, members)
    t0 = time.perf_counter()
    for s in strengths:
        jax.block_until_ready(alone(Params(**{name: s})))
    t_seq = time.perf_counter() - t0
    ensemble = {"members": args.members, "steps": args.ensemble_steps, "particles": scene.n,
                "vmapped_s": t_vmap, "sequential_s": t_seq, "members_per_s_vmapped": args.members / t_vmap,
                "members_per_s_sequential": args.members / t_seq, "vmapped_memory_bytes": memory_bytes(together)}
    print(json.dumps(ensemble), flush=True)
    write_result(args.out, {**result, "ensemble": ensemble})
    print("wrote", args.out)


if __name__ == "__main__":
    main()
