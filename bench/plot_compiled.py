"""Figure of the compiled-optimisation rows of ``bench/results/all.json`` (one run of run_all.py).

    python bench/plot_compiled.py [--json bench/results/all.json] [--out docs/figures/compiled_benchmarks.png]

Left: recovery OCP solve time at N = 100 on the virtual machine, from compiled C and in rockit.
Right: wall time of ``spin-ocp recover`` with a cold cache, a warm cache and --no-compile.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

HERE = Path(__file__).resolve().parent


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--json", default=str(HERE / "results" / "all.json"))
    ap.add_argument("--out", default=str(HERE.parent / "docs" / "figures" / "compiled_benchmarks.png"))
    args = ap.parse_args(argv)
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    d = json.loads(Path(args.json).read_text())
    med = d["medians"]
    rec = med["recovery_solve_s"]
    n = max(int(k.split("_")[0]) for k in rec)
    labels, vals = ["virtual machine", "compiled C"], [rec[f"{n}_vm"], rec[f"{n}_compiled"]]
    if med.get("rockit_solve_s"):
        labels.append("rockit (VM)")
        vals.append(med["rockit_solve_s"])
    fig, axes = plt.subplots(1, 2, figsize=(11, 3.8))
    ax = axes[0]
    bars = ax.barh(labels, vals, color=["#888888", "#1f77b4", "#ff7f0e"][:len(vals)])
    ax.bar_label(bars, [f"{v:.1f} s" for v in vals], padding=3)
    ax.set_xlabel("Ipopt solve time, s")
    ax.set_title(f"recovery OCP, N = {n} (same problem, same guess)")
    ax.set_xlim(0, max(vals) * 1.25)
    ax.invert_yaxis()
    cli = med.get("cli_recover_s")
    ax = axes[1]
    if cli:
        lab = ["cold cache (compiles)", "warm cache", "--no-compile"]
        v = [cli["cold_cache_s"], cli["warm_cache_s"], cli["no_compile_s"]]
        bars = ax.barh(lab, v, color=["#d62728", "#1f77b4", "#888888"])
        ax.bar_label(bars, [f"{x:.0f} s" for x in v], padding=3)
        ax.set_xlim(0, max(v) * 1.25)
        ax.invert_yaxis()
    ax.set_xlabel("wall time of the command, s")
    ax.set_title("whole spin-ocp recover command, N = 100")
    m = d["machine"]
    la = m.get("load_average_before", [float("nan")])[0]
    fig.suptitle(f"{m['cpu_model']}, {m['cpu_count']} CPUs (shared; load {la:.1f} at the start). "
                 "SYNTHETIC Wamira-like tables", fontsize=9)
    fig.tight_layout()
    Path(args.out).parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(args.out, dpi=110)
    print(args.out)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
