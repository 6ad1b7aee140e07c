"""The weakly compressible step (`WC`) beside the default semi-implicit preset and `EC`:
the tank at rest and the dam break against Martin & Moyce (the standing wave is
`standing_wave.py --presets WC`, the drop `convergence.py --presets WC`).

* ``tank``: the ``hydrostatic`` scene (0.36 x 0.48 m) at dx 0.02 m to 10 s. Targets (issue
  46): max ``E_k <= 1e-4 m g H`` after 0.5 s (``m`` the whole water's mass) and the
  pressure within 1 % of ``rho g (H - y)`` below the top two rows (``pressure_error``: the
  largest relative error there at the end).
* ``dam-break``: the Koshizuka & Oka column (a = 0.146 m, scene defaults, dx 7.3 mm) to
  ``T = t sqrt(2 g / a) = 8``. ``front_error``: the largest relative difference of the
  surge front ``Z = z/a`` from Martin & Moyce's (1952, Phil. Trans. R. Soc. A 244, fig. 3,
  n^2 = 2, a = 2.25 in; as digitised in PySPH's examples/db_exp_data.py) at their times
  while ``Z < 3.9`` (before the far wall at 4a); target 10 %.
* ``speed``: one step of each preset on the standing wave (dx 0.02 and 0.01 m), timed in one
  process one after the other (300 fixed steps of a jitted rollout, after a warm-up call):
  ms per step, particle-steps per second, and the time a second of flow takes at each
  preset's own step; `WC` also at 2.1 l0. Target (issue 46): `WC` >= 3x the semi-implicit
  step per particle-step.

    python benchmarks/wc.py [--cases tank,dam-break,speed] [--presets WC,MPS-HS-HL-ECS-GC-DS,EC]

Rows are merged into benchmarks/results/wc.json (keyed by case and preset); wc.png shows
the tank's kinetic energy and the fronts against the experiment.
"""

from __future__ import annotations

import argparse
import math
import os
import tempfile
import time

import numpy as np

import jax

jax.config.update("jax_enable_x64", True)

from common import RESULTS, begin, cpu_counters, row_stamp, steal_fraction, write_result  # noqa: E402

OUT = os.path.join(RESULTS, "wc.json")
PRESETS = ("WC", "MPS-HS-HL-ECS-GC-DS", "EC")

# Martin & Moyce 1952, fig. 3 (n^2 = 2, a = 2.25 in): T = t sqrt(2 g / a), Z = z / a
MARTIN_MOYCE = np.array([
    (0.832, 1.217), (1.219, 1.474), (1.997, 2.292), (2.547, 2.995), (3.345, 4.134), (4.034, 4.944),
    (4.418, 5.881), (5.091, 6.980), (5.685, 7.945), (6.306, 8.966)])


def _simulate(scene, preset: str, t_end: float, output_every: float, path: str):
    import mpsjax

    config = mpsjax.Config(schemes=mpsjax.Schemes.parse(preset), t_end=t_end, output_every=output_every)
    start, counters = time.perf_counter(), cpu_counters()
    row = dict(preset=preset, particles=int(scene.n), stamp=row_stamp())
    try:
        run = mpsjax.simulate(scene, config, out=path, progress=False)
        row.update(status="completed", dt=run.config.dt, steps=run.stats["steps"],
                   particle_steps_per_second=run.stats["particle_steps_per_second"],
                   compile_s=run.stats["compile_time_s"])
    except mpsjax.SimulationError as err:  # the file keeps every frame up to the failure
        run = None
        row.update(status="failed", error=str(err), dt=config.for_scene(scene).dt)
    row.update(wall_s=time.perf_counter() - start, cpu_steal=steal_fraction(counters))
    return run, row


