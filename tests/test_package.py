"""The package surface: the flat lazy API, progress bars, CasADi's messages kept away from the
user, and the Table-1 comparison only where an aircraft declares it."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
FLAT = {"load_aircraft": "spin_ocp.aircraft", "SpinModel": "spin_ocp.dynamics", "rectilinear_trim": "spin_ocp.trim",
        "simulate": "spin_ocp.simulate", "run_manoeuvre": "spin_ocp.manoeuvre",
        "find_spin_modes": "spin_ocp.spin.modes", "continue_spin": "spin_ocp.spin.continuation",
        "solve_recovery": "spin_ocp.recovery.solve", "generate_c": "spin_ocp.codegen"}


def test_flat_api_is_lazy_and_complete():
    """``import spin_ocp`` imports no CasADi (so builds nothing); each public name resolves to the
    object of its module, and ``spin_ocp.simulate`` stays the function once its module is imported."""
    code = ("import sys, spin_ocp as so\n"
            "assert 'casadi' not in sys.modules, 'casadi imported by import spin_ocp'\n"
            f"for name, mod in {FLAT!r}.items():\n"
            "    obj = getattr(so, name)\n"
            "    assert obj is getattr(sys.modules[mod], name) and obj.__module__ == mod, name\n"
            "import spin_ocp.simulate\n"
            "assert callable(so.simulate) and so.simulate is sys.modules['spin_ocp.simulate'].simulate\n"
            "assert set(so.__all__) >= set(" + repr(sorted(FLAT)) + ")\n")
    proc = subprocess.run([sys.executable, "-c", code], cwd=REPO, capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr
    import spin_ocp

    with pytest.raises(AttributeError, match="no_such_name"):
        spin_ocp.no_such_name  # noqa: B018


@pytest.mark.parametrize("given", [None, "2"])
def test_command_line_sets_blas_threads_before_numpy_loads_unless_given(given):
    """The command line's module sets OPENBLAS_NUM_THREADS to 1 before anything imports numpy
    (OpenBLAS reads it once, when it loads); a value the environment gives is kept."""
    import os

    env = {k: v for k, v in os.environ.items() if k != "OPENBLAS_NUM_THREADS"}
    if given is not None:
        env["OPENBLAS_NUM_THREADS"] = given
    code = ("import os, sys, importlib.abc\n"
            "class Watch(importlib.abc.MetaPathFinder):\n"
            "    def find_spec(self, name, path, target=None):\n"
            "        if name == 'numpy':\n"
            "            print('numpy', os.environ.get('OPENBLAS_NUM_THREADS'))\n"
            "        return None\n"
            "sys.meta_path.insert(0, Watch())\n"
            "import spin_ocp.cli\n")
    proc = subprocess.run([sys.executable, "-c", code], cwd=REPO, capture_output=True, text=True, env=env)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.splitlines()[0] == f"numpy {given or '1'}"


def test_progress_bars(capsys):
    from spin_ocp.progress import Silent, bars_on, progress, progress_enabled

    assert not bars_on()  # pytest's stderr is not a terminal: quiet by default
    bar = progress(range(4), desc="cells")
    assert isinstance(bar, Silent) and list(bar) == [0, 1, 2, 3] and bar.total == 4
    with progress_enabled(True):
        with progress(total=3, desc="demo bar", unit="cell") as live:
            live.update(2)
            live.echo(print, "a line beside the bar")
        assert list(progress(range(3), desc="loop")) == [0, 1, 2]
    with progress_enabled(True), progress_enabled(False):
        assert not bars_on()
    assert bars_on(True) and not bars_on(False)
    cap = capsys.readouterr()
    assert "demo bar" in cap.err and "2/3" in cap.err and "a line beside the bar" in cap.out


def test_casadi_messages_hidden(capsys):
    """A solve evaluated at NaN makes CasADi warn; inside the filter nothing of it reaches the user,
    while the program's own lines pass; with the filter off (--verbose) the warning shows."""
    import casadi as ca

    from spin_ocp.solver_output import casadi_messages_hidden

    x = ca.MX.sym("x")
    nlp = ca.nlpsol("s", "ipopt", {"x": x, "f": (x - 1) ** 2 + ca.sqrt(x)},
                    {"ipopt.print_level": 0, "print_time": False, "ipopt.sb": "yes"})
    with casadi_messages_hidden() as (out, err):
        print("own line")
        nlp(x0=float("nan"))
        print("own error line", file=sys.stderr)
    cap = capsys.readouterr()
    assert err.dropped >= 1 and "CasADi" not in cap.out + cap.err
    assert "own line" in cap.out and "own error line" in cap.err
    with casadi_messages_hidden(enabled=False):
        nlp(x0=float("nan"))
    assert "NaN detected" in capsys.readouterr().err


def test_port_spin_has_no_table1_block(tmp_path, capsys):
    """The Wamira-like aircraft declares the comparison, but dr = +25 deg (a port spin) is not the
    report's Table-1 setting: a plain modes table with its own controls, no Table-1 files."""
    from spin_ocp.cli import main

    out = tmp_path / "port"
    assert main(["spin-modes", "--aircraft", "wamira_like", "--de", "-25", "--dr", "25", "--da", "0",
                 "--altitude-ft", "10000", "--out", str(out)]) == 0
    text = capsys.readouterr().out
    assert "de -25 dr 25 da 0 deg" in text and "alpha    Om*" in text
    assert "Table 1" not in text and "FDSM" not in text and "Ref. 5" not in text and "de = dr = -25" not in text
    assert "data: SYNTHETIC data generated by spin_ocp's strip-theory model" in text
    assert not (out / "table1.json").exists() and not (out / "table1.md").exists()
    summary = json.loads((out / "summary.json").read_text())
    assert summary["controls"]["dr_deg"] == 25 and summary["modes"]
    assert all(m["Omega_radps"] < 0 for m in summary["modes"])  # port rudder, port spins


def test_table1_needs_the_declaration(aircraft):
    import dataclasses

    import numpy as np

    from spin_ocp.dynamics import SpinModel
    from spin_ocp.errors import InputError
    from spin_ocp.spin.modes import TABLE1_U, is_table1_setting, table1_comparison

    assert aircraft.table1 and is_table1_setting(aircraft, TABLE1_U) and is_table1_setting(aircraft, TABLE1_U[:3])
    assert not is_table1_setting(aircraft, TABLE1_U * np.array([1, -1, 1, 1]))  # port spin
    assert not is_table1_setting(aircraft, TABLE1_U + np.array([0, 0, 1e-3, 0]))
    undeclared = dataclasses.replace(aircraft, table1=False)
    assert not is_table1_setting(undeclared, TABLE1_U)
    with pytest.raises(InputError, match="does not declare"):
        table1_comparison(SpinModel(undeclared))
