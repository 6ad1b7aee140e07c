"""Figures of a run (``mpsjax plot``): particles by pressure, energy, scene metrics."""

from __future__ import annotations

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from . import io, report  # noqa: E402
from .operators import DUMMY  # noqa: E402


def plot(path: str, out: str) -> str:
    data = io.read(path)
    scene = str(data["attrs"]["scene"])
    kind = data["frames/kind"]
    has_budget = "budget/time" in data
    fig, axes = plt.subplots(1, 4 if has_budget else 3, figsize=(21 if has_budget else 16, 5))
    ax = axes[0]
    P, p = data["frames/position"][-1], data["frames/pressure"][-1]
    show = kind != DUMMY
    sc = ax.scatter(P[show, 0], P[show, 1], c=p[show], s=4, cmap="viridis")
    ax.scatter(P[kind == DUMMY, 0], P[kind == DUMMY, 1], c="0.7", s=2)
    fig.colorbar(sc, ax=ax, label="pressure (Pa)")
    ax.set_aspect("equal")
    ax.set_title(f"{scene}, t = {data['frames/time'][-1]:.3f} s")
    ax = axes[1]
    t, ek, ep = data["energy/time"], data["energy/kinetic"], data["energy/potential"]
    ax.plot(t, ek, label="E_k")
    ax.plot(t, ep - ep[0], label="E_p - E_p(0)")
    ax.plot(t, ek + ep - ep[0] - ek[0], label="E_m - E_m(0)")
    ax.set_xlabel("t (s)")
    ax.set_ylabel("J/m")
    ax.legend()
    ax.set_title("energy (fluid)")
    ax = axes[2]
    if scene == "hydrostatic":
        m = report.hydrostatic(data)
        y, pm = np.asarray(m["profile_y"]), np.asarray(m["profile_p"])
        H = float(data["attrs"]["scene_info"]["surface_height"])
        rho, g = float(data["attrs"]["rho"]), float(data["attrs"]["g"])
        ax.plot(pm, y, "o", ms=3, label="MPS (time-averaged)")
        ax.plot(rho * g * (H - y), y, "k-", label="rho g (H - y)")
        ax.set_xlabel("p (Pa)")
        ax.set_ylabel("y (m)")
    elif scene == "dam-break":
        m = report.dam_break(data)
        ax.plot(m["front_T"], m["front_over_a"], label="front x/a")
        ax.plot(m["front_T"], m["column_over_a"], label="column height/a")
        ax.set_xlabel("T = t sqrt(2g/a)")
    elif scene == "standing-wave":
        m = report.standing_wave(data)
        ax.plot(m["time"], m["elevation_centre"], label="MPS, centre")
        ax.plot(m["time"], m["elevation_theory"], "k--", lw=0.8, label="2nd-order theory")
        ax.set_xlabel("t (s)")
        ax.set_ylabel("elevation (m)")
        axes[1].cla()
        axes[1].plot(m["frame_time"], m["wave_energy_ratio"], label="E_w/E_w(0), profile form")
        axes[1].plot(m["frame_time"], m["wave_energy_ratio_still"], label="E_w/E_w(0), E_p,still form")
        axes[1].axhline(1.0, color="k", lw=0.5)
        axes[1].set_xlabel("t (s)")
        axes[1].legend()
        axes[1].set_title("wave energy")
    elif scene == "solitary-wave":
        info = data["attrs"]["scene_info"]
        h = float(info["depth"])
        for x in info["gauges"]:
            key = f"probes/height_x{x:.3f}"
            if key in data:
                ax.plot(data["probes/time"], (data[key] - h) / h, lw=0.8, label=f"x = {x:g} m")
        ax.axhline(float(info["height_ratio"]), color="k", ls="--", lw=0.6, label="target H/h")
        ax.set_xlabel("t (s)")
        ax.set_ylabel("eta / h")
    else:
        ax.plot(data["solver/time"], data["solver/cg_iterations"], label="CG iterations")
        ax.set_xlabel("t (s)")
    ax.legend()
    if has_budget:
        stacked_budget(axes[3], data)
    fig.tight_layout()
    fig.savefig(out, dpi=110)
    plt.close(fig)
    return out


def stacked_budget(ax, data) -> None:
    """Cumulative energy added by each mechanism, gains stacked up and losses down, with
    the measured change of ``E_k + E_p`` (which their sum must equal)."""
    t, series, measured = report.budget_series(data)
    up = np.zeros_like(t)
    down = np.zeros_like(t)
    colours = plt.get_cmap("tab10")
    for i, (name, v) in enumerate(series.items()):
        pos, neg = np.maximum(v, 0.0), np.minimum(v, 0.0)
        ax.fill_between(t, up, up + pos, color=colours(i), alpha=0.7, lw=0, label=name)
        ax.fill_between(t, down, down + neg, color=colours(i), alpha=0.7, lw=0)
        up, down = up + pos, down + neg
    ax.plot(t, measured, "k-", lw=1.2, label="measured E - E(0)")
    ax.axhline(0.0, color="k", lw=0.5)
    ax.set_xlabel("t (s)")
    ax.set_ylabel("energy added (J/m)")
    ax.set_title("energy budget by mechanism")
    ax.legend(fontsize=8)
