import shutil
import tempfile

import jax
import pytest

# mpsjax leaves JAX's 64-bit mode to its user; the tests run the float64 default.
jax.config.update("jax_enable_x64", True)

# Reuse XLA executables between the tests of one session: many tests compile the same
# step (same scene, same settings) more than once. Set before anything is compiled; a fresh
# cache each session, so nothing carries over between runs.
_XLA_CACHE = tempfile.mkdtemp(prefix="mpsjax_xla_cache_")
jax.config.update("jax_compilation_cache_dir", _XLA_CACHE)
jax.config.update("jax_persistent_cache_min_compile_time_secs", 0.5)


def pytest_sessionfinish(session, exitstatus):
    shutil.rmtree(_XLA_CACHE, ignore_errors=True)


@pytest.fixture
def tmp_h5(tmp_path):
    return str(tmp_path / "run.h5")
