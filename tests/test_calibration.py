"""Gradient calibration (mpsjax calibrate): a tiny standing-wave case."""

import json
import subprocess
import sys

import pytest

from mpsjax import Config, ConfigError, calibrate, scenes


@pytest.mark.slow  # CI budget: see README *Tests*
def test_calibration_reduces_the_loss_and_writes_the_result(tmp_path):
    out = tmp_path / "cal.json"
    r = subprocess.run([sys.executable, "-m", "mpsjax.cli", "calibrate", "standing-wave", "--dx", "0.05",
                        "--param", "ds_strength", "--horizon", "0.1", "--iters", "10", "--lr", "0.1",
                        "--dt", "1.25e-3", "--validate-horizon", "0.2", "--out", str(out)],
                       capture_output=True, text=True, timeout=900)
    assert r.returncode == 0, r.stderr
    assert r.stdout.count("loss") >= 10  # the loss is printed per iteration
    result = json.loads(out.read_text())
    losses = result["loss_history"]
    assert len(losses) == 10
    # Adam follows the gradient downhill: the loss (rms error / a against the
    # second-order theory) must fall; its gradient was checked against differences.
    assert min(losses[1:]) < losses[0]
    assert result["params"]["ds_strength"] != result["initial_params"]["ds_strength"]
    v = result["validation"]
    assert v["calibrated"]["error_train_horizon"] < v["initial"]["error_train_horizon"]
    assert v["horizon"] == pytest.approx(0.2)


def test_unknown_parameter_is_a_clear_error():
    scene = scenes.build("standing-wave", dx=0.05)
    with pytest.raises(ConfigError, match="param"):
        calibrate(scene, Config(dt=1.25e-3), ("ds_strenght",), horizon=0.01, iters=1)
