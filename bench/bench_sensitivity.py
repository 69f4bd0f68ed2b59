"""Cost of one spin mode's full sensitivity set against the trims it replaces, in one run.

    python bench/bench_sensitivity.py [--repeats 5]

Rows (medians over repeats, same machine, same moment):
- one mode's sensitivities to every table node value (implicit-function theorem, 6 quantities);
- one re-trim with perturbed tables (Newton on the parametric model from the nominal trim, plus
  the eigenvalues), the unit of a finite-difference check;
- their ratio, and the cost of central differences over every node value (2 re-trims per node).
Never part of pytest.
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=5)
    args = ap.parse_args(argv)
    import casadi as ca

    from spin_ocp import load_aircraft
    from spin_ocp.uncertainty.sensitivity import spin_sensitivities
    from spin_ocp.units import DEG, ft2m

    ac = load_aircraft("wamira_like")
    u, h = np.array([-25 * DEG, -25 * DEG, 0.0, 0.0]), ft2m(10000.0)
    res, eng = spin_sensitivities(ac, u, h)
    flat = max(res, key=lambda s: s.values["alpha"])
    t_sens, t_trim = [], []
    vals = eng.tables.nominal_values["base"].copy()
    vals[(0, 0, 1, 5, 7, 5)] += 1e-6
    p = ca.DM(eng.tables.parameters({"base": vals}))
    for _ in range(args.repeats):
        t0 = time.perf_counter()
        eng.mode_sensitivity(flat.mode)
        t_sens.append(time.perf_counter() - t0)
        t0 = time.perf_counter()
        z, _ = eng.retrim(flat.z, u, h, p)
        eng.quantities(z, u, h, p)
        t_trim.append(time.perf_counter() - t0)
    n_nodes = sum(int(np.prod(l.node_shape)) for l in eng.tables.layouts.values())
    s, t = statistics.median(t_sens), statistics.median(t_trim)
    print(f"one mode, all {n_nodes} node values, 6 quantities: {s:.3f} s (build once: {eng.build_time_s:.2f} s)")
    print(f"one perturbed re-trim + eigenvalues: {t * 1e3:.1f} ms; ratio sensitivities / re-trim: {s / t:.1f}")
    print(f"central differences over every node value would take about {2 * n_nodes * t:.0f} s "
          f"({2 * n_nodes * t / s:.0f}x the exact set)")


if __name__ == "__main__":
    main()
