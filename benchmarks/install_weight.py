"""What installing mpsjax costs (issue 26 item 8): time, disk, package count, heaviest packages.

jax-md declares flax, pymatgen, e3nn-jax, optax, ml-collections ... as requirements,
although mpsjax imports only ``jax_md.space`` and ``jax_md.partition``. This script builds
fresh venvs under /tmp (Python 3.11, ``--no-cache-dir`` so that every wheel is downloaded)
and measures each:

* ``full``: ``pip install -e "<repo>[test]"``, the documented install;
* ``nodeps_jaxmd``: mpsjax's other requirements (and the test extra) from pyproject.toml,
  then ``pip install --no-deps jax-md`` and ``pip install --no-deps -e <repo>``; then
  ``import jax_md.space, jax_md.partition`` is tried (jax_md/__init__.py imports every
  submodule, so this tells whether jax-md's heavy requirements are needed for our two);
* ``nodeps_jaxmd_plus``: the same venv after adding, with ``--no-deps``, the smallest set of
  packages found (by trial) that makes that import work, then ``import mpsjax`` and the
  neighbour-list tests.

For each: install wall time, ``du -sb`` of the venv, ``pip list`` count, and the 10 largest
distributions in site-packages (bytes of the files in their RECORD) with their direct
``Required-by`` (as ``pip show`` gives it) and which of mpsjax's direct requirements pull
them in. Writes ``benchmarks/results/install_weight.json``.

    python benchmarks/install_weight.py            # about 5-10 min (downloads ~1 GB)
    python benchmarks/install_weight.py --keep     # reuse nothing, but keep the venvs
"""

from __future__ import annotations

import argparse
import datetime
import json
import platform
import shutil
import subprocess
import sys
import time
import tomllib
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
RESULT = ROOT / "benchmarks" / "results" / "install_weight.json"
PY311 = "/root/.pyenv/versions/3.11.7/bin/python"
# What jax_md/__init__.py needs beyond jax, numpy, scipy, optax (found by trying the import
# and adding the missing module with --no-deps until it succeeds; jax-md 0.2.29).
JAXMD_IMPORT_MINIMUM = ["absl-py", "jraph", "flax", "msgpack", "rich", "PyYAML", "treescope",
                        "e3nn-jax", "attrs", "sympy", "mpmath", "ml-collections"]

# Run inside a venv: every distribution with its size, its direct requirements and
# (computed here) its direct dependents.
INSPECT = r"""
import json, importlib.metadata as md, os, re
from pip._vendor.packaging.requirements import Requirement
def norm(n): return re.sub(r"[-_.]+", "-", n).lower()
dists = {}
for d in md.distributions():
    name = norm(d.metadata["Name"])
    size = 0
    for f in d.files or []:
        try:
            size += os.path.getsize(d.locate_file(f))
        except OSError:
            pass
    reqs = []
    for r in d.requires or []:
        try:
            q = Requirement(r)
        except Exception:
            continue
        if q.marker is not None:
            try:
                if not q.marker.evaluate({"extra": ""}):
                    continue
            except Exception:
                continue
        reqs.append(norm(q.name))
    dists[name] = {"version": d.version, "bytes": size, "requires": sorted(set(reqs))}
for n, v in dists.items():
    v["required_by"] = sorted(m for m, w in dists.items() if n in w["requires"])
print(json.dumps(dists))
"""


def norm(name: str) -> str:
    import re

    return re.sub(r"[-_.]+", "-", name).lower()


def project_requirements() -> tuple[list[str], list[str]]:
    meta = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]
    return meta["dependencies"], meta["optional-dependencies"]["test"]


def sh(cmd: list[str], **kw) -> subprocess.CompletedProcess:
    return subprocess.run(cmd, capture_output=True, text=True, **kw)


def timed_pip(py: Path, args: list[str]) -> dict:
    t0 = time.perf_counter()
    proc = sh([str(py), "-m", "pip", "install", "--no-cache-dir", "-q", *args])
    return {"args": args, "seconds": round(time.perf_counter() - t0, 1),
            "returncode": proc.returncode,
            **({"error": (proc.stderr or proc.stdout)[-1500:]} if proc.returncode else {})}


def measure(venv: Path, direct: list[str]) -> dict:
    py = venv / "bin" / "python"
    du = sh(["du", "-sb", str(venv)])
    listing = sh([str(py), "-m", "pip", "list", "--format=freeze"])
    lines = [l for l in listing.stdout.splitlines() if l.strip()]
    dists = json.loads(sh([str(py), "-c", INSPECT]).stdout)
    direct = [norm(d) for d in direct]

    def pulled_in_by(name: str) -> list[str]:
        """mpsjax's direct requirements from which ``name`` is reachable."""
        out = []
        for root in direct:
            seen, todo = set(), [root]
            while todo:
                n = todo.pop()
                if n in seen or n not in dists:
                    continue
                seen.add(n)
                todo.extend(dists[n]["requires"])
            if name in seen:
                out.append(root)
        return out

    largest = sorted(dists.items(), key=lambda kv: -kv[1]["bytes"])[:10]
    versions = {n: dists[n]["version"] for n in ("jax", "jaxlib", "jax-md", "numpy") if n in dists}
    return {
        "venv_bytes": int(du.stdout.split()[0]),
        "venv_du_sh": sh(["du", "-sh", str(venv)]).stdout.split()[0],
        "pip_list_packages": len(lines),
        "versions": versions,
        "largest": [{"package": n, "version": v["version"], "mb": round(v["bytes"] / 1e6, 1),
                     "required_by": v["required_by"], "pulled_in_by": pulled_in_by(n)}
                    for n, v in largest],
        "direct_requirement_sizes": {n: {"version": dists[n]["version"],
                                         "mb": round(dists[n]["bytes"] / 1e6, 1)}
                                     for n in direct if n in dists},
        "only_via_jax_md_mb": round(sum(
            v["bytes"] for n, v in dists.items()
            if n != "jax-md" and pulled_in_by(n) == ["jax-md"]) / 1e6, 1),
        "only_via_jax_md": sorted(
            n for n in dists
            if pulled_in_by(n) == ["jax-md"] and n != "jax-md"),
    }


