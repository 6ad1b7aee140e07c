"""Where the piston's work goes: the solitary wave's energy budget per preset, against theory.

One ``mpsjax run solitary-wave --budget`` process per preset (dx 0.01 m, 4 m flume, to 1.7 s:
the paddle stops at 1.53 s). At each of a few times the script reads the work of the moving
wall, the energy each mechanism added (``report.budget``), and the fluid's kinetic and
potential energy over their start values. At the paddle's stop it sets them against theory
(:func:`mpsjax.theory.energy`): the piston works ``rho g h^2 S / 2 + E`` (the still water's
hydrostatic force over the stroke ``S``, plus the wave's energy ``E``), and the fluid ends
with ``E_p - E_p(0) = rho g h^2 S / 2 + E / 2`` and ``E_k = E / 2``.

    python benchmarks/solitary_budget.py                          # default preset and EC, ~3 min
    python benchmarks/solitary_budget.py --presets EC --reuse      # recompute from the run files
    python benchmarks/solitary_budget.py --dx 0.02; python benchmarks/solitary_budget.py --dt 5e-4   # refinement

Writes benchmarks/results/solitary_budget.json (rows replaced by preset, dx and dt).
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)
from speed_vs_error import machine_info  # noqa: E402

TIMES = (0.5, 1.0)  # s, before the paddle's stop; its stop and t_end are added


def budget_row(path: str, times) -> dict:
    """Each mechanism's energy (the piston's: ``wall_motion``) and the fluid's E_k and
    E_p over their start values, at ``times``."""
    from mpsjax import io, report

    data = io.read(path)
    t, kinetic, potential = (np.asarray(data[f"energy/{k}"]) for k in ("time", "kinetic", "potential"))
    rows = []
    for time in times:
        b = report.budget(io.until(data, time))
        i = int(np.argmin(np.abs(t - time)))
        rows.append({"time": b["time"], "mechanisms": b["mechanisms"], "closure_error": b["closure_error"],
                     "kinetic": float(kinetic[i] - kinetic[0]), "potential": float(potential[i] - potential[0])})
    return {"at": rows}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--dx", type=float, default=0.01)
    ap.add_argument("--length", type=float, default=4.0)
    ap.add_argument("--t-end", type=float, default=1.7)
    ap.add_argument("--dt", type=float, default=None, help="the step, s (the cap of the CFL step; default the scene's, min(1e-3, 0.1 dx) s)")
    ap.add_argument("--presets", default="MPS-HS-HL-ECS-GC-DS,EC")
    ap.add_argument("--reuse", action="store_true", help="do not run where the HDF5 run exists")
    ap.add_argument("--out", default=os.path.join(HERE, "results", "solitary_budget.json"))
    args = ap.parse_args()
    from mpsjax import scenes
    from mpsjax.theory import energy

    scene = scenes.build("solitary-wave", dx=args.dx, length=args.length, height_ratio=0.3)
    info = scene.info
    h, H = info["depth"], info["height"]
    rho, g = scene.rho, scene.g
    wave = energy(H, h, rho, g)
    hydrostatic = 0.5 * rho * g * h**2 * info["stroke"]
    theory = {"wave_energy": wave, "hydrostatic_work": hydrostatic, "piston_work": hydrostatic + wave,
              "potential": hydrostatic + wave / 2, "kinetic": wave / 2, "paddle_stop": info["paddle_duration"]}
    times = TIMES + (info["paddle_duration"], args.t_end)

    runs_dir = os.path.join(HERE, "results", "runs")
    os.makedirs(runs_dir, exist_ok=True)
    machine, device = machine_info()
    rows = []
    if os.path.exists(args.out):
        with open(args.out) as f:
            rows = json.load(f)["runs"]
    for preset in args.presets.split(","):
        tag = f"_dt{args.dt:g}" if args.dt else ""
        path = os.path.join(runs_dir, f"solitary_budget_{preset}_dx{args.dx}_L{args.length}{tag}.h5")
        if not (args.reuse and os.path.exists(path)):
            if os.path.exists(path):
                os.remove(path)
            subprocess.run([sys.executable, "-m", "mpsjax.cli", "run", "solitary-wave", "--schemes", preset,
                            "--dx", str(args.dx), "--length", str(args.length), "--height-ratio", "0.3",
                            "--t-end", str(args.t_end), "--budget", "--out", path, "--no-progress"]
                           + (["--dt", str(args.dt)] if args.dt else []), check=True)
        row = {"preset": preset, "dx": args.dx, "length": args.length, "dt": args.dt, "cpu": machine.get("cpu"),
               **budget_row(path, times)}
        key = (preset, args.dx, args.length, args.dt)
        rows = [r for r in rows if (r["preset"], r["dx"], r["length"], r.get("dt")) != key] + [row]
        stop = row["at"][len(TIMES)]
        print(f"{preset}: at {stop['time']:.3f} s piston {stop['mechanisms'].get('wall_motion', 0):.3f} J/m "
              f"(theory {theory['piston_work']:.3f}), pressure {stop['mechanisms'].get('pressure', 0):+.3f}, "
              f"E_p {stop['potential']:.3f} ({theory['potential']:.3f}), E_k {stop['kinetic']:.3f} ({theory['kinetic']:.3f})")
        with open(args.out, "w") as f:
            json.dump({"machine": machine, "device": device, "theory": theory, "runs": rows}, f, indent=1)


if __name__ == "__main__":
    main()
