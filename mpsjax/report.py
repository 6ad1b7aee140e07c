"""Metrics of a finished run against its theory (``mpsjax report``)."""

from __future__ import annotations

import functools
import math
from typing import Any

import numpy as np

from . import io
from .operators import FLUID


def _common(data: dict[str, Any]) -> dict[str, Any]:
    attrs = data["attrs"]
    solver = {k: data[f"solver/{k}"] for k in ("dt", "cg_iterations", "cg_residual", "rebuilds")}
    steps = len(solver["dt"])
    n = data["frames/kind"].shape[0]
    out = {
        "scene": str(attrs["scene"]),
        "schemes": attrs["config"]["schemes"]["label"],
        "status": str(attrs["status"]),
        "particles": int(n),
        "fluid_particles": int(np.sum(data["frames/kind"] == FLUID)),
        "l0": float(attrs["l0"]),
        "t_end": float(data["frames/time"][-1]),
        "steps": steps,
        "dt_min": float(solver["dt"].min()) if steps else None,
        "dt_max": float(solver["dt"].max()) if steps else None,
        "cg_iterations_mean": float(solver["cg_iterations"].mean()) if steps else None,
        "cg_iterations_max": int(solver["cg_iterations"].max()) if steps else None,
        "cg_residual_max": float(solver["cg_residual"].max()) if steps else None,
        "neighbour_rebuilds": int(solver["rebuilds"].sum()) if steps else 0,
    }
    return out


def hydrostatic(data: dict[str, Any]) -> dict[str, Any]:
    """Pressure profile against ``rho g (H - y)`` in both conventions of docs/benchmarks.md section 4.2.

    The profile is averaged over the second half of the frames, per horizontal layer of
    thickness l0 (fluid particles, by current height); errors are relative to rho g H.

    * ``pressure_profile_error_{l2,linf}``: H = the initial top-row centre, where MPS
      imposes p = 0; every layer.
    * ``pressure_profile_error_continuum_{l2,linf}``: H_c = H + l0/2, the fill depth (N
      layers of l0), so that ``rho g (H_c - y)`` is the weight of the water above ``y``;
      over the solved layers, i.e. without the top one, whose surface particles carry the
      imposed p = 0 rather than a solution. The solved pressure follows this convention:
      its bulk sits ~0.45 rho g l0 above ``rho g (H - y)`` (hydrostatic tank, dx 0.02 m).
    """
    attrs = data["attrs"]
    rho, g, l0 = float(attrs["rho"]), float(attrs["g"]), float(attrs["l0"])
    H = float(attrs["scene_info"]["surface_height"])
    fluid = data["frames/kind"] == FLUID
    times = data["frames/time"]
    late = times >= 0.5 * times[-1]
    y = data["frames/position"][late][:, fluid, 1].ravel()
    p = data["frames/pressure"][late][:, fluid].ravel()
    edges = np.arange(0.0, H + l0, l0)
    which = np.digitize(y, edges) - 1
    centres, mean_p = [], []
    for b in range(len(edges) - 1):
        sel = which == b
        if sel.sum() > 0:
            centres.append(float(y[sel].mean()))
            mean_p.append(float(p[sel].mean()))
    centres, mean_p = np.asarray(centres), np.asarray(mean_p)
    scale = rho * g * H
    err = (mean_p - rho * g * (H - centres)) / scale
    solved = centres < H - 0.5 * l0
    err_continuum = (mean_p - rho * g * (H + 0.5 * l0 - centres))[solved] / scale
    out = _common(data)
    ek = data["energy/kinetic"]
    mass = rho * l0**2 * fluid.sum()
    et = data["energy/time"]
    bottom = [k for k in data if k.startswith("probes/pressure_") and abs(float(k.split("_y")[1]) - 0.5 * l0) < 1e-9]
    if bottom:
        pb = data[bottom[0]][data["probes/time"] >= 0.5 * times[-1]]
        out["bottom_pressure_mean_over_rho_g_H"] = float(pb.mean() / scale)
        out["bottom_pressure_std_over_rho_g_H"] = float(pb.std() / scale)
    out.update({
        "surface_reference": "H = centre of the initial top particle row (Dirichlet p = 0 there); "
                             "continuum: H_c = H + l0/2 (fill depth), solved layers only",
        "pressure_profile_error_l2": float(np.sqrt(np.mean(err**2))),
        "pressure_profile_error_linf": float(np.max(np.abs(err))),
        "pressure_profile_error_continuum_l2": float(np.sqrt(np.mean(err_continuum**2))),
        "pressure_profile_error_continuum_linf": float(np.max(np.abs(err_continuum))),
        "kinetic_energy_per_mass_max_late": float(ek[et >= 0.5 * times[-1]].max() / mass),
        "kinetic_energy_per_mass_limit": 1e-4 * g * H,
        "profile_y": centres.tolist(), "profile_p": mean_p.tolist(),
    })
    return out


