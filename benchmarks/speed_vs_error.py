"""Speed against error: the standing wave at several dx x the 7 seed presets (issue 6).

Each (preset, dx) is one run of ``mpsjax run standing-wave`` in its own process
(``standing_wave.run_preset``: a fresh JIT cache, so compile time is measured and
reported apart), run one after the other. The metrics are read back from the HDF5 file
(``mpsjax.report``) and written to ``benchmarks/results/speed_vs_error.json``:

    {"machine": {...}, "device": "...", "runs": [{"preset", "dx", "particles", "steps",
     "wall_time_s", "compile_time_s", "particle_steps_per_second", "cg_iterations_mean",
     "cg_iterations_max", "rms_error_3T", "energy_retention", ...}, ...]}

* ``wall_time_s``, ``compile_time_s``: of ``simulate`` (HDF5 ``solver`` attributes); the
  report and the process start are not included.
* ``particle_steps_per_second`` = particles x steps / (wall - compile).
* ``wall_per_simulated_second`` = (wall - compile) / t_end: the x axis of the plot.
* ``rms_error_3T``: RMS of (eta_centre - eta_theory) over the first 3 periods, over a;
  ``rms_window_complete`` says whether the run covered all 3 (t_end >= 3 T = 2.41 s).
* ``energy_retention``: E_w/E_w(0) over the last period (E_p,still form);
  ``energy_retention_profile`` is the settling-proof form (see mpsjax.report).

and the Pareto plot ``speed_vs_error.png``: rms_error_3T against wall time per simulated
second, one marker per (preset, dx), colour = preset, marker = dx.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)
from common import cpu_counters, machine_info, steal_fraction  # noqa: E402,F401  (re-exported: older scripts import them from here)
from standing_wave import PRESETS, run_preset  # noqa: E402  (reuse: one run = one CLI process)

PERIOD = 0.8018  # s, mode 2 in the 1 m x 0.5 m tank (scene info "period")
DEFAULT_DX = "0.02,0.01"
DEFAULT_T_END = 2.5  # just over 3 periods: rms_error_3T covers its whole window
KEYS = ("preset", "dx", "particles", "steps", "wall_time_s", "compile_time_s", "particle_steps_per_second",
        "cg_iterations_mean", "cg_iterations_max", "rms_error_3T", "energy_retention")

EPILOG = """\
the full matrix (what the README table and plot come from; run it alone on the machine,
nothing else using the cores, since the timings are the point):

  python benchmarks/speed_vs_error.py                       # dx 0.02, 0.01 x 7 presets, t_end 2.5 s
  python benchmarks/speed_vs_error.py --dx 0.02,0.01,0.005  # adds the 21,760-particle runs

wall time on the 2-core CI CPU (float64, CG at 1e-8, "auto" preconditioner): measured at
dx 0.04 and 0.02 (benchmarks/results/speed_vs_error.json; 5.7e4-6.8e4 particle-steps/s on a
slow day of this machine, 1.4e5-1.8e5 on a fast one), estimated beyond from the dx 0.01 run
of benchmarks/standing_wave.py (171 ms per step, multigrid, a slow day):
  dx 0.04  :    605 particles,  2,500 steps, 28-32 s per preset      ->  ~4 min (measured)
  dx 0.02  :  1,754 particles,  5,000 steps, 140-162 s per preset    ->  ~18 min (measured)
  dx 0.01  :  5,920 particles, 10,000 steps, about 29 min per preset ->  ~3.4 h
  dx 0.005 : 21,760 particles, 20,000 steps, about 4 h per preset    ->  ~1 day (hence optional)
