"""Issue 6's CPU target: mpsjax against a compiled C++/OpenMP MPS code on the same machine.

``benchmarks/cpp/mps_reference.cpp`` is plain MPS written the way a C++ MPS code is
(cell-linked neighbour lists, CSR PPE matrix, Jacobi-preconditioned CG, OpenMP loops),
the same algorithm as mpsjax's ``MPS`` preset step for step. This script compiles it
(``g++ -O3 -march=native -fopenmp``), feeds both codes the same dam-break particles and fixed
dt, and

* checks that they are the same method: after ``--check-steps`` steps the particles of
  the two codes agree to round-off (largest position difference over l0, written to the
  JSON, ``--check-tol``; the CG iteration counts agree too);
* times both over ``--steps`` steps (after the first step / the compile) at each ``--dx``:
  C++ with 1 and with all threads, mpsjax's ``MPS`` preset with the Jacobi preconditioner
  (the same CG) and with its default preconditioner, and the default preset
  ``MPS-HS-HL-ECS-GC-DS`` (what users run; the C++ code has none of its schemes). The five
  run in turn, ``--rounds`` times, and each reports its fastest round (and the median):
  one run each, in sequence, gave ratios that moved 0.64-0.80x between reruns of the same
  code, and 34.7 against 23.3 ms per step for the same mpsjax step minutes apart.

Writes benchmarks/results/cpp_reference.json (runs one at a time: 2 cores).

    python benchmarks/cpp_reference.py                       # dx 0.0073 / 0.0035 / 0.0025 m: 2,464 / 6,930 / 11,594 particles
    python benchmarks/cpp_reference.py --dx 0.0035 --steps 200   # 6,930 particles (the issue quotes 6,955)
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time

import numpy as np

import jax
jax.config.update("jax_enable_x64", True)  # the float64 default needs it; mpsjax leaves it to the program

HERE = os.path.dirname(os.path.abspath(__file__))
SOURCE = os.path.join(HERE, "cpp", "mps_reference.cpp")
sys.path.insert(0, HERE)
from speed_vs_error import cpu_counters, machine_info, steal_fraction  # noqa: E402

DX = (0.0073, 0.0035, 0.0025)


def compile_reference(folder: str) -> str:
    """Build the C++ code; returns the executable's path."""
    exe = os.path.join(folder, "mps_reference")
    cmd = ["g++", "-O3", "-march=native", "-fopenmp", "-std=c++17", "-o", exe, SOURCE]
    proc = subprocess.run(cmd, capture_output=True, text=True)
    if proc.returncode != 0:
        raise RuntimeError(f"building the C++ reference failed ({' '.join(cmd)}):\n{proc.stderr[-2000:]}")
    return exe


def write_particles(scene, path: str) -> None:
    kind = np.asarray(scene.kind)
    if np.any(kind > 2):
        raise ValueError("the C++ reference has no moving walls")
    with open(path, "w") as f:
        f.write(f"{scene.n}\n")
        for (x, y), k in zip(np.asarray(scene.position), kind):
            f.write(f"{x:.17g} {y:.17g} {int(k)}\n")


def run_reference(exe: str, particles: str, l0: float, dt: float, steps: int, threads: int,
                  state: str | None = None) -> dict:
    cmd = [exe, particles, "--l0", repr(l0), "--dt", repr(dt), "--steps", str(steps)]
    if state:
        cmd += ["--state", state]
    env = dict(os.environ, OMP_NUM_THREADS=str(threads))
    proc = subprocess.run(cmd, capture_output=True, text=True, env=env)
    if proc.returncode != 0:  # bad input, CG not converged (3), non-finite positions (4)
        raise RuntimeError(f"the C++ reference stopped with code {proc.returncode}: {proc.stderr.strip()[-500:]}")
    return json.loads(proc.stdout.strip().splitlines()[-1])


def run_mpsjax(scene, dt: float, steps: int, schemes: str, preconditioner: str):
    from mpsjax import Config, Schemes, simulate

    config = Config(dt=dt, adaptive_dt=False, t_end=dt * steps, output_every=dt * steps,
                    schemes=Schemes.parse(schemes), cg_preconditioner=preconditioner)
    run = simulate(scene, config, progress=False)
    s = run.steps
    n_steps = len(s["dt"])
    return run, {
        "code": "mpsjax", "schemes": schemes, "preconditioner": config.for_particles(scene.n).cg_preconditioner,
        "particles": scene.n, "steps": n_steps, "run_time_s": run.stats["run_time_s"],
        "compile_time_s": run.stats["compile_time_s"],
        "particle_steps_per_second": scene.n * n_steps / run.stats["run_time_s"],
        "ms_per_step": 1e3 * run.stats["run_time_s"] / n_steps,
        "cg_iterations_mean": float(s["cg_iterations"].mean()), "cg_iterations_max": int(s["cg_iterations"].max()),
    }


