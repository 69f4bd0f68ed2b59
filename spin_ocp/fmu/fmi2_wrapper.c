/* spin_fmu.c -- FMI 2.0 wrapper (model exchange and co-simulation) of the spin_ocp spin model.
 *
 * Part of spin_ocp (BSD-3-Clause). Copied unchanged into every FMU's sources/ folder by
 * spin_ocp.fmu; the model-specific numbers live in spin_fmu_config.h (generated), the dynamics
 * in spin_fmu_model.c (CasADi-generated C: spin_f, spin_outputs and, if SPIN_FMU_HAS_FWD,
 * their forward derivatives spin_f_fwd, spin_outputs_fwd).
 *
 * Variables (all Real, value reference = index in modelDescription.xml - 1):
 *   VR_X   .. +NX   states x (SI, rad), VR_DX .. +NX  their derivatives,
 *   VR_U   .. +NU   inputs u (de, dr, da rad, thrust N), checked against [min, max],
 *   VR_Y   .. +NY   outputs y of spin_outputs,
 *   VR_X0  .. +NX   parameters: initial state (the quaternion is normalised at initialisation),
 *   VR_STEP         parameter: fixed RK4 step of fmi2DoStep (s).
 * Co-simulation: a communication step h is split into n = ceil(h / step) equal RK4 substeps;
 * inputs are held over the step, or follow u + du * (t - t_step) if fmi2SetRealInputDerivatives
 * gave first derivatives. Bad use (NaN, inputs outside their limits, h <= 0, a call in the
 * wrong state) returns fmi2Error with a message through the logger; nothing is clamped.
 */
#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi2Functions.h"
#include "spin_fmu_config.h"
#include "spin_fmu_model.h"

#define NX SPIN_FMU_NX
#define NU SPIN_FMU_NU
#define NY SPIN_FMU_NY

typedef enum { M_INSTANTIATED, M_INIT, M_EVENT, M_CONT, M_STEP, M_TERMINATED, M_ERROR } Mode;

/* work memory of one CasADi-generated function */
typedef struct {
  int (*eval)(const casadi_real**, casadi_real**, casadi_int*, casadi_real*, int);
  const casadi_real** arg;
  casadi_real** res;
  casadi_int* iw;
  casadi_real* w;
} Work;

typedef struct {
  fmi2CallbackFunctions cb;
  char name[256];
  fmi2Type type;
  int logging;
  Mode mode;
  double t;
  double x[NX], u[NU], du[NU], x0[NX], step;
  double dx[NX], y[NY];
  int fresh; /* dx, y valid for the current (x, u) */
  Work wf, wy;
#if SPIN_FMU_HAS_FWD
  Work wfd, wyd;
#endif
} Instance;

/* ---------------------------------------------------------------------------------- logging */
static fmi2Status fail(Instance* m, const char* fmt, ...) {
  char msg[1024];
  va_list ap;
  va_start(ap, fmt);
  vsnprintf(msg, sizeof msg, fmt, ap);
  va_end(ap);
  if (m && m->cb.logger) m->cb.logger(m->cb.componentEnvironment, m->name, fmi2Error, "logStatusError", "%s", msg);
  return fmi2Error;
}

static int allowed(Instance* m, const char* fn, int mask) {
  if (!m) return 0;
  if (mask & (1 << m->mode)) return 1;
  fail(m, "%s: not allowed in the current state (%d) of the FMU", fn, (int)m->mode);
  return 0;
}
#define S(mode) (1 << (mode))
#define ANY_BUT_ERROR (S(M_INSTANTIATED) | S(M_INIT) | S(M_EVENT) | S(M_CONT) | S(M_STEP) | S(M_TERMINATED))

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
static int eval_f(Instance* m, const double* x, const double* u, double* xdot) {
  m->wf.arg[0] = x; m->wf.arg[1] = u; m->wf.res[0] = xdot;
  return m->wf.eval(m->wf.arg, m->wf.res, m->wf.iw, m->wf.w, 0) || !all_finite(xdot, NX);
}