default matrix: about 3.5 h (1.5 h on a fast day). A quick look: --dx 0.05 --presets MPS-HS-HL-ECS-GC-DS --t-end 0.3
"""


def measure(preset: str, dx: float, t_end: float, path: str, dt: float | None = None,
            preconditioner: str = "auto") -> dict:
    """Run one (preset, dx) and collect its row."""
    t0 = time.perf_counter()
    proc = run_preset(preset, dx, t_end, path, dt=dt, extra=["--cg-preconditioner", preconditioner])
    row = {"returncode": proc.returncode, "process_wall_s": time.perf_counter() - t0}
    if proc.returncode:
        row["error"] = (proc.stderr.strip().splitlines() or [""])[-1]
    return {**collect(preset, dx, t_end, path), **row}


def collect(preset: str, dx: float, t_end: float, path: str) -> dict:
    """The row of one run file: its speed is the whole run's, its accuracy that of the run
    cut at ``t_end`` (``mpsjax.io.until``), so a longer run of the same
    configuration (e.g. a benchmarks/standing_wave.py run) gives the matrix's row."""
    import h5py

    from mpsjax import io, report

    row = {"preset": preset, "dx": dx, "t_end": t_end}
    if not os.path.exists(path):
        return row
    data = io.read(path)
    whole = report.from_data(data)
    if whole["schemes"] != preset or abs(whole["l0"] - dx) > 1e-12:
        raise SystemExit(f"{path}: a run of {whole['schemes']} at dx {whole['l0']}, not {preset} at dx {dx}")
    m = whole if whole["t_end"] <= t_end + 1e-9 else report.from_data(io.until(data, t_end))
    with h5py.File(path, "r") as f:
        solver = dict(f["solver"].attrs)
        resolved = json.loads(f.attrs["config"])["cg_preconditioner"]  # what "auto" chose
    wall, compile_s = float(solver.get("wall_time_s", float("nan"))), float(solver.get("compile_time_s", 0.0))
    run_s = wall - compile_s
    simulated = whole["t_end"]
    row.update({
        "status": whole["status"], "particles": whole["particles"], "fluid_particles": whole["fluid_particles"],
        "steps": whole["steps"], "simulated_time_s": simulated, "wall_time_s": wall, "compile_time_s": compile_s,
        "particle_steps_per_second": whole["particles"] * whole["steps"] / run_s if run_s > 0 else None,
        "wall_per_simulated_second": run_s / simulated if simulated > 0 else None,
        "preconditioner": resolved, "capacity": int(solver.get("capacity", 0)),
        "reallocations": int(solver.get("reallocations", 0)),
        "cg_iterations_mean": m["cg_iterations_mean"], "cg_iterations_max": m["cg_iterations_max"],
        "rms_error_3T": m["rms_error_3T"], "rms_window_complete": m["t_end"] >= 3 * PERIOD - 1e-9,
        "energy_retention": m["energy_retention"], "energy_retention_profile": m["energy_retention_profile"],
        "amplitude_ratio": m["amplitude_ratio"], "settling_over_l0": m["settling_over_l0"],
        "fit_decay_rate": m.get("fit_3T_decay_rate"),
    })
    return row


