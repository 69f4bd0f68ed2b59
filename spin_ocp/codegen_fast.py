"""A specialised C RK4 step of the table spin model: ``spin_rk4_fast``, exact and cheap.

The CasADi-generated ``spin_rk4`` (:mod:`spin_ocp.codegen`) evaluates every table in full in
each of its 4 ``f`` calls and contracts the 5-D base table again for the alpha-dot loop. This
module writes a hand-structured C evaluator of the same model (``spin_ocp_fast.c`` /
``spin_ocp_fast.h``; knots and spline coefficients as ``static const`` arrays) that computes
the same function with far less arithmetic:

1. the B-spline basis of each axis is evaluated once per input (de Boor) and shared by all
   outputs; the alpha-dot loop and the final coefficients reuse them;
2. the controls are constant within a step (and usually over many steps), so the control axes
   (de, dr of the base table; da of the aileron table) are contracted once over the local block
   of (beta, alpha, Omega*) coefficients of the current cell (the basis support) and the block
   is cached in a caller-owned workspace keyed by the cell indices; a new control value or a
   new cell computes its block again (exact, only slower);
3. each ``f`` contracts its cached block over beta and alpha to the Omega* coefficients of the
   cell (a 1-D window, all 6 outputs) and runs the alpha-dot fixed point on that window with the
   same iteration count as :class:`~spin_ocp.dynamics.SpinModel`: on one Omega* cell the spline
   is a polynomial, so each iterate evaluates the cell's (Cx, Cz) polynomials (power form, by
   Horner) and the map Omega* -> Omega* is multiplied out into an affine function of (Cx, Cz);
   the last iterate uses the model's formulas as written, and an iterate that leaves the cell
   fetches that cell's window. The final coefficients use the de Boor basis.

The rigid-body part mirrors ``SpinModel._terms`` formula by formula. The arithmetic is the
model's, regrouped (summation order of the contractions, the power form of the Omega* cell,
the multiplied-out loop map), so results agree to rounding: the tests ask 1e-12 relative.
The workspace holds counters of the work done, from which :func:`step_flops` counts the
arithmetic of a run.

Refused (:class:`~spin_ocp.codegen.CodegenError`): models that are not the default table model
(another aero object, gravity or aerodynamics switched off, another density function).
"""

from __future__ import annotations

import ctypes
import shutil
import subprocess
from pathlib import Path

import numpy as np

FAST_C = "spin_ocp_fast.c"
FAST_HEADER = "spin_ocp_fast.h"
FAST_LIBRARY = "libspin_ocp_fast.so"
FAST_BENCH = "bench_rk4_fast.c"
N_SLOTS = 8  #: cached blocks per table (round-robin replacement)
#: workspace counters, in this order (index in ``spin_fast_ws.count``)
COUNTERS = ("f_calls", "alpha_dot_iterations", "base_blocks", "aileron_blocks", "base_windows",
            "aileron_windows", "control_updates", "steps")


def _error(msg):
    from .codegen import CodegenError

    return CodegenError(msg)


def check_model(model):
    """Raise CodegenError unless ``model`` is a default table SpinModel (what the C mirrors)."""
    from .aero import TableAero
    from .atmosphere import density

    if not isinstance(model.aero, TableAero):
        raise _error(f"the fast C step needs the table aerodynamics (TableAero); this model uses "
                     f"{type(model.aero).__name__}: use spin_rk4 of spin_ocp.codegen instead")
    if not (model.gravity and model.aero_on and model.density_fn is density):
        raise _error("the fast C step mirrors the full model only (gravity and aerodynamics on, ISA "
                     "density); build SpinModel(aircraft) with its defaults, or use spin_rk4")
    for tab in (model.aero.base, model.aero.aileron, model.aero.damping_table):
        if tab.coefficients is None or max(tab.degrees) > 3:
            raise _error(f"table {tab.name}: needs stored spline coefficients of degree <= 3")


# --- C text --------------------------------------------------------------------------------------
def _arr(name, values):
    vals = np.asarray(values, float).ravel()
    body = ",".join(f"{v:.17g}" for v in vals)
    return f"static const double {name}[{len(vals)}] = {{{body}}};"


def _axis_defs(prefix, tab, i, with_knots=True):
    t = np.asarray(tab.knots[i], float)
    k = tab.degrees[i]
    n = len(t) - k - 1
    lo, hi = tab.domain[i]
    if t[k] != lo or t[n] != hi:
        raise _error(f"table {tab.name}: knots of axis {tab.axes[i]} do not end at its domain")
    return [f"#define {prefix}_N {n}", f"#define {prefix}_K {k}"] + ([_arr(prefix + "_T", t)] if with_knots else [])


def cell_polynomials(knots, degree):
    """Power-form coefficients of the basis functions on each cell, shape (cells, k+1, k+1).

    Entry [c, j, p]: on cell c (knots t[c+k] <= x < t[c+k+1], the cell whose first basis index
    is c), basis function c + j equals sum_p entry * (x - t[c+k])**p. The same polynomials as the
    de Boor recursion (a B-spline is piecewise polynomial), to rounding.
    """
    from scipy.interpolate import BSpline, PPoly

    t = np.asarray(knots, float)
    k = int(degree)
    n = len(t) - k - 1
    out = np.zeros((n - k, k + 1, k + 1))
    for j in range(n):
        pp = PPoly.from_spline(BSpline(t, np.eye(n)[j], k))
        for c in range(max(0, j - k), min(n - k, j + 1)):
            # pp.c[m, interval]: coefficient of (x - t[interval])**(k - m); interval index = knot index
            out[c, j - c, :] = pp.c[::-1, c + k]
    return out


