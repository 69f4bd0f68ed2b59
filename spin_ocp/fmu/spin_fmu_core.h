/* spin_fmu_core.h -- the model instance shared by the FMI 2.0 and FMI 3.0 wrappers of spin_ocp.
 *
 * Part of spin_ocp (BSD-3-Clause); copied into the FMU's sources/. Included once by one wrapper
 * (static functions). The model-specific numbers are in spin_fmu_config.h (generated), the
 * dynamics in spin_fmu_model.c (CasADi-generated: spin_f, spin_outputs and, if SPIN_FMU_HAS_FWD,
 * spin_f_fwd, spin_outputs_fwd) and in spin_ocp_fast.c (spin_f_fast, the same f evaluated with
 * cached table blocks, equal to spin_f to rounding: it drives the co-simulation RK4 substeps).
 *
 * Variables (all 64-bit reals; the value reference ranges of spin_fmu_config.h):
 *   VR_X   .. +NX   states x (SI, rad), VR_DX .. +NX  their derivatives,
 *   VR_U   .. +NU   inputs u (de, dr, da rad, thrust N), checked against [min, max],
 *   VR_Y   .. +NY   outputs y of spin_outputs,
 *   VR_X0  .. +NX   parameters: initial state (the quaternion is normalised),
 *   VR_STEP         parameter: largest RK4 substep of a co-simulation step (s),
 *   VR_TIME         the independent variable, time (s).
 * Co-simulation: a communication step h is split into n = ceil(h / step) equal RK4 substeps;
 * inputs are held over the step, or follow u + du (t - t_step) with first derivatives du
 * (set by the FMI 2.0 wrapper's fmi2SetRealInputDerivatives).
 * Bad use (NaN, inputs outside their limits, h <= 0, a call in the wrong state) is an error
 * with a message through the wrapper's logger; nothing is clamped.
 */
#ifndef SPIN_FMU_CORE_H
#define SPIN_FMU_CORE_H

#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "spin_fmu_config.h"
#include "spin_fmu_model.h"
#include "spin_ocp_fast.h"

#define NX SPIN_FMU_NX
#define NU SPIN_FMU_NU
#define NY SPIN_FMU_NY

typedef enum { M_INSTANTIATED, M_INIT, M_EVENT, M_CONT, M_STEP, M_TERMINATED, M_ERROR } Mode;
#define S(mode) (1 << (mode))
#define ANY_BUT_ERROR (S(M_INSTANTIATED) | S(M_INIT) | S(M_EVENT) | S(M_CONT) | S(M_STEP) | S(M_TERMINATED))

/* work memory of one CasADi-generated function */
typedef struct {
  int (*eval)(const casadi_real**, casadi_real**, casadi_int*, casadi_real*, int);
  const casadi_real** arg;
  casadi_real** res;
  casadi_int* iw;
  casadi_real* w;
} Work;

typedef struct Core {
  void (*emit)(struct Core*, const char* msg); /* the wrapper's logger, status error */
  char name[256];
  int is_me, logging;
  Mode mode;
  double t;
  double x[NX], u[NU], du[NU], x0[NX], step;
  double dx[NX], y[NY];
  int fresh; /* dx, y valid for the current (x, u) */
  Work wf, wy;
  spin_fast_ws* fast; /* workspace of spin_f_fast (cache of table blocks) */
#if SPIN_FMU_HAS_FWD
  Work wfd, wyd;
#endif
} Core;

/* ---------------------------------------------------------------------------------- logging */
static int fail(Core* m, const char* fmt, ...) {
  char msg[1024];
  va_list ap;
  va_start(ap, fmt);
  vsnprintf(msg, sizeof msg, fmt, ap);
  va_end(ap);
  if (m && m->emit) m->emit(m, msg);
  return -1;
}

static int allowed(Core* m, const char* fn, int mask) {
  if (!m) return 0;
  if (mask & (1 << m->mode)) return 1;
  fail(m, "%s: not allowed in the current state (%d) of the FMU", fn, (int)m->mode);
  return 0;
}

