"""dt- and dx-convergence of the energy loss: the instrument of the energy issue.

A consistent step loses energy at a rate that does not grow as dt shrinks (fixed dx) and
falls as dx shrinks (fixed Courant number). Three cases, each preset at dt, dt/2, dt/4
and, with ``--dx-refine``, at dx/2 with dt/2:

* ``standing-wave``: the seed's wave (L 1 m, d 0.5 m, a 0.05 m, mode 2) at dx 0.02 m to
  2.5 s (3.1 periods); the loss is ``fit_3T_decay_rate`` (amplitude decay rate, 1/s; the
  wave energy decays at twice it), with the settling of the mean level in l0.
* ``elliptic-drop``: a force-free, inviscid circular patch of radius R = 0.5 m in the
  pure strain ``u = A0 (x, -y)``, A0 = 1/s, no gravity, no walls, to t = 1 s. Its kinetic
  energy is exactly conserved (the free surface does no work on an incompressible drop);
  the semi-axes follow ``a' = A a``, ``b' = -A b``, ``A' = A^2 (b^2 - a^2)/(a^2 + b^2)``
  (Monaghan 1994, J. Comput. Phys. 110). The loss is ``-ln(E_k/E_k0)/t`` (1/s), and
  ``scattered`` is the fraction of particles more than l0 outside the exact ellipse.
* ``hydrostatic``: the tank at rest (dx 0.012 m) to 1 s: the largest kinetic energy over
  ``m g H`` (should be 0) as the loss.

    python benchmarks/convergence.py                       # all cases, the default presets
    python benchmarks/convergence.py --cases elliptic-drop --presets EC,MPS-HS-HL-ECS-GC-DS
    python benchmarks/convergence.py --dx-refine           # also dx/2 at fixed Courant number

Rows are merged into benchmarks/results/convergence.json (keyed by case, preset, dx,
dt), with the CPU, date and steal; ``--plot-only`` redraws convergence.png from it.
"""

from __future__ import annotations

import argparse
import datetime
import json
import math
import os
import tempfile
import time

import numpy as np

from common import cpu_counters, machine_info, row_stamp, started, steal_fraction, write_result

import jax
jax.config.update("jax_enable_x64", True)  # the float64 default needs it; mpsjax leaves it to the program

HERE = os.path.dirname(os.path.abspath(__file__))
OUT = os.path.join(HERE, "results", "convergence.json")
PRESETS = ["EC", "MPS-HS-HL-ECS-GC-DS", "MPS-HS-HL-ECS-GC-DS@velocity", "MPS-HS-HL-ECS-GC"]
CASES = {  # name: (dx, base dt, t_end)
    "standing-wave": (0.02, 1e-3, 2.5),
    "elliptic-drop": (0.04, 4e-3, 1.0),
    "hydrostatic": (0.012, 2e-3, 1.0),
}


MODIFIERS = {"velocity": {"ds_form": "velocity"}, "no-collision": {"collision": False}}
"""``NAME@MOD[@MOD]``: the preset with ``velocity`` (the OpenMps form of DS) or ``no-collision``."""


def schemes(preset: str):
    import mpsjax

    name, *mods = preset.split("@")
    return mpsjax.Schemes.parse(name, **{k: v for m in mods for k, v in MODIFIERS[m].items()})


def elliptic_drop(dx: float, radius: float = 0.5, strain: float = 1.0):
    """The circular patch on the square lattice (centres within R), u = A0 (x, -y)."""
    import mpsjax

    half = radius + dx
    grid = mpsjax.lattice(-half, half, -half, half, dx)
    fluid = grid[np.hypot(grid[:, 0], grid[:, 1]) < radius]
    velocity = strain * np.stack([fluid[:, 0], -fluid[:, 1]], axis=1)
    return mpsjax.Scene.from_particles(fluid, dx, velocity=velocity, g=0.0, room=2.5 * radius,
                                       name="elliptic-drop")


def ellipse_axes(t: float, radius: float = 0.5, strain: float = 1.0) -> tuple[float, float]:
    from scipy.integrate import solve_ivp

    def rhs(_, y):
        a, b, s = y
        return [s * a, -s * b, s**2 * (b**2 - a**2) / (a**2 + b**2)]

    sol = solve_ivp(rhs, (0.0, t), [radius, radius, strain], rtol=1e-10, atol=1e-12)
    return float(sol.y[0, -1]), float(sol.y[1, -1])