/* dx and y at the current (x, u), cached until x or u change */
static fmi2Status update(Instance* m) {
  if (m->fresh) return fmi2OK;
  if (eval_f(m, m->x, m->u, m->dx))
    return fail(m, "the spin model's derivatives are not finite at t = %g s (V = %g m/s, alpha = %g rad)",
                m->t, m->x[0], m->x[1]);
  m->wy.arg[0] = m->x; m->wy.arg[1] = m->u; m->wy.res[0] = m->y;
  if (m->wy.eval(m->wy.arg, m->wy.res, m->wy.iw, m->wy.w, 0))
    return fail(m, "evaluating the spin model's outputs failed at t = %g s", m->t);
  m->fresh = 1;
  return fmi2OK;
}

/* ----------------------------------------------------------------------------- checks */
static fmi2Status check_input(Instance* m, int i, double v) {
  if (!isfinite(v)) return fail(m, "input %s = %g is not a finite number", SPIN_FMU_U_NAMES[i], v);
  if (v < SPIN_FMU_U_MIN[i] - SPIN_FMU_INPUT_TOL || v > SPIN_FMU_U_MAX[i] + SPIN_FMU_INPUT_TOL)
    return fail(m, "input %s = %.10g %s is outside its limits [%.10g, %.10g] %s; choose a value inside them",
                SPIN_FMU_U_NAMES[i], v, SPIN_FMU_U_UNITS[i], SPIN_FMU_U_MIN[i], SPIN_FMU_U_MAX[i],
                SPIN_FMU_U_UNITS[i]);
  return fmi2OK;
}

/* x = x0 with the quaternion normalised; 0 if the quaternion is (nearly) zero */
static int set_initial_state(Instance* m) {
  double n = sqrt(m->x0[6] * m->x0[6] + m->x0[7] * m->x0[7] + m->x0[8] * m->x0[8] + m->x0[9] * m->x0[9]);
  int i;
  memcpy(m->x, m->x0, sizeof m->x);
  if (!(n > 1e-6)) return 0;
  for (i = 6; i < 10; ++i) m->x[i] /= n;
  return 1;
}

/* ------------------------------------------------------------------------------ common */
const char* fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }
const char* fmi2GetVersion(void) { return fmi2Version; }

fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean loggingOn, size_t n, const fmi2String cat[]) {
  Instance* m = (Instance*)c;
  (void)n; (void)cat;
  if (!allowed(m, "fmi2SetDebugLogging", ANY_BUT_ERROR | S(M_ERROR))) return fmi2Error;
  m->logging = loggingOn;
  return fmi2OK;
}

static void set_defaults(Instance* m) {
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

fmi2Component fmi2Instantiate(fmi2String name, fmi2Type type, fmi2String guid, fmi2String location,
                              const fmi2CallbackFunctions* cb, fmi2Boolean visible, fmi2Boolean loggingOn) {
  Instance* m;
  int ok;
  (void)location; (void)visible;
  if (!cb || !cb->logger) return NULL;
  if (!guid || strcmp(guid, SPIN_FMU_GUID) != 0) {
    cb->logger(cb->componentEnvironment, name, fmi2Error, "logStatusError",
               "fmi2Instantiate: GUID %s does not match this FMU's %s", guid ? guid : "(null)", SPIN_FMU_GUID);
    return NULL;
  }
  if ((type == fmi2ModelExchange && !SPIN_FMU_HAS_ME) || (type == fmi2CoSimulation && !SPIN_FMU_HAS_CS)) {
    cb->logger(cb->componentEnvironment, name, fmi2Error, "logStatusError",
               "fmi2Instantiate: this FMU was built without %s", type == fmi2ModelExchange ?
               "model exchange" : "co-simulation");
    return NULL;
  }
  m = calloc(1, sizeof *m);
  if (!m) return NULL;
  m->cb = *cb;
  snprintf(m->name, sizeof m->name, "%s", name ? name : "");
  m->type = type;
  m->logging = loggingOn;
  ok = work_init(&m->wf, spin_f, spin_f_work) && work_init(&m->wy, spin_outputs, spin_outputs_work);
#if SPIN_FMU_HAS_FWD
  ok = ok && work_init(&m->wfd, spin_f_fwd, spin_f_fwd_work) &&
       work_init(&m->wyd, spin_outputs_fwd, spin_outputs_fwd_work);
#endif
  if (!ok) {
    fail(m, "fmi2Instantiate: out of memory");
    return NULL;
  }
  set_defaults(m);
  return m;
}

void fmi2FreeInstance(fmi2Component c) {
  Instance* m = (Instance*)c;
  if (!m) return;
  work_free(&m->wf); work_free(&m->wy);
#if SPIN_FMU_HAS_FWD
  work_free(&m->wfd); work_free(&m->wyd);
#endif
  free(m);
}

fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean tolDefined, fmi2Real tol, fmi2Real t0,
                               fmi2Boolean stopDefined, fmi2Real tStop) {
  Instance* m = (Instance*)c;
  (void)tolDefined; (void)tol; (void)stopDefined; (void)tStop;
  if (!allowed(m, "fmi2SetupExperiment", S(M_INSTANTIATED))) return fmi2Error;
  if (!isfinite(t0)) return fail(m, "fmi2SetupExperiment: start time %g is not finite", t0);
  m->t = t0;
  return fmi2OK;
}