def _connected_extent(values: np.ndarray, l0: float) -> float:
    """Largest value reached from the smallest without a gap wider than 2 l0, plus l0/2."""
    v = np.sort(values)
    if v.size == 0:
        return 0.0
    gaps = np.nonzero(np.diff(v) > 2 * l0)[0]
    return float(v[gaps[0]] if gaps.size else v[-1]) + 0.5 * l0


def front_position(position: np.ndarray, fluid: np.ndarray, l0: float) -> float:
    """Surge front: the largest x of fluid on the floor (y < 1.5 l0) still connected to
    the body (no gap wider than 2 l0 along the floor from x = 0)."""
    return _connected_extent(position[fluid & (position[:, 1] < 1.5 * l0), 0], l0)


def column_height(position: np.ndarray, fluid: np.ndarray, l0: float) -> float:
    """Residual column height at the left wall: top of the fluid with x < 1.5 l0, connected."""
    return _connected_extent(position[fluid & (position[:, 0] < 1.5 * l0), 1], l0)


def dam_break(data: dict[str, Any]) -> dict[str, Any]:
    """Front and column histories (scaled: Z/a vs T = t sqrt(2g/a)) and energy."""
    attrs = data["attrs"]
    info = attrs["scene_info"]
    a, g, l0, rho = float(info["column_width"]), float(attrs["g"]), float(attrs["l0"]), float(attrs["rho"])
    H0 = float(info["column_height"])
    fluid = data["frames/kind"] == FLUID
    times = data["frames/time"]
    front = np.array([front_position(P, fluid, l0) for P in data["frames/position"]])
    column = np.array([column_height(P, fluid, l0) for P in data["frames/position"]])
    em = data["energy/kinetic"] + data["energy/potential"]
    width = float(info["tank_width"])
    n_fluid = fluid.sum()
    final_depth = n_fluid * l0**2 / width
    ep_inf = rho * g * width * final_depth**2 / 2
    available = data["energy/potential"][0] - ep_inf if len(em) else np.nan
    out = _common(data)
    T = times * math.sqrt(2 * g / a)
    speed = np.diff(front) / np.maximum(np.diff(times), 1e-12)
    before_impact = front[1:] < width - 2 * l0
    out.update({
        "front_T": T.tolist(), "front_over_a": (front / a).tolist(), "column_over_a": (column / a).tolist(),
        "front_speed_max": float(speed[before_impact].max()) if before_impact.any() else None,
        "front_speed_bound": 2 * math.sqrt(g * H0),
        "energy_available": float(available),
        "energy_change_over_available": float((em[-1] - em[0]) / available) if len(em) else None,
        "energy_rise_max_over_available": float((em.max() - em[0]) / available) if len(em) else None,
    })
    return out


REPORTS = {"hydrostatic": hydrostatic, "dam-break": dam_break}


