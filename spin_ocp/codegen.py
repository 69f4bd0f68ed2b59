"""Self-contained C code of the spin model: dynamics, Jacobians, RK4 step, outputs, trim residual.

:func:`generate_c` writes, into one folder,

* ``spin_ocp_model_gen.c`` / ``spin_ocp_model_gen.h`` -- CasADi's ``CodeGenerator`` output, one C
  file holding every function below (the B-spline tables are embedded as constant arrays, so
  the C code needs no CasADi runtime, only ``libm``);
* ``spin_ocp_model.h`` -- the header to include: state/control/output layout (names, units,
  indices, generated from :mod:`spin_ocp.dynamics`), sign conventions, the data provenance
  (SYNTHETIC for the shipped aircraft) and the function signatures;
* ``Makefile`` (``gcc -O3 -fPIC``: ``libspin_ocp_model.so``, ``example_spin``, ``bench_rk4``);
* ``example_spin.c`` -- integrates 5 s of a developed spin with ``spin_rk4``;
* ``bench_rk4.c`` -- times ``spin_rk4`` in a C loop (ns/step), used by ``bench/bench_codegen.py``;
* ``spin_ocp_fast.c`` / ``spin_ocp_fast.h`` -- ``spin_rk4_fast``, the same RK4 step written for
  speed (:mod:`spin_ocp.codegen_fast`: shared bases, cached control-contracted table blocks),
  built as ``libspin_ocp_fast.so``, and ``bench_rk4_fast.c`` that times it;
* ``manifest.json`` -- which functions the C file holds, for :func:`load`.

Generated functions (CasADi calling convention ``int f(const double** arg, double** res,
casadi_int* iw, double* w, int mem)``, returns 0 on success):

============== ======================================= ==========================================
name           inputs                                  outputs
============== ======================================= ==========================================
spin_f         x[13], u[4]                             xdot[13]
spin_f_jac     x[13], u[4]                             A[13x13] = dxdot/dx, B[13x4] = dxdot/du
                                                       (dense, column-major)
spin_rk4       x[13], u[4], dt[1]                      x_next[13] (one classical RK4 step)
spin_outputs   x[13], u[4]                             y[30] (``OUTPUT_NAMES``)
spin_residual  z[6]=(V,alpha,beta,Omega,theta,phi),    res[6], the steady-spin trim residual of
               u[4], altitude[1]                       :func:`spin_ocp.spin.trim.spin_residual_function`
============== ======================================= ==========================================

``spin_residual`` is generated only when :mod:`spin_ocp.spin.trim` provides it and it can be
code-generated; otherwise it is left out with a logged note (see ``manifest.json``).
"""

from __future__ import annotations

import json
import math
import shutil
import subprocess
from pathlib import Path

from .codegen_fast import FAST_BENCH, FAST_C, FAST_HEADER, FAST_LIBRARY
from .errors import SpinOcpError
from .results import output_dir


GEN_BASENAME = "spin_ocp_model_gen"
C_FILE = GEN_BASENAME + ".c"
GEN_HEADER = GEN_BASENAME + ".h"
HEADER = "spin_ocp_model.h"
MAKEFILE = "Makefile"
EXAMPLE = "example_spin.c"
BENCH = "bench_rk4.c"
MANIFEST = "manifest.json"
LIBRARY = "libspin_ocp_model.so"
FAST_FILES = (FAST_C, FAST_HEADER, FAST_BENCH)  # the fast step, written by spin_ocp.codegen_fast
FILES = (C_FILE, GEN_HEADER, HEADER, MAKEFILE, EXAMPLE, BENCH, MANIFEST) + FAST_FILES
FUNCTION_NAMES = ("spin_f", "spin_f_jac", "spin_rk4", "spin_outputs", "spin_residual")