def agreement(scene, run, state_file: str) -> dict:
    """Largest difference between the two codes' particles (fluid), in l0 and m/s."""
    ref = np.loadtxt(state_file)
    fluid = np.asarray(scene.kind) == 0
    pos = np.asarray(run.state.position)[fluid]
    vel = np.asarray(run.state.velocity)[fluid]
    p = np.asarray(run.state.pressure)
    return {
        "max_position_difference_over_l0": float(np.max(np.abs(pos - ref[fluid, :2])) / scene.l0),
        "max_velocity_difference": float(np.max(np.abs(vel - ref[fluid, 2:4]))),
        "max_pressure_difference_over_max_pressure": float(np.max(np.abs(p - ref[:, 4])) / np.max(np.abs(ref[:, 4]))),
        "max_fluid_displacement_over_l0": float(np.max(np.abs(pos - np.asarray(scene.position)[fluid])) / scene.l0),
    }


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--dx", default=",".join(map(str, DX)), help="particle spacings (m), comma-separated")
    ap.add_argument("--steps", type=int, default=300, help="timed steps per run")
    ap.add_argument("--rounds", type=int, default=3,
                    help="timings of each variant, taken in turn; each variant's fastest is reported")
    ap.add_argument("--check-steps", type=int, default=100, help="steps of the agreement check")
    ap.add_argument("--check-tol", type=float, default=1e-6,
                    help="largest position difference (l0) the agreement check accepts")
    ap.add_argument("--out", default=os.path.join(HERE, "results", "cpp_reference.json"))
    args = ap.parse_args()

    from mpsjax import scenes

    machine, device = machine_info()
    threads = os.cpu_count() or 1
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        exe = compile_reference(tmp)
        for dx in map(float, args.dx.split(",")):
            scene = scenes.build("dam-break", dx=dx)
            dt = scene.defaults["dt"]
            particles = os.path.join(tmp, f"dam_{dx}.txt")
            write_particles(scene, particles)
            common = {"dx": dx, "dt": dt, "cpu": machine["cpu"], "date": time.strftime("%Y-%m-%d"),
                      "time": time.strftime("%H:%M"), "mpsjax_commit": mpsjax_commit()}

            state = os.path.join(tmp, "state.txt")
            ref_check = run_reference(exe, particles, scene.l0, dt, args.check_steps, threads, state)
            run, jax_check = run_mpsjax(scene, dt, args.check_steps, "MPS", "jacobi")
            check = agreement(scene, run, state)
            check.update(steps=args.check_steps, cg_iterations_mean_cpp=ref_check["cg_iterations_mean"],
                         cg_iterations_mean_mpsjax=jax_check["cg_iterations_mean"])
            print(json.dumps({"dx": dx, "agreement": check}), flush=True)
            if not check["max_position_difference_over_l0"] <= args.check_tol:
                raise SystemExit(f"dx {dx}: the codes differ by {check['max_position_difference_over_l0']:.3g} l0 "
                                 f"after {args.check_steps} steps (tolerance {args.check_tol}): not the same method")

            # every variant once per round, in turn, so a slow spell of the VM (its speed drifts
            # 1.2-1.5x within minutes) hits all of them; each is then its fastest round
            variants = [("c++", n_threads) for n_threads in sorted({1, threads})]
            variants += [("mpsjax", v) for v in (("MPS", "jacobi"), ("MPS", "auto"), ("MPS-HS-HL-ECS-GC-DS", "auto"))]
            by_variant = {v: [] for v in variants}
            for _ in range(args.rounds):
                for code, what in variants:
                    start = cpu_counters()
                    if code == "c++":
                        r = {"code": "c++", "schemes": "MPS", "preconditioner": "jacobi",
                             **run_reference(exe, particles, scene.l0, dt, args.steps, what)}
                    else:
                        _, r = run_mpsjax(scene, dt, args.steps, *what)
                        r["threads"] = threads
                    r["cpu_steal"] = steal_fraction(start)
                    by_variant[(code, what)].append(r)
            timed = []
            for runs in by_variant.values():
                best = dict(min(runs, key=lambda r: r["ms_per_step"]))
                best.update(rounds=len(runs), ms_per_step_rounds=[r["ms_per_step"] for r in runs],
                            ms_per_step_median=float(np.median([r["ms_per_step"] for r in runs])),
                            cpu_steal_rounds=[r["cpu_steal"] for r in runs])
                timed.append(best)
            for r in timed:
                r.update(common)
                print(f"dx {dx}: {r['code']:6s} {r['schemes']:20s} {r['preconditioner']:9s} {r['threads']} thr "
                      f"{r['particles']} particles {r['particle_steps_per_second']:.3g} particle-steps/s "
                      f"{r['ms_per_step']:.2f} ms/step (fastest of {r['rounds']}, median {r['ms_per_step_median']:.2f}) "
                      f"CG {r['cg_iterations_mean']:.1f} steal {r['cpu_steal'] or 0:.0%}", flush=True)
            fastest_cpp = max(r["particle_steps_per_second"] for r in timed if r["code"] == "c++")
            for r in timed:
                r["speed_over_cpp"] = r["particle_steps_per_second"] / fastest_cpp
            rows.append({**common, "particles": scene.n, "agreement": check, "runs": timed})
            os.makedirs(os.path.dirname(args.out), exist_ok=True)
            with open(args.out, "w") as f:
                json.dump({"machine": machine, "device": device, "compiler": compiler_version(),
                           "benchmark": "dam break, fixed dt, C++ reference vs mpsjax", "sizes": rows}, f, indent=1)
    print("wrote", args.out)


def mpsjax_commit() -> str:
    """The checkout's commit (short), with ``+changes`` when its package differs from it."""
    def git(*a):
        return subprocess.run(["git", *a], capture_output=True, text=True, cwd=HERE).stdout.strip()
    commit = git("rev-parse", "--short", "HEAD") or "unknown"
    return commit + ("+changes" if git("status", "--porcelain", "--", "../mpsjax") else "")


def compiler_version() -> str:
    out = subprocess.run(["g++", "--version"], capture_output=True, text=True).stdout
    return out.splitlines()[0] if out else "unknown"


if __name__ == "__main__":
    main()
