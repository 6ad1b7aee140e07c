import os

if os.environ.get("PYTEST_XDIST_WORKER"):
    # One XLA thread per worker (set before jax starts its backend): with two workers on
    # the 2-core CI machine, XLA's multi-threaded pools of both processes fight for the
    # cores; measured, a second multi-threaded process slows a small run 2-5x.
    os.environ["XLA_FLAGS"] = (os.environ.get("XLA_FLAGS", "") + " --xla_cpu_multi_thread_eigen=false"
                               " intra_op_parallelism_threads=1").strip()

import pytest  # noqa: E402

import mpsjax  # noqa: E402,F401  (enables x64)



@pytest.fixture
def tmp_h5(tmp_path):
    return str(tmp_path / "run.h5")
