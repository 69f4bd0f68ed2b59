"""JSBSim speed anchor: median wall time of one ``FGFDMExec.run()`` step and of a 70 s flight.

Two models: the linear-aero twin of SpinModel (tests/jsbsim_model, no engine, no FCS) and a
shipped JSBSim aircraft (default 'c172x', with its engine, FCS and gear). Other benchmarks
can quote their times as ratios to these numbers.

    python bench/bench_jsbsim_anchor.py [--repeats 5] [--aircraft c172x] [--dt 0.0041667]
"""

from __future__ import annotations

import argparse
import importlib.util
import statistics
import time
from pathlib import Path

from machine import machine_line

REPO = Path(__file__).resolve().parent.parent
MODEL_DIR = REPO / "tests" / "jsbsim_model"


def _linear_module():
    spec = importlib.util.spec_from_file_location("jsbsim_linear", MODEL_DIR / "jsbsim_linear.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def _make(model, dt):
    """A ready FGFDMExec (after run_ic) for 'spin_linear' or a shipped aircraft name."""
    import jsbsim

    if model == "spin_linear":
        J = _linear_module()
        fdm = J.make_fdm(MODEL_DIR, dt=dt)
        J.set_controls(fdm)
        # a spin-like tumbling state, as in tests/test_jsbsim_crosscheck.py
        J.set_ic(fdm, V=40.0, alpha=0.785, beta=-0.087, p=1.5, q=0.3, r=2.0, phi=0.2, theta=-0.7,
                 psi=1.0, altitude=3000.0)
        return fdm
    fdm = jsbsim.FGFDMExec(jsbsim.get_default_root_dir(), None)
    fdm.set_debug_level(0)
    if not fdm.load_model(model):
        raise RuntimeError(f"JSBSim could not load the shipped aircraft {model!r}")
    fdm.set_dt(dt)
    fdm["ic/h-sl-ft"] = 5000.0
    fdm["ic/vc-kts"] = 100.0
    fdm["ic/gamma-deg"] = 0.0
    fdm.run_ic()
    fdm["propulsion/set-running"] = -1
    fdm["fcs/throttle-cmd-norm"] = 0.7
    fdm["fcs/mixture-cmd-norm"] = 0.9
    return fdm


def jsbsim_step_time(model="spin_linear", dt=1 / 240, repeats=5, steps=2000, flight_s=70.0):
    """Median wall times (s) for ``model``: {'step': one run() call, 'flight': flying flight_s}.

    'step' is the median over ``repeats`` of (time of ``steps`` run() calls) / steps; 'flight'
    the median over ``repeats`` of a fresh flight of flight_s seconds (model load excluded).
    """
    step_t, flight_t = [], []
    for _ in range(repeats):
        fdm = _make(model, dt)
        t0 = time.perf_counter()
        for _ in range(steps):
            fdm.run()
        step_t.append((time.perf_counter() - t0) / steps)
        fdm = _make(model, dt)
        n = int(round(flight_s / dt))
        t0 = time.perf_counter()
        for _ in range(n):
            fdm.run()
        flight_t.append(time.perf_counter() - t0)
    return {"model": model, "dt": dt, "step": statistics.median(step_t),
            "flight": statistics.median(flight_t), "flight_s": flight_s, "repeats": repeats}


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--aircraft", default="c172x", help="shipped JSBSim aircraft for the second row")
    ap.add_argument("--dt", type=float, default=1 / 240)
    a = ap.parse_args(argv)
    print("machine:", machine_line())
    for model in ("spin_linear", a.aircraft):
        r = jsbsim_step_time(model, dt=a.dt, repeats=a.repeats)
        print(f"{model:12s} dt {r['dt']:.6f} s: median step {r['step'] * 1e6:8.2f} us, "
              f"median {r['flight_s']:g} s flight {r['flight'] * 1e3:8.1f} ms "
              f"({r['flight_s'] / r['flight']:.0f}x real time), {r['repeats']} repeats")


if __name__ == "__main__":
    main()
