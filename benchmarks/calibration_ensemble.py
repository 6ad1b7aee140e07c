"""Does an ensemble-averaged loss make a 2-period calibration hold at 10 s?

The round-1 calibration (``calibration.py``, 0.4 s horizon) improved its own horizon and
worsened the wave at 10 s. Here the same coefficients are calibrated on a horizon of
``--periods`` standing-wave periods twice: with the loss of the one nominal run, and with
the mean loss of ``--members`` runs from initial states perturbed by ``--perturbation``
particle spacings (``mpsjax.calibrate(members=..., perturbation=...)``). Each result (and
the shared initial coefficients) is then run with the production driver (``mpsjax run``,
same fixed dt) to ``--check-t-end`` and scored by ``mpsjax report``.

Writes benchmarks/results/calibration_ensemble.json and .png.

    python benchmarks/calibration_ensemble.py --dx 0.04 --periods 2 --iters 12 --members 4 --perturbation 0.1
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time

import numpy as np

import jax
jax.config.update("jax_enable_x64", True)  # the float64 default needs it; mpsjax leaves it to the program

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)
from calibration import KEYS, SCHEMES, check  # noqa: E402
from speed_vs_error import machine_info  # noqa: E402


def error_windows(row: dict, period: float, horizon: float, amplitude: float) -> dict:
    """RMS(eta_c - eta_th)/a over the whole run, the training horizon, after it, and the
    second half: ``rms_error_3T`` covers only the first 3 periods, most of them trained on."""
    t = np.asarray(row["series"]["time"])
    err = np.asarray(row["series"]["elevation_centre"]) - np.asarray(row["series"]["elevation_theory"])
    t_end = float(t[-1])
    windows = {"whole": (0.0, t_end), "training": (0.0, horizon), "after_training": (horizon, t_end),
               "second_half": (0.5 * t_end, t_end)}
    return {k: float(np.sqrt(np.mean(err[(t > lo) & (t <= hi + 1e-9)] ** 2)) / amplitude)
            for k, (lo, hi) in windows.items()}


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--dx", type=float, default=0.04)
    ap.add_argument("--periods", type=float, default=2.0)
    ap.add_argument("--iters", type=int, default=12)
    ap.add_argument("--lr", type=float, default=0.1)
    ap.add_argument("--params", default="ds_strength,ecs_scale")
    ap.add_argument("--members", type=int, default=4)
    ap.add_argument("--perturbation", type=float, default=0.1)
    ap.add_argument("--check-t-end", type=float, default=10.0)
    ap.add_argument("--out", default=os.path.join(HERE, "results", "calibration_ensemble.json"))
    ap.add_argument("--rescore", action="store_true", help="only recompute the error windows and the plot of --out")
    args = ap.parse_args()
    if args.rescore:
        with open(args.out) as f:
            out = json.load(f)
        for row in out["checks"]:
            row["rms_error_windows"] = error_windows(row, out["period"], out["horizon"], out["amplitude"])
        with open(args.out, "w") as f:
            json.dump(out, f, indent=1)
        plot(out, args.out.replace(".json", ".png"))
        return

    from mpsjax import Config, Schemes, calibrate, scenes

    scene = scenes.build("standing-wave", dx=args.dx)
    dt = scene.defaults["dt"]
    period = scene.info["period"]
    horizon = round(args.periods * period / dt) * dt
    config = Config(schemes=Schemes.parse(SCHEMES), dt=dt, adaptive_dt=False)
    names = tuple(args.params.split(","))
    runs_dir = os.path.join(HERE, "results", "runs")
    os.makedirs(runs_dir, exist_ok=True)
    variants = {}
    for label, members in (("single", 1), ("ensemble", args.members)):
        t0 = time.perf_counter()
        result = calibrate(scene, config, names, horizon=horizon, iters=args.iters, learning_rate=args.lr,
                           members=members, perturbation=args.perturbation if members > 1 else 0.0)
        variants[label] = {**result.to_dict(), "calibration_wall_s": time.perf_counter() - t0}
        print(label, json.dumps(result.params), f"{variants[label]['calibration_wall_s']:.0f} s", flush=True)
    checks = []
    sets = [("initial", variants["single"]["initial_params"])] + [(k, v["params"]) for k, v in variants.items()]
    for label, values in sets:
        row = check(args.dx, dt, args.check_t_end, values,
                    os.path.join(runs_dir, f"calibration_ensemble_{label}.h5"))
        row.update(params=label, values=values)
        if "series" in row:
            row["rms_error_windows"] = error_windows(row, period, horizon, scene.info["amplitude"])
        checks.append(row)
        print(json.dumps({k: v for k, v in row.items() if k != "series"}), flush=True)
    machine, device = machine_info()
    out = {"machine": {**machine, "date": time.strftime("%Y-%m-%d")}, "device": device, "dx": args.dx, "dt": dt, "period": period, "horizon": horizon,
           "amplitude": scene.info["amplitude"],
           "particles": scene.n, "schemes": SCHEMES, "learning_rate": args.lr, "names": list(names),
           "members": args.members, "perturbation": args.perturbation, "variants": variants, "checks": checks,
           "keys": list(KEYS)}
    with open(args.out, "w") as f:
        json.dump(out, f, indent=1)
    plot(out, args.out.replace(".json", ".png"))
    print("wrote", args.out)


def plot(out: dict, path: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 2, figsize=(14, 4.5))
    for label, v in out["variants"].items():
        axes[0].plot(v["loss_history"], "o-", label=f"{label} ({v['members']} member(s))")
    axes[0].set_xlabel("iteration")
    axes[0].set_ylabel(f"training loss: rms(eta_c - eta_th)/a over {out['horizon']:.3g} s")
    axes[0].legend(fontsize=8)
    for c in out["checks"]:
        if "series" in c:
            s = c["series"]
            axes[1].plot(s["time"], s["elevation_centre"], lw=0.7,
                         label=f"{c['params']}: rms error / a, first 3T {c.get('rms_error_3T', float('nan')):.3f}, "
                               f"whole run {c.get('rms_error_windows', {}).get('whole', float('nan')):.3f}")
    if out["checks"] and "series" in out["checks"][0]:
        s = out["checks"][0]["series"]
        axes[1].plot(s["time"], s["elevation_theory"], "k--", lw=0.5, label="2nd-order theory")
    axes[1].set_xlabel("t (s)")
    axes[1].set_ylabel("centre elevation (m)")
    axes[1].legend(fontsize=7)
    fig.suptitle(f"standing wave dx {out['dx']} m, {out['schemes']}: calibration on {out['horizon']:.3g} s, "
                 f"checked to {out['checks'][0]['t_end'] if out['checks'] else '?'} s")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


if __name__ == "__main__":
    main()
