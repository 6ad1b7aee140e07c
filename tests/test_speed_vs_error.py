"""benchmarks/speed_vs_error.py on a tiny matrix (one preset, dx = 0.05 m, 0.3 s): the JSON
has every key of issue 6 with consistent values, and the plot is written."""

import json
import os
import sys

import pytest

from mpsjax import Config, scenes

BENCH = os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), "benchmarks")
KEYS = ("preset", "dx", "particles", "steps", "wall_time_s", "compile_time_s", "particle_steps_per_second",
        "cg_iterations_mean", "cg_iterations_max", "rms_error_3T", "energy_retention")


@pytest.fixture(scope="module")
def result(tmp_path_factory):
    sys.path.insert(0, BENCH)
    try:
        import speed_vs_error
    finally:
        sys.path.remove(BENCH)
    folder = tmp_path_factory.mktemp("sve")
    out = str(folder / "sve.json")
    rc = speed_vs_error.main(["--dx", "0.05", "--presets", "MPS-HS-HL-ECS-GC-DS", "--t-end", "0.3",
                              "--out", out, "--runs-dir", str(folder / "runs")])
    assert rc == 0
    with open(out) as f:
        return json.load(f), out


@pytest.mark.slow  # CI budget: see README *Tests*
def test_json_has_the_issue_keys_with_consistent_values(result):
    data, _ = result
    assert {"machine", "device", "runs"} <= set(data)
    assert data["machine"]["cpus"] >= 1 and data["device"]
    (run,) = data["runs"]
    assert set(KEYS) <= set(run)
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


@pytest.mark.slow  # CI budget: see README *Tests*
def test_pareto_plot_is_written(result):
    _, out = result
    png = os.path.splitext(out)[0] + ".png"
    with open(png, "rb") as f:
        assert f.read(8) == b"\x89PNG\r\n\x1a\n"
