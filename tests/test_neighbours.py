"""How mpsjax loads jax-md."""

import subprocess
import sys


def test_mpsjax_loads_only_the_jax_md_modules_it_uses_and_jax_md_stays_whole():
    # jax_md/__init__.py imports everything, and jax_md.rigid_body runs jitted code at
    # import (12 of the 15 s `import mpsjax` took on the CI machine)
    code = ("import sys, mpsjax; print('jax_md.rigid_body' in sys.modules, 'jax_md' in sys.modules); "
            "import jax_md; print(jax_md.partition is mpsjax.neighbours.partition, hasattr(jax_md, 'energy'))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout.split()
    assert out == ["False", "False", "True", "True"]
