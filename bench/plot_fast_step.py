"""Figure of the fast C step from ``bench/results/codegen.json`` (one run of bench_codegen.py).

    python bench/plot_fast_step.py [--json bench/results/codegen.json] [--out docs/figures/fast_step.png]

Left: one RK4 step, CasADi-generated C, the fast C step (also with the elevator changing every
step, so its cached blocks are rebuilt every step) and JSBSim c172x (same run).
Middle: flops per RK4 step of both C steps. Right: the gap between 7000 fast steps and CasADi's
step over 70 s of the spin, both spin directions (round-off growth).
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

HERE = Path(__file__).resolve().parent


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--json", default=str(HERE / "results" / "codegen.json"))
    ap.add_argument("--out", default=str(HERE.parent / "docs" / "figures" / "fast_step.png"))
    args = ap.parse_args(argv)
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    d = json.loads(Path(args.json).read_text())
    st = d["rk4_step_s"]
    labels = ["CasADi C spin_rk4", "fast C spin_rk4_fast", "fast C, de changing\nevery step",
              "JSBSim c172x run()"]
    vals = [1e6 * st["c_loop"], 1e6 * st["fast_c_loop"], 1e6 * st["fast_c_loop_changing_controls"],
            1e6 * st["jsbsim_run_python"]]
    fig, axes = plt.subplots(1, 3, figsize=(15, 4.0))
    ax = axes[0]
    bars = ax.barh(labels, vals, color=["#888888", "#1f77b4", "#6baed6", "#ff7f0e"])
    ax.bar_label(bars, [f"{v:.1f} µs" for v in vals], padding=3)
    ax.set_xlabel("one step, µs (median)")
    ax.set_xlim(0, 1.25 * max(vals))
    ax.invert_yaxis()
    ax.set_title(f"one RK4 step (same run; load average {d['machine']['load_average_1_5_15'][0]:.1f})")
    ax = axes[1]
    fl = [d["arithmetic"]["rk4_flops"], d["arithmetic_fast"]["flops_per_step"]]
    bars = ax.barh(labels[:2], fl, color=["#888888", "#1f77b4"])
    ax.bar_label(bars, [f"{v:,.0f}" for v in fl], padding=3)
    ax.set_xlabel("flops per RK4 step (thousands)")
    ax.xaxis.set_major_formatter(plt.FuncFormatter(lambda v, _: f"{v / 1000:.0f}"))
    ax.set_xlim(0, 1.3 * max(fl))
    ax.invert_yaxis()
    ax.set_title("arithmetic")
    ax = axes[2]
    g = d["fast_vs_casadi_gap_70s"]
    for name in ("starboard", "port"):
        ax.semilogy(g["t_s"], g[name], label=f"{name} spin")
    ax.axhline(1e-12, color="k", lw=0.8, ls="--", label="1e-12")
    ax.set_xlabel("t, s")
    ax.set_ylabel("max so far of |fast − CasADi| / range")
    ax.set_title("70 s of the spin, dt 0.01 s")
    ax.legend(loc="lower right")
    fig.tight_layout()
    fig.savefig(args.out, dpi=110)
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