fmi2Status fmi2EnterInitializationMode(fmi2Component c) {
  Instance* m = (Instance*)c;
  if (!allowed(m, "fmi2EnterInitializationMode", S(M_INSTANTIATED))) return fmi2Error;
  m->mode = M_INIT;
  return fmi2OK;
}

fmi2Status fmi2ExitInitializationMode(fmi2Component c) {
  Instance* m = (Instance*)c;
  if (!allowed(m, "fmi2ExitInitializationMode", S(M_INIT))) return fmi2Error;
  if (!set_initial_state(m))
    return fail(m, "the initial quaternion x0_q0..x0_q3 is (nearly) zero; give a unit quaternion (scalar first)");
  m->fresh = 0;
  if (update(m) != fmi2OK) { m->mode = M_ERROR; return fmi2Error; }
  m->mode = m->type == fmi2ModelExchange ? M_EVENT : M_STEP;
  return fmi2OK;
}

fmi2Status fmi2Terminate(fmi2Component c) {
  Instance* m = (Instance*)c;
  if (!allowed(m, "fmi2Terminate", S(M_EVENT) | S(M_CONT) | S(M_STEP))) return fmi2Error;
  m->mode = M_TERMINATED;
  return fmi2OK;
}

fmi2Status fmi2Reset(fmi2Component c) {
  Instance* m = (Instance*)c;
  if (!allowed(m, "fmi2Reset", ANY_BUT_ERROR | S(M_ERROR))) return fmi2Error;
  set_defaults(m);
  return fmi2OK;
}

/* --------------------------------------------------------------------------- get / set */
fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Real value[]) {
  Instance* m = (Instance*)c;
  size_t i;
  if (!allowed(m, "fmi2GetReal", ANY_BUT_ERROR)) return fmi2Error;
  if (n > 0 && m->mode != M_INSTANTIATED && update(m) != fmi2OK) return fmi2Error;
  for (i = 0; i < n; ++i) {
    fmi2ValueReference r = vr[i];
    if (r < VR_DX) value[i] = m->x[r - VR_X];
    else if (r < VR_U) {
      if (m->mode == M_INSTANTIATED) return fail(m, "fmi2GetReal: derivatives are known after initialisation");
      value[i] = m->dx[r - VR_DX];
    } else if (r < VR_Y) value[i] = m->u[r - VR_U];
    else if (r < VR_X0) {
      if (m->mode == M_INSTANTIATED) return fail(m, "fmi2GetReal: outputs are known after initialisation");
      value[i] = m->y[r - VR_Y];
    } else if (r < VR_STEP) value[i] = m->x0[r - VR_X0];
    else if (r == VR_STEP) value[i] = m->step;
    else return fail(m, "fmi2GetReal: unknown value reference %u", (unsigned)r);
  }
  return fmi2OK;
}

fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Real value[]) {
  Instance* m = (Instance*)c;
  size_t i;
  int before_run;
  if (!allowed(m, "fmi2SetReal", S(M_INSTANTIATED) | S(M_INIT) | S(M_EVENT) | S(M_CONT) | S(M_STEP))) return fmi2Error;
  before_run = m->mode == M_INSTANTIATED || m->mode == M_INIT;
  for (i = 0; i < n; ++i) { /* check everything before changing anything */
    fmi2ValueReference r = vr[i];
    if (r >= VR_U && r < VR_Y) {
      if (check_input(m, (int)(r - VR_U), value[i]) != fmi2OK) return fmi2Error;
    } else if (r >= VR_X0 && r <= VR_STEP) {
      if (!before_run) return fail(m, "fmi2SetReal: parameter (value reference %u) is fixed after initialisation", (unsigned)r);
      if (!isfinite(value[i])) return fail(m, "fmi2SetReal: parameter (value reference %u) = %g is not finite", (unsigned)r, value[i]);
      if (r == VR_STEP && !(value[i] > 0))
        return fail(m, "fmi2SetReal: rk4_step = %g s must be positive", value[i]);
    } else {
      return fail(m, "fmi2SetReal: value reference %u is not an input or parameter; states are set with "
                  "fmi2SetContinuousStates (model exchange) or through the x0_* parameters", (unsigned)r);
    }
  }
  for (i = 0; i < n; ++i) {
    fmi2ValueReference r = vr[i];
    if (r < VR_Y) m->u[r - VR_U] = value[i];
    else if (r < VR_STEP) m->x0[r - VR_X0] = value[i];
    else m->step = value[i];
  }
  if (before_run) set_initial_state(m); /* the states are calculated from x0_* */
  m->fresh = 0;
  return fmi2OK;
}

fmi2Status fmi2GetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Integer v[]) {
  (void)vr; (void)v;
  return n ? fail((Instance*)c, "fmi2GetInteger: this FMU has no Integer variables") : fmi2OK;
}
fmi2Status fmi2GetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Boolean v[]) {
  (void)vr; (void)v;
  return n ? fail((Instance*)c, "fmi2GetBoolean: this FMU has no Boolean variables") : fmi2OK;
}
fmi2Status fmi2GetString(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2String v[]) {
  (void)vr; (void)v;
  return n ? fail((Instance*)c, "fmi2GetString: this FMU has no String variables") : fmi2OK;
}
fmi2Status fmi2SetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Integer v[]) {
  (void)vr; (void)v;
  return n ? fail((Instance*)c, "fmi2SetInteger: this FMU has no Integer variables") : fmi2OK;
}
fmi2Status fmi2SetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Boolean v[]) {
  (void)vr; (void)v;
  return n ? fail((Instance*)c, "fmi2SetBoolean: this FMU has no Boolean variables") : fmi2OK;
}
fmi2Status fmi2SetString(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2String v[]) {
  (void)vr; (void)v;
  return n ? fail((Instance*)c, "fmi2SetString: this FMU has no String variables") : fmi2OK;
}

/* FMU state save/restore is not supported (canGetAndSetFMUstate = false) */
fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate* s) {
  (void)s; return fail((Instance*)c, "fmi2GetFMUstate: not supported by this FMU");
}
fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate s) {
  (void)s; return fail((Instance*)c, "fmi2SetFMUstate: not supported by this FMU");
}
fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate* s) {
  (void)s; return fail((Instance*)c, "fmi2FreeFMUstate: not supported by this FMU");
}
fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate s, size_t* size) {
  (void)s; (void)size; return fail((Instance*)c, "fmi2SerializedFMUstateSize: not supported by this FMU");
}
fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate s, fmi2Byte b[], size_t size) {
  (void)s; (void)b; (void)size; return fail((Instance*)c, "fmi2SerializeFMUstate: not supported by this FMU");
}
fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte b[], size_t size, fmi2FMUstate* s) {
  (void)s; (void)b; (void)size; return fail((Instance*)c, "fmi2DeSerializeFMUstate: not supported by this FMU");
}

/* Directional derivatives of derivatives and outputs with respect to states and inputs,
 * from the forward-mode derivatives generated with the model (exact, not finite differences). */
