"""Pressure-gradient form, particle shifting and the negative-pressure clamp on the
standing wave: where the wave's energy goes when the p_min repulsion is taken away.

Each variant is one CLI run (``standing_wave.run_preset``, its own process); the
report's metrics and the wave-energy series go to
benchmarks/results/gradient_variants_t{T}.json and .png (rows of variants not rerun are kept).
The committed round-1 files name the midpoint gradient by its old name, ``cmps``
(``full-cmps...``, ``no-ds-cmps...``): those rows are the ``...-midpoint...`` variants.

    python benchmarks/gradient_variants.py --dx 0.02 --t-end 3
    python benchmarks/gradient_variants.py --dx 0.02 --t-end 10 \
        --variants full-pmin,full-pmin-mixed,full-midpoint-shifting-mixed-0.1,no-ds-midpoint,no-ds-midpoint-mixed,hl-gc-midpoint
    python benchmarks/gradient_variants.py --dx 0.02 --t-end 3 --out benchmarks/results/kernel_radius_t3.json \
        --variants full-pmin,full-pmin-re3.1,wend-re2.1,wend-re3.1,wend-re4.0
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import time

from standing_wave import HERE, KEYS, run_preset

FULL = "MPS-HS-HL-ECS-GC-DS"
WEND = FULL + "-WEND"
VARIANTS = {  # name: (preset, extra CLI flags)
    "full-pmin": (FULL, []),
    "full-pmin-shifting": (FULL, ["--shifting"]),
    "full-midpoint": (FULL, ["--gradient", "midpoint"]),
    "full-midpoint-noclamp": (FULL, ["--gradient", "midpoint", "--no-clamp"]),
    "full-midpoint-shifting": (FULL, ["--gradient", "midpoint", "--shifting"]),
    "full-midpoint-shifting-A0.5": (FULL, ["--gradient", "midpoint", "--shifting", "--shifting-coefficient", "0.5"]),
    "full-midpoint-ds0.25": (FULL, ["--gradient", "midpoint", "--ds-strength", "0.25"]),
    "full-midpoint-ds0.1": (FULL, ["--gradient", "midpoint", "--ds-strength", "0.1"]),
    "full-difference-shifting": (FULL, ["--gradient", "difference", "--shifting"]),
    "full-pmin-mixed": (FULL, ["--mixed-source"]),
    "full-midpoint-mixed": (FULL, ["--gradient", "midpoint", "--mixed-source"]),
    "full-midpoint-shifting-mixed": (FULL, ["--gradient", "midpoint", "--shifting", "--mixed-source"]),
    "full-midpoint-shifting-mixed-0.1": (FULL, ["--gradient", "midpoint", "--shifting", "--mixed-source",
                                            "--mixed-relaxation", "0.1"]),
    "no-ds-midpoint": ("MPS-HS-HL-ECS-GC", ["--gradient", "midpoint"]),
    "no-ds-midpoint-mixed": ("MPS-HS-HL-ECS-GC", ["--gradient", "midpoint", "--mixed-source"]),
    "no-ds-midpoint-shifting-mixed": ("MPS-HS-HL-ECS-GC", ["--gradient", "midpoint", "--shifting", "--mixed-source"]),
    "hl-gc-midpoint": ("HL,GC", ["--gradient", "midpoint"]),
    "hl-gc-pmin": ("HL,GC", []),
    # operator radii (re_pnd = re_grad; re_lap 3.1 unless given): the Wendland kernel at 2.1 l0
    # weighs the 4 nearest neighbours 0.22 and the diagonal ones 0.04, i.e. hardly averages
    "full-pmin-re3.1": (FULL, ["--re-pnd", "3.1", "--re-grad", "3.1"]),
    "wend-re2.1": (WEND, []),
    "wend-re3.1": (WEND, ["--re-pnd", "3.1", "--re-grad", "3.1"]),
    "wend-re4.0": (WEND, ["--re-pnd", "4.0", "--re-grad", "4.0", "--re-lap", "4.0"]),
}


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--dx", type=float, default=0.02)
    ap.add_argument("--t-end", type=float, default=3.0)
    ap.add_argument("--variants", default=",".join(VARIANTS))
    ap.add_argument("--out", default=None, help="default results/gradient_variants_t{T}.json; "
                    "rows of variants not rerun are kept")
    ap.add_argument("--reuse", action="store_true",
                    help="where a variant's HDF5 run exists, recompute its row from it instead of running")
    args = ap.parse_args()
    out = args.out or os.path.join(HERE, "results", f"gradient_variants_t{args.t_end:g}.json")
    os.makedirs(os.path.join(HERE, "results", "runs"), exist_ok=True)
    from mpsjax import report

    rows = []
    if os.path.exists(out):  # rows of earlier invocations with other variants are kept
        with open(out) as f:
            rows = [r for r in json.load(f)["runs"] if r["variant"] not in args.variants.split(",")]
    for name in args.variants.split(","):
        preset, extra = VARIANTS[name]
        row = {"variant": name, "preset": preset, "flags": " ".join(extra), "dx": args.dx, "t_end": args.t_end}
        if args.reuse and os.path.exists(_path(name, args)):
            row.update(wall_s=None, returncode=None)
        else:
            start = time.perf_counter()
            proc = run_preset(preset, args.dx, args.t_end, _path(name, args), extra=extra)
            row.update(wall_s=round(time.perf_counter() - start, 1), returncode=proc.returncode)
        if os.path.exists(_path(name, args)):
            m = report.report(_path(name, args))
            row.update({k: m.get(k) for k in KEYS})
        rows.append(row)
        print(json.dumps(row), flush=True)
    rows.sort(key=lambda r: list(VARIANTS).index(r["variant"]))
    machine = {"platform": platform.platform(), "cpus": os.cpu_count(), "python": platform.python_version()}
    with open(out, "w") as f:
        json.dump({"machine": machine, "device": "cpu", "runs": rows}, f, indent=1)
    series = {}
    for row in rows:
        if os.path.exists(_path(row["variant"], args)):
            m = report.report(_path(row["variant"], args))
            series[row["variant"]] = {k: m[k] for k in ("frame_time", "wave_energy_ratio", "time",
                                                        "elevation_centre", "elevation_theory")}
    plot(series, args, os.path.splitext(out)[0] + ".png")
    print("wrote", out)


def _path(name, args) -> str:
    return os.path.join(HERE, "results", "runs", f"gradient_{name}_dx{args.dx}_t{args.t_end:g}.h5")


def plot(series, args, out):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (top, bottom) = plt.subplots(2, 1, figsize=(11, 7), sharex=True)
    theory = next(iter(series.values()), None)
    if theory is not None:
        top.plot(theory["time"], theory["elevation_theory"], "k--", lw=0.8, label="2nd-order theory")
    for name, s in series.items():
        top.plot(s["time"], s["elevation_centre"], lw=0.8, label=name)
        bottom.plot(s["frame_time"], s["wave_energy_ratio"], lw=0.9, label=name)
    top.set_ylabel("centre eta (m)")
    top.legend(fontsize=6, ncol=3)
    bottom.axhline(1, color="k", lw=0.5)
    bottom.set_yscale("log")
    bottom.set_ylabel("E_w/E_w(0)")
    bottom.set_xlabel("t (s)")
    fig.suptitle(f"standing wave, gradient / shifting / clamp variants, dx = {args.dx} m (CPU)")
    fig.tight_layout()
    fig.savefig(out, dpi=90)


if __name__ == "__main__":
    main()