def _same_axis(a, i, b, j):
    return a.degrees[i] == b.degrees[j] and np.array_equal(a.knots[i], b.knots[j])


def c_text(model):
    """(header, source) of the fast evaluator of ``model`` (a default table SpinModel)."""
    from .aero import XZ
    from .atmosphere import _EXP, LAPSE_KPM, RHO0_KGPM3, T0_K
    from .dynamics import QUAT_GAIN
    from .units import G0

    check_model(model)
    ac, aero = model.aircraft, model.aero
    base, ail, damp = aero.base, aero.aileron, aero.damping_table
    g = ac.geometry
    inertia = np.asarray(ac.mass.inertia, float)
    flags = {"A_AL_IS_B": _same_axis(ail, 1, base, 3), "A_OM_IS_B": _same_axis(ail, 2, base, 4),
             "D_AL_IS_B": _same_axis(damp, 0, base, 3), "D_OM_IS_B": _same_axis(damp, 1, base, 4)}
    unused = {"A_AL": flags["A_AL_IS_B"], "D_AL": flags["D_AL_IS_B"], "D_OM": flags["D_OM_IS_B"]}
    defs = []
    for prefix, tab, i in (("B_DE", base, 0), ("B_DR", base, 1), ("B_BE", base, 2), ("B_AL", base, 3),
                           ("B_OM", base, 4), ("A_DA", ail, 0), ("A_AL", ail, 1), ("A_OM", ail, 2),
                           ("D_AL", damp, 0), ("D_OM", damp, 1)):
        defs += _axis_defs(prefix, tab, i, with_knots=not unused.get(prefix, False))
    defs += [_arr("B_C", base.coefficients), _arr("A_C", ail.coefficients), _arr("D_C", damp.coefficients),
             _arr("B_OM_P", cell_polynomials(base.knots[4], base.degrees[4])),
             _arr("A_OM_P", cell_polynomials(ail.knots[2], ail.degrees[2]))]
    consts = {
        "SF_NIT": model.iterations, "SF_IX": XZ[0], "SF_IZ": XZ[1], "SF_FULL_DAMPING": int(aero.full_damping),
        "SF_S": g.S_m2, "SF_B": g.b_m, "SF_CBAR": g.cbar_m, "SF_MASS": ac.mass.mass_kg, "SF_G0": G0,
        "SF_RHO0": RHO0_KGPM3, "SF_T0": T0_K, "SF_LAPSE": LAPSE_KPM, "SF_EXPM1": _EXP - 1.0,
        "SF_QGAIN": QUAT_GAIN,
    }
    lines = [f"#define {k} {int(v)}" for k, v in flags.items()]
    for k, v in consts.items():
        lines.append(f"#define {k} ({v!r})" if isinstance(v, float) else f"#define {k} {v}")
    lines.append(_arr("SF_I", inertia))
    lines.append(_arr("SF_IINV", np.linalg.inv(inertia)))
    kb, ka, ko = base.degrees[2] + 1, base.degrees[3] + 1, base.degrees[4] + 1
    kaa, koa = ail.degrees[1] + 1, ail.degrees[2] + 1
    header = (HEADER_TEMPLATE.replace("@BASE_BLK@", str(kb * ka * ko * 6))
              .replace("@AIL_BLK@", str(kaa * koa * 6)).replace("@NSLOT@", str(N_SLOTS))
              .replace("@NCOUNT@", str(len(COUNTERS)))
              .replace("@COUNTERS@", ", ".join(f"{i} {n}" for i, n in enumerate(COUNTERS)))
              .replace("@AIRCRAFT@", ac.name))
    src = (SOURCE_TEMPLATE.replace("@TABLES@", "\n".join(defs)).replace("@CONSTANTS@", "\n".join(lines))
           .replace("@AIRCRAFT@", ac.name))
    return header, src


def write(model, out):
    """Write ``spin_ocp_fast.h``, ``spin_ocp_fast.c`` and ``bench_rk4_fast.c`` into folder ``out``."""
    out = Path(out)
    header, src = c_text(model)
    (out / FAST_HEADER).write_text(header)
    (out / FAST_C).write_text(src)
    (out / FAST_BENCH).write_text(BENCH_TEXT)
    return {"fast_c": out / FAST_C, "fast_header": out / FAST_HEADER, "fast_bench": out / FAST_BENCH}


def build(out, opt="-O3", timeout=300):
    """Compile ``libspin_ocp_fast.so`` alone in ``out`` (gcc); returns its path."""
    out = Path(out)
    if shutil.which("gcc") is None:
        raise _error(f"building needs 'gcc' on PATH; or compile it yourself: gcc -O3 -fPIC -shared "
                     f"{FAST_C} -o {FAST_LIBRARY} -lm")
    if not (out / FAST_C).exists():
        raise _error(f"{out / FAST_C} does not exist; write it with spin_ocp.codegen_fast.write or "
                     f"'spin-ocp codegen --out {out}'")
    cmd = ["gcc", opt, "-fPIC", "-shared", "-o", FAST_LIBRARY, FAST_C, "-lm"]
    proc = subprocess.run(cmd, cwd=out, capture_output=True, text=True, timeout=timeout, check=False)
    if proc.returncode != 0:
        raise _error(f"'{' '.join(cmd)}' failed in {out}:\n{proc.stderr[-2000:]}")
    return out / FAST_LIBRARY


