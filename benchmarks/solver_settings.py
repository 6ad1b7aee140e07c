"""Error against time to solution over the solver's settings (issue 25 item 1): the time
step, the CG tolerance and the precision, on the standing wave.

Each row is one ``mpsjax run standing-wave`` process (``standing_wave.run_preset``),
with ``--fixed-dt`` off (dt is the cap of the adaptive CFL step, as in any run) and the
metrics of ``speed_vs_error.collect`` (rms_error_3T, energy retention, settling, CG
iterations, particle-steps/s, wall time per simulated second), plus

* ``seed_equivalent_speed``: particles x t_end / dt_seed / run wall time, with the seed's
  step ``dt_seed = 2.5e-4 (dx / 0.01)`` s: the particle-steps per second a run at the seed's
  dt would need to finish in the same wall time (issue 25's "seed-equivalent" measure).

    python benchmarks/solver_settings.py --dx 0.02                    # the sweep below
    python benchmarks/solver_settings.py --dx 0.01 --rows "MPS-HS-HL-ECS-GC-DS:2e-3:1e-8:float64"

With ``--cpp-reference`` the C++ code of ``cpp_reference.py`` (its dam break at dx 0.0035 m,
200 steps, all cores, fastest of 3) runs just before and just after each row, and the row
gets ``cpp_particle_steps_per_second`` (the faster of the two) and
``seed_equivalent_over_cpp``: the VM's speed swings up to 2x within an hour, so only a C++
run minutes from the measured one compares (issue 25's second target).

    python benchmarks/solver_settings.py --dx 0.01 --rows "MPS-HS-HL-ECS-GC-DS:1e-3:1e-8:float64" \
        --cpp-reference --out benchmarks/results/solver_settings_interleaved.json

Rows are ``PRESET:DT:CG_TOL:DTYPE``; the default sweep is every dt of ``--dts`` at
1e-8/float64 for each preset, and for the default preset also 1e-6, 1e-4 and float32 at
1e-6 at ``--settings-dt``. Results: ``benchmarks/results/solver_settings.json`` (rows of
earlier calls kept unless rerun) and ``solver_settings.png``.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)
from speed_vs_error import collect, cpu_counters, machine_info, steal_fraction  # noqa: E402
from standing_wave import run_preset  # noqa: E402

DEFAULT = "MPS-HS-HL-ECS-GC-DS"
OUT = os.path.join(HERE, "results", "solver_settings.json")


def seed_dt(dx: float) -> float:
    return 2.5e-4 * dx / 0.01


def default_rows(presets: list[str], dts: list[float], settings_dt: float) -> list[tuple[str, float, float, str]]:
    rows = [(p, dt, 1e-8, "float64") for p in presets for dt in dts]
    if DEFAULT in presets:
        rows += [(DEFAULT, settings_dt, 1e-6, "float64"), (DEFAULT, settings_dt, 1e-4, "float64"),
                 (DEFAULT, settings_dt, 1e-6, "float32")]
    return rows


def key(row: dict) -> tuple:
    return (row["preset"], row["dx"], row["dt"], row["cg_tol"], row["dtype"], row["t_end"])


def measure(preset: str, dx: float, dt: float, tol: float, dtype: str, t_end: float, runs_dir: str) -> dict:
    path = os.path.join(runs_dir, f"settings_{preset}_dx{dx}_dt{dt:g}_tol{tol:g}_{dtype}_t{t_end:g}.h5")
    start, t0 = cpu_counters(), time.perf_counter()
    proc = run_preset(preset, dx, t_end, path, dt=dt, extra=["--cg-tol", f"{tol:g}", "--dtype", dtype])
    row = {"returncode": proc.returncode, "process_wall_s": time.perf_counter() - t0,
           "cpu_steal": steal_fraction(start)}
    if proc.returncode:
        row["error"] = (proc.stderr.strip().splitlines() or [""])[-1]
    row.update(collect(preset, dx, t_end, path))
    row.update(dt=dt, cg_tol=tol, dtype=dtype, date=time.strftime("%Y-%m-%d"))
    run_s = (row.get("wall_time_s") or 0) - (row.get("compile_time_s") or 0)
    if run_s > 0 and row.get("particles"):
        row["seed_equivalent_speed"] = row["particles"] * t_end / seed_dt(dx) / run_s
    return row


class CppReference:
    """The C++ code of ``cpp_reference.py`` on its dam break (dx 0.0035 m), built once in a
    temporary folder that lives as long as this object."""

    def __init__(self, dx: float = 0.0035, steps: int = 200, rounds: int = 3):
        import tempfile

        from cpp_reference import compile_reference, write_particles

        from mpsjax import scenes

        scene = scenes.build("dam-break", dx=dx)
        self._folder = tempfile.TemporaryDirectory(prefix="mpsjax_cpp_")
        self.exe = compile_reference(self._folder.name)
        self.particles = os.path.join(self._folder.name, f"dam_{dx}.txt")
        write_particles(scene, self.particles)
        self.l0, self.dt, self.steps, self.rounds = scene.l0, scene.defaults["dt"], steps, rounds

    def speed(self) -> float:
        """Particle-steps per second, the fastest of ``rounds`` runs on all cores."""
        from cpp_reference import run_reference

        runs = [run_reference(self.exe, self.particles, self.l0, self.dt, self.steps, os.cpu_count() or 1)
                for _ in range(self.rounds)]
        return max(r["particle_steps_per_second"] for r in runs)


def plot(rows: list[dict], out: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 2, figsize=(13, 5))
    presets = sorted({r["preset"] for r in rows})
    colours = {p: plt.cm.tab10(i) for i, p in enumerate(presets)}
    markers = {"1e-08": "o", "1e-06": "s", "0.0001": "^"}
    for r in rows:
        if r.get("rms_error_3T") is None or not r.get("wall_per_simulated_second"):
            continue
        style = dict(color=colours[r["preset"]], marker=markers.get(f"{r['cg_tol']:g}", "x"), s=50,
                     edgecolor="k" if r["dtype"] == "float64" else "r", linewidth=1.2)
        for ax, y in zip(axes, ("rms_error_3T", "fit_decay_rate")):
            if r.get(y) is not None:
                ax.scatter(r["wall_per_simulated_second"], r[y], **style)
                ax.annotate(f"{r['dt']:g}", (r["wall_per_simulated_second"], r[y]), fontsize=6,
                            xytext=(3, 3), textcoords="offset points")
    for p in presets:
        axes[0].scatter([], [], color=colours[p], marker="o", label=p)
    for tol, m in markers.items():
        axes[0].scatter([], [], color="w", edgecolor="k", marker=m, label=f"cg_tol {tol}")
    axes[0].scatter([], [], color="w", edgecolor="r", marker="o", label="float32 (red edge)")
    axes[0].legend(fontsize=7)
    for ax, label in zip(axes, ("rms_error_3T (/ a)", "amplitude decay rate over 3 T (1/s)")):
        ax.set_xscale("log")
        ax.set_xlabel("wall time per simulated second (s/s, compile excluded); labels: dt (s)")
        ax.set_ylabel(label)
        ax.grid(alpha=0.3, which="both")
    dx = sorted({r["dx"] for r in rows})
    fig.suptitle(f"standing wave, dx {dx} m: dt, CG tolerance and precision", fontsize=9)
    fig.tight_layout()
    fig.savefig(out, dpi=100)
    plt.close(fig)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--dx", type=float, default=0.02)
    ap.add_argument("--t-end", type=float, default=2.5)
    ap.add_argument("--presets", default=f"{DEFAULT},EC")
    ap.add_argument("--dts", default=None, help="comma list (default: 1, 2, 4, 8 x the seed's dt at this dx)")
    ap.add_argument("--settings-dt", type=float, default=None, help="dt of the tolerance/precision rows "
                    "(default 4x the seed's)")
    ap.add_argument("--rows", default=None, help="explicit rows PRESET:DT:CG_TOL:DTYPE, comma separated")
    ap.add_argument("--out", default=OUT)
    ap.add_argument("--runs-dir", default=os.path.join(HERE, "results", "runs"))
    ap.add_argument("--plot-only", action="store_true")
    ap.add_argument("--cpp-reference", action="store_true",
                    help="time the C++ reference just before and after each row (see the module docstring)")
    args = ap.parse_args(argv)
    previous = []
    if os.path.exists(args.out):
        with open(args.out) as f:
            previous = json.load(f)["runs"]
    machine, device = machine_info()
    rows: list[dict] = []

    def save():
        done = {key(r) for r in rows}
        kept = [r for r in previous if key(r) not in done] + rows
        with open(args.out, "w") as f:
            json.dump({"machine": machine, "device": device, "benchmark": "standing wave: dt, cg_tol, dtype",
                       "runs": kept}, f, indent=1)
        return kept

    if not args.plot_only:
        if args.rows:
            todo = [(p, float(dt), float(tol), dtype) for p, dt, tol, dtype in
                    (spec.split(":") for spec in args.rows.split(","))]
        else:
            base = seed_dt(args.dx)
            dts = [float(v) for v in args.dts.split(",")] if args.dts else [base * k for k in (1, 2, 4, 8)]
            todo = default_rows(args.presets.split(","), dts, args.settings_dt or 4 * base)
        os.makedirs(args.runs_dir, exist_ok=True)
        cpp = CppReference() if args.cpp_reference else None
        for preset, dt, tol, dtype in todo:
            before = cpp.speed() if cpp else None
            row = measure(preset, args.dx, dt, tol, dtype, args.t_end, args.runs_dir)
            row["cpu"] = machine["cpu"]
            if cpp:
                after = cpp.speed()
                row.update(cpp_particle_steps_per_second=max(before, after),
                           cpp_particle_steps_per_second_before_after=[before, after])
                if row.get("seed_equivalent_speed"):
                    row["seed_equivalent_over_cpp"] = row["seed_equivalent_speed"] / row["cpp_particle_steps_per_second"]
            rows.append(row)
            save()
            print(json.dumps({k: row.get(k) for k in ("preset", "dt", "cg_tol", "dtype", "rms_error_3T",
                                                        "fit_decay_rate", "energy_retention_profile",
                                                        "settling_over_l0", "cg_iterations_mean",
                                                        "wall_time_s", "seed_equivalent_speed",
                                                        "seed_equivalent_over_cpp", "error")}),
                  flush=True)
    all_rows = save()
    plot(all_rows, os.path.splitext(args.out)[0] + ".png")
    print("wrote", args.out)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