/* ------------------------------------------------------------------------ CasADi functions */
static int work_init(Work* k, int (*eval)(const casadi_real**, casadi_real**, casadi_int*, casadi_real*, int),
                     int (*work)(casadi_int*, casadi_int*, casadi_int*, casadi_int*)) {
  casadi_int n_arg, n_res, n_iw, n_w;
  work(&n_arg, &n_res, &n_iw, &n_w);
  k->eval = eval;
  k->arg = calloc(n_arg > 0 ? n_arg : 1, sizeof(*k->arg));
  k->res = calloc(n_res > 0 ? n_res : 1, sizeof(*k->res));
  k->iw = calloc(n_iw > 0 ? n_iw : 1, sizeof(*k->iw));
  k->w = calloc(n_w > 0 ? n_w : 1, sizeof(*k->w));
  return k->arg && k->res && k->iw && k->w;
}

static void work_free(Work* k) {
  free((void*)k->arg); free(k->res); free(k->iw); free(k->w);
}

static int all_finite(const double* v, int n) {
  int i;
  for (i = 0; i < n; ++i) if (!isfinite(v[i])) return 0;
  return 1;
}

/* xdot = f(x, u); 0 on success */
static int eval_f(Core* m, const double* x, const double* u, double* xdot) {
  m->wf.arg[0] = x; m->wf.arg[1] = u; m->wf.res[0] = xdot;
  return m->wf.eval(m->wf.arg, m->wf.res, m->wf.iw, m->wf.w, 0) || !all_finite(xdot, NX);
}

/* dx and y at the current (x, u), cached until x or u change; 0 on success */
static int update(Core* m) {
  if (m->fresh) return 0;
  if (eval_f(m, m->x, m->u, m->dx))
    return fail(m, "the spin model's derivatives are not finite at t = %g s (V = %g m/s, alpha = %g rad)",
                m->t, m->x[0], m->x[1]);
  m->wy.arg[0] = m->x; m->wy.arg[1] = m->u; m->wy.res[0] = m->y;
  if (m->wy.eval(m->wy.arg, m->wy.res, m->wy.iw, m->wy.w, 0))
    return fail(m, "evaluating the spin model's outputs failed at t = %g s", m->t);
  m->fresh = 1;
  return 0;
}

/* ----------------------------------------------------------------------------- checks */
static int check_input(Core* m, int i, double v) {
  if (!isfinite(v)) return fail(m, "input %s = %g is not a finite number", SPIN_FMU_U_NAMES[i], v);
  if (v < SPIN_FMU_U_MIN[i] - SPIN_FMU_INPUT_TOL || v > SPIN_FMU_U_MAX[i] + SPIN_FMU_INPUT_TOL)
    return fail(m, "input %s = %.10g %s is outside its limits [%.10g, %.10g] %s; choose a value inside them",
                SPIN_FMU_U_NAMES[i], v, SPIN_FMU_U_UNITS[i], SPIN_FMU_U_MIN[i], SPIN_FMU_U_MAX[i],
                SPIN_FMU_U_UNITS[i]);
  return 0;
}

/* x = x0 with the quaternion normalised; 0 if the quaternion is (nearly) zero */
static int set_initial_state(Core* m) {
  double n = sqrt(m->x0[6] * m->x0[6] + m->x0[7] * m->x0[7] + m->x0[8] * m->x0[8] + m->x0[9] * m->x0[9]);
  int i;
  memcpy(m->x, m->x0, sizeof m->x);
  if (!(n > 1e-6)) return 0;
  for (i = 6; i < 10; ++i) m->x[i] /= n;
  return 1;
}

/* ------------------------------------------------------------------------------ lifetime */
static void core_defaults(Core* m) {
  int i;
  memcpy(m->x0, SPIN_FMU_X0_START, sizeof m->x0);
  set_initial_state(m);
  memcpy(m->u, SPIN_FMU_U_START, sizeof m->u);
  for (i = 0; i < NU; ++i) m->du[i] = 0;
  m->step = SPIN_FMU_STEP_START;
  m->t = 0;
  m->fresh = 0;
  m->mode = M_INSTANTIATED;
}

static void core_free(Core* m) {
  work_free(&m->wf); work_free(&m->wy);
  free(m->fast);
#if SPIN_FMU_HAS_FWD
  work_free(&m->wfd); work_free(&m->wyd);
#endif
}

