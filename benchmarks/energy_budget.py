"""Where the standing wave's energy goes: the energy budget of the seed's 7 presets.

Each preset runs ``mpsjax run standing-wave --budget`` (one process each, one after the
other: the machine has 2 cores); the HDF5 runs go to benchmarks/results/runs/ (not
committed). Writes benchmarks/results/energy_budget.json (final energy added by each
mechanism, J/m, the closure error, the wave energy it compares with, the cost of
the accounting, and for ``--still-presets`` the same run with a flat surface: the
settling baseline, whose budget is subtracted to give the wave's own) and energy_budget.png (stacked bars per preset, and the cumulative
budget against time for the full preset).

    python benchmarks/energy_budget.py --dx 0.02 --t-end 10
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import subprocess
import sys

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)
from standing_wave import PRESETS  # noqa: E402

FULL = "MPS-HS-HL-ECS-GC-DS"


def run(preset: str, dx: float, t_end: float, path: str, budget: bool = True, amplitude: float | None = None,
        reuse: bool = False) -> tuple[int, str]:
    if reuse and os.path.exists(path):
        return 0, "reused " + path
    cmd = [sys.executable, "-m", "mpsjax.cli", "run", "standing-wave", "--schemes", preset, "--dx", str(dx),
           "--t-end", str(t_end), "--out", path, "--no-progress"] + (["--budget"] if budget else [])
    if amplitude is not None:
        cmd += ["--amplitude", repr(amplitude)]
    proc = subprocess.run(cmd, capture_output=True, text=True)
    line = [ln.strip() for ln in proc.stdout.splitlines() if "particle-steps/s" in ln]
    return proc.returncode, line[0] if line else proc.stderr.strip()[-300:]


def overhead(dx: float, t_end: float, runs_dir: str) -> dict:
    """Run time (without compile) of the full preset with and without --budget,
    alternating, twice each; the faster of each pair is kept."""
    import h5py

    times: dict[bool, list[float]] = {True: [], False: []}
    for _ in range(2):
        for budget in (False, True):
            path = os.path.join(runs_dir, f"budget_overhead_{budget}.h5")
            run(FULL, dx, t_end, path, budget)
            with h5py.File(path, "r") as f:
                a = f["solver"].attrs
                times[budget].append(float(a["wall_time_s"] - a["compile_time_s"]))
    on, off = min(times[True]), min(times[False])
    return {"preset": FULL, "dx": dx, "t_end": t_end, "run_time_s_budget": on, "run_time_s_plain": off,
            "overhead": on / off - 1.0, "times": {"budget": times[True], "plain": times[False]}}


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--dx", type=float, default=0.02)
    ap.add_argument("--t-end", type=float, default=10.0)
    ap.add_argument("--presets", default=",".join(PRESETS))
    ap.add_argument("--overhead-t-end", type=float, default=1.0,
                    help="simulated time of the with/without --budget timing runs (0: skip)")
    ap.add_argument("--still-presets", default="",
                    help="presets also run with a flat surface (amplitude 0): the settling baseline, "
                         "subtracted to give the wave's own budget")
    ap.add_argument("--reuse", action="store_true", help="reuse HDF5 runs already in results/runs/")
    ap.add_argument("--out", default=os.path.join(HERE, "results", "energy_budget.json"))
    args = ap.parse_args()
    runs_dir = os.path.join(HERE, "results", "runs")
    os.makedirs(runs_dir, exist_ok=True)
    from mpsjax import io, report

    rows, series = [], {}
    for preset in args.presets.split(","):
        path = os.path.join(runs_dir, f"energy_budget_{preset}_dx{args.dx}.h5")
        rc, summary = run(preset, args.dx, args.t_end, path, reuse=args.reuse)
        row = {"preset": preset, "dx": args.dx, "t_end": args.t_end, "returncode": rc, "summary": summary}
        if os.path.exists(path):
            data = io.read(path)
            m = report.standing_wave(data)
            b = report.budget(data)
            row.update(status=m["status"], steps=m["steps"], time=b.get("time"),
                       wave_energy_initial=m["wave_energy_initial"], energy_retention=m["energy_retention"],
                       energy_retention_profile=m["energy_retention_profile"], rms_error_3T=m["rms_error_3T"],
                       budget=b.get("mechanisms"), budget_sum=b.get("sum"), measured=b.get("measured"),
                       closure_error=b.get("closure_error"))
            t, cumulative, measured = report.budget_series(data)
            every = max(1, len(t) // 400)
            series[preset] = {"time": t[::every].tolist(), "measured": measured[::every].tolist(),
                              **{k: v[::every].tolist() for k, v in cumulative.items()}}
        if preset in args.still_presets.split(",") and row.get("budget"):
            still_path = os.path.join(runs_dir, f"energy_budget_still_{preset}_dx{args.dx}.h5")
            run(preset, args.dx, args.t_end, still_path, amplitude=0.0, reuse=args.reuse)
            still = report.budget(io.read(still_path))
            row["still_budget"], row["still_measured"] = still["mechanisms"], still["measured"]
            row["wave_budget"] = {k: v - still["mechanisms"][k] for k, v in row["budget"].items()}
            row["wave_measured"] = row["measured"] - still["measured"]
        rows.append(row)
        print(json.dumps({k: v for k, v in row.items() if k != "summary"}), flush=True)
    cost = overhead(args.dx, args.overhead_t_end, runs_dir) if args.overhead_t_end > 0 else None
    if cost is None and args.reuse and os.path.exists(args.out):
        with open(args.out) as f:
            cost = json.load(f).get("budget_overhead")
    machine = {"platform": platform.platform(), "cpus": os.cpu_count(), "python": platform.python_version()}
    with open(args.out, "w") as f:
        json.dump({"machine": machine, "device": "cpu", "budget_overhead": cost, "runs": rows,
                   "series": series}, f, indent=1)
    plot(rows, series, args.out.replace(".json", ".png"))
    print("wrote", args.out)


def plot(rows: list[dict], series: dict, out: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    done = [r for r in rows if r.get("budget")]
    names = sorted({k for r in done for k in r["budget"]},
                   key=lambda k: ["gravity", "viscosity", "collision", "pressure", "p_min", "clamp", "ds", "wall_motion"].index(k))
    colours = dict(zip(names, plt.get_cmap("tab10").colors))
    waves = [r for r in done if r.get("wave_budget")]
    fig, axes = plt.subplots(1, 3 if waves else 2, figsize=(22 if waves else 15, 5.5))
    ax = axes[0]
    x = np.arange(len(done))
    up, down = np.zeros(len(done)), np.zeros(len(done))
    for name in names:
        v = np.array([r["budget"].get(name, 0.0) for r in done])
        pos, neg = np.maximum(v, 0), np.minimum(v, 0)
        ax.bar(x, pos, bottom=up, color=colours[name], label=name)
        ax.bar(x, neg, bottom=down, color=colours[name])
        up, down = up + pos, down + neg
    ax.plot(x, [r["measured"] for r in done], "k_", ms=28, mew=2.5, label="measured E(T) - E(0)")
    ax.plot(x, [-r["wave_energy_initial"] for r in done], "rv", label="-E_w(0) (all wave energy)")
    ax.axhline(0, color="k", lw=0.5)
    ax.set_xticks(x, [r["preset"].replace("MPS-", "").replace("-", "\n") or "MPS" for r in done], fontsize=8)
    ax.set_yscale("symlog", linthresh=1.0)
    ax.set_ylabel("energy added by t_end (J/m; symlog)")
    ax.set_title(f"standing wave, dx = {done[0]['dx'] if done else '?'} m, to {done[0]['t_end'] if done else '?'} s "
                 "(MPS: to its failure)")
    ax.legend(fontsize=8)
    if waves:
        ax = axes[2]
        x = np.arange(len(waves))
        width = 0.8 / len(names)
        for i, name in enumerate(names):
            ax.bar(x + (i - len(names) / 2) * width, [r["wave_budget"].get(name, 0.0) for r in waves], width,
                   color=colours[name], label=name)
        ax.plot(x, [r["wave_measured"] for r in waves], "k_", ms=30, mew=2.5, label="measured, wave minus still")
        ax.plot(x, [-r["wave_energy_initial"] for r in waves], "rv", label="-E_w(0)")
        ax.axhline(0, color="k", lw=0.5)
        ax.set_xticks(x, [r["preset"] for r in waves], fontsize=8)
        ax.set_ylabel("wave run minus still-water run (J/m)")
        ax.set_title("the wave's own budget (settling baseline removed)")
        ax.legend(fontsize=8)
    ax = axes[1]
    if FULL in series:
        s = series[FULL]
        for name in names:
            if name in s:
                ax.plot(s["time"], s[name], color=colours[name], label=name)
        ax.plot(s["time"], s["measured"], "k--", label="measured E - E(0)")
        ax.set_xlabel("t (s)")
        ax.set_ylabel("cumulative energy added (J/m)")
        ax.set_title(f"{FULL}: budget against time")
        ax.axhline(0, color="k", lw=0.5)
        ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(out, dpi=110)
    plt.close(fig)


if __name__ == "__main__":
    main()
