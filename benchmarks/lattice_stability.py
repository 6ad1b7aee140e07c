"""Lattice stability under pressure: the Brillouin-zone table and the `EC` tank at rest.

Two parts (the stable-projection issue, items 1-3 and its tank target):

* ``--table``: the minimum over the Brillouin zone of the constrained second variation of
  ``n`` over ``n0`` (:func:`mpsjax.theory.lattice_stability.stability_minimum`; negative =
  unstable) and the long-wave shear stiffness, for every kernel, radius and lattice.
* ``--tank``: the tank at rest (``hydrostatic`` scene, 0.36 x 0.48 m) under ``EC``
  (float64, dt 2e-3 s) to 10 s at dx 0.04 / 0.02 / 0.01 m on the square and the triangular
  lattice, for each kernel given. Target (the issue's): max ``E_k <= 1e-4 m g H`` over the
  run, no growth over the last 5 s (``growth_rate``: slope of ``ln E_k`` fitted there, 1/s).

    python benchmarks/lattice_stability.py --table
    python benchmarks/lattice_stability.py --tank --kernels wendland,wendland6 --dx 0.04,0.02

Rows are merged into benchmarks/results/lattice_stability.json; ``--plot-only`` redraws
lattice_stability.png (E_k / m g H against time).
"""

from __future__ import annotations

import argparse
import json
import os
import time

import numpy as np

from common import RESULTS, begin, cpu_counters, row_stamp, steal_fraction, write_result

OUT = os.path.join(RESULTS, "lattice_stability.json")
RADII = (2.1, 2.5, 3.1, 3.5, 4.0)
KERNELS = ("standard", "wendland", "wendland4", "wendland6")


def table() -> list[dict]:
    from mpsjax.kernels import Lattice, lattice_reference
    from mpsjax.theory.lattice_stability import shear_stiffness, stability_minimum

    rows = []
    for kernel in KERNELS:
        for re in RADII:
            for kind in ("square", "hex"):
                lat = Lattice(kind)
                rows.append(dict(kernel=kernel, re=re, lattice=kind, n0=lattice_reference(kernel, re, 1.0, lat).n0,
                                 minimum=stability_minimum(kernel, re, lat),
                                 shear_stiffness=shear_stiffness(kernel, re, lat)))
    return rows


def tank(kernel: str, lattice: str, dx: float, t_end: float, dt: float, preset: str) -> tuple[dict, dict]:
    import mpsjax

    scene = mpsjax.scenes.build("hydrostatic", dx=dx, lattice=lattice)
    schemes = mpsjax.Schemes.parse(preset, kernel=kernel)
    if schemes.method == "weakly-compressible":
        dt = None  # its own acoustic limit
    config = mpsjax.Config(schemes=schemes, dt=dt, t_end=t_end, output_every=0.5, dtype="float64")
    fluid = scene.kind == 0
    mgh = float(fluid.sum() * scene.particle_mass * scene.g * scene.info["surface_height"])
    row = dict(kernel=kernel, lattice=lattice, dx=dx, dt=dt, t_end=t_end, preset=schemes.label,
               particles=int(scene.n), m_g_H=mgh, stamp=row_stamp())
    start, counters = time.perf_counter(), cpu_counters()
    try:
        run = mpsjax.simulate(scene, config, progress=False)
        row["status"] = "completed"
    except mpsjax.SimulationError as err:
        row.update(status="failed", error=str(err))
        return row, {}
    finally:
        row["wall_s"] = time.perf_counter() - start
        row["cpu_steal"] = steal_fraction(counters)
    t, ek, ep = run.steps["time"], run.steps["kinetic"], run.steps["potential"]
    late = t >= t_end - 5.0
    slope = np.polyfit(t[late], np.log(np.maximum(ek[late], 1e-300)), 1)[0]
    row.update(max_ek_over_mgh=float(ek.max() / mgh), max_ek_after_0p5_over_mgh=float(ek[t >= 0.5].max() / mgh),
               final_ek_over_mgh=float(ek[-1] / mgh), growth_rate=float(slope),
               potential_change=float(ep[-1] - ep[0]), cg_iterations_mean=float(np.mean(run.steps["cg_iterations"])))
    every = max(1, len(t) // 400)
    return row, dict(time=t[::every].tolist(), ek_over_mgh=(ek[::every] / mgh).tolist())


def plot(results: dict, out: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(8, 4.5))
    for key, s in results.get("series", {}).items():
        ax.semilogy(s["time"], np.maximum(s["ek_over_mgh"], 1e-12), lw=0.9,
                    ls="-" if "hex" in key else "--", label=key)
    ax.axhline(1e-4, color="k", lw=0.6)
    ax.set_xlabel("t (s)")
    ax.set_ylabel("E_k / (m g H)")
    ax.set_title("EC tank at rest: square (dashed) against triangular lattice")
    ax.legend(fontsize=6, ncol=2)
    fig.tight_layout()
    fig.savefig(out, dpi=90)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--table", action="store_true")
    ap.add_argument("--tank", action="store_true")
    ap.add_argument("--kernels", default="wendland,wendland4,wendland6")
    ap.add_argument("--lattices", default="square,hex")
    ap.add_argument("--dx", default="0.04,0.02,0.01")
    ap.add_argument("--dt", type=float, default=2e-3)
    ap.add_argument("--t-end", type=float, default=10.0)
    ap.add_argument("--preset", default="EC")
    ap.add_argument("--out", default=OUT)
    ap.add_argument("--plot-only", action="store_true")
    args = ap.parse_args()
    results = begin(args.out)
    if not args.plot_only:
        if args.table:
            results["table"] = table()
            write_result(args.out, results)
        if args.tank:
            rows = {(r["kernel"], r["lattice"], r["dx"], r["dt"], r["preset"]): r for r in results.get("tank", [])}
            series = results.setdefault("series", {})
            for dx in map(float, args.dx.split(",")):
                for kernel in args.kernels.split(","):
                    for lattice in args.lattices.split(","):
                        row, s = tank(kernel, lattice, dx, args.t_end, args.dt, args.preset)
                        rows[(kernel, lattice, dx, args.dt, row["preset"])] = row
                        series[f"{row['preset']} {kernel} {lattice} dx {dx}"] = s
                        results["tank"] = list(rows.values())
                        print(json.dumps(row), flush=True)
                        write_result(args.out, results)  # after every run: a killed benchmark keeps what it did
    plot(results, os.path.splitext(args.out)[0] + ".png")


if __name__ == "__main__":
    main()