# --- Python access (ctypes) ----------------------------------------------------------------------
class FastStep:
    """The compiled fast evaluator in ``out_dir`` (``libspin_ocp_fast.so``), called through ctypes.

    Owns one workspace (block cache and counters), so one instance serves one caller at a time.
    """

    def __init__(self, out_dir):
        so = Path(out_dir).resolve() / FAST_LIBRARY
        if not so.exists():
            raise _error(f"{so} does not exist; build it with spin_ocp.codegen_fast.build('{out_dir}')")
        lib = ctypes.CDLL(str(so))
        dp, ws = ctypes.POINTER(ctypes.c_double), ctypes.c_void_p
        lib.spin_fast_ws_size.restype = ctypes.c_size_t
        lib.spin_fast_init.argtypes = [ws]
        lib.spin_f_fast.argtypes = [ws, dp, dp, dp]
        lib.spin_rk4_fast.argtypes = [ws, dp, dp, ctypes.c_double, dp]
        lib.spin_simulate_fast.argtypes = [ws, dp, dp, ctypes.c_double, ctypes.c_long, dp]
        lib.spin_fast_counts.argtypes = [ws, ctypes.POINTER(ctypes.c_long)]
        self._lib = lib
        self._ws = ctypes.create_string_buffer(lib.spin_fast_ws_size())
        lib.spin_fast_init(self._ws)

    @staticmethod
    def _vec(v, n):
        a = np.ascontiguousarray(np.asarray(v, float).ravel())
        if a.size != n:
            raise _error(f"expected {n} numbers, got {a.size}")
        return a

    @staticmethod
    def _p(a):
        return a.ctypes.data_as(ctypes.POINTER(ctypes.c_double))

    def f(self, x, u):
        """xdot[13] at state x[13], control u[4] (SI, rad)."""
        x, u, out = self._vec(x, 13), self._vec(u, 4), np.empty(13)
        self._lib.spin_f_fast(self._ws, self._p(x), self._p(u), self._p(out))
        return out

    def rk4(self, x, u, dt):
        """One classical RK4 step of length dt (s), u held: x_next[13]."""
        x, u, out = self._vec(x, 13), self._vec(u, 4), np.empty(13)
        self._lib.spin_rk4_fast(self._ws, self._p(x), self._p(u), float(dt), self._p(out))
        return out

    def simulate(self, x0, u, dt, n_steps):
        """States after 0..n_steps RK4 steps with u held, array (n_steps + 1, 13)."""
        x0, u = self._vec(x0, 13), self._vec(u, 4)
        X = np.empty((int(n_steps) + 1, 13))
        self._lib.spin_simulate_fast(self._ws, self._p(x0), self._p(u), float(dt), int(n_steps), self._p(X))
        return X

    def counts(self):
        """Work counters of this workspace since it was made, dict name -> int."""
        c = (ctypes.c_long * len(COUNTERS))()
        self._lib.spin_fast_counts(self._ws, c)
        return dict(zip(COUNTERS, c))

    def reset(self):
        """Empty the block cache and zero the counters."""
        self._lib.spin_fast_init(self._ws)


# --- arithmetic count ----------------------------------------------------------------------------
#: per f, counted by hand from the C (a sine or a pow counts 1): atmosphere, trig, DCM, the alpha-dot
#: loop's affine map and last iterate, forces, 3x3 products, xdot
RIGID_BODY_FLOPS = 350


def step_flops(model, counts):
    """Flops of the work in ``counts`` (see :data:`COUNTERS`) and per RK4 step, a dict.

    Counts per event from the loop sizes: a de Boor basis of degree k costs 2 + 2k + 5k(k+1)/2
    (a division counts 1), a multiply-add 2. ``RIGID_BODY_FLOPS`` is the rest of one f, counted
    by hand.
    """
    aero = model.aero
    base, ail, damp = aero.base, aero.aileron, aero.damping_table
    kb = [d + 1 for d in base.degrees]
    ka = [d + 1 for d in ail.degrees]
    kd = [d + 1 for d in damp.degrees]
    md = len(damp.outputs)

    def basis(s):  # clamp (2), then per level j = 1..k: 2 offsets and j x (add, divide, 2 multiply, add)
        k = s - 1
        return 2 + 2 * k + 5 * k * (k + 1) // 2

    block_base = kb[0] * kb[1] * (1 + kb[2] * kb[3] * kb[4] * 6 * 2)
    block_ail = ka[0] * ka[1] * ka[2] * 6 * 2
    win_base = kb[2] * kb[3] * (1 + kb[4] * 6 * 2)
    win_ail = ka[1] * ka[2] * 6 * 2
    # an iteration: 2 clamps, 4 compares, 2 offsets, 4 Horner polynomials, the affine update
    it = 4 + 4 + 2 + 2 * 2 * (kb[4] - 1 + ka[2] - 1) + 6
    poly = 2 * 2 * (kb[4] ** 2 + ka[2] ** 2)  # cell polynomials of (Cx, Cz), per window fetched
    win_base += poly
    per_f = (basis(kb[2]) + basis(kb[3]) + basis(ka[1]) + basis(kd[0])  # beta, alpha bases
             + basis(kb[4]) + basis(ka[2]) + basis(kd[1])  # final Omega* bases
             + 2 * 6 * (kb[4] + ka[2]) + kd[0] * (1 + kd[1] * md * 2)  # final coefficients, damping
             + RIGID_BODY_FLOPS)
    ctrl = basis(kb[0]) + basis(kb[1]) + basis(ka[0])
    total = (counts["f_calls"] * per_f + counts["alpha_dot_iterations"] * it
             + counts["base_blocks"] * block_base + counts["aileron_blocks"] * block_ail
             + counts["base_windows"] * win_base + counts["aileron_windows"] * win_ail
             + counts["control_updates"] * ctrl + counts["steps"] * 13 * 7)
    steps = max(counts["steps"], 1)
    return {"total_flops": int(total), "flops_per_step": total / steps,
            "blocks_per_step": (counts["base_blocks"] + counts["aileron_blocks"]) / steps,
            "windows_per_f": (counts["base_windows"] + counts["aileron_windows"]) / max(counts["f_calls"], 1),
            "note": "counted from the work counters and the loop sizes (spin_ocp.codegen_fast.step_flops)"}


