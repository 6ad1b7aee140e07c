"""Write the results tables of docs/ from benchmarks/results/*.json.

Each table sits between ``<!-- table:NAME -->`` and ``<!-- /table:NAME -->`` in a docs
page and is rewritten from the JSON, so that the numbers in the docs are the numbers of
the committed results:

    python benchmarks/tables.py           # rewrite the blocks
    python benchmarks/tables.py --check   # exit 1 if a block differs (tests/test_tables.py)
    python benchmarks/tables.py --stale   # every result file: fresh, stale or unstamped

**Staleness**, a simple rule: a result is stale when a commit after the one it records
(``provenance.commit``, or the ``commit`` of its rows) changed a file under ``mpsjax/``,
except the commits of :data:`EQUIVALENT` (shown to leave every result as it was); a result
that records no commit is *unstamped* (it cannot be checked). A generated table whose file
is stale or unstamped says so under it, so the ``--check`` test fails when a table cites a
stale file without saying so (rerun this script after a change to ``mpsjax/``).
"""

from __future__ import annotations

import argparse
import json
import os
import re
import sys

import subprocess

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)
RESULTS = os.path.join(HERE, "results")


EQUIVALENT = {
    # the step split into scheme modules, State/StepInfo moved, simulate split: the 34 recorded
    # runs and the gradient equal to the last bit (tests/test_step_reference.py)
    "0280474": "step as a composition, part 1 (bit for bit)",
    "b036ad7": "step as a composition, part 2 (bit for bit)",
    "f882b17": "simulate split (bit for bit)",
    # Config() and `mpsjax run` defaults and the CLI's input checks: a run whose Config names its
    # schemes and dt (every benchmark script does; profile.py's one call was pinned to MPS) is unchanged
    "36f6a16": "one default (only what an unnamed schemes / dt means)",
    "c2472c0": "step.py's module docstring only",
    "04cd7a7": "the ensemble's unset dt resolved by its own config (the same step); a docstring",
    "b0b1ccb": "schemes/hl.py's docstring only",
    "f7d4981": "the packed-pair sizing moved to mpsjax/slots.py (the step record holds)",
    # the WC step added beside the semi-implicit one (which the step record holds bit for bit);
    # a WC result made before it is dirty-stamped on 9b7d89f
    "2e8ab7d": "adds the weakly compressible step (the semi-implicit runs bit for bit)",
    "02f53a0": "schemes/wc.py's hydrostatic start: a variable renamed (same values)",
    "456f151": "dtype and mass moved to a shared mixin (the step record holds bit for bit)",
    "4f03bdb": "a docstring (Config.re_wc)",
}


def _commits(data) -> set[str]:
    """Every ``commit`` recorded anywhere in a result (its provenance, its rows' stamps)."""
    found = set()
    if isinstance(data, dict):
        for key, value in data.items():
            if key == "commit" and isinstance(value, str) and re.fullmatch(r"[0-9a-f]{7,40}", value):
                found.add(value)
            else:
                found |= _commits(value)
    elif isinstance(data, list):
        for value in data:
            found |= _commits(value)
    return found


STALENESS_MARK = "<!-- staleness -->"
"""Ends a table's staleness note; ``--check`` without the git history leaves those lines out."""


def history_available() -> bool:
    """Whether this checkout has the git history the staleness rule needs (not shallow)."""
    out = subprocess.run(["git", "rev-parse", "--is-shallow-repository"], cwd=ROOT, capture_output=True, text=True)
    return out.returncode == 0 and out.stdout.strip() == "false"


def _without_staleness(text: str) -> str:
    return "\n".join(line for line in text.splitlines() if not line.endswith(STALENESS_MARK))


def _row_commits(data: dict) -> tuple[set[str], int, int]:
    """The commits a result's rows were made with, and how many of its rows record none.

    A row's commit is its own (a ``stamp``, ``provenance`` or ``commit`` in it), else the
    file's provenance, unless the row's ``date`` is before the provenance's (an older row kept
    by a later writer). A file without a list of rows is one row: its provenance."""
    if isinstance(data, list):  # a bare list of rows (ab_step.json)
        data = {"runs": data}
    top = (data.get("provenance") or {}).get("commit")
    top_date = (data.get("provenance") or {}).get("date", "")[:10]
    rows = next((data[k] for k in ("runs", "rows", "tank") if isinstance(data.get(k), list)), None)
    if rows is None:
        commits = _commits(data)
        return commits, 0 if commits else 1, 1
    commits, missing = set(), 0
    for row in rows:
        own = _commits(row) if isinstance(row, dict) else set()
        if not own and top and (not isinstance(row, dict) or str(row.get("date", top_date))[:10] >= top_date):
            own = {top}
        commits |= own
        missing += not own
    return commits, missing, len(rows)