fmi2Status fmi2GetDirectionalDerivative(fmi2Component c, const fmi2ValueReference vUnknown[], size_t nUnknown,
                                        const fmi2ValueReference vKnown[], size_t nKnown,
                                        const fmi2Real dvKnown[], fmi2Real dvUnknown[]) {
  Instance* m = (Instance*)c;
#if SPIN_FMU_HAS_FWD
  double sx[NX] = {0}, su[NU] = {0}, dxd[NX], dyd[NY];
  size_t i;
  if (!allowed(m, "fmi2GetDirectionalDerivative", S(M_INIT) | S(M_EVENT) | S(M_CONT) | S(M_STEP))) return fmi2Error;
  for (i = 0; i < nKnown; ++i) {
    fmi2ValueReference r = vKnown[i];
    if (!isfinite(dvKnown[i])) return fail(m, "fmi2GetDirectionalDerivative: seed %g is not finite", dvKnown[i]);
    if (r < VR_DX) sx[r - VR_X] += dvKnown[i];
    else if (r >= VR_U && r < VR_Y) su[r - VR_U] += dvKnown[i];
    else return fail(m, "fmi2GetDirectionalDerivative: known value reference %u is not a state or input", (unsigned)r);
  }
  m->wfd.arg[0] = m->x; m->wfd.arg[1] = m->u; m->wfd.arg[2] = sx; m->wfd.arg[3] = su; m->wfd.res[0] = dxd;
  m->wyd.arg[0] = m->x; m->wyd.arg[1] = m->u; m->wyd.arg[2] = sx; m->wyd.arg[3] = su; m->wyd.res[0] = dyd;
  if (m->wfd.eval(m->wfd.arg, m->wfd.res, m->wfd.iw, m->wfd.w, 0) ||
      m->wyd.eval(m->wyd.arg, m->wyd.res, m->wyd.iw, m->wyd.w, 0))
    return fail(m, "fmi2GetDirectionalDerivative: evaluating the derivative failed");
  for (i = 0; i < nUnknown; ++i) {
    fmi2ValueReference r = vUnknown[i];
    if (r >= VR_DX && r < VR_U) dvUnknown[i] = dxd[r - VR_DX];
    else if (r >= VR_Y && r < VR_X0) dvUnknown[i] = dyd[r - VR_Y];
    else return fail(m, "fmi2GetDirectionalDerivative: unknown value reference %u is not a derivative or output", (unsigned)r);
  }
  return fmi2OK;
#else
  (void)vUnknown; (void)nUnknown; (void)vKnown; (void)nKnown; (void)dvKnown; (void)dvUnknown;
  return fail(m, "fmi2GetDirectionalDerivative: this FMU was built without derivatives (providesDirectionalDerivative = false)");
#endif
}

/* ---------------------------------------------------------------------- model exchange */
fmi2Status fmi2EnterEventMode(fmi2Component c) {
  Instance* m = (Instance*)c;
  if (!allowed(m, "fmi2EnterEventMode", S(M_EVENT) | S(M_CONT))) return fmi2Error;
  m->mode = M_EVENT;
  return fmi2OK;
}

fmi2Status fmi2NewDiscreteStates(fmi2Component c, fmi2EventInfo* info) {
  Instance* m = (Instance*)c;
  if (!allowed(m, "fmi2NewDiscreteStates", S(M_EVENT))) return fmi2Error;
  info->newDiscreteStatesNeeded = fmi2False;
  info->terminateSimulation = fmi2False;
  info->nominalsOfContinuousStatesChanged = fmi2False;
  info->valuesOfContinuousStatesChanged = fmi2False;
  info->nextEventTimeDefined = fmi2False;
  info->nextEventTime = 0;
  return fmi2OK;
}

fmi2Status fmi2EnterContinuousTimeMode(fmi2Component c) {
  Instance* m = (Instance*)c;
  if (!allowed(m, "fmi2EnterContinuousTimeMode", S(M_EVENT))) return fmi2Error;
  m->mode = M_CONT;
  return fmi2OK;
}

fmi2Status fmi2CompletedIntegratorStep(fmi2Component c, fmi2Boolean noSetFMUStatePriorToCurrentPoint,
                                       fmi2Boolean* enterEventMode, fmi2Boolean* terminateSimulation) {
  Instance* m = (Instance*)c;
  (void)noSetFMUStatePriorToCurrentPoint;
  if (!allowed(m, "fmi2CompletedIntegratorStep", S(M_CONT))) return fmi2Error;
  *enterEventMode = fmi2False;
  *terminateSimulation = fmi2False;
  return fmi2OK;
}