# --- C templates ---------------------------------------------------------------------------------
HEADER_TEMPLATE = r"""/* spin_ocp_fast.h -- fast exact RK4 step of the spin model of '@AIRCRAFT@'.
 * Generated by spin_ocp.codegen_fast; regenerate, do not edit. Same state/control layout and
 * units as spin_ocp_model.h (x[13], u[4], SI and radians).
 *
 * The caller owns a workspace (cache of control-contracted table blocks, work counters):
 *   spin_fast_ws ws; spin_fast_init(&ws);
 *   spin_rk4_fast(&ws, x, u, dt, x_next);      one classical RK4 step, u held (x_next may be x)
 *   spin_f_fast(&ws, x, u, xdot);              xdot = f(x, u)
 *   spin_simulate_fast(&ws, x0, u, dt, n, X);  n steps; X[(n+1)*13] row per state (X may be NULL:
 *                                              then x0 is overwritten with the final state)
 * One workspace per thread. Results equal spin_f / spin_rk4 of spin_ocp_model_gen.c to rounding.
 * Counters (spin_fast_counts): @COUNTERS@.
 */
#ifndef SPIN_OCP_FAST_H
#define SPIN_OCP_FAST_H
#include <stddef.h>

#define SPIN_FAST_BASE_BLK @BASE_BLK@
#define SPIN_FAST_AIL_BLK @AIL_BLK@
#define SPIN_FAST_NSLOT @NSLOT@
#define SPIN_FAST_NCOUNT @NCOUNT@

typedef struct { int key[3]; int valid; double c[SPIN_FAST_BASE_BLK]; } spin_fast_base_block;
typedef struct { int key[2]; int valid; double c[SPIN_FAST_AIL_BLK]; } spin_fast_ail_block;
typedef struct {
  double de, dr, da;            /* controls the cached blocks belong to */
  int have_de_dr, have_da;
  int i_de, i_dr, i_da;         /* first basis index of each control */
  double n_de[4], n_dr[4], n_da[4];
  spin_fast_base_block base[SPIN_FAST_NSLOT];
  spin_fast_ail_block ail[SPIN_FAST_NSLOT];
  int base_next, ail_next;
  long count[SPIN_FAST_NCOUNT];
} spin_fast_ws;

size_t spin_fast_ws_size(void);
void spin_fast_init(spin_fast_ws* ws);
int spin_f_fast(spin_fast_ws* ws, const double* x, const double* u, double* xdot);
int spin_rk4_fast(spin_fast_ws* ws, const double* x, const double* u, double dt, double* x_next);
int spin_simulate_fast(spin_fast_ws* ws, double* x0, const double* u, double dt, long n, double* X);
void spin_fast_counts(const spin_fast_ws* ws, long* out);

#endif /* SPIN_OCP_FAST_H */
"""