def staleness(name: str) -> str:
    """'' for a fresh result file, else why it is not: stale (commits since changed
    ``mpsjax/``), unstamped (no commit recorded) or partly so."""
    with open(os.path.join(RESULTS, name)) as f:
        commits, missing, total = _row_commits(json.load(f))
    if not commits:
        return "unstamped (no commit recorded: cannot be checked against the code)"
    since = set()
    for commit in commits:
        out = subprocess.run(["git", "rev-list", f"{commit}..HEAD", "--", "mpsjax/"], cwd=ROOT,
                             capture_output=True, text=True)
        if out.returncode != 0:
            return f"unknown (commit {commit[:8]} is not in this checkout's history)"
        since |= {c for c in out.stdout.split() if not any(c.startswith(e) for e in EQUIVALENT)}
    why = [f"stale: {len(since)} commit(s) since changed mpsjax/"] if since else []
    if missing:
        why.append(f"{missing} of {total} rows unstamped")
    return "; ".join(why)


def _number(v, fmt: str = "{:.3g}") -> str:
    if v is None:
        return "-"
    return fmt.format(v)


def convergence(case: str) -> str:
    """One row per preset: the loss at its dt, dt/2, dt/4 (fixed dx) and at dx/2 (dt/2); each
    preset's own dt (`WC` takes its acoustic limit)."""
    with open(os.path.join(RESULTS, "convergence.json")) as f:
        data = json.load(f)
    rows = [r for r in data["runs"] if r["case"] == case]
    if not rows:
        return "(no runs)"
    dx0 = max(r["dx"] for r in rows)
    levels = max(len({r["dt"] for r in rows if r["dx"] == dx0 and r["preset"] == p}) for p in {r["preset"] for r in rows})
    extra = {"standing-wave": ("settling_over_l0", "settling / l0"), "elliptic-drop": ("scattered", "scattered")}.get(case)
    head = ["preset", "dt (s)"] + ["dt" if k == 0 else f"dt/{2**k}" for k in range(levels)] + ["dx/2, dt/2"]
    if extra:
        head.append(f"{extra[1]} at the smallest dt")
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]

    def cell(r):
        if r is None:
            return "-"
        return _number(r.get("loss")) if r.get("status") == "completed" else "failed"

    for preset in dict.fromkeys(r["preset"] for r in rows):
        mine = [r for r in rows if r["preset"] == preset]
        coarse = sorted((r for r in mine if r["dx"] == dx0), key=lambda r: -r["dt"])
        fine = [r for r in mine if r["dx"] < dx0]
        cells = [_number(coarse[0]["dt"], "{:.3g}") if coarse else "-"]
        cells += [cell(coarse[k] if k < len(coarse) else None) for k in range(levels)]
        cells.append(cell(fine[0] if fine else None))
        if extra:
            cells.append(_number(coarse[-1].get(extra[0])) if coarse else "-")
        lines.append(f"| {preset} | " + " | ".join(cells) + " |")
    machine = data.get("machine", {})
    dates = sorted({r.get("date", "") for r in rows})
    lines.append("")
    lines.append(f"({machine.get('cpu', 'CPU unknown')}, {', '.join(d for d in dates if d)}; "
                 f"`python benchmarks/convergence.py --cases {case}`)")
    return "\n".join(lines)


def _failure(status: str) -> str:
    """'failed: CFL violation: ... at step 1135, t = 2.03012 s: ...' -> 'failed: CFL violation at 2.03 s'."""
    reason = status.split(":")[1].strip() if ":" in status else status
    at = re.search(r"t = ([0-9.eE+-]+) s", status)
    return f"failed: {reason}" + (f" at {float(at.group(1)):.2f} s" if at else "")


def solver_settings(dx: float) -> str:
    """One row per (preset, dt, cg_tol, dtype) of the standing wave at ``dx``."""
    with open(os.path.join(RESULTS, "solver_settings.json")) as f:
        data = json.load(f)
    rows = sorted((r for r in data["runs"] if abs(r["dx"] - dx) < 1e-12),
                  key=lambda r: (r["preset"], r["t_end"], r["dtype"], -r["cg_tol"], r["dt"]))
    if not rows:
        return "(no runs)"
    head = ["preset", "t_end (s)", "dt (s)", "cg_tol", "dtype", "rms_error_3T", "decay (1/s)", "E_w kept", "settling / l0",
            "CG mean", "wall (s)", "particle-steps/s", "seed-equivalent"]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for r in rows:
        cells = [r["preset"], f"{r['t_end']:g}", f"{r['dt']:g}", f"{r['cg_tol']:g}", r["dtype"]]
        if r.get("returncode"):
            cells += [_failure(r.get("status", ""))] + ["-"] * (len(head) - 6)
        else:
            cells += [_number(r.get(k)) for k in ("rms_error_3T", "fit_decay_rate", "energy_retention_profile",
                                                   "settling_over_l0", "cg_iterations_mean", "wall_time_s",
                                                   "particle_steps_per_second", "seed_equivalent_speed")]
        lines.append("| " + " | ".join(cells) + " |")
    dates = sorted({r.get("date", "") for r in rows})
    cpus = sorted({r.get("cpu", "") for r in rows})
    steal = [r["cpu_steal"] for r in rows if r.get("cpu_steal") is not None]
    lines.append("")
    lines.append(f"({', '.join(cpus)}, {', '.join(dates)}, steal {min(steal):.0%}-{max(steal):.0%}; "
                 f"`python benchmarks/solver_settings.py --dx {dx:g}`)" if steal else
                 f"({', '.join(cpus)}, {', '.join(dates)}; `python benchmarks/solver_settings.py --dx {dx:g}`)")
    return "\n".join(lines)