def tank(preset: str) -> tuple[dict, dict]:
    import mpsjax
    from mpsjax.operators import FLUID

    scene = mpsjax.scenes.build("hydrostatic", dx=0.02)
    with tempfile.TemporaryDirectory() as tmp:
        run, row = _simulate(scene, preset, 10.0, 0.5, os.path.join(tmp, "run.h5"))
        if run is None:
            return dict(row, case="tank"), {}
        depth = float(scene.info["depth"])
        fluid = scene.kind == FLUID
        mgh = float(fluid.sum() * scene.particle_mass * scene.g * depth)
        t, ek = run.steps["time"], run.steps["kinetic"]
        late = t >= 5.0
        y = np.asarray(run.state.position)[fluid, 1]
        p = np.asarray(run.state.pressure)[fluid]
        deep = y < depth - 2 * scene.l0
        expected = scene.rho * scene.g * (depth - y[deep])
        row.update(case="tank", m_g_H=mgh, max_ek_after_0p5_over_mgh=float(ek[t >= 0.5].max() / mgh),
                   growth_rate=float(np.polyfit(t[late], np.log(np.maximum(ek[late], 1e-300)), 1)[0]),
                   pressure_error=float(np.max(np.abs(p[deep] - expected) / expected)))
        every = max(1, len(t) // 400)
        return row, dict(time=t[::every].tolist(), ek_over_mgh=(ek[::every] / mgh).tolist())


def dam_break(preset: str) -> tuple[dict, dict]:
    import mpsjax
    from mpsjax import report

    scene = mpsjax.scenes.build("dam-break")
    a = float(scene.info["column_width"])
    t_end = round(8 / math.sqrt(2 * scene.g / a) + 0.01, 2)
    with tempfile.TemporaryDirectory() as tmp:
        path = os.path.join(tmp, "run.h5")
        run, row = _simulate(scene, preset, t_end, 0.01, path)
        m = report.report(path)  # a failed run's file still holds the front up to its failure
    T, Z = np.asarray(m["front_T"]), np.asarray(m["front_over_a"])
    before = MARTIN_MOYCE[(MARTIN_MOYCE[:, 1] < 3.9) & (MARTIN_MOYCE[:, 0] <= T[-1])]
    simulated = np.interp(before[:, 0], T, Z)
    row.update(case="dam-break", front_error=float(np.max(np.abs(simulated / before[:, 1] - 1))),
               front_speed_max=m["front_speed_max"], front_speed_bound=m["front_speed_bound"],
               energy_rise_max_over_available=m["energy_rise_max_over_available"])
    return row, dict(T=T.tolist(), Z=Z.tolist())


def speed(preset: str) -> list[dict]:
    import mpsjax

    rows = []
    for dx in (0.02, 0.01):
        scene = mpsjax.scenes.build("standing-wave", dx=dx)
        for fields in ([{}, {"re_wc": 2.1}] if preset == "WC" else [{}]):
            config = mpsjax.Config(schemes=mpsjax.Schemes.parse(preset), adaptive_dt=False, **fields)
            roll = mpsjax.Rollout.build(scene, config, 300, checkpoint=None)
            run = jax.jit(lambda p, roll=roll: roll(p).state.position)
            run(mpsjax.Params()).block_until_ready()
            start = time.perf_counter()
            run(mpsjax.Params()).block_until_ready()
            step = (time.perf_counter() - start) / 300
            rows.append(dict(case="speed", preset=preset + "".join(f" {k} {v}" for k, v in fields.items()), dx=dx,
                             particles=int(scene.n), dt=roll.dt, ms_per_step=1e3 * step,
                             particle_steps_per_second=scene.n / step, seconds_per_simulated_second=step / roll.dt,
                             stamp=row_stamp()))
    return rows


def plot(results: dict, path: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(10, 4))
    for key, s in results.get("series", {}).items():
        case, preset = key.split("|")
        if case == "tank":
            ax1.semilogy(s["time"], np.maximum(s["ek_over_mgh"], 1e-14), label=preset)
        else:
            ax2.plot(s["T"], s["Z"], label=preset)
    ax1.axhline(1e-4, color="k", lw=0.6)
    ax1.set(xlabel="t (s)", ylabel="E_k / (m g H)", title="tank at rest, dx 0.02 m")
    ax2.plot(MARTIN_MOYCE[:, 0], MARTIN_MOYCE[:, 1], "ko", label="Martin & Moyce 1952")
    ax2.set(xlabel="T = t sqrt(2g/a)", ylabel="Z = front / a", title="dam break, dx 7.3 mm", ylim=(0.8, 4.2),
            xlim=(0, 4))
    for ax in (ax1, ax2):
        ax.legend(fontsize=7)
        ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=110)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--cases", default="tank,dam-break,speed")
    ap.add_argument("--presets", default=",".join(PRESETS))
    ap.add_argument("--out", default=OUT)
    args = ap.parse_args()
    results = begin(args.out)
    rows = {(r["case"], r["preset"], r.get("dx")): r for r in results.get("rows", [])}
    series = results.get("series", {})
    for case in args.cases.split(","):
        for preset in args.presets.split(","):
            if case == "speed":
                for row in speed(preset):
                    rows[(case, row["preset"], row["dx"])] = row
            else:
                row, s = {"tank": tank, "dam-break": dam_break}[case](preset)
                rows[(case, preset, None)] = row
                if s:
                    series[f"{case}|{preset}"] = s
            print(rows, flush=True)
            results.update(rows=list(rows.values()), series=series)
            write_result(args.out, results)
    plot(results, args.out.replace(".json", ".png"))


if __name__ == "__main__":
    main()