def try_import(py: Path, code: str) -> dict:
    proc = sh([str(py), "-c", code], cwd="/tmp")
    return {"code": code, "ok": proc.returncode == 0,
            **({"error": proc.stderr.strip().splitlines()[-1]} if proc.returncode else {})}


def fresh(venv: Path) -> Path:
    if venv.exists():
        shutil.rmtree(venv)
    subprocess.run([PY311, "-m", "venv", str(venv)], check=True)
    return venv / "bin" / "python"


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--keep", action="store_true", help="keep the venvs afterwards")
    ap.add_argument("--out", type=Path, default=RESULT)
    args = ap.parse_args(argv)
    deps, test = project_requirements()
    direct = [d.split(">")[0].split("=")[0].split("!")[0].split("<")[0].strip() for d in deps]
    direct_test = direct + [t.split(">")[0].split("=")[0].strip() for t in test]
    result = {
        "description": "benchmarks/install_weight.py: fresh Python 3.11 venvs, pip --no-cache-dir "
                       "from the local registry mirror (times include downloads from it)",
        "python": sh([PY311, "--version"]).stdout.strip(),
        "pip": sh([PY311, "-m", "pip", "--version"]).stdout.split()[1],
        "machine": platform.platform(),
        "date": datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds"),
        "direct_requirements": deps,
        "test_extra": test,
    }
    check = "import jax_md.space, jax_md.partition"

    # 1. the documented install
    venv = Path("/tmp/mpsjax-install-full")
    py = fresh(venv)
    step = timed_pip(py, ["-e", f"{ROOT}[test]"])
    full = {"command": f'pip install --no-cache-dir -e "{ROOT}[test]"', "install": step,
            **measure(venv, direct_test), "jax_md_import": try_import(py, check),
            "mpsjax_import": try_import(py, "import mpsjax")}
    result["full"] = full
    print(json.dumps({k: full[k] for k in ("install", "venv_du_sh", "pip_list_packages")}),
          file=sys.stderr, flush=True)
    if not args.keep:
        shutil.rmtree(venv)

    # 2. jax-md without its requirements
    venv = Path("/tmp/mpsjax-install-nodeps")
    py = fresh(venv)
    others = [d for d in deps if not d.startswith("jax-md")] + test
    steps = [timed_pip(py, others), timed_pip(py, ["--no-deps", "jax-md"]),
             timed_pip(py, ["--no-deps", "-e", str(ROOT)])]
    nodeps = {"commands": ["pip install --no-cache-dir <pyproject deps except jax-md> <test extra>",
                           "pip install --no-cache-dir --no-deps jax-md",
                           f"pip install --no-cache-dir --no-deps -e {ROOT}"],
              "install": steps, "seconds": round(sum(s["seconds"] for s in steps), 1),
              **measure(venv, direct_test), "jax_md_import": try_import(py, check)}
    result["nodeps_jaxmd"] = nodeps
    print(json.dumps({k: nodeps[k] for k in ("seconds", "venv_du_sh", "pip_list_packages",
                                             "jax_md_import")}), file=sys.stderr, flush=True)

    # 3. plus the smallest set that makes jax_md's __init__ import
    step = timed_pip(py, ["--no-deps", *JAXMD_IMPORT_MINIMUM])
    tests = sh([str(py), "-m", "pytest", "-q", "-x", "-p", "no:cacheprovider",
                "tests/test_neighbours.py"], cwd=ROOT)
    plus = {"command": "pip install --no-cache-dir --no-deps " + " ".join(JAXMD_IMPORT_MINIMUM),
            "install": step, "seconds": round(nodeps["seconds"] + step["seconds"], 1),
            **measure(venv, direct_test), "jax_md_import": try_import(py, check),
            "mpsjax_import": try_import(py, "import mpsjax"),
            "tests_neighbours": {"returncode": tests.returncode,
                                 "tail": tests.stdout.strip().splitlines()[-1:]}}
    result["nodeps_jaxmd_plus"] = plus
    print(json.dumps({k: plus[k] for k in ("seconds", "venv_du_sh", "pip_list_packages",
                                           "jax_md_import", "tests_neighbours")}),
          file=sys.stderr, flush=True)
    if not args.keep:
        shutil.rmtree(venv)

    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(result, indent=2) + "\n")
    print(f"wrote {args.out}", file=sys.stderr)


if __name__ == "__main__":
    main()