SOURCE_TEMPLATE = r"""/* spin_ocp_fast.c -- fast exact RK4 step of the spin model of '@AIRCRAFT@' (see spin_ocp_fast.h).
 * Generated by spin_ocp.codegen_fast from the aircraft's B-spline tables; regenerate, do not edit.
 * Tables: B = base C_rb(de, dr, beta, alpha, Omega*), A = aileron dC(da, alpha, Omega*),
 * D = damping(alpha, Omega*); per axis: _N basis functions, _K degree, _T knots; _C coefficients
 * in C order (axis 0 slowest, output fastest).
 */
#include <math.h>
#include <string.h>
#include "spin_ocp_fast.h"

@TABLES@

@CONSTANTS@

#define KB_BE (B_BE_K + 1)
#define KB_AL (B_AL_K + 1)
#define KB_OM (B_OM_K + 1)
#define KA_AL (A_AL_K + 1)
#define KA_OM (A_OM_K + 1)
#define B_IDX(i0, i1, i2, i3, i4) (((((i0) * B_DR_N + (i1)) * B_BE_N + (i2)) * B_AL_N + (i3)) * B_OM_N + (i4)) * 6
#define A_IDX(i0, i1, i2) ((((i0) * A_AL_N + (i1)) * A_OM_N + (i2)) * 6)
#define D_M (SF_FULL_DAMPING ? 9 : 3)

/* Basis of degree k at x (clamped to [t[k], t[n]]): N[0..k] are the values of basis functions
 * i-k .. i of the cell t[i] <= x < t[i+1] (the last cell at the right end); returns i - k. */
static inline int sf_basis(const double* t, int n, int k, double x, double* N) {
  int lo = k, hi = n, i, j, r;
  double left[4], right[4], saved, temp;
  x = fmin(fmax(x, t[k]), t[n]);
  while (hi - lo > 1) {
    int mid = (lo + hi) >> 1;
    if (t[mid] <= x) lo = mid; else hi = mid;
  }
  i = lo;
  N[0] = 1.0;
  for (j = 1; j <= k; ++j) {
    left[j] = x - t[i + 1 - j];
    right[j] = t[i + j] - x;
    saved = 0.0;
    for (r = 0; r < j; ++r) {
      temp = N[r] / (right[r + 1] + left[j - r]);
      N[r] = saved + right[r + 1] * temp;
      saved = left[j - r] * temp;
    }
    N[j] = saved;
  }
  return i - k;
}

size_t spin_fast_ws_size(void) { return sizeof(spin_fast_ws); }

void spin_fast_init(spin_fast_ws* ws) { memset(ws, 0, sizeof(*ws)); }

void spin_fast_counts(const spin_fast_ws* ws, long* out) {
  int i;
  for (i = 0; i < SPIN_FAST_NCOUNT; ++i) out[i] = ws->count[i];
}

/* Control bases; a changed control empties the blocks that depend on it. */
static void sf_controls(spin_fast_ws* ws, const double* u) {
  int s;
  if (!ws->have_de_dr || u[0] != ws->de || u[1] != ws->dr) {
    ws->i_de = sf_basis(B_DE_T, B_DE_N, B_DE_K, u[0], ws->n_de);
    ws->i_dr = sf_basis(B_DR_T, B_DR_N, B_DR_K, u[1], ws->n_dr);
    ws->de = u[0]; ws->dr = u[1]; ws->have_de_dr = 1;
    for (s = 0; s < SPIN_FAST_NSLOT; ++s) ws->base[s].valid = 0;
    ws->count[6]++;
  }
  if (!ws->have_da || u[2] != ws->da) {
    ws->i_da = sf_basis(A_DA_T, A_DA_N, A_DA_K, u[2], ws->n_da);
    ws->da = u[2]; ws->have_da = 1;
    for (s = 0; s < SPIN_FAST_NSLOT; ++s) ws->ail[s].valid = 0;
    ws->count[6]++;
  }
}

/* Base coefficients of the (beta, alpha, Omega*) cell block, de and dr contracted (cached). */
static const double* sf_base_block(spin_fast_ws* ws, int ib, int ia, int io) {
  int s, i, j, kb, ka, t;
  spin_fast_base_block* blk;
  for (s = 0; s < SPIN_FAST_NSLOT; ++s) {
    blk = &ws->base[s];
    if (blk->valid && blk->key[0] == ib && blk->key[1] == ia && blk->key[2] == io) return blk->c;
  }
  blk = &ws->base[ws->base_next];
  ws->base_next = (ws->base_next + 1) % SPIN_FAST_NSLOT;
  memset(blk->c, 0, sizeof(blk->c));
  for (i = 0; i <= B_DE_K; ++i) {
    for (j = 0; j <= B_DR_K; ++j) {
      const double w = ws->n_de[i] * ws->n_dr[j];
      for (kb = 0; kb < KB_BE; ++kb) {
        for (ka = 0; ka < KB_AL; ++ka) {
          const double* src = &B_C[B_IDX(ws->i_de + i, ws->i_dr + j, ib + kb, ia + ka, io)];
          double* dst = blk->c + (kb * KB_AL + ka) * KB_OM * 6;
          for (t = 0; t < KB_OM * 6; ++t) dst[t] += w * src[t];
        }
      }
    }
  }
  blk->key[0] = ib; blk->key[1] = ia; blk->key[2] = io; blk->valid = 1;
  ws->count[2]++;
  return blk->c;
}

/* Aileron coefficients of the (alpha, Omega*) cell block, da contracted (cached). */
static const double* sf_ail_block(spin_fast_ws* ws, int ia, int io) {
  int s, i, ka, t;
  spin_fast_ail_block* blk;
  for (s = 0; s < SPIN_FAST_NSLOT; ++s) {
    blk = &ws->ail[s];
    if (blk->valid && blk->key[0] == ia && blk->key[1] == io) return blk->c;
  }
  blk = &ws->ail[ws->ail_next];
  ws->ail_next = (ws->ail_next + 1) % SPIN_FAST_NSLOT;
  memset(blk->c, 0, sizeof(blk->c));
  for (i = 0; i <= A_DA_K; ++i) {
    const double w = ws->n_da[i];
    for (ka = 0; ka < KA_AL; ++ka) {
      const double* src = &A_C[A_IDX(ws->i_da + i, ia + ka, io)];
      double* dst = blk->c + ka * KA_OM * 6;
      for (t = 0; t < KA_OM * 6; ++t) dst[t] += w * src[t];
    }
  }
  blk->key[0] = ia; blk->key[1] = io; blk->valid = 1;
  ws->count[3]++;
  return blk->c;
}

/* Omega* window of the base table: win[ko*6 + out], beta and alpha contracted. */
static void sf_base_window(spin_fast_ws* ws, int ib, const double* nb, int ia, const double* na, int io,
                           double* win) {
  const double* c = sf_base_block(ws, ib, ia, io);
  int kb, ka, t;
  memset(win, 0, KB_OM * 6 * sizeof(double));
  for (kb = 0; kb < KB_BE; ++kb) {
    for (ka = 0; ka < KB_AL; ++ka) {
      const double w = nb[kb] * na[ka];
      const double* src = c + (kb * KB_AL + ka) * KB_OM * 6;
      for (t = 0; t < KB_OM * 6; ++t) win[t] += w * src[t];
    }
  }
  ws->count[4]++;
}

/* Omega* window of the aileron table: win[ko*6 + out], alpha contracted. */
static void sf_ail_window(spin_fast_ws* ws, int ia, const double* na, int io, double* win) {
  const double* c = sf_ail_block(ws, ia, io);
  int ka, t;
  memset(win, 0, KA_OM * 6 * sizeof(double));
  for (ka = 0; ka < KA_AL; ++ka) {
    const double w = na[ka];
    for (t = 0; t < KA_OM * 6; ++t) win[t] += w * c[ka * KA_OM * 6 + t];
  }
  ws->count[5]++;
}

/* The two Omega* windows of one f (base and aileron), refetched when Omega* changes cell. */
typedef struct {
  int ib, ia, iaa, io, ioa;
  double nb[4], na[4], naa[4], no[4], noa[4];
  double wb[KB_OM * 6], wa[KA_OM * 6];
} sf_stage;

static void sf_omega(spin_fast_ws* ws, sf_stage* st, double om) {
  int io = sf_basis(B_OM_T, B_OM_N, B_OM_K, om, st->no), ioa;
  if (io != st->io) { sf_base_window(ws, st->ib, st->nb, st->ia, st->na, io, st->wb); st->io = io; }
#if A_OM_IS_B
  ioa = io;
  memcpy(st->noa, st->no, sizeof(st->no));
#else
  ioa = sf_basis(A_OM_T, A_OM_N, A_OM_K, om, st->noa);
#endif
  if (ioa != st->ioa) { sf_ail_window(ws, st->iaa, st->naa, ioa, st->wa); st->ioa = ioa; }
}

/* (Cx, Cz) of the current Omega* cells as polynomials in (Omega* - cell start): px, pz from the
 * windows and the cells' basis polynomials; lo, hi bound the Omega* where they hold. */
typedef struct { double px[4], pz[4], lo, hi, alo, ahi, apx[4], apz[4]; } sf_poly;

static void sf_cell_poly(const sf_stage* st, sf_poly* py) {
  int j, p;
  const double* mb = B_OM_P + st->io * KB_OM * KB_OM;
  const double* ma = A_OM_P + st->ioa * KA_OM * KA_OM;
  for (p = 0; p < KB_OM; ++p) {
    double x = 0.0, z = 0.0;
    for (j = 0; j < KB_OM; ++j) { x += st->wb[j * 6 + SF_IX] * mb[j * KB_OM + p]; z += st->wb[j * 6 + SF_IZ] * mb[j * KB_OM + p]; }
    py->px[p] = x; py->pz[p] = z;
  }
  for (p = 0; p < KA_OM; ++p) {
    double x = 0.0, z = 0.0;
    for (j = 0; j < KA_OM; ++j) { x += st->wa[j * 6 + SF_IX] * ma[j * KA_OM + p]; z += st->wa[j * 6 + SF_IZ] * ma[j * KA_OM + p]; }
    py->apx[p] = x; py->apz[p] = z;
  }
  py->lo = B_OM_T[st->io + B_OM_K]; py->hi = B_OM_T[st->io + B_OM_K + 1];
  py->alo = A_OM_T[st->ioa + A_OM_K]; py->ahi = A_OM_T[st->ioa + A_OM_K + 1];
  if (py->hi == B_OM_T[B_OM_N]) py->hi = INFINITY;  /* clamped inputs: the last cell is closed */
  if (py->ahi == A_OM_T[A_OM_N]) py->ahi = INFINITY;
}

static double sf_coef(const sf_stage* st, int out) {
  double s = 0.0, a = 0.0;
  int k;
  for (k = 0; k < KB_OM; ++k) s += st->no[k] * st->wb[k * 6 + out];
  for (k = 0; k < KA_OM; ++k) a += st->noa[k] * st->wa[k * 6 + out];
  return s + a;
}

int spin_f_fast(spin_fast_ws* ws, const double* x, const double* u, double* xdot) {
  const double V = x[0], al = x[1], be = x[2], p = x[3], q = x[4], r = x[5];
  const double q0 = x[6], q1 = x[7], q2 = x[8], q3 = x[9], thrust = u[3];
  const double b = SF_B, c = SF_CBAR, S = SF_S, m = SF_MASS;
  double C[3][3], coef[6], dmat[9], nd_al[4], nd_om[4];
  double kb[3], grav[3], force[3], moment[3], accel[3], vdot[3], wd[3], Iw[3], rhs[3], vned[3];
  sf_stage st;
  int it, i, j, ida, ido, ka, ko;

  sf_controls(ws, u);
  ws->count[0]++;
  const double rho = SF_RHO0 * pow((SF_T0 - SF_LAPSE * x[12]) / SF_T0, SF_EXPM1);
  const double qbar = 0.5 * rho * (V * V);
  const double ca_ = cos(al), sa = sin(al), cb = cos(be), sb = sin(be);
  const double ub = V * ca_ * cb, vb = V * sb, wb = V * sa * cb;
  C[0][0] = q0 * q0 + q1 * q1 - q2 * q2 - q3 * q3; C[0][1] = 2 * (q1 * q2 + q0 * q3); C[0][2] = 2 * (q1 * q3 - q0 * q2);
  C[1][0] = 2 * (q1 * q2 - q0 * q3); C[1][1] = q0 * q0 - q1 * q1 + q2 * q2 - q3 * q3; C[1][2] = 2 * (q2 * q3 + q0 * q1);
  C[2][0] = 2 * (q1 * q3 + q0 * q2); C[2][1] = 2 * (q2 * q3 - q0 * q1); C[2][2] = q0 * q0 - q1 * q1 - q2 * q2 + q3 * q3;
  const double qn2 = q0 * q0 + q1 * q1 + q2 * q2 + q3 * q3;
  for (i = 0; i < 3; ++i) { kb[i] = C[i][2] / qn2; grav[i] = SF_G0 * kb[i]; }
  const double ax_na = grav[0] + thrust / m, az_na = grav[2];
  const double lift_factor = qbar * S / m;
  const double proj = p * ca_ * cb + q * sb + r * sa * cb;

  /* bases of the state axes, shared by the tables with equal knots */
  st.ib = sf_basis(B_BE_T, B_BE_N, B_BE_K, be, st.nb);
  st.ia = sf_basis(B_AL_T, B_AL_N, B_AL_K, al, st.na);
#if A_AL_IS_B
  st.iaa = st.ia; memcpy(st.naa, st.na, sizeof(st.na));
#else
  st.iaa = sf_basis(A_AL_T, A_AL_N, A_AL_K, al, st.naa);
#endif
  st.io = -1; st.ioa = -1;

  /* alpha-dot fixed point, as SpinModel._terms: Omega* -> (Cx, Cz) -> alpha-dot -> Omega */
  const double vcb2 = (V * V) * (cb * cb), tanb = tan(be), kin = tanb * (p * ca_ + r * sa);
  /* Each iterate evaluates the Omega* cells' polynomials (Horner); one that leaves a cell
   * refetches. Between iterates Omega* -> Omega* is affine in (Cx, Cz): om' = o0 + ox Cx + oz Cz
   * (the formulas above, multiplied out); the last iterate uses them as written. */
  const double kom = b / (2 * V), gk = kom * sb * lift_factor / vcb2;
  const double o0 = kom * (proj - sb * (q - kin + (ub * az_na - wb * ax_na) / vcb2));
  const double ox = gk * wb, oz = -gk * ub;
  double Omega = proj, om_it = proj * kom;
  sf_poly py;
  memset(&py, 0, sizeof(py));  /* the first iterate always fills it: no cell yet */
  py.lo = INFINITY; py.hi = -INFINITY; py.alo = INFINITY; py.ahi = -INFINITY;
  for (it = 0; it < SF_NIT; ++it) {
    const double om = fmin(fmax(om_it, B_OM_T[B_OM_K]), B_OM_T[B_OM_N]);
    const double oma = fmin(fmax(om_it, A_OM_T[A_OM_K]), A_OM_T[A_OM_N]);
    if (!(om >= py.lo && om < py.hi && oma >= py.alo && oma < py.ahi)) {
      sf_omega(ws, &st, om);
      sf_cell_poly(&st, &py);
    }
    const double sb_ = om - py.lo, sa_ = oma - py.alo;
    double cx = py.px[KB_OM - 1], cz = py.pz[KB_OM - 1], ax = py.apx[KA_OM - 1], az = py.apz[KA_OM - 1];
    for (i = KB_OM - 2; i >= 0; --i) { cx = cx * sb_ + py.px[i]; cz = cz * sb_ + py.pz[i]; }
    for (i = KA_OM - 2; i >= 0; --i) { ax = ax * sa_ + py.apx[i]; az = az * sa_ + py.apz[i]; }
    if (it < SF_NIT - 1) {
      om_it = o0 + ox * (cx + ax) + oz * (cz + az);
    } else {
      const double axx = ax_na + lift_factor * (cx + ax);
      const double azz = az_na + lift_factor * (cz + az);
      const double ad = q + (ub * azz - wb * axx) / vcb2 - kin;
      Omega = proj - ad * sb;
    }
  }
  ws->count[1] += SF_NIT;
  const double om_star = Omega * b / (2 * V);
  sf_omega(ws, &st, om_star);  /* the final coefficients by the de Boor basis, all 6 outputs */
  for (i = 0; i < 6; ++i) coef[i] = sf_coef(&st, i);

  /* damping table at (alpha, Omega*) */
#if D_AL_IS_B
  ida = st.ia; memcpy(nd_al, st.na, sizeof(nd_al));
#else
  ida = sf_basis(D_AL_T, D_AL_N, D_AL_K, al, nd_al);
#endif
#if D_OM_IS_B
  ido = st.io; memcpy(nd_om, st.no, sizeof(nd_om));
#else
  ido = sf_basis(D_OM_T, D_OM_N, D_OM_K, om_star, nd_om);
#endif
  for (i = 0; i < D_M; ++i) dmat[i] = 0.0;
  for (ka = 0; ka <= D_AL_K; ++ka) {
    for (ko = 0; ko <= D_OM_K; ++ko) {
      const double w = nd_al[ka] * nd_om[ko];
      const double* src = &D_C[((ida + ka) * D_OM_N + ido + ko) * D_M];
      for (i = 0; i < D_M; ++i) dmat[i] += w * src[i];
    }
  }
  const double xw[3] = {ca_ * cb, sb, sa * cb};
  const double wdist[3] = {p - Omega * xw[0], q - Omega * xw[1], r - Omega * xw[2]};
  const double dh[3] = {wdist[0] * b / (2 * V), wdist[1] * c / (2 * V), wdist[2] * b / (2 * V)};
  for (i = 0; i < 3; ++i) {
#if SF_FULL_DAMPING
    coef[3 + i] += dmat[3 * i] * dh[0] + dmat[3 * i + 1] * dh[1] + dmat[3 * i + 2] * dh[2];
#else
    coef[3 + i] += dmat[i] * dh[i];
#endif
  }

  /* rigid body */
  const double qs = qbar * S;
  force[0] = qs * coef[0] + thrust; force[1] = qs * coef[1]; force[2] = qs * coef[2];
  moment[0] = qs * (b * coef[3]); moment[1] = qs * (c * coef[4]); moment[2] = qs * (b * coef[5]);
  for (i = 0; i < 3; ++i) accel[i] = force[i] / m + grav[i];
  vdot[0] = accel[0] - (q * wb - r * vb);
  vdot[1] = accel[1] - (r * ub - p * wb);
  vdot[2] = accel[2] - (p * vb - q * ub);
  const double V_dot = (ub * vdot[0] + vb * vdot[1] + wb * vdot[2]) / V;
  xdot[0] = V_dot;
  xdot[1] = (ub * vdot[2] - wb * vdot[0]) / (ub * ub + wb * wb);
  xdot[2] = (V * vdot[1] - vb * V_dot) / ((V * V) * cb);
  for (i = 0; i < 3; ++i) Iw[i] = SF_I[3 * i] * p + SF_I[3 * i + 1] * q + SF_I[3 * i + 2] * r;
  rhs[0] = moment[0] - (q * Iw[2] - r * Iw[1]);
  rhs[1] = moment[1] - (r * Iw[0] - p * Iw[2]);
  rhs[2] = moment[2] - (p * Iw[1] - q * Iw[0]);
  for (i = 0; i < 3; ++i) wd[i] = SF_IINV[3 * i] * rhs[0] + SF_IINV[3 * i + 1] * rhs[1] + SF_IINV[3 * i + 2] * rhs[2];
  xdot[3] = wd[0]; xdot[4] = wd[1]; xdot[5] = wd[2];
  const double qg = SF_QGAIN * (1 - qn2);
  xdot[6] = 0.5 * (-p * q1 - q * q2 - r * q3) + qg * q0;
  xdot[7] = 0.5 * (p * q0 + r * q2 - q * q3) + qg * q1;
  xdot[8] = 0.5 * (q * q0 - r * q1 + p * q3) + qg * q2;
  xdot[9] = 0.5 * (r * q0 + q * q1 - p * q2) + qg * q3;
  for (j = 0; j < 3; ++j) vned[j] = (C[0][j] * ub + C[1][j] * vb + C[2][j] * wb) / qn2;
  xdot[10] = vned[0]; xdot[11] = vned[1]; xdot[12] = -vned[2];
  return 0;
}

int spin_rk4_fast(spin_fast_ws* ws, const double* x, const double* u, double dt, double* x_next) {
  double k1[13], k2[13], k3[13], k4[13], xs[13];
  const double h2 = dt / 2, h6 = dt / 6;
  int i;
  spin_f_fast(ws, x, u, k1);
  for (i = 0; i < 13; ++i) xs[i] = x[i] + h2 * k1[i];
  spin_f_fast(ws, xs, u, k2);
  for (i = 0; i < 13; ++i) xs[i] = x[i] + h2 * k2[i];
  spin_f_fast(ws, xs, u, k3);
  for (i = 0; i < 13; ++i) xs[i] = x[i] + dt * k3[i];
  spin_f_fast(ws, xs, u, k4);
  for (i = 0; i < 13; ++i) x_next[i] = x[i] + h6 * (k1[i] + 2 * k2[i] + 2 * k3[i] + k4[i]);
  ws->count[7]++;
  return 0;
}

int spin_simulate_fast(spin_fast_ws* ws, double* x0, const double* u, double dt, long n, double* X) {
  double x[13];
  long k;
  memcpy(x, x0, sizeof(x));
  if (X) memcpy(X, x, sizeof(x));
  for (k = 0; k < n; ++k) {
    spin_rk4_fast(ws, x, u, dt, x);
    if (X) memcpy(X + 13 * (k + 1), x, sizeof(x));
  }
  if (!X) memcpy(x0, x, sizeof(x));
  return 0;
}
"""

