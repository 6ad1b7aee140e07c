"""Throughput on whatever device JAX sees: the issue-6 GPU check, prepared for a lent machine.

Issue 6 asks, when a GPU is available, for particle-steps per second on the 40k-particle
solitary-wave flume (target >= 5e7) and the core dam-break sizes there. A lent machine
gives a session about 15 minutes of device time in all, so this is one script of a few
minutes that runs, in order of importance, and rewrites its JSON after every run (a run
stopped at its time limit keeps the finished rows):

* ``flume``: the solitary-wave flume, dx 5 mm, 8.5 m long (41,120 particles; the Goring
  piston moves, so the moving-wall path is timed too), MPS-HS-HL-ECS-GC-DS, float64 with
  the multigrid and the Jacobi preconditioner, and float32 with the multigrid (cg_tol 1e-6,
  the tightest float32 reaches);
* ``dam_break``: the core dam break of ``core_dam_break.py`` at 2.5k-72k particles and one
  size past the CPU's reach (259k), float64, multigrid.

Each row is ``core_dam_break.timed_run``'s (``particles``, ``steps``, ``ms_per_step``,
``particle_steps_per_second``, ``compile_time_s`` of the first call, CG iterations, neighbour
rebuilds and reallocations, peak RSS) plus the device's peak memory
(``memory_stats()['peak_bytes_in_use']``, GPUs only). Both peaks are running maxima over the
process: the rows run from small to large so that each is its own run's peak.

    python benchmarks/device.py                          # on the device: benchmarks/results/device.json
    python benchmarks/device.py --quick --out /tmp/d.json  # minutes on a CPU: small sizes, few steps

On a lent machine (device README): the image has jax 0.11.2 with CUDA, equinox, optax,
h5py and the rest, but not jax-md and its jraph; carry their wheels (pure Python):

    echo /.whl/ >> .git/info/exclude
    python3 -m pip download --no-deps -d .whl jax-md==0.2.29 jraph==0.0.6.dev0

and run (carry ``.whl``; about 5 min of device time)::

    python3 -m pip install -q --no-index --no-deps --target /tmp/site .whl/*.whl && \\
    PYTHONPATH=/tmp/site:. PYTHONUNBUFFERED=1 python3 benchmarks/device.py --out $OUT/device.json

then copy ``device.json`` to ``benchmarks/results/`` and record the numbers beside the CPU
ones (README *Benchmarks*). mpsjax imports only ``jax_md.partition`` and ``jax_md.space``,
which need jraph and absl-py (the image has absl-py), not the rest of jax-md's requirements.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time

HERE = os.path.dirname(os.path.abspath(__file__))
FULL_PRESET = "MPS-HS-HL-ECS-GC-DS"

# (section, scene, scene options, dtype, preconditioner, steps); small to large within a section
FLUME = dict(dx=0.005, length=8.5)  # 41,120 particles
PLAN = [
    ("flume", "solitary-wave", FLUME, "float64", "multigrid", 1000),
    ("flume", "solitary-wave", FLUME, "float32", "multigrid", 1000),
    ("flume", "solitary-wave", FLUME, "float64", "jacobi", 500),
    ("dam_break", "dam-break", dict(dx=0.0073), "float64", "multigrid", 400),  # 2,464 particles
    ("dam_break", "dam-break", dict(dx=0.0029), "float64", "multigrid", 400),  # 9,198
    ("dam_break", "dam-break", dict(dx=0.00122), "float64", "multigrid", 400),  # 38,500
    ("dam_break", "dam-break", dict(dx=0.00086), "float64", "multigrid", 400),  # 71,708
    ("dam_break", "dam-break", dict(dx=0.00043), "float64", "multigrid", 200),  # 258,652
]
QUICK = {  # --quick: the same code paths at CPU-friendly sizes
    "solitary-wave": dict(dx=0.02, length=3.0), "dam-break": dict(dx=0.02),
}


def peak_device_memory_mb() -> float | None:
    """The device's peak memory so far (``memory_stats()``; GPUs report it, CPUs do not)."""
    import jax

    stats = jax.devices()[0].memory_stats() or {}
    return stats["peak_bytes_in_use"] / 2**20 if "peak_bytes_in_use" in stats else None


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--sections", default="flume,dam_break", help="comma list of: flume, dam_break")
    ap.add_argument("--quick", action="store_true", help="small scenes and 20 steps (a CPU check of the script)")
    ap.add_argument("--out", default=os.path.join(HERE, "results", "device.json"))
    args = ap.parse_args()
    sys.path.insert(0, HERE)
    import jax

    from core_dam_break import timed_run
    from speed_vs_error import machine_info

    machine, device = machine_info()
    result = {"benchmark": "device throughput (issue 6)", "machine": machine, "device": device,
              "date": time.strftime("%Y-%m-%d"), "quick": args.quick, "runs": []}
    sections = set(args.sections.split(","))
    plan = [p for p in PLAN if p[0] in sections]
    if args.quick:  # the flume's three variants and the first dam break, small and short
        plan = [p for p in plan if p[0] == "flume"] + [p for p in plan if p[0] == "dam_break"][:1]
        plan = [(sec, name, QUICK[name], dtype, pc, 20) for sec, name, _, dtype, pc, _ in plan]
    print(f"{device}, jax {jax.__version__}: {len(plan)} runs", flush=True)
    for section, name, options, dtype, preconditioner, steps in plan:
        t0 = time.perf_counter()
        try:
            row = timed_run(name, options, steps, FULL_PRESET, dtype, preconditioner)
            row["peak_device_memory_mb"] = peak_device_memory_mb()
        except Exception as e:  # keep the rows done so far and say what broke
            row = {"scene": name, "options": options, "dtype": dtype, "preconditioner": preconditioner,
                   "error": f"{type(e).__name__}: {e}"[:500]}
        row.update(section=section, process_wall_s=time.perf_counter() - t0)
        result["runs"].append(row)
        os.makedirs(os.path.dirname(os.path.abspath(args.out)), exist_ok=True)
        with open(args.out, "w") as f:
            json.dump(result, f, indent=1)
        label = f"{name} {options} {dtype} {preconditioner}"
        if "error" in row:
            print(f"{label}: FAILED {row['error']}", flush=True)
        else:
            print(f"{label}: {row['particles']} particles, {row['ms_per_step']:.2f} ms/step, "
                  f"{row['particle_steps_per_second']:.3g} particle-steps/s, CG {row['cg_iterations_mean']:.1f} "
                  f"(max {row['cg_iterations_max']}), compile {row['compile_time_s']:.1f} s, "
                  f"peak RSS {row['peak_rss_mb']:.0f} MB, device {row['peak_device_memory_mb'] or 'n/a'} MB, "
                  f"{row['process_wall_s']:.0f} s", flush=True)
    print("wrote", args.out)


if __name__ == "__main__":
    main()