def speed_vs_error() -> str:
    """One row per (preset, dx) of benchmarks/speed_vs_error.py: the standing wave to 2.5 s."""
    with open(os.path.join(RESULTS, "speed_vs_error.json")) as f:
        data = json.load(f)
    rows = sorted(data["runs"], key=lambda r: (-r["dx"], r["preset"]))
    head = ["preset", "dx (m)", "particles", "steps", "rms_error_3T", "E_w kept", "CG mean", "preconditioner",
            "wall per simulated s", "particle-steps/s", "date"]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for r in rows:
        error = _failure(r.get("status", "")) if r.get("returncode") else _number(r.get("rms_error_3T"))
        lines.append("| " + " | ".join([r["preset"], f"{r['dx']:g}", str(r.get("particles", "-")), str(r.get("steps", "-")),
                                        error, _number(r.get("energy_retention_profile")),
                                        _number(r.get("cg_iterations_mean")), r.get("preconditioner", "-"),
                                        _number(r.get("wall_per_simulated_second")),
                                        _number(r.get("particle_steps_per_second")), r.get("date", "-")]) + " |")
    lines.append("")
    lines.append(f"({data['machine'].get('cpu', '?')}; rows before 2026-12-20 ran round 1's code; "
                 "`python benchmarks/speed_vs_error.py --merge`)")
    return "\n".join(lines)


def ensembles() -> str:
    """Members per second by mode and dx (benchmarks/ensembles.py)."""
    with open(os.path.join(RESULTS, "ensembles.json")) as f:
        data = json.load(f)
    rows = [r for r in data["runs"] if "members_per_second" in r]
    dxs = sorted({r["dx"] for r in rows}, reverse=True)
    modes = list(dict.fromkeys(r["mode"] for r in rows))
    head = ["mode"] + [f"dx {dx:g}: members/s (x loop)" for dx in dxs] + [f"dx {dx:g}: compile (s)" for dx in dxs]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    by = {(r["mode"], r["dx"]): r for r in rows}
    for mode in modes:
        cells = []
        for dx in dxs:
            r, loop = by.get((mode, dx)), by.get(("loop", dx))
            cells.append("-" if r is None else f"{r['members_per_second']:.3g}" + (
                f" ({r['members_per_second'] / loop['members_per_second']:.2f})" if loop else ""))
        cells += ["-" if by.get((mode, dx)) is None else f"{by[(mode, dx)]['compile_time_s']:.1f}" for dx in dxs]
        lines.append(f"| {mode} | " + " | ".join(cells) + " |")
    sizes = ", ".join(f"dx {dx:g}: {by[('loop', dx)]['members']} members x {by[('loop', dx)]['steps']} steps, "
                      f"{by[('loop', dx)]['particles']} particles" for dx in dxs if ("loop", dx) in by)
    steal = [r["cpu_steal"] for r in rows if r.get("cpu_steal") is not None]
    lines.append("")
    lines.append(f"({data['machine'].get('cpu', '?')}, {', '.join(sorted({r['date'] for r in rows}))}, steal "
                 f"{min(steal):.0%}-{max(steal):.0%}; {sizes}; `python benchmarks/ensembles.py`)")
    return "\n".join(lines)


def solitary() -> str:
    """One row per run of benchmarks/solitary_wave.py: crest heights, decay against
    Keulegan's, celerity, wall time (a resumed run's parts added); the newest code first."""
    from mpsjax.theory import keulegan_ratio

    with open(os.path.join(RESULTS, "solitary_wave.json")) as f:
        data = json.load(f)
    rows = sorted(data["runs"], key=lambda r: (r.get("date", ""), -r["dx"], r["length"]), reverse=True)
    head = ["preset", "dx (m)", "flume (m)", "a/h at 1 m", "2 m", "3 m", "9 m", "3 m over Keulegan from 1 m",
            "9 m over Keulegan from 1 m", "celerity (m/s)", "wall (s)", "date"]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for r in rows:
        a = dict(zip(r.get("gauges") or [], r.get("a_over_h") or []))
        decay_3m = a[3.0] / (a[1.0] * keulegan_ratio(a[1.0], 2.0, 0.1)) if 1.0 in a and 3.0 in a else None
        summaries = [r.get("summary", "")] + [part.get("summary", "") for part in r.get("earlier_parts", [])]
        wall = sum(float(w) for text in summaries for w in re.findall(r"wall ([0-9.]+) s", text)) or None
        label = f"{r['preset']} {r.get('variant', '')}".strip()
        lines.append("| " + " | ".join([label, f"{r['dx']:g}", f"{r['length']:g}"] + [_number(a.get(x), "{:.3f}") for x in (1.0, 2.0, 3.0, 9.0)]
                                       + [_number(decay_3m, "{:.2f}"), _number(r.get("decay_vs_keulegan"), "{:.2f}"),
                                          _number(r.get("celerity"), "{:.3f}"), _number(wall, "{:,.0f}"), r.get("date", "-")]) + " |")
    lines.append("")
    lines.append(f"(theory: celerity 1.129 m/s at H/h = 0.3; {data['machine'].get('cpu', '?')}; rows before 2026-12-20 and undated rows ran "
                 "round 1's code, with the velocity form of DS; rows before 2026-12-24 ran in float64 with CG to 1e-8, the "
                 "scene's defaults then (float32 and 1e-6 since); `python benchmarks/solitary_wave.py`)")
    return "\n".join(lines)