/* work memory and defaults; 0 on success */
static int core_init(Core* m, const char* name, int is_me, int logging) {
  int ok;
  snprintf(m->name, sizeof m->name, "%s", name ? name : "");
  m->is_me = is_me;
  m->logging = logging;
  ok = work_init(&m->wf, spin_f, spin_f_work) && work_init(&m->wy, spin_outputs, spin_outputs_work);
  m->fast = malloc(sizeof *m->fast);
  if (m->fast) spin_fast_init(m->fast); else ok = 0;
#if SPIN_FMU_HAS_FWD
  ok = ok && work_init(&m->wfd, spin_f_fwd, spin_f_fwd_work) &&
       work_init(&m->wyd, spin_outputs_fwd, spin_outputs_fwd_work);
#endif
  if (!ok) return fail(m, "instantiating the FMU: out of memory");
  core_defaults(m);
  return 0;
}

static int core_exit_init(Core* m) {
  if (!set_initial_state(m))
    return fail(m, "the initial quaternion x0_q0..x0_q3 is (nearly) zero; give a unit quaternion (scalar first)");
  m->fresh = 0;
  if (update(m)) { m->mode = M_ERROR; return -1; }
  m->mode = m->is_me ? M_EVENT : M_STEP;
  return 0;
}

/* --------------------------------------------------------------------------- get / set */
static int core_get(Core* m, const unsigned int vr[], size_t n, double value[]) {
  size_t i;
  if (n > 0 && m->mode != M_INSTANTIATED && update(m)) return -1;
  for (i = 0; i < n; ++i) {
    unsigned int r = vr[i];
    if (r < VR_DX) value[i] = m->x[r - VR_X];
    else if (r < VR_U) {
      if (m->mode == M_INSTANTIATED) return fail(m, "derivatives are known after initialisation");
      value[i] = m->dx[r - VR_DX];
    } else if (r < VR_Y) value[i] = m->u[r - VR_U];
    else if (r < VR_X0) {
      if (m->mode == M_INSTANTIATED) return fail(m, "outputs are known after initialisation");
      value[i] = m->y[r - VR_Y];
    } else if (r < VR_STEP) value[i] = m->x0[r - VR_X0];
    else if (r == VR_STEP) value[i] = m->step;
    else if (r == VR_TIME) value[i] = m->t;
    else return fail(m, "unknown value reference %u", r);
  }
  return 0;
}

static int core_set(Core* m, const unsigned int vr[], size_t n, const double value[]) {
  size_t i;
  int before_run = m->mode == M_INSTANTIATED || m->mode == M_INIT;
  for (i = 0; i < n; ++i) { /* check everything before changing anything */
    unsigned int r = vr[i];
    if (r >= VR_U && r < VR_Y) {
      if (check_input(m, (int)(r - VR_U), value[i])) return -1;
    } else if (r >= VR_X0 && r <= VR_STEP) {
      if (!before_run) return fail(m, "parameter (value reference %u) is fixed after initialisation", r);
      if (!isfinite(value[i])) return fail(m, "parameter (value reference %u) = %g is not finite", r, value[i]);
      if (r == VR_STEP && !(value[i] > 0)) return fail(m, "rk4_step = %g s must be positive", value[i]);
    } else {
      return fail(m, "value reference %u is not an input or parameter; states are set with the "
                  "continuous-states call (model exchange) or through the x0_* parameters", r);
    }
  }
  for (i = 0; i < n; ++i) {
    unsigned int r = vr[i];
    if (r < VR_Y) m->u[r - VR_U] = value[i];
    else if (r < VR_STEP) m->x0[r - VR_X0] = value[i];
    else m->step = value[i];
  }
  if (before_run) set_initial_state(m); /* the states are calculated from x0_* */
  m->fresh = 0;
  return 0;
}

static int core_set_states(Core* m, const double x[], size_t nx) {
  if (nx != NX) return fail(m, "%u states given, the model has %d", (unsigned)nx, NX);
  if (!all_finite(x, NX)) return fail(m, "a state is not finite (NaN or inf)");
  memcpy(m->x, x, sizeof m->x);
  m->fresh = 0;
  return 0;
}

/* Directional derivatives of derivatives and outputs with respect to states and inputs, from
 * the forward-mode derivatives generated with the model (exact, not finite differences). */