def budget_series(data: dict[str, Any]) -> tuple[np.ndarray, dict[str, np.ndarray], np.ndarray]:
    """``(time, {mechanism: cumulative energy added (J/m)}, measured E(t) - E(0))``."""
    group = data["budget/time"]
    attrs = data["budget_attrs"]
    names = attrs["mechanisms"]
    e0 = attrs["initial_kinetic"] + attrs["initial_potential"]
    measured = np.interp(group, data["energy/time"], data["energy/kinetic"] + data["energy/potential"]) - e0
    return group, {n: data[f"budget/{n}"] for n in names}, measured


def budget(data: dict[str, Any]) -> dict[str, Any]:
    """The energy budget at the end of the run: energy added by each mechanism (J/m),
    the measured change of ``E_k + E_p`` and the closure error (their difference)."""
    t, series, measured = budget_series(data)
    if not len(t):
        return {}
    end = {name: float(v[-1]) for name, v in series.items()}
    total = sum(end.values())
    return {"time": float(t[-1]), "mechanisms": end, "sum": total, "measured": float(measured[-1]),
            "closure_error": total - float(measured[-1])}


def report(path: str, until: float | None = None) -> dict[str, Any]:
    """The scene's metrics of the run in ``path``; with ``until``, of the run cut at that
    time (:func:`mpsjax.io.until`), e.g. the energy retention at 10 s of a 25 s run."""
    data = io.read(path)
    return from_data(data if until is None else io.until(data, until))


def from_data(data: dict[str, Any]) -> dict[str, Any]:
    """:func:`report` of a run already read (:func:`mpsjax.io.read`, cut or not): several
    cuts of one file then cost one read."""
    scene = str(data["attrs"]["scene"])
    metrics = REPORTS.get(scene, _common)(data)
    if "budget/time" in data:
        metrics["budget"] = budget(data)
    return metrics


def summary_lines(metrics: dict[str, Any]) -> list[str]:
    """A one-screen summary (lists are left to ``--json``), then the energy budget table."""
    lines = []
    for k, v in metrics.items():
        if isinstance(v, (list, dict)):
            continue
        if isinstance(v, float):
            v = f"{v:.4g}"
        lines.append(f"  {k:38s} {v}")
    b = metrics.get("budget")
    if b:
        lines.append(f"  energy budget to t = {b['time']:.4g} s (J/m added; + gains, - losses)")
        for name, value in b["mechanisms"].items():
            lines.append(f"    {name:36s} {value:+.6g}")
        lines.append(f"    {'sum of mechanisms':36s} {b['sum']:+.6g}")
        lines.append(f"    {'measured change of E_k + E_p':36s} {b['measured']:+.6g}")
        lines.append(f"    {'closure error':36s} {b['closure_error']:+.3g}")
    return lines


@functools.cache
def _surface_heights():
    """The in-run gauge vmapped over gauge positions, jitted once per process: called per
    frame, the eager version dispatched every op (6.8 s for the 41 frames of a dx = 0.04 m
    run, most of ``report`` on it)."""
    import jax

    from .diagnostics import surface_height

    return jax.jit(jax.vmap(surface_height, in_axes=(None, None, None, 0, None, 0)))


def surface_profile(position: np.ndarray, fluid: np.ndarray, l0: float, xs: np.ndarray,
                    y_grid: np.ndarray, normalisation: np.ndarray) -> np.ndarray:
    """:func:`mpsjax.diagnostics.surface_height` (the in-run gauge) at many positions ``xs``."""
    return np.asarray(_surface_heights()(position, fluid, l0, xs, y_grid, normalisation))