BENCH_TEXT = r"""/* bench_rk4_fast.c -- time spin_rk4_fast in a C loop.
 * Usage: bench_rk4_fast [n_steps] [repeats] [dt] [changing]
 * Same input (bench_state.txt: x[13] u[4]) and output lines as bench_rk4, plus the work counters.
 * The workspace is fresh for each repeat (its block cache starts empty). With a 4th argument
 * "changing" the elevator alternates by 1e-3 rad every step, so every step rebuilds its blocks
 * (the worst case of the cache: controls that change every step).
 */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>
#include "spin_ocp_fast.h"

static double now(void) {
  struct timespec ts;
  clock_gettime(CLOCK_MONOTONIC, &ts);
  return ts.tv_sec + 1e-9 * ts.tv_nsec;
}

int main(int argc, char** argv) {
  long n_steps = argc > 1 ? atol(argv[1]) : 7000;
  int repeats = argc > 2 ? atoi(argv[2]) : 5;
  double dt = argc > 3 ? atof(argv[3]) : 0.01;
  int changing = argc > 4 && strcmp(argv[4], "changing") == 0;
  double x0[13], u[4], x[13], ua[4];
  long k, cnt[SPIN_FAST_NCOUNT];
  int r;
  static spin_fast_ws ws;
  FILE* f = fopen("bench_state.txt", "r");
  memset(x0, 0, sizeof(x0)); memset(u, 0, sizeof(u));
  x0[0] = 45; x0[1] = 0.8; x0[6] = 1; x0[12] = 3000;
  if (f) {
    for (k = 0; k < 13; ++k) if (fscanf(f, "%lf", &x0[k]) != 1) return 2;
    for (k = 0; k < 4; ++k) if (fscanf(f, "%lf", &u[k]) != 1) return 2;
    fclose(f);
  }
  for (r = 0; r < repeats; ++r) {
    spin_fast_init(&ws);
    memcpy(x, x0, sizeof(x));
    double t0 = now();
    memcpy(ua, u, sizeof(ua));
    for (k = 0; k < n_steps; ++k) {
      if (changing) ua[0] = u[0] + ((k & 1) ? 1e-3 : 0.0);
      spin_rk4_fast(&ws, x, ua, dt, x);
    }
    double t1 = now();
    printf("ns_per_step %.6g total_s %.6g\n", 1e9 * (t1 - t0) / n_steps, t1 - t0);
  }
  spin_fast_counts(&ws, cnt);
  printf("counts");
  for (k = 0; k < SPIN_FAST_NCOUNT; ++k) printf(" %ld", cnt[k]);
  printf("\nfinal");
  for (k = 0; k < 13; ++k) printf(" %.17g", x[k]);
  printf("\n");
  return 0;
}
"""
