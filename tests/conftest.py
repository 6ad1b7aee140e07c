import pytest

import mpsjax  # noqa: F401  (enables x64)



@pytest.fixture
def tmp_h5(tmp_path):
    return str(tmp_path / "run.h5")
