"""The package as users get it: sdist -> wheel -> a fresh virtual environment, run from elsewhere.

The shipped aircraft must travel inside the wheel (``spin_ocp/tables``, copied from the
repository's ``tables/`` at build time), so an installed spin_ocp finds ``wamira_like`` with no
clone in sight and gives the same trim as the clone. Everything is built and installed under
pytest's tmp folder; the test venv reaches the already-installed dependencies (casadi, numpy, ...)
through a ``.pth`` line, and spin_ocp itself only from the wheel.
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import sysconfig
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
SOURCES = ("pyproject.toml", "setup.py", "MANIFEST.in", "README.md", "LICENSE", "spin_ocp", "tables", "problems")


def _run(cmd, cwd):
    """Run ``cmd`` in ``cwd`` with no PYTHONPATH or SPIN_OCP_TABLES pointing back at the clone."""
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "SPIN_OCP_TABLES")}
    proc = subprocess.run([str(c) for c in cmd], cwd=cwd, capture_output=True, text=True, env=env)
    assert proc.returncode == 0, f"{' '.join(map(str, cmd))} failed:\n{proc.stdout[-3000:]}\n{proc.stderr[-3000:]}"
    return proc


@pytest.fixture(scope="module")
def installed(tmp_path_factory):
    """A venv with spin_ocp installed from a wheel that was built from the sdist (PyPA ``build``)."""
    root = tmp_path_factory.mktemp("wheel")
    src = root / "src"
    src.mkdir()
    for name in SOURCES:  # a copy, so the build writes nothing into the repository
        p = REPO / name
        if p.is_dir():
            shutil.copytree(p, src / name, ignore=shutil.ignore_patterns("__pycache__", "*.pyc"))
        else:
            shutil.copy(p, src / name)
    # python -m build: the sdist first, then the wheel built from that sdist
    _run([sys.executable, "-m", "build", "--outdir", root / "dist", src], root)
    wheel = next((root / "dist").glob("spin_ocp-*.whl"))
    venv = root / "venv"
    _run([sys.executable, "-m", "venv", venv], root)
    py = venv / "bin" / "python"
    purelib = Path(_run([py, "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])"], root).stdout.strip())
    (purelib / "spin_ocp_test_deps.pth").write_text(sysconfig.get_paths()["purelib"] + "\n")
    _run([py, "-m", "pip", "install", "-q", "--no-deps", "--no-index", wheel], root)
    return {"root": root, "venv": venv, "purelib": purelib, "wheel": wheel}


@pytest.mark.slow
def test_wheel_carries_the_aircraft(installed):
    import zipfile

    names = zipfile.ZipFile(installed["wheel"]).namelist()
    for f in ("aircraft.toml", "metadata.toml", "MODEL.md", "processed/damping.csv"):
        assert f"spin_ocp/tables/wamira_like/{f}" in names
    shipped = sorted(p.relative_to(REPO / "tables").as_posix() for p in (REPO / "tables").rglob("*") if p.is_file()
                     and "__pycache__" not in p.parts)
    packaged = sorted(n[len("spin_ocp/tables/"):] for n in names if n.startswith("spin_ocp/tables/"))
    assert packaged == shipped
    problems = sorted(p.name for p in (REPO / "problems").glob("*.toml"))
    assert problems and sorted(n.rsplit("/", 1)[1] for n in names if n.startswith("spin_ocp/problems/")) == problems


@pytest.mark.slow
def test_wheel_declares_its_licence_and_carries_its_text(installed):
    import zipfile

    zf = zipfile.ZipFile(installed["wheel"])
    meta = next(n for n in zf.namelist() if n.endswith(".dist-info/METADATA"))
    headers = zf.read(meta).decode().split("\n\n", 1)[0].splitlines()
    assert "License-Expression: BSD-3-Clause" in headers
    text = next(n for n in zf.namelist() if n.endswith(".dist-info/licenses/LICENSE"))
    assert zf.read(text) == (REPO / "LICENSE").read_bytes()


@pytest.mark.slow
def test_installed_package_trims_from_another_directory(installed, model):
    from spin_ocp.trim import rectilinear_trim
    from spin_ocp.units import ft2m, kt2mps

    work = installed["root"] / "elsewhere"
    work.mkdir()
    where = _run([installed["venv"] / "bin" / "python", "-c",
                  "import spin_ocp, spin_ocp.aircraft as a; print(spin_ocp.__file__); print(a.TABLES_DIR); "
                  "print(a.find_problem_file('problems/uncertainty_default.toml'))"], work)
    module, tables, problem = (Path(s) for s in where.stdout.split())
    assert all(p.is_relative_to(installed["purelib"]) for p in (module, tables, problem))
    _run([installed["venv"] / "bin" / "spin-ocp", "trim", "rectilinear", "--aircraft", "wamira_like",
          "--speed-kt", "90", "--altitude-ft", "10000", "--thrust", "0", "--out", "trim"], work)
    got = json.loads((work / "trim" / "summary.json").read_text())
    ref = rectilinear_trim(model, kt2mps(90), ft2m(10000), 0.0)
    assert got["trimmed"] and got["residual_norm"] <= 1e-9
    for key, v in (("alpha_deg", ref.alpha), ("de_deg", ref.de), ("dr_deg", ref.dr), ("da_deg", ref.da)):
        assert abs(got[key] - v * 180 / 3.141592653589793) < 1e-6, key