def solitary_budget() -> str:
    """Per preset, at the paddle's stop: the piston's work, what the pressure added, and
    the fluid's energy over its start, against theory (benchmarks/solitary_budget.py)."""
    with open(os.path.join(RESULTS, "solitary_budget.json")) as f:
        data = json.load(f)
    th = data["theory"]
    head = ["preset", "dx (m)", "dt (s)", "piston work", "pressure", "DS", "E_p - E_p(0)", "E_k", "E_k + E_p - E(0)"]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head),
             "| theory | - | - | " + " | ".join(_number(v, "{:.3f}") for v in
                                           (th["piston_work"], 0.0, 0.0, th["potential"], th["kinetic"], th["piston_work"])) + " |"]
    for r in sorted(data["runs"], key=lambda r: (r["preset"] == "EC", -r["dx"], -(r.get("dt") or min(1e-3, 0.1 * r["dx"])))):
        stop = min(r["at"], key=lambda a: abs(a["time"] - th["paddle_stop"]))
        m = stop["mechanisms"]
        dt = r.get("dt") or min(1e-3, 0.1 * r["dx"])  # the scene's default step
        lines.append("| " + " | ".join([r["preset"], f"{r['dx']:g}", f"{dt:g}"] + [_number(v, "{:+.3f}" if k in (1, 2) else "{:.3f}") for k, v in enumerate(
            (m.get("wall_motion"), m.get("pressure"), m.get("ds"), stop["potential"], stop["kinetic"],
             stop["potential"] + stop["kinetic"]))]) + " |")
    lines.append("")
    lines.append(f"(J/m at t = {th['paddle_stop']:.2f} s, the paddle's stop; wave energy E = {th['wave_energy']:.3f} J/m, "
                 f"hydrostatic work rho g h^2 S / 2 = {th['hydrostatic_work']:.3f} J/m; {data['machine'].get('cpu', '?')}; "
                 "`python benchmarks/solitary_budget.py`)")
    return "\n".join(lines)


def peak_rss() -> str:
    """One row per run of benchmarks/peak_rss.py: the peak RSS of each revision's rounds."""
    with open(os.path.join(RESULTS, "peak_rss.json")) as f:
        data = json.load(f)
    lines = ["| run | old | peak RSS (GB) | new | peak RSS (GB) | same frames | date |", "|---|---|---|---|---|---|---|"]
    for r in data["runs"]:
        gb = {k: " / ".join(f"{v:.2f}" for v in r["peak_rss_gb"][k]) for k in ("old", "new")}
        lines.append(f"| `{r['run']}` | {r['old'][:7]} | {gb['old']} | {r['new'][:7]} | {gb['new']} | "
                     f"{'yes' if r['same_frames'] else 'no'} | {r['date']} |")
    lines.append("")
    lines.append(f"({data['machine'].get('cpu', '?')}; rounds in turn, one process each; "
                 "`python benchmarks/peak_rss.py OLD NEW -- RUN ARGS`)")
    return "\n".join(lines)


