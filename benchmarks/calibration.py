"""Calibrate DS strength and the ECS coefficient scale on the standing wave by gradient.

1. ``mpsjax.calibrate`` (Adam in log space) minimises the RMS error of the centre
   elevation against the second-order theory over ``--horizon`` seconds;
2. the initial and the calibrated coefficients are then run with the production
   driver (``mpsjax run``, same fixed dt) to each of ``--check-t-end`` seconds and
   scored by ``mpsjax report``: rms_error_3T, energy retention (both forms).

Writes benchmarks/results/calibration.json and calibration.png (loss per iteration;
centre elevation against theory before and after).

    python benchmarks/calibration.py --dx 0.04 --horizon 1.6 --iters 20 --check-t-end 10,25
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import subprocess
import sys
import time

import jax
jax.config.update("jax_enable_x64", True)  # the float64 default needs it; mpsjax leaves it to the program

HERE = os.path.dirname(os.path.abspath(__file__))
SCHEMES = "MPS-HS-HL-ECS-GC-DS"
KEYS = ("status", "rms_error_3T", "energy_retention", "energy_retention_profile", "amplitude_ratio",
        "settling_over_l0")


def check(dx: float, dt: float, t_end: float, params: dict, path: str) -> dict:
    from mpsjax import report

    cmd = [sys.executable, "-m", "mpsjax.cli", "run", "standing-wave", "--schemes", SCHEMES, "--dx", str(dx),
           "--dt", str(dt), "--fixed-dt", "--t-end", str(t_end), "--out", path, "--no-progress"]
    for name, value in params.items():
        cmd += ["--" + name.replace("_", "-"), repr(value)]
    proc = subprocess.run(cmd, capture_output=True, text=True)
    row = {"t_end": t_end, "returncode": proc.returncode}
    if os.path.exists(path):
        m = report.report(path)
        row.update({k: m.get(k) for k in KEYS})
        row["series"] = {k: m[k] for k in ("time", "elevation_centre", "elevation_theory")}
    return row


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--dx", type=float, default=0.04)
    ap.add_argument("--horizon", type=float, default=1.6)
    ap.add_argument("--iters", type=int, default=20)
    ap.add_argument("--lr", type=float, default=0.1)
    ap.add_argument("--params", default="ds_strength,ecs_scale")
    ap.add_argument("--check-t-end", default="10,25")
    ap.add_argument("--out", default=os.path.join(HERE, "results", "calibration.json"))
    args = ap.parse_args()
    import jax

    from mpsjax import Config, Params, Schemes, calibrate, scenes

    scene = scenes.build("standing-wave", dx=args.dx)
    dt = scene.defaults["dt"]
    config = Config(schemes=Schemes.parse(SCHEMES), dt=dt, adaptive_dt=False)
    names = tuple(args.params.split(","))
    t0 = time.perf_counter()
    result = calibrate(scene, config, names, horizon=args.horizon, iters=args.iters, learning_rate=args.lr,
                       validate_horizon=2 * args.horizon)
    wall = time.perf_counter() - t0
    runs_dir = os.path.join(HERE, "results", "runs")
    os.makedirs(runs_dir, exist_ok=True)
    checks = []
    for t_end in [float(t) for t in args.check_t_end.split(",") if t]:
        for label, values in (("initial", result.initial_params), ("calibrated", result.params)):
            row = check(args.dx, dt, t_end, values, os.path.join(runs_dir, f"calibration_{label}_{t_end:g}.h5"))
            row["params"] = label
            checks.append(row)
            print(json.dumps({k: v for k, v in row.items() if k != "series"}), flush=True)
    machine = {"platform": platform.platform(), "cpus": os.cpu_count(), "python": platform.python_version(),
               "jax": jax.__version__}
    out = {"machine": machine, "device": str(jax.devices()[0].platform), "dx": args.dx, "dt": dt,
           "particles": scene.n, "schemes": SCHEMES, "learning_rate": args.lr, "calibration_wall_s": wall,
           **result.to_dict(), "checks": checks, "defaults": Params().to_dict()}
    with open(args.out, "w") as f:
        json.dump(out, f, indent=1)
    plot(out, args.out.replace(".json", ".png"))
    print("wrote", args.out)


def plot(out: dict, path: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 2, figsize=(14, 4.5))
    axes[0].plot(out["loss_history"], "o-")
    axes[0].set_xlabel("iteration")
    axes[0].set_ylabel(f"rms(eta_c - eta_th)/a over {out['horizon']} s")
    axes[0].set_title("calibration loss, " + ", ".join(out["names"]))
    last = [c for c in out["checks"] if "series" in c]
    if last:
        t_end = max(c["t_end"] for c in last)
        for c in last:
            if c["t_end"] == t_end:
                s = c["series"]
                axes[1].plot(s["time"], s["elevation_centre"], lw=0.8, label=f"{c['params']} ({c['params'] == 'initial' and out['initial_params'] or out['params']})")
        axes[1].plot(s["time"], s["elevation_theory"], "k--", lw=0.6, label="2nd-order theory")
        axes[1].set_xlabel("t (s)")
        axes[1].set_ylabel("centre elevation (m)")
        axes[1].legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


if __name__ == "__main__":
    main()