def run_case(case: str, preset: str, dx: float, dt: float, t_end: float) -> dict:
    import mpsjax
    from mpsjax import report

    config = dict(schemes=schemes(preset), dt=dt, adaptive_dt=False, t_end=t_end, output_every=t_end / 50)
    if case == "standing-wave":
        scene = mpsjax.scenes.standing_wave(dx=dx)
        config["output_every"] = 0.02
    elif case == "hydrostatic":
        scene = mpsjax.scenes.build("hydrostatic", dx=dx)
    else:
        scene = elliptic_drop(dx)
    if config["schemes"].method == "weakly-compressible":  # dt, dt/2, dt/4 of its own (acoustic) limit
        limit = mpsjax.Config(schemes=config["schemes"]).for_scene(scene).dt
        dt = config["dt"] = limit * dt / CASES[case][1] * (CASES[case][0] / dx)
    row = dict(case=case, preset=preset, dx=dx, dt=dt, t_end=t_end, particles=int(scene.n))
    with tempfile.TemporaryDirectory() as tmp:  # the standing wave's report reads the run file
        path = os.path.join(tmp, "run.h5")
        start, counters = time.perf_counter(), cpu_counters()
        try:
            run = mpsjax.simulate(scene, mpsjax.Config(**config), out=path, progress=False)
            row["status"] = "completed"
        except mpsjax.SimulationError as err:
            row.update(status="failed", error=str(err))
            return row
        finally:
            row["wall_s"] = time.perf_counter() - start
            row["cpu_steal"] = steal_fraction(counters)
        metrics = report.report(path) if case == "standing-wave" else {}
        # the run reads its frames from the file: everything below stays inside the folder's life
        steps = run.steps
        row["cg_iterations_mean"] = float(np.mean(steps["cg_iterations"]))
        fluid = scene.kind == 0
        mass = scene.rho * dx**2
        if case == "standing-wave":
            for key in ("fit_3T_decay_rate", "rms_error_3T", "energy_retention_profile", "settling_over_l0",
                        "fit_3T_frequency_ratio"):
                row[key] = metrics.get(key)
            row["loss"] = metrics.get("fit_3T_decay_rate")
        elif case == "hydrostatic":
            height = float(scene.info["surface_height"])
            row["loss"] = float(np.max(steps["kinetic"])) / (mass * fluid.sum() * scene.g * height)
        else:
            ke = steps["kinetic"]
            ke0 = 0.5 * mass * float(np.sum(scene.velocity[fluid] ** 2))
            row["kinetic_retention"] = float(ke[-1] / ke0)
            row["loss"] = -math.log(max(row["kinetic_retention"], 1e-300)) / t_end
            a, b = ellipse_axes(t_end)
            p = run.frames["position"][-1][fluid]
            outside = (p[:, 0] / (a + dx)) ** 2 + (p[:, 1] / (b + dx)) ** 2 > 1.0
            row["scattered"] = float(np.mean(outside))
            row["semi_axis_error"] = float(np.max(np.abs(p[:, 0])) / a - 1.0)
        return row


def plot(rows: list[dict], path: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    cases = [c for c in CASES if any(r["case"] == c for r in rows)]
    fig, axes = plt.subplots(1, len(cases), figsize=(4.6 * len(cases), 3.8), squeeze=False)
    for ax, case in zip(axes[0], cases):
        dx0 = CASES[case][0]
        for preset in sorted({r["preset"] for r in rows if r["case"] == case}):
            sel = sorted((r for r in rows if r["case"] == case and r["preset"] == preset and r["dx"] == dx0
                          and r.get("status") == "completed" and r.get("loss") is not None), key=lambda r: r["dt"])
            if sel:
                ax.plot([r["dt"] for r in sel], [r["loss"] for r in sel], "o-", label=preset)
        ax.set_xscale("log")
        if case == "elliptic-drop":
            ax.set_yscale("symlog", linthresh=1e-2)  # a negative loss is a gain
        elif case == "hydrostatic":
            ax.set_yscale("log")
        ax.set_xlabel("dt (s), dx = %g m" % dx0)
        ax.set_ylabel({"standing-wave": "amplitude decay rate (1/s)", "elliptic-drop": "-ln(Ek/Ek0)/t (1/s)",
                       "hydrostatic": "max Ek / (m g H)"}[case])
        ax.set_title(case)
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(fontsize=6)
    fig.tight_layout()
    fig.savefig(path, dpi=120)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--cases", default=",".join(CASES))
    ap.add_argument("--presets", default=",".join(PRESETS))
    ap.add_argument("--refinements", type=int, default=3, help="dt, dt/2, ... (default 3: down to dt/4)")
    ap.add_argument("--dx-refine", action="store_true", help="also dx/2 at dt/2 (fixed Courant number)")
    ap.add_argument("--out", default=OUT)
    ap.add_argument("--plot-only", action="store_true")
    args = ap.parse_args()
    data = {"runs": []}
    if os.path.exists(args.out):
        with open(args.out) as f:
            data = json.load(f)
    rows = data["runs"]
    if not args.plot_only:
        started()
        machine, _ = machine_info()
        data["machine"] = machine
        for case in args.cases.split(","):
            dx, dt0, t_end = CASES[case]
            plan = [(dx, dt0 / 2**k) for k in range(args.refinements)]
            if args.dx_refine:
                plan.append((dx / 2, dt0 / 2))
            for preset in args.presets.split(","):
                for dx_k, dt_k in plan:
                    row = run_case(case, preset, dx_k, dt_k, t_end)
                    row["date"] = datetime.date.today().isoformat()
                    row["stamp"] = row_stamp()
                    rows[:] = [r for r in rows if (r["case"], r["preset"], r["dx"], r["dt"]) !=
                               (case, preset, dx_k, dt_k)] + [row]
                    print(json.dumps({k: row.get(k) for k in ("case", "preset", "dx", "dt", "status", "loss",
                                                              "settling_over_l0", "scattered", "wall_s")}), flush=True)
                    write_result(args.out, {k: v for k, v in data.items() if k != "provenance"})
    plot(rows, os.path.splitext(args.out)[0] + ".png")


if __name__ == "__main__":
    main()