def plot(rows: list[dict], out: str, title: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    named = {r["preset"] for r in rows}  # the seed's order first: stable colours and legend
    presets = [p for p in PRESETS if p in named] + sorted(named - set(PRESETS))
    dxs = sorted({r["dx"] for r in rows}, reverse=True)
    colours = {p: plt.cm.tab10(i) for i, p in enumerate(presets)}
    markers = {dx: m for dx, m in zip(dxs, "os^Dv<>")}
    fig, ax = plt.subplots(figsize=(8, 5.5))
    drawn = [r for r in rows if r.get("rms_error_3T") is not None and r.get("wall_per_simulated_second")]
    for r in drawn:
        style = (dict(color=colours[r["preset"]], edgecolor="k") if r.get("rms_window_complete", True)
                 else dict(facecolor="none", edgecolor=colours[r["preset"]]))
        ax.scatter(r["wall_per_simulated_second"], r["rms_error_3T"], marker=markers[r["dx"]], s=60,
                   linewidth=0.8, **style)
    # a run stopped before 3 periods (hollow) has no comparable error: not on the front
    ok = [r for r in drawn if r.get("rms_window_complete", True)]
    # Pareto front: no other run is both faster and more accurate
    front = sorted((r for r in ok if not any(
        o["wall_per_simulated_second"] <= r["wall_per_simulated_second"] and o["rms_error_3T"] <= r["rms_error_3T"]
        and o is not r and (o["wall_per_simulated_second"], o["rms_error_3T"])
        != (r["wall_per_simulated_second"], r["rms_error_3T"]) for o in ok)),
        key=lambda r: r["wall_per_simulated_second"])
    if front:
        ax.step([r["wall_per_simulated_second"] for r in front], [r["rms_error_3T"] for r in front],
                where="post", color="0.5", lw=1, ls="--", label="Pareto front")
    for p in presets:
        ax.scatter([], [], color=colours[p], marker="o", label=p)
    for dx in dxs:
        ax.scatter([], [], color="w", edgecolor="k", marker=markers[dx], label=f"dx = {dx} m")
    if len(ok) < len(drawn):
        ax.scatter([], [], facecolor="none", edgecolor="0.4", marker="o", label="hollow: stopped before 3 T")
    ax.set_xscale("log")
    ax.set_xlabel("wall time per simulated second (s/s, compile excluded)")
    ax.set_ylabel("rms_error_3T (centre elevation vs 2nd-order theory, / a)")
    ax.set_title(title, fontsize=9)
    ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.01, 1.0))  # outside: no marker hidden
    ax.grid(alpha=0.3, which="both")
    fig.tight_layout()
    fig.savefig(out, dpi=100, bbox_inches="tight")
    plt.close(fig)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0], epilog=EPILOG,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--dx", default=DEFAULT_DX, help=f"comma list of particle spacings, m (default {DEFAULT_DX})")
    ap.add_argument("--presets", default=",".join(PRESETS), help="comma list of presets (default: the 7 of the seed)")
    ap.add_argument("--t-end", type=float, default=DEFAULT_T_END,
                    help=f"simulated time, s (default {DEFAULT_T_END}: rms_error_3T needs >= 3 T = 2.41 s)")
    ap.add_argument("--dt", type=float, default=None, help="maximum time step, s (default: the scene's, 2.5e-4 dx/0.01)")
    ap.add_argument("--cg-preconditioner", default="auto", choices=["auto", "jacobi", "multigrid"],
                    help="the CLI's --cg-preconditioner (default auto: Jacobi below 2,000 particles)")
    ap.add_argument("--out", default=os.path.join(HERE, "results", "speed_vs_error.json"),
                    help="JSON file; the plot goes next to it with .png (default benchmarks/results/)")
    ap.add_argument("--runs-dir", default=os.path.join(HERE, "results", "runs"),
                    help="where the HDF5 runs go (not committed)")
    ap.add_argument("--from-files", action="store_true",
                    help="run nothing: collect the rows of the run files already in --runs-dir "
                         "(speed_vs_error_PRESET_dxDX.h5, which may be a link to a longer run of the same "
                         "configuration); a (preset, dx) without one is left out")
    ap.add_argument("--merge", action="store_true",
                    help="keep the rows already in --out for every (preset, dx) this call does not produce")
    args = ap.parse_args(argv)
    dxs = [float(v) for v in args.dx.split(",")]
    presets = args.presets.split(",")
    os.makedirs(args.runs_dir, exist_ok=True)
    os.makedirs(os.path.dirname(os.path.abspath(args.out)), exist_ok=True)
    machine, device = machine_info()
    # speeds compare only on one machine: each measured row says which CPU and day gave it
    measured_on = {"cpu": machine["cpu"], "date": time.strftime("%Y-%m-%d")}
    rows = []
    previous = []
    if args.merge and os.path.exists(args.out):
        with open(args.out) as f:
            previous = json.load(f)["runs"]

    def all_rows() -> list[dict]:
        produced = {(r["preset"], r["dx"]) for r in rows}
        return [r for r in previous if (r["preset"], r["dx"]) not in produced] + rows

    def save():
        with open(args.out, "w") as f:
            json.dump({"machine": machine, "device": device, "benchmark": "standing wave speed vs error",
                       "t_end": args.t_end, "runs": all_rows()}, f, indent=1)

    for dx in dxs:
        for preset in presets:
            path = os.path.join(args.runs_dir, f"speed_vs_error_{preset}_dx{dx}.h5")
            if args.from_files:
                if not os.path.exists(path):
                    continue
                row = {**collect(preset, dx, args.t_end, path), "returncode": 0,
                       "from_file": os.path.basename(os.path.realpath(path))}
            else:
                start = cpu_counters()
                row = {**measure(preset, dx, args.t_end, path, dt=args.dt, preconditioner=args.cg_preconditioner),
                       **measured_on}
                row["cpu_steal"] = steal_fraction(start)
            rows.append(row)
            save()  # a long matrix keeps what it has done
            print(json.dumps({k: row.get(k) for k in KEYS + ("returncode",)}), flush=True)
    cpus = sorted({r.get("cpu", "?") for r in all_rows()})
    where = (f"{cpus[0]} ({machine['cpus']} cores), {device}" if len(cpus) == 1 else
             f"speeds from {len(cpus)} CPUs ({', '.join(cpus)}): compare within one")
    plot(all_rows(), os.path.splitext(args.out)[0] + ".png", f"standing wave, t_end = {args.t_end} s, {where}")
    print("wrote", args.out, "and", os.path.splitext(args.out)[0] + ".png")
    return 0 if all(r["returncode"] == 0 for r in rows) else 1


if __name__ == "__main__":
    raise SystemExit(main())