def cpp_reference(day: str) -> str:
    """One row per run of benchmarks/cpp_reference.py on ``day`` (``cpp_reference_DAY*.json``,
    dx 0.0035 m): each variant's fastest / median round (ms per step) and `MPS` with the
    multigrid over the faster C++ run; the C++ code's CG start (the last solution before the
    clamp since 2026-12-24 evening, as mpsjax; before, the clamped pressure: JSONs without
    ``warm_start``) and both codes' CG iterations a step."""
    import glob

    variants = [("c++", "MPS", None, 1), ("c++", "MPS", None, 2), ("mpsjax", "MPS", "jacobi", None),
                ("mpsjax", "MPS", "multigrid", None), ("mpsjax", "MPS-HS-HL-ECS-GC-DS", "multigrid", None)]
    lines = ["| run | time | mpsjax commit | C++ CG start | CG C++ / `MPS` multigrid | C++ 1 thread | C++ 2 threads "
             "| `MPS` Jacobi | `MPS` multigrid | default preset | `MPS` multigrid over the faster C++ run (fastest / median) |",
             "|---|---|---|---|---|---|---|---|---|---|---|"]
    for path in sorted(glob.glob(os.path.join(RESULTS, f"cpp_reference_{day}*.json"))):
        with open(path) as f:
            size = next(r for r in json.load(f)["sizes"] if r["dx"] == 0.0035)
        cells, by = [], {}
        for code, schemes, preconditioner, threads in variants:
            run = next(r for r in size["runs"] if r["code"] == code and r["schemes"] == schemes
                       and (preconditioner is None or r["preconditioner"] == preconditioner)
                       and (threads is None or r["threads"] == threads))
            by[(code, schemes, preconditioner, threads)] = run
            cells.append(f"{run['ms_per_step']:.2f} / {run['ms_per_step_median']:.2f}")
        cpp = [by[("c++", "MPS", None, t)] for t in (1, 2)]
        mg = by[("mpsjax", "MPS", "multigrid", None)]
        ratio_fastest = min(r["ms_per_step"] for r in cpp) / mg["ms_per_step"]
        ratio_median = min(r["ms_per_step_median"] for r in cpp) / mg["ms_per_step_median"]
        start = cpp[1].get("warm_start", "clamped")
        iterations = f"{cpp[1]['cg_iterations_mean']:.1f} / {mg['cg_iterations_mean']:.1f}"
        lines.append(f"| `{os.path.basename(path)}` | {size.get('time', '?')} | {size.get('mpsjax_commit', '?')} | "
                     f"{start} | {iterations} | " + " | ".join(cells) + f" | **{ratio_fastest:.2f}** / {ratio_median:.2f} |")
    lines.append("")
    lines.append("(ms per step, fastest / median of the rounds taken in turn; dam break dx 0.0035 m, 6,930 "
                 "particles, 200 steps; `python benchmarks/cpp_reference.py --dx 0.0035 --steps 200 --rounds 5`)")
    return "\n".join(lines)


def _load(name: str) -> dict:
    with open(os.path.join(RESULTS, name)) as f:
        return json.load(f)


def _stamp(data: dict, rows=()) -> str:
    """'(CPU, date(s), commit(s); `command`)' of a result file and of the rows merged into it."""
    p = data.get("provenance", {})
    stamps = [r.get("stamp") for r in rows if r.get("stamp")] or [p]
    dates = sorted({st.get("date", "")[:10] for st in stamps})
    commits = sorted({st.get("commit", "")[:8] + ("+dirty" if st.get("dirty") else "") for st in stamps})
    return f"({p.get('cpu', '?')}, {', '.join(dates)}, commit {', '.join(commits)})"


def lattice_stability() -> str:
    """The Brillouin-zone minimum of the constrained second variation over n0, and the
    long-wave shear stiffness, per kernel and radius, square against triangular lattice."""
    data = _load("lattice_stability.json")
    by = {(r["kernel"], r["re"], r["lattice"]): r for r in data["table"]}
    lines = ["| kernel | re/l0 | square: minimum | triangular: minimum | square: shear stiffness | "
             "triangular: shear stiffness |", "|---|---|---|---|---|---|"]
    for kernel, re_ in dict.fromkeys((k, r) for k, r, _ in by):
        sq, hx = by.get((kernel, re_, "square"), {}), by.get((kernel, re_, "hex"), {})
        lines.append(f"| {kernel} | {re_:g} | {_number(sq.get('minimum'), '{:+.2g}')} | "
                     f"{_number(hx.get('minimum'), '{:+.2g}')} | {_number(sq.get('shear_stiffness'), '{:+.2g}')} | "
                     f"{_number(hx.get('shear_stiffness'), '{:+.2g}')} |")
    return "\n".join(lines) + f"\n\n{_stamp(data)}; `python benchmarks/lattice_stability.py --table`"