#: units of the model outputs (``spin_ocp.dynamics.OUTPUT_NAMES``), same spelling as STATE_UNITS
OUTPUT_UNITS = {
    "omega_star": "", "Omega": "radps", "omega_residual": "radps", "alpha_dot": "radps",
    "beta_dot": "radps", "phi": "rad", "theta": "rad", "psi": "rad", "gamma": "rad", "track": "rad",
    "nz": "g", "ny": "g", "nx": "g", "qbar": "Pa", "p_rot": "radps", "q_rot": "radps",
    "r_rot": "radps", "p_dist": "radps", "q_dist": "radps", "r_dist": "radps",
    "Cx": "", "Cy": "", "Cz": "", "Cl": "", "Cm": "", "Cn": "", "CL": "", "CD": "",
    "quat_norm": "", "sink_rate": "mps",
}

#: the example's spin-like initial condition (near the steady starboard spin), SI/rad
EXAMPLE_SPIN = {"V": 45.0, "alpha_deg": 49.0, "beta_deg": -5.0, "Omega": 2.7, "theta_deg": -40.0,
                "phi_deg": 0.0, "psi_deg": 0.0, "altitude": 3000.0, "de_deg": -25.0, "dr_deg": -25.0,
                "da_deg": 0.0, "thrust": 0.0}
EXAMPLE_DT, EXAMPLE_DURATION, EXAMPLE_PRINT_EVERY = 0.01, 5.0, 0.5


class CodegenError(SpinOcpError):
    """C code generation, compilation or loading failed; the message says what to try."""


# ------------------------------------------------------------------------------------------------
def build_functions(aircraft, model=None):
    """The CasADi Functions that go into the C file, as a dict name -> ``casadi.Function``.

    These are also the Python references the tests compare the compiled code with.
    ``spin_residual`` is included only if :mod:`spin_ocp.spin.trim` provides it.
    """
    import casadi as ca

    from .dynamics import SpinModel

    model = model if model is not None else SpinModel(aircraft)
    x, u, dt = ca.MX.sym("x", 13), ca.MX.sym("u", 4), ca.MX.sym("dt")
    xdot = model.f(x, u)
    funs = {"spin_f": ca.Function("spin_f", [x, u], [xdot], ["x", "u"], ["xdot"])}
    funs["spin_f_jac"] = ca.Function("spin_f_jac", [x, u], [ca.densify(ca.jacobian(xdot, x)),
                                                            ca.densify(ca.jacobian(xdot, u))],
                                     ["x", "u"], ["A", "B"])
    f = model.f
    k1 = f(x, u)
    k2 = f(x + dt / 2 * k1, u)
    k3 = f(x + dt / 2 * k2, u)
    k4 = f(x + dt * k3, u)
    funs["spin_rk4"] = ca.Function("spin_rk4", [x, u, dt], [x + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)],
                                   ["x", "u", "dt"], ["x_next"])
    funs["spin_outputs"] = ca.Function("spin_outputs", [x, u], [model.outputs(x, u)], ["x", "u"], ["y"])
    funs["spin_residual"] = residual_function(model)
    return funs


def residual_function(model):
    """``spin_residual`` from :mod:`spin_ocp.spin.trim`, named ``spin_residual`` for the C file."""
    from .spin.trim import spin_residual_function

    fun = spin_residual_function(model)
    if fun.name() != "spin_residual":
        # the C symbol is the Function's name; wrap so it is always spin_residual
        fun = _renamed(fun, "spin_residual")
    return fun


def _renamed(fun, name):
    import casadi as ca

    args = [ca.MX.sym(fun.name_in(i), fun.sparsity_in(i)) for i in range(fun.n_in())]
    return ca.Function(name, args, fun(*args), fun.name_in(), fun.name_out())


