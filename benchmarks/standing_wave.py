"""The seed's Fig. 2 study: the 7 cumulative presets on the standing wave.

Runs each preset at the seed's step (`--seed-settings`; or `--dt`), one process each,
sequentially (the machine has 2 cores); writes HDF5 runs to benchmarks/results/runs/ (not
committed) and collects benchmarks/results/standing_wave.json plus standing_wave.png (centre
elevation against the second-order theory, and wave energy against time).

    python benchmarks/standing_wave.py --dx 0.02 --t-end 10
    python benchmarks/standing_wave.py --dx 0.01 --t-end 10 --out benchmarks/results/standing_wave_dx0.01.json
    python benchmarks/standing_wave.py ... --budget   # also the energy budget (J/m added by each mechanism)
    python benchmarks/standing_wave.py ... --from-files  # only report the runs already there

A run cut short (or stopped by hand) is continued with ``mpsjax run standing-wave --resume
RUN.h5 --t-end 10``; its wall time is then only that of the last part (the README says which).
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time

from common import started, write_result

HERE = os.path.dirname(os.path.abspath(__file__))
PRESETS = ["MPS", "MPS-HS", "MPS-HS-HL", "MPS-HS-HL-ECS", "MPS-HS-HL-ECS-GC", "MPS-HS-HL-ECS-GC-DS",
           "MPS-HS-HL-ECS-GC-DS-WEND"]
KEYS = ("status", "steps", "periods", "rms_error_3T", "rms_error_3T_fitted", "fit_3T_amplitude",
        "fit_3T_decay_rate", "fit_3T_frequency_ratio", "energy_retention", "energy_retention_profile",
        "amplitude_ratio", "settling", "settling_over_l0", "cg_iterations_mean", "cg_iterations_max")


def run_preset(preset: str, dx: float, t_end: float, path: str, dt: float | None = None,
               hl_form: str = "normalised", extra: list[str] = ()) -> subprocess.CompletedProcess:
    """One standing-wave run through the CLI, in its own process (a fresh JIT cache and a
    clean timing); the HDF5 file ``path`` holds the result, stdout the one-screen summary."""
    cmd = [sys.executable, "-m", "mpsjax.cli", "run", "standing-wave", "--schemes", preset, "--dx",
           str(dx), "--t-end", str(t_end), "--out", path, "--overwrite", "--no-progress", "--hl-form", hl_form,
           *extra]  # the benchmark owns its run files: a rerun replaces the last one
    if preset.upper() == "WC":  # the explicit step takes its own (acoustic) step; the seed's is 3x above it
        cmd += ["--dt", str(dt)] if dt else []
    else:
        cmd += ["--dt", str(dt)] if dt else ["--seed-settings"]  # the seed's Fig. 2 ran at the seed's step
    return subprocess.run(cmd, capture_output=True, text=True)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--dx", type=float, default=0.02)
    ap.add_argument("--t-end", type=float, default=10.0)
    ap.add_argument("--dt", type=float, default=None)
    ap.add_argument("--presets", default=",".join(PRESETS))
    ap.add_argument("--hl-form", default="normalised", choices=["normalised", "published"])
    ap.add_argument("--out", default=os.path.join(HERE, "results", "standing_wave.json"))
    ap.add_argument("--budget", action="store_true", help="record the energy budget (about 15 %% slower)")
    ap.add_argument("--from-files", action="store_true",
                    help="run nothing: report the run files already in benchmarks/results/runs/ (e.g. a run "
                         "continued with `mpsjax run --resume`); a preset without one is left out")
    ap.add_argument("--keep", action="store_true",
                    help="keep the rows of --out that a killed benchmark finished and run only the other "
                         "presets (the kept rows have no series in the figure unless their run files remain)")
    args = ap.parse_args()
    started()  # the stamp of the code this benchmark starts with
    os.makedirs(os.path.join(HERE, "results", "runs"), exist_ok=True)
    from mpsjax import io, report

    rows, series = [], {}
    if args.keep and os.path.exists(args.out):
        with open(args.out) as f:
            kept = json.load(f)
        # a kept row carries the stamp of the benchmark that made it
        rows = [{**r, "provenance": r.get("provenance", kept["provenance"])} for r in kept["runs"]]
    done = {r["preset"] for r in rows}
    for preset in args.presets.split(","):
        if preset in done:
            continue
        path = os.path.join(HERE, "results", "runs", f"standing_wave_{preset}_{args.hl_form}_dx{args.dx}.h5")
        if args.from_files:
            if not os.path.exists(path):
                continue
            row, line = {"preset": preset, "hl_form": args.hl_form, "dx": args.dx, "t_end": args.t_end,
                         "from_file": os.path.basename(path)}, []
        else:
            launched = time.time()
            proc = run_preset(preset, args.dx, args.t_end, path, dt=args.dt, hl_form=args.hl_form,
                              extra=["--budget"] if args.budget else [])
            line = [ln for ln in proc.stdout.splitlines() if "particle-steps/s" in ln]
            row = {"preset": preset, "hl_form": args.hl_form, "dx": args.dx, "t_end": args.t_end,
                   "returncode": proc.returncode,
                   "stderr": proc.stderr.strip().splitlines()[-1] if proc.returncode else ""}
        if os.path.exists(path) and not args.from_files and os.path.getmtime(path) < launched:
            row["status"] = f"failed: {row['stderr']}"  # the run wrote nothing: the file is an older run's
        elif os.path.exists(path):
            data = io.read(path)
            m = report.from_data(data)
            row.update({k: m.get(k) for k in KEYS}, t_reached=m["t_end"])
            if m["t_end"] > 10.0 + 1e-9:  # the targets are at 10 s and at the end (25 s)
                m10 = report.from_data(io.until(data, 10.0))
                row["at_10s"] = {k: m10.get(k) for k in ("energy_retention", "energy_retention_profile",
                                                          "amplitude_ratio", "settling_over_l0")}
            if "budget" in m:
                row["budget"] = m["budget"]
            row["summary"] = line[0].strip() if line else ""
            series[preset] = {k: m[k] for k in ("time", "elevation_centre", "elevation_theory", "frame_time",
                                                "wave_energy_ratio")}
        rows.append(row)
        print(json.dumps({k: v for k, v in row.items() if k != "summary"}), flush=True)
        # rewritten after every preset: a killed benchmark keeps the presets it finished
        write_result(args.out, {"device": "cpu", "precision": "float64 (mpsjax run's default)", "runs": rows})
        plot(series, args, os.path.splitext(args.out)[0] + ".png")
        print("wrote", args.out, flush=True)


def plot(series, args, out):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    n = len(series)
    fig, axes = plt.subplots(n + 1, 1, figsize=(11, 2.0 * (n + 1)), sharex=True)
    for ax, (preset, s) in zip(axes, series.items()):
        ax.plot(s["time"], s["elevation_theory"], "k--", lw=0.7, label="2nd-order theory")
        ax.plot(s["time"], s["elevation_centre"], lw=0.9, label=preset)
        ax.set_ylabel("eta (m)")
        ax.legend(loc="upper right", fontsize=7)
    for preset, s in series.items():
        axes[-1].plot(s["frame_time"], s["wave_energy_ratio"], label=preset)
    axes[-1].axhline(1, color="k", lw=0.5)
    axes[-1].set_ylabel("E_w/E_w(0)")
    axes[-1].set_xlabel("t (s)")
    axes[-1].legend(fontsize=6, ncol=2)
    fig.suptitle(f"standing wave, centre elevation, dx = {args.dx} m (CPU)")
    fig.tight_layout()
    fig.savefig(out, dpi=90)


if __name__ == "__main__":
    main()