fmi2Status fmi2SetTime(fmi2Component c, fmi2Real time) {
  Instance* m = (Instance*)c;
  if (!allowed(m, "fmi2SetTime", S(M_EVENT) | S(M_CONT))) return fmi2Error;
  if (!isfinite(time)) return fail(m, "fmi2SetTime: time %g is not finite", time);
  m->t = time;
  return fmi2OK;
}

fmi2Status fmi2SetContinuousStates(fmi2Component c, const fmi2Real x[], size_t nx) {
  Instance* m = (Instance*)c;
  if (!allowed(m, "fmi2SetContinuousStates", S(M_CONT))) return fmi2Error;
  if (nx != NX) return fail(m, "fmi2SetContinuousStates: %u states given, the model has %d", (unsigned)nx, NX);
  if (!all_finite(x, NX)) return fail(m, "fmi2SetContinuousStates: a state is not finite (NaN or inf)");
  memcpy(m->x, x, sizeof m->x);
  m->fresh = 0;
  return fmi2OK;
}

fmi2Status fmi2GetDerivatives(fmi2Component c, fmi2Real dx[], size_t nx) {
  Instance* m = (Instance*)c;
  if (!allowed(m, "fmi2GetDerivatives", S(M_INIT) | S(M_EVENT) | S(M_CONT) | S(M_TERMINATED))) return fmi2Error;
  if (nx != NX) return fail(m, "fmi2GetDerivatives: %u derivatives asked, the model has %d", (unsigned)nx, NX);
  if (update(m) != fmi2OK) return fmi2Error;
  memcpy(dx, m->dx, sizeof m->dx);
  return fmi2OK;
}

fmi2Status fmi2GetEventIndicators(fmi2Component c, fmi2Real z[], size_t nz) {
  Instance* m = (Instance*)c;
  (void)z;
  if (nz != 0) return fail(m, "fmi2GetEventIndicators: the model has no event indicators");
  return fmi2OK;
}

fmi2Status fmi2GetContinuousStates(fmi2Component c, fmi2Real x[], size_t nx) {
  Instance* m = (Instance*)c;
  if (!allowed(m, "fmi2GetContinuousStates", S(M_INIT) | S(M_EVENT) | S(M_CONT) | S(M_TERMINATED))) return fmi2Error;
  if (nx != NX) return fail(m, "fmi2GetContinuousStates: %u states asked, the model has %d", (unsigned)nx, NX);
  memcpy(x, m->x, sizeof m->x);
  return fmi2OK;
}

fmi2Status fmi2GetNominalsOfContinuousStates(fmi2Component c, fmi2Real x_nominal[], size_t nx) {
  Instance* m = (Instance*)c;
  if (!allowed(m, "fmi2GetNominalsOfContinuousStates", ANY_BUT_ERROR)) return fmi2Error;
  if (nx != NX) return fail(m, "fmi2GetNominalsOfContinuousStates: %u asked, the model has %d", (unsigned)nx, NX);
  memcpy(x_nominal, SPIN_FMU_X_NOMINAL, sizeof(double) * NX);
  return fmi2OK;
}

/* ------------------------------------------------------------------------ co-simulation */
fmi2Status fmi2SetRealInputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                                       const fmi2Integer order[], const fmi2Real value[]) {
  Instance* m = (Instance*)c;
  size_t i;
  if (!allowed(m, "fmi2SetRealInputDerivatives", S(M_INIT) | S(M_STEP))) return fmi2Error;
  for (i = 0; i < n; ++i) {
    if (vr[i] < VR_U || vr[i] >= VR_Y) return fail(m, "fmi2SetRealInputDerivatives: value reference %u is not an input", (unsigned)vr[i]);
    if (order[i] != 1) return fail(m, "fmi2SetRealInputDerivatives: only first derivatives are used (order %d given)", (int)order[i]);
    if (!isfinite(value[i])) return fail(m, "fmi2SetRealInputDerivatives: derivative of %s = %g is not finite", SPIN_FMU_U_NAMES[vr[i] - VR_U], value[i]);
  }
  for (i = 0; i < n; ++i) m->du[vr[i] - VR_U] = value[i];
  return fmi2OK;
}

fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                                        const fmi2Integer order[], fmi2Real value[]) {
  (void)vr; (void)order; (void)value;
  return n ? fail((Instance*)c, "fmi2GetRealOutputDerivatives: not provided (maxOutputDerivativeOrder = 0)") : fmi2OK;
}