def example_initial_state(aircraft):
    """(x0, u0, description) of the example: V 45 m/s, alpha 49 deg, beta -5 deg, theta -40 deg,
    body rates of a rotation Omega = 2.7 rad/s about the vertical (clockwise seen from above,
    the starboard spin: p > 0, r > 0), altitude 3000 m, de = dr = -25 deg."""
    import numpy as np

    from .dynamics import make_state
    from .frames import dcm_body_from_ned

    s, d = EXAMPLE_SPIN, math.radians
    phi, theta, psi = d(s["phi_deg"]), d(s["theta_deg"]), d(s["psi_deg"])
    x = make_state(s["V"], d(s["alpha_deg"]), d(s["beta_deg"]), phi=phi, theta=theta, psi=psi,
                   altitude=s["altitude"])
    C = np.array(dcm_body_from_ned(*x[6:10]), float)
    x[3:6] = s["Omega"] * C[:, 2]  # spin axis = NED down, in body axes
    u = np.array([d(s["de_deg"]), d(s["dr_deg"]), d(s["da_deg"]), s["thrust"]])
    for name, val in zip(("de", "dr", "da"), u[:3]):
        aircraft.controls.check(name, val, where="example_spin: ")
    return x, u


# ------------------------------------------------------------------------------------------------
def generate_c(aircraft, out_dir, force=False) -> dict:
    """Write the self-contained C code of ``aircraft``'s spin model into ``out_dir``.

    Returns a dict role -> Path: ``c``, ``gen_header``, ``header``, ``makefile``, ``example``,
    ``bench``, ``fast_c``, ``fast_header``, ``fast_bench``, ``manifest``. Refuses to overwrite
    existing files unless ``force``.
    """
    import casadi as ca

    from . import codegen_fast
    from .dynamics import SpinModel

    out = output_dir(out_dir, FILES + (LIBRARY, FAST_LIBRARY), force)
    model = SpinModel(aircraft)
    codegen_fast.check_model(model)
    funs = build_functions(aircraft, model)
    notes = []
    text = _generate(ca, out, funs, aircraft)
    if "#error" in text:
        raise CodegenError(f"{out / C_FILE} contains '#error': a function of the model cannot be "
                           "code-generated; look for rootfinder('newton') or external calls in it")
    x0, u0 = example_initial_state(aircraft)
    paths = {"c": out / C_FILE, "gen_header": out / GEN_HEADER}
    paths["header"] = _write(out / HEADER, header_text(aircraft, funs))
    paths["makefile"] = _write(out / MAKEFILE, MAKEFILE_TEXT)
    paths["example"] = _write(out / EXAMPLE, example_text(x0, u0))
    paths["bench"] = _write(out / BENCH, BENCH_TEXT)
    paths.update(codegen_fast.write(model, out))
    manifest = {"aircraft": aircraft.name, "label": aircraft.label, "synthetic": aircraft.synthetic,
                "provenance": aircraft.provenance, "casadi": ca.__version__,
                "functions": list(funs), "notes": notes, "library": LIBRARY,
                "fast_step": {"library": FAST_LIBRARY, "functions": ["spin_f_fast", "spin_rk4_fast",
                                                                     "spin_simulate_fast"]},
                "example_x0": [float(v) for v in x0], "example_u0": [float(v) for v in u0]}
    paths["manifest"] = _write(out / MANIFEST, json.dumps(manifest, indent=2) + "\n")
    return paths


def _generate(ca, out, funs, aircraft):
    gen = ca.CodeGenerator(C_FILE, {"with_header": True})
    for fun in funs.values():
        gen.add(fun)
    gen.generate(str(out) + "/")
    banner = ("/* spin_ocp.codegen: spin model of '%s'. %s\n * Provenance: %s\n * Documented interface: "
              + HEADER + ". */\n") % (aircraft.name, _c_comment(aircraft.label), _c_comment(aircraft.provenance))
    for name in (GEN_HEADER, C_FILE):
        (out / name).write_text(banner + (out / name).read_text())
    return (out / C_FILE).read_text()


def _write(path, text):
    path.write_text(text)
    return path


