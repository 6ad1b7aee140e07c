"""The seed's Fig. 5: crest height a/h at the gauges for the 7 presets.

One ``mpsjax run solitary-wave`` process per preset (sequential: 2 cores); HDF5 runs go
to benchmarks/results/runs/ (not committed). Writes benchmarks/results/solitary_wave.json
(a/h per gauge, crest times, celerity, decay_vs_keulegan when the 1 m and 9 m gauges
exist; rows are merged by (preset, dx, length) and carry the CPU and day of their run; the
file is rewritten after every run, so presets can be run in separate invocations and a
killed run keeps the finished ones) and solitary_wave.png (a/h against gauge position per
preset; the default preset's gauge records, and those of the run with the largest
crest_growth above 1.1).

    python benchmarks/solitary_wave.py --dx 0.01 --length 10.5 --t-end 9.5   # the seed's gauges 1-9 m (16-20 min a preset on the 2-core EPYC)
    python benchmarks/solitary_wave.py --dx 0.01 --length 4 --presets MPS-HS-HL-ECS-GC,MPS-HS-HL-ECS-GC-DS
    python benchmarks/solitary_wave.py ... --presets MPS-HS-HL-ECS-GC --variant "--gradient midpoint --mixed-source"
    python benchmarks/solitary_wave.py --dx 0.005 --length 10.5 --t-end 9.5 --presets EC --resume   # an interrupted run goes on

With ``--resume`` the run continues from its file's last frame (``mpsjax run --resume``) and the
row keeps what the earlier parts' runs reported (``earlier_parts``; the docs table adds their
wall times).
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)
from speed_vs_error import machine_info  # noqa: E402
from standing_wave import PRESETS  # noqa: E402

DEPTH = 0.1  # the scene's still depth h (m)
KEYS = ("status", "steps", "gauges", "a_over_h", "crest_time", "celerity", "celerity_theory",
        "celerity_theory_measured", "decay_vs_keulegan", "a_over_h_keulegan_9m", "still_level", "a_over_h_above_still",
        "decay_vs_keulegan_above_still", "crest_growth", "cg_iterations_mean")


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--dx", type=float, default=0.01)
    ap.add_argument("--length", type=float, default=12.0)
    ap.add_argument("--height-ratio", type=float, default=0.3)
    ap.add_argument("--t-end", type=float, default=None, help="end time, s (default: the scene's)")
    ap.add_argument("--presets", default=",".join(PRESETS))
    ap.add_argument("--variant", default="", help="extra `mpsjax run` scheme options, e.g. '--gradient midpoint'; "
                    "rows are keyed by preset and variant")
    ap.add_argument("--reuse", action="store_true",
                    help="do not run where the HDF5 run exists: only recompute its row (the report changed)")
    ap.add_argument("--resume", action="store_true",
                    help="continue the run in its HDF5 file from its last frame (an interrupted run) to --t-end; "
                    "the row keeps the earlier part's summary beside the new one")
    ap.add_argument("--out", default=os.path.join(HERE, "results", "solitary_wave.json"))
    args = ap.parse_args()
    runs_dir = os.path.join(HERE, "results", "runs")
    os.makedirs(runs_dir, exist_ok=True)
    from mpsjax import report

    machine, device = machine_info()
    rows, records = [], {}
    if os.path.exists(args.out):
        with open(args.out) as f:
            old = json.load(f)
        rows, records = old["runs"], old.get("records", {})
    for preset in args.presets.split(","):
        tag = args.variant.replace("--", "").replace(" ", "")
        path = os.path.join(runs_dir, f"solitary_{preset}{tag}_dx{args.dx}_L{args.length}.h5")
        key = (preset, args.variant, args.dx, args.length)
        previous = [r for r in rows if _key(r) == key]
        cmd = [sys.executable, "-m", "mpsjax.cli", "run", "solitary-wave", "--no-progress"]
        if args.resume:  # the scene, schemes and config come from the file
            if not (os.path.exists(path) and previous):
                sys.exit(f"solitary_wave.py: --resume: no earlier run {path} with a row in {args.out}")
            cmd += ["--resume", path]
        else:
            cmd += ["--schemes", preset, "--dx", str(args.dx), "--length", str(args.length),
                    "--height-ratio", str(args.height_ratio), "--out", path] + args.variant.split()
        if args.t_end is not None:
            cmd += ["--t-end", str(args.t_end)]
        row = {"preset": preset, "variant": args.variant, "dx": args.dx, "length": args.length,
               "height_ratio": args.height_ratio}
        if args.reuse and os.path.exists(path) and previous:
            row.update({k: previous[0][k] for k in ("returncode", "summary", "cpu", "date") if k in previous[0]})
        else:
            proc = subprocess.run(cmd, capture_output=True, text=True)
            line = [ln.strip() for ln in proc.stdout.splitlines() if "particle-steps/s" in ln]
            last = (proc.stderr.strip().splitlines() or [""])[-1]  # a failed run's one-line reason
            row.update(returncode=proc.returncode, summary=line[0] if line else last,
                       cpu=machine["cpu"], date=time.strftime("%Y-%m-%d"))
            if args.resume:
                row["earlier_parts"] = previous[0].get("earlier_parts", []) + [
                    {k: previous[0].get(k) for k in ("returncode", "summary", "cpu", "date")}]
        if os.path.exists(path):
            m = report.report(path)
            row.update({k: m.get(k) for k in KEYS})
            from mpsjax import io

            data = io.read(path)
            t = data["probes/time"]
            every = max(1, len(t) // 1500)
            records[f"{_label(row)} dx{args.dx} L{args.length}"] = {"time": t[::every].tolist(),
                                                               **{f"{x:g}": data[f"probes/height_x{x:.3f}"][::every].tolist() for x in m["gauges"]}}
        rows = [r for r in rows if _key(r) != key] + [row]
        print(json.dumps(row), flush=True)
        with open(args.out, "w") as f:
            json.dump({"machine": machine, "device": device, "runs": rows, "records": records}, f, indent=1)
        plot(rows, records, args.out.replace(".json", ".png"))
        print("wrote", args.out, flush=True)


def _key(row: dict) -> tuple:
    return row["preset"], row.get("variant", ""), row["dx"], row["length"]


def _label(row: dict) -> str:
    return f"{row['preset']} {row.get('variant', '')}".strip()


def plot(rows, records, out) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from mpsjax.theory import keulegan_ratio

    fig, axes = plt.subplots(1, 3, figsize=(20, 4.8))
    # the seed's Fig. 5: each preset's longest flume at the finest dx, colours in the seed's preset order
    best = {}
    for r in rows:
        if r.get("gauges"):
            key = _label(r)
            if key not in best or (r["length"], -r["dx"]) > (best[key]["length"], -best[key]["dx"]):
                best[key] = r
    order = {p: k for k, p in enumerate(PRESETS)}
    shown = sorted(best.values(), key=lambda r: (order.get(r["preset"], len(PRESETS)), r.get("variant", "")))
    for r in shown:
        colour = plt.cm.tab10(order.get(r["preset"], len(PRESETS)) % 10)
        axes[0].plot(r["gauges"], r["a_over_h"], "o-", color=colour, label=f"{_label(r)} (dx {r['dx']}, L {r['length']} m)")
        if 1.0 in r["gauges"] and r.get("a_over_h_keulegan_9m"):  # Keulegan's decay from the 1 m crest
            a1, x = r["a_over_h"][r["gauges"].index(1.0)], np.linspace(1.0, max(r["gauges"]), 50)
            axes[0].plot(x, a1 * keulegan_ratio(a1, x - 1.0, DEPTH), ":", color=colour, lw=1)
    if rows:
        axes[0].axhline(rows[0]["height_ratio"], color="k", ls="--", lw=0.7, label="target H/h")
    axes[0].plot([], [], "k:", lw=1, label="Keulegan's laminar decay from the 1 m crest")
    axes[0].set_xlabel("gauge position (m)")
    axes[0].set_ylabel("a/h (crest above the bed's still depth)")
    axes[0].legend(fontsize=7)
    axes[0].set_title("solitary wave, H/h = 0.3: crest height per gauge")
    # gauge records: the default preset's, and the run whose later crests outgrow the first
    # most (crest_growth: a noisy surface, whose gauge maxima are spikes)
    default = [k for k in records if k.startswith("MPS-HS-HL-ECS-GC-DS ")]
    panels = [max(default, key=lambda k: records[k]["time"][-1])] if default else list(records)[-1:]
    noisy = [r for r in shown if (r.get("crest_growth") or 0) > 1.1]
    if noisy:
        worst = max(noisy, key=lambda r: r["crest_growth"])
        panels.append(f"{_label(worst)} dx{worst['dx']} L{worst['length']}")
    for ax, name in zip(axes[1:], panels):
        rec = records.get(name)
        if rec is None:
            continue
        for k, v in rec.items():
            if k != "time":
                ax.plot(rec["time"], v, lw=0.8, label=f"x = {k} m")
        ax.set_xlabel("t (s)")
        ax.set_ylabel("surface height (m)")
        ax.set_title(f"gauges: {name}", fontsize=10)
        ax.legend(fontsize=7, ncol=3)
    for ax in axes[1 + len(panels):]:
        ax.set_visible(False)
    fig.tight_layout()
    fig.savefig(out, dpi=110)
    plt.close(fig)


if __name__ == "__main__":
    main()
