"""benchmarks/speed_vs_error.py on a tiny matrix (one preset, dx = 0.05 m, 0.3 s): the JSON
has every key of issue 6 with consistent values, the plot is written, and ``--from-files
--merge`` rereads a run cut at a shorter ``--t-end`` beside the rows it keeps."""

import json
import os
import sys

import pytest

from mpsjax import Config, scenes

BENCH = os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), "benchmarks")
KEYS = ("preset", "dx", "particles", "steps", "wall_time_s", "compile_time_s", "particle_steps_per_second",
        "cg_iterations_mean", "cg_iterations_max", "rms_error_3T", "energy_retention")


sys.path.insert(0, BENCH)
try:
    import speed_vs_error
finally:
    sys.path.remove(BENCH)


@pytest.fixture(scope="module")
def result(tmp_path_factory):
    folder = tmp_path_factory.mktemp("sve")
    out = str(folder / "sve.json")
    rc = speed_vs_error.main(["--dx", "0.05", "--presets", "MPS-HS-HL-ECS-GC-DS", "--t-end", "0.3",
                              "--out", out, "--runs-dir", str(folder / "runs")])
    assert rc == 0
    with open(out) as f:
        return json.load(f), out


@pytest.mark.slow  # CI budget: see docs/development.md
def test_json_has_the_issue_keys_with_consistent_values(result):
    data, _ = result
    assert {"machine", "device", "runs"} <= set(data)
    assert data["machine"]["cpus"] >= 1 and data["device"]
    (run,) = data["runs"]
    assert set(KEYS) <= set(run)
    # speeds compare only on one CPU: a measured row names the machine's CPU and the day
    assert run["cpu"] == data["machine"]["cpu"] and len(run["date"]) == len("2026-12-17")
    scene = scenes.standing_wave(dx=0.05)
    assert run["preset"] == "MPS-HS-HL-ECS-GC-DS" and run["dx"] == 0.05
    assert run["particles"] == scene.n
    # dt = 1e-3 s at dx = 0.05 (scene default); the wave is slow enough that CFL never shortens it
    assert run["steps"] == round(0.3 / scene.defaults["dt"])
    assert 0 < run["compile_time_s"] < run["wall_time_s"]
    run_s = run["wall_time_s"] - run["compile_time_s"]
    assert run["particle_steps_per_second"] == pytest.approx(run["particles"] * run["steps"] / run_s)
    assert run["wall_per_simulated_second"] == pytest.approx(run_s / 0.3)
    assert 1 <= run["cg_iterations_mean"] <= run["cg_iterations_max"] <= Config().cg_maxiter
    # 0.3 s is under 3 periods: the error is over what was run, and flagged as such
    assert run["rms_window_complete"] is False
    # measured 0.32 a; bound 0.5 a as in tests/test_standing_wave.py (a lost wave gives ~0.7 a)
    assert 0 < run["rms_error_3T"] < 0.5
    # E_w/E_w(0) over the last period of 0.3 s: measured 1.2 (E_p,still form, which settling
    # inflates) and 0.95 (profile form); a blown-up or dead wave is far outside these bounds
    assert 0.5 < run["energy_retention"] < 2.0
    assert 0.5 < run["energy_retention_profile"] < 1.1


@pytest.mark.slow  # CI budget: see docs/development.md
def test_pareto_plot_is_written(result):
    _, out = result
    png = os.path.splitext(out)[0] + ".png"
    with open(png, "rb") as f:
        assert f.read(8) == b"\x89PNG\r\n\x1a\n"


@pytest.mark.slow  # CI budget: see docs/development.md
def test_from_files_cuts_accuracy_keeps_speed_and_merges(result, tmp_path):
    from mpsjax import report

    data, out = result
    (run,) = data["runs"]
    other = {**run, "dx": 0.1}  # a row of an earlier call, for a (preset, dx) this call does not produce
    merged = str(tmp_path / "merged.json")
    with open(merged, "w") as f:
        json.dump({**data, "runs": [other]}, f)
    runs_dir = os.path.join(os.path.dirname(out), "runs")
    rc = speed_vs_error.main(["--from-files", "--merge", "--dx", "0.05", "--presets", "MPS,MPS-HS-HL-ECS-GC-DS",
                              "--t-end", "0.15", "--out", merged, "--runs-dir", runs_dir])
    assert rc == 0
    with open(merged) as f:
        rows = json.load(f)["runs"]
    assert [(r["preset"], r["dx"]) for r in rows] == [("MPS-HS-HL-ECS-GC-DS", 0.1), ("MPS-HS-HL-ECS-GC-DS", 0.05)]
    cut = rows[1]
    # speed: the whole 0.3 s run's; accuracy: the run as it stood at 0.15 s
    for key in ("steps", "wall_time_s", "particle_steps_per_second", "wall_per_simulated_second"):
        assert cut[key] == pytest.approx(run[key])
    path = os.path.join(runs_dir, "speed_vs_error_MPS-HS-HL-ECS-GC-DS_dx0.05.h5")
    assert cut["rms_error_3T"] == pytest.approx(report.report(path, until=0.15)["rms_error_3T"])
    assert cut["rms_error_3T"] != pytest.approx(run["rms_error_3T"])


def test_steal_fraction_of_two_proc_stat_readings(tmp_path):
    """The two readings around the slow dam-break run of 2026-12-17 10:20: 888 jiffies of
    steal among 4,934 (user 2455, system 232, idle 1350, iowait 3, softirq 6, steal 888;
    the guest columns are inside user and are not counted twice)."""
    readings = []
    for k, line in enumerate(["cpu  5492793 0 145947 1582802 8869 0 6970 51247 0 0",
                              "cpu  5495248 0 146179 1584152 8872 0 6976 52135 7 0"]):
        path = tmp_path / f"stat{k}"
        path.write_text(line + "\ncpu0 1 2 3 4 5 6 7 8 0 0\n")
        readings.append(speed_vs_error.cpu_counters(str(path)))
    assert speed_vs_error.steal_fraction(*readings) == pytest.approx(888 / 4934, rel=1e-12)
    assert speed_vs_error.cpu_counters(str(tmp_path / "absent")) is None
    assert speed_vs_error.steal_fraction(None, readings[1]) is None