def build(out_dir, opt="-O3", targets=("all",), timeout=900) -> Path:
    """Run ``make`` in ``out_dir`` (``OPT`` overrides the optimisation flag); returns the .so path."""
    out = Path(out_dir)
    if not (out / MAKEFILE).exists():
        raise CodegenError(f"{out} has no Makefile; run generate_c(aircraft, '{out}') or "
                           f"'spin-ocp codegen --out {out}' first")
    if shutil.which("make") is None or shutil.which("gcc") is None:
        raise CodegenError("building needs 'make' and 'gcc' on PATH; install them, or compile "
                           f"{C_FILE} yourself: gcc -O3 -fPIC -shared {C_FILE} -o {LIBRARY} -lm")
    cmd = ["make", "-C", str(out), f"OPT={opt}", *targets]
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=timeout)
    if proc.returncode != 0:
        tail = "\n".join((proc.stdout + proc.stderr).strip().splitlines()[-20:])
        raise CodegenError(f"'{' '.join(cmd)}' failed (exit {proc.returncode}):\n{tail}\n"
                           "check that gcc works, or regenerate the folder with --force")
    return out / LIBRARY


def load(out_dir) -> dict:
    """The compiled functions as ``casadi.external`` Functions, dict name -> Function."""
    import casadi as ca

    out = Path(out_dir).resolve()
    so = out / LIBRARY
    if not so.exists():
        raise CodegenError(f"{so} does not exist; build it with spin_ocp.codegen.build('{out}') "
                           f"or 'spin-ocp codegen --out {out} --build --force'")
    names = json.loads((out / MANIFEST).read_text())["functions"] if (out / MANIFEST).exists() \
        else list(FUNCTION_NAMES[:4])
    return {n: ca.external(n, str(so)) for n in names}


# ------------------------------------------------------------------------------------------------
def _c_comment(text):
    return text.replace("*/", "* /")


def _ident(name):
    return "".join(ch if ch.isalnum() else "_" for ch in name).upper()