def fit_standing_wave(time: np.ndarray, elevation: np.ndarray, theory) -> dict[str, float]:
    """Where the error of a gauge record against the theory comes from.

    Least-squares fit of ``eta(t) ~ A exp(-lambda t) eta_th(s t) + b`` (``theory`` a
    function of t): ``A`` the initial amplitude ratio, ``lambda`` the amplitude decay rate
    (1/s; the wave energy then decays as ``exp(-2 lambda t)``), ``s`` the frequency ratio
    omega_sim / omega_th, ``b`` a level offset (m). ``rms_residual`` is the RMS of what
    the fit leaves, in the units of ``elevation``: the error no damping, phase or level
    correction removes (the shape of the wave, the noise).
    """
    from scipy.optimize import least_squares

    def residual(p):
        amplitude, decay, scale, offset = p
        return elevation - (amplitude * np.exp(-decay * time) * theory(scale * time) + offset)

    fit = least_squares(residual, np.array([1.0, 0.0, 1.0, 0.0]))
    amplitude, decay, scale, offset = (float(v) for v in fit.x)
    return {"amplitude": amplitude, "decay_rate": decay, "frequency_ratio": scale, "offset": offset,
            "rms_residual": float(np.sqrt(np.mean(fit.fun**2)))}


def standing_wave(data: dict[str, Any]) -> dict[str, Any]:
    """Centre elevation and wave energy against the second-order theory.

    * ``rms_error_3T``: RMS of (eta_centre - eta_theory) over the first 3 periods, over a.
    * ``energy_retention``: E_w/E_w(0) averaged over the last period, with
      E_w = E_k + E_p - E_p,still (E_p,still of the same particles stacked flat).
    * ``energy_retention_profile``: the same with the settling-proof
      E_w = E_k + (rho g / 2) int (eta - mean eta)^2 dx, eta from the surface profile
      of the frames (docs/benchmarks.md section 1.5).
    * ``fit_3T_*``, ``rms_error_3T_fitted``: the split of ``rms_error_3T`` by
      :func:`fit_standing_wave` (initial amplitude ratio, amplitude decay rate in 1/s,
      frequency ratio, level offset over a; what the fit leaves, over a).
    * ``amplitude_ratio``: mean crest height at the centre over the last 2 periods over
      the theory's over the same windows.
    * ``settling``: change of the mean surface level (profile) from t = 0 to the end, m.

    A run with ``amplitude = 0`` (flat surface) gets the common metrics only.
    """
    from .theory import StandingWave

    attrs = data["attrs"]
    info = attrs["scene_info"]
    rho, g, l0 = float(attrs["rho"]), float(attrs["g"]), float(attrs["l0"])
    L, d, a, m = float(info["length"]), float(info["depth"]), float(info["amplitude"]), int(info["mode"])
    if a == 0:  # a flat surface (the settling baseline): nothing to compare with a wave
        return _common(data)
    wave = StandingWave(length=L, depth=d, amplitude=a, mode=m, g=g)
    T = wave.period
    t = data["probes/time"]
    centre = data[f"probes/elevation_x{0.5 * L:.3f}"]
    theory = wave.elevation(0.5 * L, t)
    early = t <= 3 * T
    out = _common(data)
    t_end = float(t[-1]) if len(t) else 0.0
    out["periods"] = t_end / T
    out["rms_error_3T"] = float(np.sqrt(np.mean((centre[early] - theory[early]) ** 2)) / a) if early.any() else None
    fitted = early & np.isfinite(centre)  # a run that failed may have recorded a NaN
    if fitted.sum() > 8:
        fit = fit_standing_wave(t[fitted], centre[fitted], lambda s: wave.elevation(0.5 * L, s))
        out["fit_3T_amplitude"] = fit["amplitude"]
        out["fit_3T_decay_rate"] = fit["decay_rate"]
        out["fit_3T_frequency_ratio"] = fit["frequency_ratio"]
        out["fit_3T_offset_over_a"] = fit["offset"] / a
        out["rms_error_3T_fitted"] = fit["rms_residual"] / a
    ew0 = wave.wave_energy(rho)
    ek, ep = data["energy/kinetic"], data["energy/potential"]
    fluid = data["frames/kind"] == FLUID
    ep0 = float(np.sum(rho * l0**2 * g * data["frames/position"][0][fluid, 1]))
    ew_initial = ep0 - float(info["potential_still"])
    ew = ek + ep - float(info["potential_still"])
    last = data["energy/time"] >= t_end - T
    out["wave_energy_theory"] = ew0
    out["wave_energy_initial"] = ew_initial
    out["energy_retention"] = float(ew[last].mean() / ew_initial) if last.any() else None
    # settling-proof energy from the frames' surface profile
    from .scene import column_spacing, gauge_normalisation, tank_lattice

    xs = (np.arange(int(round(L / l0))) + 0.5) * l0  # the profile's sample points (the square lattice's columns)
    lat = tank_lattice(attrs["scene_options"].get("lattice", "square"), L, l0)
    columns = np.unique(np.round(data["frames/position"][0][fluid, 0] / l0, 6)) * l0
    norm = gauge_normalisation(columns, xs, l0, column_spacing(lat, l0))
    y_grid = np.arange(d - 2 * a - 4 * l0, d + 2 * a + 4 * l0, 0.5 * l0)
    ft = data["frames/time"]
    profiles = np.array([surface_profile(P, fluid, l0, xs, y_grid, norm) for P in data["frames/position"]])
    mean_level = profiles.mean(axis=1)
    ep_wave = 0.5 * rho * g * np.sum((profiles - mean_level[:, None]) ** 2, axis=1) * l0
    ek_frames = np.interp(ft, data["energy/time"], ek, left=0.0)
    ew_profile = ek_frames + ep_wave
    last_f = ft >= t_end - T
    out["energy_retention_profile"] = float(ew_profile[last_f].mean() / ew_profile[0]) if last_f.any() else None
    out["settling"] = float(mean_level[-1] - mean_level[0])
    out["settling_over_l0"] = out["settling"] / l0
    # crests over the last two periods
    crests, crests_th = [], []
    for k in range(2):
        lo, hi = t_end - (k + 1) * T, t_end - k * T
        win = (t >= lo) & (t < hi)
        if win.sum() > 2 and lo >= 0:
            crests.append(centre[win].max())
            crests_th.append(theory[win].max())
    out["amplitude_ratio"] = float(np.mean(crests) / np.mean(crests_th)) if crests else None
    out["time"] = t[:: max(1, len(t) // 2000)].tolist()
    out["elevation_centre"] = centre[:: max(1, len(t) // 2000)].tolist()
    out["elevation_theory"] = theory[:: max(1, len(t) // 2000)].tolist()
    out["frame_time"] = ft.tolist()
    out["wave_energy_ratio"] = (ew_profile / ew_profile[0]).tolist()
    out["wave_energy_ratio_still"] = (np.interp(ft, data["energy/time"], ew, left=ew_initial) / ew_initial).tolist()
    return out


REPORTS["standing-wave"] = standing_wave


def solitary_wave(data: dict[str, Any]) -> dict[str, Any]:
    """Crest height and arrival per gauge against the solitary-wave theory.

    * gauges that the theoretical wave has not passed by the end of the record (crest at
      ``T_p/2 + x/c``, plus ``3/kappa`` of its tail) are left out, as are records still
      rising at the end: their maximum would be still-water noise or a half-arrived front;
    * ``a_over_h``: the gauge's largest height above the still depth, over h;
    * ``still_level``: the gauge's mean height over the 0.2 s before the theoretical front
      (1 % of H) arrives, and ``a_over_h_above_still`` the crest above that level, over h:
      a lattice that expands or settles before the wave arrives shifts ``a_over_h`` by the
      same amount at every gauge, which the second measure removes;
    * ``crest_time``: the centroid in time of the top half of the peak;
    * ``celerity``: least-squares slope of gauge position against crest time (needs 2
      gauges), with ``celerity_theory = sqrt(g (h + H))`` for the target H and for the
      measured first-gauge H (``celerity_theory_measured``);
    * ``decay_vs_keulegan``: a/h at the 9 m gauge over Keulegan's laminar prediction
      from the 1 m value (2-D, bed only; docs/benchmarks.md section 2.4), when both gauges exist;
    * ``crest_growth``: the largest a/h of the later gauges over the first gauge's. A
      solitary wave over a flat bed only decays (Keulegan), so a value above 1 by more
      than the gauge noise (about +-0.02 in a/h measured at dx 0.01 m, i.e. ~1.07 on a
      0.3 wave) says the gauge maxima are spikes of a noisy surface, not the crest, and
      ``decay_vs_keulegan`` then measures the noise.
    """
    from .theory import GoringPaddle, keulegan_ratio

    attrs = data["attrs"]
    info = attrs["scene_info"]
    g, h, H = float(attrs["g"]), float(info["depth"]), float(info["height"])
    paddle = GoringPaddle(height=H, depth=h, g=g)
    nu = float(attrs["params"]["viscosity"])
    t = data["probes/time"]
    out = _common(data)
    out["height_ratio_target"] = H / h
    gauges, a_over_h, crest_time, still_level = [], [], [], []
    for x in info["gauges"]:
        key = f"probes/height_x{x:.3f}"
        if key not in data or not len(t):
            continue
        if t[-1] < paddle.passed_time(x) - 0.01:  # (10 ms: the scene's default t_end is this time rounded)
            continue
        eta = data[key] - h
        k = int(np.argmax(eta))
        if k == len(t) - 1:  # still rising at the end: the crest has not arrived
            continue
        # crest time: centroid of the contiguous top half of the peak (a sech^2 crest is
        # symmetric; robust to the step-to-step noise of the highest sample)
        top = eta > 0.5 * eta[k]
        lo_k, hi_k = k, k
        while lo_k > 0 and top[lo_k - 1]:
            lo_k -= 1
        while hi_k < len(t) - 1 and top[hi_k + 1]:
            hi_k += 1
        window = slice(lo_k, hi_k + 1)
        tk = float(np.sum(t[window] * eta[window]) / np.sum(eta[window]))
        before = (t > paddle.front_time(x) - 0.2) & (t <= paddle.front_time(x))
        gauges.append(float(x))
        a_over_h.append(float(eta[k] / h))
        crest_time.append(float(tk))
        still_level.append(float(np.mean(data[key][before])) if before.any() else h)
    out["gauges"] = gauges
    out["a_over_h"] = a_over_h
    out["still_level"] = still_level
    out["a_over_h_above_still"] = [a - (s - h) / h for a, s in zip(a_over_h, still_level)]
    out["crest_time"] = crest_time
    out["celerity"] = float(np.polyfit(crest_time, gauges, 1)[0]) if len(gauges) >= 2 else None
    out["celerity_theory"] = math.sqrt(g * (h + H))
    out["celerity_theory_measured"] = math.sqrt(g * h * (1 + a_over_h[0])) if a_over_h else None
    out["crest_growth"] = max(a_over_h[1:]) / a_over_h[0] if len(a_over_h) >= 2 else None
    if 1.0 in gauges and 9.0 in gauges:
        a1, a9 = a_over_h[gauges.index(1.0)], a_over_h[gauges.index(9.0)]
        predicted = a1 * float(keulegan_ratio(a1, 8.0, h, nu=nu, g=g))
        out["a_over_h_keulegan_9m"] = predicted
        out["decay_vs_keulegan"] = a9 / predicted
        b1, b9 = (out["a_over_h_above_still"][gauges.index(x)] for x in (1.0, 9.0))
        out["decay_vs_keulegan_above_still"] = b9 / (b1 * float(keulegan_ratio(b1, 8.0, h, nu=nu, g=g)))
    return out


REPORTS["solitary-wave"] = solitary_wave