def ec_tank() -> str:
    """`EC`'s tank at rest (benchmarks/lattice_stability.py --tank): kernel x lattice x dx."""
    data = _load("lattice_stability.json")
    rows = sorted(data.get("tank", []), key=lambda r: (-r["dx"], -r["dt"], r["kernel"], r["lattice"]))
    if not rows:
        return "(no runs)"
    lines = ["| dx (m) | dt (s) | kernel | lattice | max E_k / mgH after 0.5 s | growth over the last 5 s (1/s) | "
             "E_p change (J/m) | CG | wall (s) |", "|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        if r["status"] != "completed":
            lines.append(f"| {r['dx']:g} | {r['dt']:g} | {r['kernel']} | {r['lattice']} | "
                         f"{_failure(r.get('error', 'failed'))} | - | - | - | {r['wall_s']:.0f} |")
            continue
        lines.append(f"| {r['dx']:g} | {r['dt']:g} | {r['kernel']} | {r['lattice']} | "
                     f"{r['max_ek_after_0p5_over_mgh']:.2g} | "
                     f"{r['growth_rate']:+.2f} | {r['potential_change']:+.3g} | {r['cg_iterations_mean']:.0f} | "
                     f"{r['wall_s']:.0f} |")
    return ("\n".join(lines) + f"\n\n({rows[0]['t_end']:g} s, float64; "
            f"{_stamp(data, rows)[1:]}; `python benchmarks/lattice_stability.py --tank`")


def ec_standing_wave() -> str:
    """`EC` variants on the standing wave (benchmarks/ec_standing_wave.py)."""
    data = _load("ec_standing_wave.json")
    rows = data["rows"]
    lines = ["| dx (m) | kernel | lattice | re_pnd / re_lap | eps | collision | dt (s) | shear stiffness | decay (1/s) | "
             "frequency / theory | E_w kept (profile) | settling / l0 | CG | pressure / collision (J/m) |",
             "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        b = (r.get("budget") or {}).get("mechanisms")
        budget = f"{b['pressure']:+.2f} / {b.get('collision', 0.0):+.2f}" if b else "-"
        lines.append(f"| {r['dx']:g} | {r['kernel']} | {r['lattice']} | {r['re_pnd']:g} / {r['re_lap']:g} | {r['eps']:g} | "
                     f"{'on' if r.get('collision', True) else 'off'} | {r['dt']:g} | {r['shear_stiffness']:+.2g} | "
                     f"{_number(r.get('fit_3T_decay_rate'))} | {_number(r.get('fit_3T_frequency_ratio'), '{:.3f}')} | "
                     f"{_number(r.get('energy_retention_profile'))} | {_number(r.get('settling_over_l0'), '{:+.2f}')} | "
                     f"{_number(r.get('cg_iterations_mean'), '{:.0f}')} | {budget} |")
    return ("\n".join(lines) + f"\n\n({rows[0]['t_end']:g} s, float64; "
            f"{_stamp(data, rows)[1:]}; `python benchmarks/ec_standing_wave.py VARIANT ...`")


def ec_loss_split() -> str:
    """The projection's removal of the old velocity's divergence, by particle class, and
    the energy budget, at three dt (benchmarks/ec_loss_split.py)."""
    data = _load("ec_loss_split.json")
    rows = data["rows"]
    classes = list(rows[0]["removal_J_per_m"])
    lines = ["| dt (s) | eps | E_k + E_p change (J/m) | budget: pressure / collision / viscosity | "
             + " | ".join(f"(m/2)\\|P u\\|^2: {c}" for c in classes) + " |", "|---|---|---|---|" + "---|" * len(classes)]
    for r in rows:
        b = r["budget_J_per_m"]
        lines.append(f"| {r['dt']:g} | {r['eps']:g} | {r['mechanical_energy_change_J_per_m']:+.3f} | {b['pressure']:+.3f} / "
                     f"{b['collision']:+.3f} / {b['viscosity']:+.3f} | "
                     + " | ".join(f"{r['removal_J_per_m'][c]:.3f}" for c in classes) + " |")
    r0 = rows[0]
    return ("\n".join(lines) + f"\n\n(`{r0['preset']}`, {r0['kernel']}, {r0['lattice']} lattice, dx {r0['dx']:g} m, "
            f"to {r0['t_end']:g} s; {_stamp(data, rows)[1:]}; `python benchmarks/ec_loss_split.py [--eps E]`")


def seed_fig2() -> str:
    """The seed's Fig. 2 presets at dx 0.01 m, the seed's step (benchmarks/standing_wave.py
    --dx 0.01 ... --out standing_wave_dx0.01_seed.json)."""
    data = _load("standing_wave_dx0.01_seed.json")
    rows = data["runs"]
    lines = ["| preset | status | rms_error_3T | decay (1/s) | E_w kept at 10 s (profile) | settling / l0 | CG | wall (s) |",
             "|---|---|---|---|---|---|---|---|"]
    for r in rows:
        status = "completed" if r["status"] == "completed" else re.sub(r" at step \d+, t = [0-9.eE+-]+ s", "", _failure(r["status"]))
        wall = re.search(r"wall ([\d.]+) s", r.get("summary", ""))
        lines.append(f"| `{r['preset']}` | {status} | {_number(r.get('rms_error_3T'))} | "
                     f"{_number(r.get('fit_3T_decay_rate'))} | {_number(r.get('energy_retention_profile'))} | "
                     f"{_number(r.get('settling_over_l0'))} | {_number(r.get('cg_iterations_mean'), '{:.1f}')} | "
                     f"{wall.group(1) if wall else '-'} |")
    stamps = [{"stamp": r.get("provenance", data["provenance"])} for r in rows]  # kept rows carry their own
    return "\n".join(lines) + f"\n\n({data.get('precision', '')}; {_stamp(data, stamps)[1:]}"


def wc_prototype() -> str:
    """The weakly compressible experiment on the standing wave (benchmarks/wc_prototype.py)."""
    data = _load("wc_prototype.json")
    lines = ["| variant | particles | dt (s) | E_k + E_p + E_el change (J/m) | centre amplitude, 1st / last period (m) | "
             "mean E_k over the last period (J/m) | wall (s) |", "|---|---|---|---|---|---|---|"]
    for r in data["rows"]:
        variant = ", ".join(f"{k} {v}" for k, v in r["args"].items() if k != "t_end") or "C2, square, dx 0.02"
        if float(r["args"]["t_end"]) != 10:
            variant += f" ({float(r['args']['t_end']):g} s)"
        amp = r["amp_per_period"]
        amps = f"{amp[0]:.3f} / {amp[-1]:.3f}" if amp else "-"
        reached = r["steps"] * r["dt"]
        status = "" if reached >= float(r["args"]["t_end"]) - 200 * r["dt"] else f" (stopped at {reached:.1f} s)"
        lines.append(f"| {variant}{status} | {r['particles']} | {r['dt']:.3g} | {r['E_total_change']:+.3g} | {amps} | "
                     f"{r['ek_last_period_mean']:.3g} | {r['wall']:.0f} |")
    return "\n".join(lines) + f"\n\n(10 s unless shown; {_stamp(data)[1:]}; `python benchmarks/wc_prototype.py t_end=10 [key=value ...]`"


def wc_standing_wave() -> str:
    """`WC` on the standing wave to 10 s at each dx run (benchmarks/standing_wave.py --presets WC
    --dx DX --budget --out standing_wave_wc_dxDX.json), beside the targets of issue 46."""
    lines = ["| dx (m) | mean dt (s) | decay over 3 T (1/s) | E_w kept at 10 s (profile) | centre crest / theory, "
             "last 2 T | frequency / theory | settling / l0 | diffusion (J/m) | walls + integrator (J/m) | "
             "particle-steps/s | wall (s) |", "|---|---|---|---|---|---|---|---|---|---|---|"]
    stamps, first = [], {}
    for name in WC_STANDING_WAVE:
        data = _load(name)
        first = first or data
        stamps.append({"stamp": data["provenance"]})
        for r in data["runs"]:
            summary = r.get("summary", "")
            wall = re.search(r"wall ([\d.]+) s", summary)
            pps = re.search(r"([\d.e+]+) particle-steps/s", summary)
            budget = (r.get("budget") or {}).get("mechanisms", {})
            steps = r.get("steps") or 0
            lines.append(f"| {r['dx']} | {_number(r['t_end'] / steps if steps else None, '{:.3g}')} | "
                         f"{_number(r.get('fit_3T_decay_rate'))} | {_number(r.get('energy_retention_profile'))} | "
                         f"{_number(r.get('amplitude_ratio'))} | "
                         f"{_number(r.get('fit_3T_frequency_ratio'), '{:.4f}')} | {_number(r.get('settling_over_l0'))} | "
                         f"{_number(budget.get('pressure_diffusion'))} | {_number(budget.get('pressure'))} | "
                         f"{pps.group(1) if pps else '-'} | {wall.group(1) if wall else '-'} |")
    return "\n".join(lines) + f"\n\n(float64, `mpsjax report`'s measures; {_stamp(first, stamps)[1:]}"


WC_STANDING_WAVE = tuple(name for name in ("standing_wave_wc_dx0.02.json", "standing_wave_wc_dx0.02_halfdt.json",
                                          "standing_wave_wc_dx0.01.json")
                         if os.path.exists(os.path.join(RESULTS, name)))
"""The dx of the table that have been run."""


def wc_variants() -> str:
    """WC's elements on the standing wave, dx 0.02 m, 5 s (benchmarks/wc_variants.py)."""
    data = _load("wc_variants.json")
    lines = ["| variant | decay over 3 T (1/s) | E_w kept at 5 s (profile) | E_k + E_p change (J/m) | diffusion | "
             "walls + integrator | elastic released | centre amplitude by period (m) | particle-steps/s |",
             "|---|---|---|---|---|---|---|---|---|"]
    for r in data["rows"]:
        if r.get("status") != "completed":
            lines.append(f"| {r['variant']} | {_failure(r.get('error', r.get('status', '')))} | | | | | | | |")
            continue
        b = r["budget"]
        amps = " ".join(f"{a:.3f}" for a in r["amplitude_per_period"])
        lines.append(f"| {r['variant']} | {_number(r.get('fit_3T_decay_rate'))} | {_number(r.get('energy_retention_profile'))} | "
                     f"{sum(b.values()):+.3g} | {b['pressure_diffusion']:+.3g} | {b['pressure']:+.3g} | {b['elastic']:+.3g} | "
                     f"{amps} | {r['particle_steps_per_second']:.3g} |")
    return "\n".join(lines) + f"\n\n(budget in J/m of the wave's 5.02; {_stamp(data)[1:]}; `python benchmarks/wc_variants.py`"


def wc_cases() -> str:
    """The tank at rest and the dam break, WC beside the default preset and EC (benchmarks/wc.py)."""
    data = _load("wc.json")
    lines = ["| case | preset | status | measure | target | dt (s) | particle-steps/s | wall (s) |", "|---|---|---|---|---|---|---|---|"]
    speed = [r for r in data["rows"] if r["case"] == "speed"]
    for r in data["rows"]:
        if r["case"] == "speed":
            continue
        status = "completed" if r.get("status") == "completed" else _failure(r.get("error", ""))
        if "front_error" not in r and "pressure_error" not in r:
            lines.append(f"| {r['case']} | `{r['preset']}` | {status} | | | | | |")
            continue
        if r["case"] == "tank":
            measure = (f"max E_k / m g H after 0.5 s {r['max_ek_after_0p5_over_mgh']:.2g}, growth {r['growth_rate']:+.2g} 1/s, "
                       f"pressure error below the top two rows {r['pressure_error']:.3g}")
            target = "1e-4; 0.01"
        else:
            measure = (f"front vs Martin & Moyce {r['front_error']:.3g}, max front speed {r['front_speed_max']:.3g} of "
                       f"{r['front_speed_bound']:.3g} m/s")
            target = "0.10"
        lines.append(f"| {r['case']} | `{r['preset']}` | {status} | {measure} | {target} | {r['dt']:.3g} | "
                     f"{_number(r.get('particle_steps_per_second'))} | {r['wall_s']:.0f} |")
    if speed:
        lines += ["", "| step (standing wave) | dx (m) | particles | dt (s) | ms per step | particle-steps/s | "
                  "wall s per simulated s |", "|---|---|---|---|---|---|---|"]
        lines += [f"| `{r['preset']}` | {r['dx']} | {r['particles']} | {r['dt']:.3g} | {r['ms_per_step']:.3g} | "
                  f"{r['particle_steps_per_second']:.3g} | {r['seconds_per_simulated_second']:.3g} |" for r in speed]
    return "\n".join(lines) + f"\n\n{_stamp(data)}; `python benchmarks/wc.py`"


TABLES = {
    "wc-standing-wave": wc_standing_wave,
    "wc-variants": wc_variants,
    "wc-cases": wc_cases,
    "wc-prototype": wc_prototype,
    "seed-fig2-dx0.01": seed_fig2,
    "lattice-stability": lattice_stability,
    "ec-tank": ec_tank,
    "ec-standing-wave": ec_standing_wave,
    "ec-loss-split": ec_loss_split,
    "convergence-standing-wave": lambda: convergence("standing-wave"),
    "convergence-elliptic-drop": lambda: convergence("elliptic-drop"),
    "convergence-hydrostatic": lambda: convergence("hydrostatic"),
    "solver-settings-dx0.02": lambda: solver_settings(0.02),
    "solver-settings-dx0.01": lambda: solver_settings(0.01),
    "speed-vs-error": speed_vs_error,
    "ensembles": ensembles,
    "solitary": solitary,
    "solitary-budget": solitary_budget,
    "peak-rss": peak_rss,
    "cpp-reference-2026-12-24": lambda: cpp_reference("2026-12-24"),
}
TABLE_FILES = {
    "convergence-standing-wave": ("convergence.json",), "convergence-elliptic-drop": ("convergence.json",),
    "convergence-hydrostatic": ("convergence.json",), "solver-settings-dx0.02": ("solver_settings.json",),
    "solver-settings-dx0.01": ("solver_settings.json",), "speed-vs-error": ("speed_vs_error.json",),
    "ensembles": ("ensembles.json",), "solitary": ("solitary_wave.json",), "solitary-budget": ("solitary_budget.json",),
    "peak-rss": ("peak_rss.json",), "lattice-stability": ("lattice_stability.json",),
    "ec-tank": ("lattice_stability.json",), "ec-standing-wave": ("ec_standing_wave.json",),
    "ec-loss-split": ("ec_loss_split.json",), "seed-fig2-dx0.01": ("standing_wave_dx0.01_seed.json",),
    "wc-prototype": ("wc_prototype.json",), "wc-standing-wave": WC_STANDING_WAVE,
    "wc-variants": ("wc_variants.json",), "wc-cases": ("wc.json",),
}
"""The result files each table is generated from (for its staleness note)."""
DOCS = [os.path.join(ROOT, "docs", name) for name in ("numerics.md", "benchmarks.md")]


def render(text: str) -> str:
    def block(match):
        name = match.group(1)
        if name not in TABLES:  # e.g. the marker syntax quoted in prose
            return match.group(0)
        notes = [f"*{file}: {why}.*" for file in TABLE_FILES.get(name, ()) if (why := staleness(file))]
        body = TABLES[name]() + ("\n\n" + " ".join(notes) + " " + STALENESS_MARK if notes else "")
        return f"<!-- table:{name} -->\n{body}\n<!-- /table:{name} -->"

    return re.sub(r"<!-- table:([\w.-]+) -->.*?<!-- /table:\1 -->", block, text, flags=re.S)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--check", action="store_true", help="report blocks that differ, change nothing")
    ap.add_argument("--stale", action="store_true", help="list every result file that is stale or unstamped")
    args = ap.parse_args(argv)
    if args.stale:
        for name in sorted(os.listdir(RESULTS)):
            if name.endswith(".json"):
                print(f"{name}: {staleness(name) or 'fresh'}")
        return 0
    stale = []
    for path in DOCS:
        with open(path) as f:
            text = f.read()
        new = render(text)
        if args.check and not history_available():  # a shallow clone cannot tell: compare the tables only
            new, text = _without_staleness(new), _without_staleness(text)
        if new != text:
            stale.append(path)
            if not args.check:
                with open(path, "w") as f:
                    f.write(new)
    if args.check and stale:
        print("tables out of date (run python benchmarks/tables.py): " + ", ".join(stale), file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