def header_text(aircraft, funs):
    """The documented header ``spin_ocp_model.h`` (layout generated from spin_ocp.dynamics)."""
    import casadi as ca

    from .dynamics import CONTROL_NAMES, CONTROL_UNITS, OUTPUT_NAMES, STATE_NAMES, STATE_UNITS

    def block(prefix, names, units, what):
        lines = [f"/* {what}: index, name, unit */"]
        for i, (n, un) in enumerate(zip(names, units)):
            lines.append(f"#define SPIN_{prefix}_{_ident(n):<16} {i:3d}  /* {n} [{un or '-'}] */")
        lines.append(f"#define SPIN_N{prefix} {len(names)}")
        lines.append(f"static const char* const SPIN_{prefix}_NAMES[SPIN_N{prefix}] = "
                     "{" + ", ".join(f'"{n}"' for n in names) + "};")
        lines.append(f"static const char* const SPIN_{prefix}_UNITS[SPIN_N{prefix}] = "
                     "{" + ", ".join(f'"{un}"' for un in units) + "};")
        return "\n".join(lines)

    out_units = [OUTPUT_UNITS.get(n, "?") for n in OUTPUT_NAMES]
    sig = []
    for name, fun in funs.items():
        ins = ", ".join(f"{fun.name_in(i)}[{_shape(fun.sparsity_in(i))}]" for i in range(fun.n_in()))
        outs = ", ".join(f"{fun.name_out(i)}[{_shape(fun.sparsity_out(i))}]" for i in range(fun.n_out()))
        sig.append(f" *   {name:<14} ({ins}) -> ({outs})")
    missing = [n for n in FUNCTION_NAMES if n not in funs]
    data = ("SYNTHETIC aerodynamic data: NOT the real aircraft's wind-tunnel data."
            if aircraft.synthetic else "Aerodynamic data as provided with the aircraft definition.")
    has = "\n".join(f"#define SPIN_OCP_HAS_{n[5:].upper()} {int(n in funs)}" for n in FUNCTION_NAMES)
    return f"""/* spin_ocp_model.h -- C interface of the spin_ocp flight dynamic spin model.
 *
 * Generated by spin_ocp.codegen (casadi {ca.__version__}); regenerate, do not edit.
 *
 * Aircraft: {_c_comment(aircraft.name)} -- {_c_comment(aircraft.label)}
 * {data}
 * Provenance: {_c_comment(aircraft.provenance)}
 *
 * Units: SI and radians throughout (m, s, kg, N, rad, rad/s).
 * Sign conventions:
 *   Body axes x forward, y starboard, z down; p, q, r body rates (rad/s).
 *   Attitude quaternion q0..q3, scalar first, rotates NED axes into body axes (C_BN).
 *   Position: north, east (m), altitude (m, positive up).
 *   de elevator: positive trailing edge down.  dr rudder: positive trailing edge to port
 *   (dr < 0 yaws the nose right).  da aileron: positive right aileron down.  thrust (N) along
 *   body x through the c.g.  Omega (spin rate about the flight path) positive clockwise seen
 *   from above: with dr < 0 the starboard spin (p > 0, r > 0, beta < 0).
 *   Tables are held constant beyond their padded domain (see spin_ocp.aerodata.interpolants).
 *
 * Functions (CasADi calling convention, see spin_ocp_model_gen.h):
 *   int NAME(const casadi_real** arg, casadi_real** res, casadi_int* iw, casadi_real* w, int mem);
 *   returns 0 on success. Size the work arrays with NAME_work(&n_arg, &n_res, &n_iw, &n_w)
 *   (arg needs n_arg >= n_in entries, res n_res >= n_out), bracket use with
 *   NAME_incref()/NAME_decref() and mem = NAME_checkout() ... NAME_release(mem).
 *   Matrices are dense, column-major.
{chr(10).join(sig)}
 *   spin_f_jac: A = d xdot / d x (13x13), B = d xdot / d u (13x4).
 *   spin_rk4:   one classical Runge-Kutta 4 step of length dt (s) with u held constant.
 *   spin_residual (if present): z = (V, alpha, beta, Omega, theta, phi), u[4], altitude[1]
 *              -> res[6], the steady-spin trim residual of spin_ocp.spin.trim.
 *   The same RK4 step, about 10x cheaper and equal to rounding: spin_rk4_fast in
 *   spin_ocp_fast.h (library libspin_ocp_fast.so; a caller-owned workspace, no CasADi convention).
""" + (f" * Not generated here: {', '.join(missing)} (see manifest.json notes).\n" if missing else "") + f""" */
#ifndef SPIN_OCP_MODEL_H
#define SPIN_OCP_MODEL_H

#include "{GEN_HEADER}"

#define SPIN_OCP_SYNTHETIC_DATA {int(bool(aircraft.synthetic))}
#define SPIN_OCP_AIRCRAFT "{aircraft.name}"
{has}

{block("X", STATE_NAMES, STATE_UNITS, "State x")}

{block("U", CONTROL_NAMES, CONTROL_UNITS, "Control u")}

{block("Y", OUTPUT_NAMES, out_units, "Outputs y of spin_outputs (g = load factor in units of g0)")}

#endif /* SPIN_OCP_MODEL_H */
"""


def _shape(sp):
    return f"{sp.size1()}x{sp.size2()}" if sp.size2() > 1 else f"{sp.size1()}"


def _c_array(values):
    return "{" + ", ".join(f"{float(v):.17g}" for v in values) + "}"


