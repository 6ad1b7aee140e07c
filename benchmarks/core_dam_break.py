"""Core-solver speed on the dam break at four particle counts (2.5k to 80k).

Runs each size in its own process (so peak memory is per size), a fixed number of
steps after compilation, and writes benchmarks/results/core_dam_break.json:
particle-steps per second, ms per step, CG iterations per step, compile time, peak RSS.

    python benchmarks/core_dam_break.py            # all sizes (results/core_dam_break.json)
    python benchmarks/core_dam_break.py --preconditioner jacobi --out benchmarks/results/core_dam_break_jacobi.json
    python benchmarks/core_dam_break.py --dx 0.0073 --steps 100 --one   # one size, prints JSON
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import subprocess
import sys
import time

import jax
jax.config.update("jax_enable_x64", True)  # the float64 default needs it; mpsjax leaves it to the program

SIZES = {"2.5k": 0.0073, "10k": 0.0029, "40k": 0.00122, "80k": 0.00086}
HERE = os.path.dirname(os.path.abspath(__file__))


def timed_run(scene_name: str, options: dict, steps: int, schemes: str, dtype: str, preconditioner: str) -> dict:
    """One scene's speed: a 2-step run that compiles (its compile time reported), then
    ``steps`` steps from the start again in one chunk; CG tolerance 1e-8 (float64) or 1e-6
    (float32, the tightest it reaches). Also used by ``device.py``.

    Each ``simulate`` compiles its own chunk (timed apart from its run time), so the 2-step
    run does not save the second one's compile; it is there because a process's first run
    is slower per step (dam break, 2,464 particles, 150 steps: 21.7 ms against 18.1 / 19.1
    for the next two runs, 2026-12-19)."""
    import jax

    import mpsjax
    from mpsjax import Config, Schemes, scenes, simulate

    scene = scenes.build(scene_name, **options)
    dt = scene.defaults["dt"]
    warm = Config(dt=dt, t_end=dt * 2, output_every=dt * 2, schemes=Schemes.parse(schemes), dtype=dtype,
                  cg_tol=1e-8 if dtype == "float64" else 1e-6, cg_preconditioner=preconditioner)
    run0 = simulate(scene, warm, progress=False)  # compile (measured) + 2 steps
    cfg = warm.replace(t_end=dt * steps, output_every=dt * steps)
    t0 = time.perf_counter()
    run = simulate(scene, cfg, progress=False)
    wall = time.perf_counter() - t0
    s = run.steps
    n_steps = len(s["dt"])
    return {
        "scene": scene_name, **options, "particles": scene.n, "fluid_particles": scene.n_fluid,
        "schemes": schemes, "dtype": dtype, "preconditioner": preconditioner, "cg_tol": cfg.cg_tol,
        "steps": n_steps, "simulated_time_s": float(s["time"][-1]),
        "wall_time_s": wall, "run_time_s": run.stats["run_time_s"],
        "compile_time_s": run0.stats["compile_time_s"],
        "ms_per_step": 1e3 * run.stats["run_time_s"] / n_steps,
        "particle_steps_per_second": scene.n * n_steps / run.stats["run_time_s"],
        "cg_iterations_mean": float(s["cg_iterations"].mean()), "cg_iterations_max": int(s["cg_iterations"].max()),
        "neighbour_rebuilds": int(s["rebuilds"].sum()), "neighbour_capacity": run.stats["capacity"],
        "neighbour_reallocations": run.stats["reallocations"],
        "peak_rss_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024,
        "jax": jax.__version__, "mpsjax": mpsjax.__version__, "device": str(jax.devices()[0]),
    }


def one(dx: float, steps: int, schemes: str, dtype: str, preconditioner: str) -> dict:
    """The dam break at particle spacing ``dx``: :func:`timed_run`."""
    return timed_run("dam-break", {"dx": dx}, steps, schemes, dtype, preconditioner)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--dx", type=float)
    ap.add_argument("--steps", type=int, default=200)
    ap.add_argument("--schemes", default="MPS-HS-HL-ECS-GC-DS")
    ap.add_argument("--dtype", default="float64")
    ap.add_argument("--preconditioner", default="multigrid", help="CG preconditioner (multigrid | jacobi | none)")
    ap.add_argument("--one", action="store_true")
    ap.add_argument("--plot-only", action="store_true", help="redraw the PNG from the JSON")
    ap.add_argument("--out", default=os.path.join(HERE, "results", "core_dam_break.json"))
    args = ap.parse_args()
    if args.one:
        print(json.dumps(one(args.dx, args.steps, args.schemes, args.dtype, args.preconditioner)))
        return
    if args.plot_only:
        plot(args.out)
        return
    sys.path.insert(0, HERE)
    from speed_vs_error import cpu_counters, machine_info, steal_fraction

    runs = []
    for label, dx in SIZES.items():
        start = cpu_counters()
        cmd = [sys.executable, __file__, "--one", "--dx", str(dx), "--steps", str(args.steps),
               "--schemes", args.schemes, "--dtype", args.dtype, "--preconditioner", args.preconditioner]
        out = subprocess.run(cmd, capture_output=True, text=True, check=True).stdout.strip().splitlines()[-1]
        r = json.loads(out)
        r["size"] = label
        r["cpu_steal"] = steal_fraction(start)  # of the whole process, compile included
        runs.append(r)
        print(f"{label}: {r['particles']} particles, {r['ms_per_step']:.1f} ms/step, "
              f"{r['particle_steps_per_second']:.3g} particle-steps/s, CG {r['cg_iterations_mean']:.1f}, "
              f"compile {r['compile_time_s']:.1f} s, peak {r['peak_rss_mb']:.0f} MB, steal {r['cpu_steal'] or 0:.0%}", flush=True)
    machine, _ = machine_info()
    os.makedirs(os.path.dirname(args.out), exist_ok=True)
    with open(args.out, "w") as f:
        json.dump({"machine": machine, "benchmark": "dam-break core speed", "runs": runs}, f, indent=1)
    plot(args.out)
    print("wrote", args.out)


def plot(path: str) -> None:
    """ms per step and CG iterations against particle count (log-log), with the fitted exponent."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    with open(path) as f:
        result = json.load(f)
    runs = result["runs"]
    n = np.array([r["particles"] for r in runs], float)
    ms = np.array([r["ms_per_step"] for r in runs])
    cg = np.array([r["cg_iterations_mean"] for r in runs])
    slope = np.polyfit(np.log(n), np.log(ms), 1)[0]
    fig, ax = plt.subplots(1, 2, figsize=(10, 4))
    ax[0].loglog(n, ms, "o-", label=f"ms/step (exponent {slope:.2f})")
    ax[0].set_xlabel("particles")
    ax[0].set_ylabel("ms per step")
    ax[0].legend()
    ax[1].semilogx(n, cg, "s-")
    ax[1].set_xlabel("particles")
    ax[1].set_ylabel("CG iterations per step (tol 1e-8)")
    machine = result["machine"]
    fig.suptitle(f"dam break, {runs[0]['schemes']}, {machine['cpu']} ({machine['cpus']} cores), {runs[0]['dtype']}, "
                 f"{runs[0].get('preconditioner', 'jacobi')} preconditioner")
    fig.tight_layout()
    fig.savefig(os.path.splitext(path)[0] + ".png", dpi=100)


if __name__ == "__main__":
    main()