static int core_directional(Core* m, const unsigned int unknowns[], size_t nu, const unsigned int knowns[],
                            size_t nk, const double seed[], double out[]) {
#if SPIN_FMU_HAS_FWD
  double sx[NX] = {0}, su[NU] = {0}, dxd[NX], dyd[NY];
  size_t i;
  for (i = 0; i < nk; ++i) {
    unsigned int r = knowns[i];
    if (!isfinite(seed[i])) return fail(m, "directional derivative: seed %g is not finite", seed[i]);
    if (r < VR_DX) sx[r - VR_X] += seed[i];
    else if (r >= VR_U && r < VR_Y) su[r - VR_U] += seed[i];
    else return fail(m, "directional derivative: known value reference %u is not a state or input", r);
  }
  m->wfd.arg[0] = m->x; m->wfd.arg[1] = m->u; m->wfd.arg[2] = sx; m->wfd.arg[3] = su; m->wfd.res[0] = dxd;
  m->wyd.arg[0] = m->x; m->wyd.arg[1] = m->u; m->wyd.arg[2] = sx; m->wyd.arg[3] = su; m->wyd.res[0] = dyd;
  if (m->wfd.eval(m->wfd.arg, m->wfd.res, m->wfd.iw, m->wfd.w, 0) ||
      m->wyd.eval(m->wyd.arg, m->wyd.res, m->wyd.iw, m->wyd.w, 0))
    return fail(m, "directional derivative: evaluating the derivative failed");
  for (i = 0; i < nu; ++i) {
    unsigned int r = unknowns[i];
    if (r >= VR_DX && r < VR_U) out[i] = dxd[r - VR_DX];
    else if (r >= VR_Y && r < VR_X0) out[i] = dyd[r - VR_Y];
    else return fail(m, "directional derivative: unknown value reference %u is not a derivative or output", r);
  }
  return 0;
#else
  (void)unknowns; (void)nu; (void)knowns; (void)nk; (void)seed; (void)out;
  return fail(m, "this FMU was built without directional derivatives");
#endif
}

/* ------------------------------------------------------------------------ co-simulation */
/* one RK4 step of length h from (t, x) with u(t') = u0 + du (t' - t0), f by spin_f_fast */
static int rk4(Core* m, double t, double h, double t0, const double* u0, double* x) {
  double k[4][NX], xs[NX], u[NU];
  static const double c[4] = {0.0, 0.5, 0.5, 1.0};
  int s, i;
  for (s = 0; s < 4; ++s) {
    for (i = 0; i < NU; ++i) u[i] = u0[i] + m->du[i] * (t + c[s] * h - t0);
    for (i = 0; i < NX; ++i) xs[i] = x[i] + (s ? c[s] * h * k[s - 1][i] : 0.0);
    spin_f_fast(m->fast, xs, u, k[s]);
    if (!all_finite(k[s], NX)) return 1;
  }
  for (i = 0; i < NX; ++i) x[i] += h / 6.0 * (k[0][i] + 2 * k[1][i] + 2 * k[2][i] + k[3][i]);
  return 0;
}

static int core_do_step(Core* m, double t, double h) {
  double x[NX], u_end[NU], hs;
  long n, k;
  int i;
  if (!(h > 0) || !isfinite(h)) return fail(m, "communication step %g s must be positive and finite", h);
  if (!isfinite(t) || fabs(t - m->t) > 1e-9 * (1.0 + fabs(t)))
    return fail(m, "current communication point %.17g s differs from the FMU's time %.17g s", t, m->t);
  for (i = 0; i < NU; ++i) {
    u_end[i] = m->u[i] + m->du[i] * h;
    if (check_input(m, i, u_end[i]))
      return fail(m, "input %s extrapolated with its derivative leaves its limits by the end of the step",
                  SPIN_FMU_U_NAMES[i]);
  }
  n = (long)ceil(h / m->step - 1e-9);
  if (n < 1) n = 1;
  hs = h / n;
  memcpy(x, m->x, sizeof x);
  for (k = 0; k < n; ++k) {
    if (rk4(m, t + k * hs, hs, t, m->u, x)) {
      m->mode = M_ERROR;
      return fail(m, "the spin model's derivatives are not finite at t = %g s", t + k * hs);
    }
  }
  memcpy(m->x, x, sizeof x);
  memcpy(m->u, u_end, sizeof u_end);
  for (i = 0; i < NU; ++i) m->du[i] = 0;
  m->t = t + h;
  m->fresh = 0;
  return 0;
}

#endif /* SPIN_FMU_CORE_H */