MAKEFILE_TEXT = f"""# Builds the spin_ocp model library and the example/bench programs. Generated by spin_ocp.codegen.
CC = gcc
OPT ?= -O3
CFLAGS = $(OPT) -fPIC
LDLIBS = -lm

all: {LIBRARY} example_spin bench_rk4 {FAST_LIBRARY} bench_rk4_fast

{LIBRARY}: {C_FILE} {GEN_HEADER}
\t$(CC) $(CFLAGS) -shared -o $@ {C_FILE} $(LDLIBS)

example_spin: {EXAMPLE} {HEADER} {LIBRARY}
\t$(CC) $(CFLAGS) -Wall -o $@ {EXAMPLE} -L. -lspin_ocp_model -Wl,-rpath,'$$ORIGIN' $(LDLIBS)

bench_rk4: {BENCH} {HEADER} {LIBRARY}
\t$(CC) $(CFLAGS) -Wall -o $@ {BENCH} -L. -lspin_ocp_model -Wl,-rpath,'$$ORIGIN' $(LDLIBS)

{FAST_LIBRARY}: {FAST_FILES[0]} {FAST_FILES[1]}
\t$(CC) $(CFLAGS) -shared -o $@ {FAST_FILES[0]} $(LDLIBS)

bench_rk4_fast: {FAST_FILES[2]} {FAST_FILES[1]} {FAST_LIBRARY}
\t$(CC) $(CFLAGS) -Wall -o $@ {FAST_FILES[2]} -L. -lspin_ocp_fast -Wl,-rpath,'$$ORIGIN' $(LDLIBS)

clean:
\trm -f {LIBRARY} example_spin bench_rk4 {FAST_LIBRARY} bench_rk4_fast

.PHONY: all clean
"""


def example_text(x0, u0):
    """C source of ``example_spin.c`` with the initial state and controls as constants."""
    n_print = int(round(EXAMPLE_PRINT_EVERY / EXAMPLE_DT))
    n_steps = int(round(EXAMPLE_DURATION / EXAMPLE_DT))
    s = EXAMPLE_SPIN
    return f"""/* example_spin.c -- integrate {EXAMPLE_DURATION:g} s of a developed spin with spin_rk4 (dt = {EXAMPLE_DT:g} s).
 * Initial state near the steady starboard spin, computed by spin_ocp.codegen.example_initial_state:
 * V {s['V']:g} m/s, alpha {s['alpha_deg']:g} deg, beta {s['beta_deg']:g} deg, theta {s['theta_deg']:g} deg,
 * body rates of Omega = {s['Omega']:g} rad/s about the vertical, altitude {s['altitude']:g} m;
 * controls de = {s['de_deg']:g} deg, dr = {s['dr_deg']:g} deg, da = {s['da_deg']:g} deg, thrust {s['thrust']:g} N.
 * Prints t and the state (SI/rad) every {EXAMPLE_PRINT_EVERY:g} s. Exit code 1 on an evaluation error.
 */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include "{HEADER}"

int main(void) {{
  const casadi_real x0[SPIN_NX] = {_c_array(x0)};
  const casadi_real u[SPIN_NU] = {_c_array(u0)};
  const casadi_real dt = {EXAMPLE_DT!r};
  const int n_steps = {n_steps}, print_every = {n_print};
  casadi_real x[SPIN_NX], x_next[SPIN_NX];
  casadi_int n_arg, n_res, n_iw, n_w;
  int k, i, mem;

  spin_rk4_work(&n_arg, &n_res, &n_iw, &n_w);
  const casadi_real** arg = malloc(n_arg * sizeof(*arg));
  casadi_real** res = malloc(n_res * sizeof(*res));
  casadi_int* iw = malloc((n_iw > 0 ? n_iw : 1) * sizeof(*iw));
  casadi_real* w = malloc((n_w > 0 ? n_w : 1) * sizeof(*w));
  if (!arg || !res || !iw || !w) {{ fprintf(stderr, "out of memory\\n"); return 1; }}
  spin_rk4_incref();
  mem = spin_rk4_checkout();

  memcpy(x, x0, sizeof(x));
  printf("t");
  for (i = 0; i < SPIN_NX; ++i) printf(" %s", SPIN_X_NAMES[i]);
  printf("\\n");
  for (k = 0; k <= n_steps; ++k) {{
    if (k % print_every == 0) {{
      printf("%.2f", k * dt);
      for (i = 0; i < SPIN_NX; ++i) printf(" %.10g", x[i]);
      printf("\\n");
    }}
    if (k == n_steps) break;
    arg[0] = x; arg[1] = u; arg[2] = &dt;
    res[0] = x_next;
    if (spin_rk4(arg, res, iw, w, mem)) {{ fprintf(stderr, "spin_rk4 failed at step %d\\n", k); return 1; }}
    memcpy(x, x_next, sizeof(x));
  }}

  spin_rk4_release(mem);
  spin_rk4_decref();
  free(arg); free(res); free(iw); free(w);
  return 0;
}}
"""