/* one RK4 step of length h from (t, x) with u(t') = u0 + du (t' - t0) */
static int rk4(Instance* m, double t, double h, double t0, const double* u0, double* x) {
  double k[4][NX], xs[NX], u[NU];
  static const double c[4] = {0.0, 0.5, 0.5, 1.0};
  int s, i;
  for (s = 0; s < 4; ++s) {
    for (i = 0; i < NU; ++i) u[i] = u0[i] + m->du[i] * (t + c[s] * h - t0);
    for (i = 0; i < NX; ++i) xs[i] = x[i] + (s ? c[s] * h * k[s - 1][i] : 0.0);
    if (eval_f(m, xs, u, k[s])) return 1;
  }
  for (i = 0; i < NX; ++i) x[i] += h / 6.0 * (k[0][i] + 2 * k[1][i] + 2 * k[2][i] + k[3][i]);
  return 0;
}

fmi2Status fmi2DoStep(fmi2Component c, fmi2Real t, fmi2Real h, fmi2Boolean noSetFMUStatePriorToCurrentPoint) {
  Instance* m = (Instance*)c;
  double x[NX], u_end[NU], hs;
  long n, k;
  int i;
  (void)noSetFMUStatePriorToCurrentPoint;
  if (!allowed(m, "fmi2DoStep", S(M_STEP))) return fmi2Error;
  if (!(h > 0) || !isfinite(h))
    return fail(m, "fmi2DoStep: communication step %g s must be positive and finite", h);
  if (!isfinite(t) || fabs(t - m->t) > 1e-9 * (1.0 + fabs(t)))
    return fail(m, "fmi2DoStep: current communication point %.17g s differs from the FMU's time %.17g s", t, m->t);
  for (i = 0; i < NU; ++i) {
    u_end[i] = m->u[i] + m->du[i] * h;
    if (check_input(m, i, u_end[i]) != fmi2OK)
      return fail(m, "fmi2DoStep: input %s extrapolated with its derivative leaves its limits by the end of the step", SPIN_FMU_U_NAMES[i]);
  }
  n = (long)ceil(h / m->step - 1e-9);
  if (n < 1) n = 1;
  hs = h / n;
  memcpy(x, m->x, sizeof x);
  for (k = 0; k < n; ++k) {
    if (rk4(m, t + k * hs, hs, t, m->u, x)) {
      m->mode = M_ERROR;
      return fail(m, "fmi2DoStep: the spin model's derivatives are not finite at t = %g s", t + k * hs);
    }
  }
  memcpy(m->x, x, sizeof x);
  memcpy(m->u, u_end, sizeof u_end);
  for (i = 0; i < NU; ++i) m->du[i] = 0;
  m->t = t + h;
  m->fresh = 0;
  return fmi2OK;
}

fmi2Status fmi2CancelStep(fmi2Component c) {
  return fail((Instance*)c, "fmi2CancelStep: fmi2DoStep never returns fmi2Pending here");
}

fmi2Status fmi2GetStatus(fmi2Component c, const fmi2StatusKind s, fmi2Status* value) {
  (void)s; (void)value; return fail((Instance*)c, "fmi2GetStatus: no asynchronous steps, no status to ask");
}
fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind s, fmi2Real* value) {
  Instance* m = (Instance*)c;
  if (s == fmi2LastSuccessfulTime) { *value = m->t; return fmi2OK; }
  return fail(m, "fmi2GetRealStatus: only fmi2LastSuccessfulTime is provided");
}
fmi2Status fmi2GetIntegerStatus(fmi2Component c, const fmi2StatusKind s, fmi2Integer* value) {
  (void)s; (void)value; return fail((Instance*)c, "fmi2GetIntegerStatus: not provided");
}
fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind s, fmi2Boolean* value) {
  (void)s; (void)value; return fail((Instance*)c, "fmi2GetBooleanStatus: not provided");
}
fmi2Status fmi2GetStringStatus(fmi2Component c, const fmi2StatusKind s, fmi2String* value) {
  (void)s; (void)value; return fail((Instance*)c, "fmi2GetStringStatus: not provided");
}