BENCH_TEXT = f"""/* bench_rk4.c -- time spin_rk4 in a C loop. Usage: bench_rk4 [n_steps] [repeats] [dt]
 * Integrates n_steps steps from the example's spin state (repeats times) and prints one line
 * per repeat: "ns_per_step <value> total_s <value>", then the final state.
 */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>
#include "{HEADER}"

static double now(void) {{
  struct timespec ts;
  clock_gettime(CLOCK_MONOTONIC, &ts);
  return ts.tv_sec + 1e-9 * ts.tv_nsec;
}}

int main(int argc, char** argv) {{
  long n_steps = argc > 1 ? atol(argv[1]) : 7000;
  int repeats = argc > 2 ? atoi(argv[2]) : 5;
  casadi_real dt = argc > 3 ? atof(argv[3]) : 0.01;
  casadi_real x0[SPIN_NX], u[SPIN_NU], x[SPIN_NX], x_next[SPIN_NX];
  casadi_int n_arg, n_res, n_iw, n_w;
  int r, mem;
  long k;
  FILE* f = fopen("bench_state.txt", "r");
  /* initial state and controls: 17 numbers in bench_state.txt, else a level-flight fallback */
  memset(x0, 0, sizeof(x0)); memset(u, 0, sizeof(u));
  x0[SPIN_X_V] = 45; x0[SPIN_X_ALPHA] = 0.8; x0[SPIN_X_Q0] = 1; x0[SPIN_X_ALTITUDE] = 3000;
  if (f) {{
    for (k = 0; k < SPIN_NX; ++k) if (fscanf(f, "%lf", &x0[k]) != 1) return 2;
    for (k = 0; k < SPIN_NU; ++k) if (fscanf(f, "%lf", &u[k]) != 1) return 2;
    fclose(f);
  }}
  spin_rk4_work(&n_arg, &n_res, &n_iw, &n_w);
  const casadi_real** arg = malloc(n_arg * sizeof(*arg));
  casadi_real** res = malloc(n_res * sizeof(*res));
  casadi_int* iw = malloc((n_iw > 0 ? n_iw : 1) * sizeof(*iw));
  casadi_real* w = malloc((n_w > 0 ? n_w : 1) * sizeof(*w));
  spin_rk4_incref();
  mem = spin_rk4_checkout();
  for (r = 0; r < repeats; ++r) {{
    memcpy(x, x0, sizeof(x));
    double t0 = now();
    for (k = 0; k < n_steps; ++k) {{
      arg[0] = x; arg[1] = u; arg[2] = &dt; res[0] = x_next;
      if (spin_rk4(arg, res, iw, w, mem)) return 1;
      memcpy(x, x_next, sizeof(x));
    }}
    double t1 = now();
    printf("ns_per_step %.6g total_s %.6g\\n", 1e9 * (t1 - t0) / n_steps, t1 - t0);
  }}
  printf("final");
  for (k = 0; k < SPIN_NX; ++k) printf(" %.17g", x[k]);
  printf("\\n");
  spin_rk4_release(mem);
  spin_rk4_decref();
  free(arg); free(res); free(iw); free(w);
  return 0;
}}
"""
