/* spin_fmu.c -- FMI 2.0 wrapper (model exchange and co-simulation) of the spin_ocp spin model.
 *
 * Part of spin_ocp (BSD-3-Clause). Copied unchanged into every FMI 2.0 FMU's sources/ folder by
 * spin_ocp.fmu. The instance, its variables and the RK4 co-simulation step are in
 * spin_fmu_core.h (shared with the FMI 3.0 wrapper); this file maps the FMI 2.0 calls onto them.
 * Value reference = index in modelDescription.xml - 1. Bad use returns fmi2Error with a message
 * through the logger.
 */
#include "fmi2Functions.h"
#include "spin_fmu_core.h"

typedef struct {
  Core core; /* first member: an Instance* is a Core* */
  fmi2CallbackFunctions cb;
} Instance;

static void emit(Core* c, const char* msg) {
  Instance* m = (Instance*)c;
  if (m->cb.logger) m->cb.logger(m->cb.componentEnvironment, c->name, fmi2Error, "logStatusError", "%s", msg);
}

#define CORE(c) ((Core*)(c))
#define STATUS(expr) ((expr) ? fmi2Error : fmi2OK)
#define ERR(c, ...) (fail(CORE(c), __VA_ARGS__), fmi2Error)

/* ------------------------------------------------------------------------------ common */
const char* fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }
const char* fmi2GetVersion(void) { return fmi2Version; }

fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean loggingOn, size_t n, const fmi2String cat[]) {
  (void)n; (void)cat;
  if (!allowed(CORE(c), "fmi2SetDebugLogging", ANY_BUT_ERROR | S(M_ERROR))) return fmi2Error;
  CORE(c)->logging = loggingOn;
  return fmi2OK;
}

fmi2Component fmi2Instantiate(fmi2String name, fmi2Type type, fmi2String guid, fmi2String location,
                              const fmi2CallbackFunctions* cb, fmi2Boolean visible, fmi2Boolean loggingOn) {
  Instance* m;
  (void)location; (void)visible;
  if (!cb || !cb->logger) return NULL;
  if (!guid || strcmp(guid, SPIN_FMU_GUID) != 0) {
    cb->logger(cb->componentEnvironment, name, fmi2Error, "logStatusError",
               "fmi2Instantiate: GUID %s does not match this FMU's %s", guid ? guid : "(null)", SPIN_FMU_GUID);
    return NULL;
  }
  if ((type == fmi2ModelExchange && !SPIN_FMU_HAS_ME) || (type == fmi2CoSimulation && !SPIN_FMU_HAS_CS)) {
    cb->logger(cb->componentEnvironment, name, fmi2Error, "logStatusError",
               "fmi2Instantiate: this FMU was built without %s",
               type == fmi2ModelExchange ? "model exchange" : "co-simulation");
    return NULL;
  }
  m = calloc(1, sizeof *m);
  if (!m) return NULL;
  m->cb = *cb;
  m->core.emit = emit;
  if (core_init(&m->core, name, type == fmi2ModelExchange, loggingOn)) {
    core_free(&m->core);
    free(m);
    return NULL;
  }
  return m;
}

void fmi2FreeInstance(fmi2Component c) {
  if (!c) return;
  core_free(CORE(c));
  free(c);
}

fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean tolDefined, fmi2Real tol, fmi2Real t0,
                               fmi2Boolean stopDefined, fmi2Real tStop) {
  (void)tolDefined; (void)tol; (void)stopDefined; (void)tStop;
  if (!allowed(CORE(c), "fmi2SetupExperiment", S(M_INSTANTIATED))) return fmi2Error;
  if (!isfinite(t0)) return ERR(c, "fmi2SetupExperiment: start time %g is not finite", t0);
  CORE(c)->t = t0;
  return fmi2OK;
}

fmi2Status fmi2EnterInitializationMode(fmi2Component c) {
  if (!allowed(CORE(c), "fmi2EnterInitializationMode", S(M_INSTANTIATED))) return fmi2Error;
  CORE(c)->mode = M_INIT;
  return fmi2OK;
}

fmi2Status fmi2ExitInitializationMode(fmi2Component c) {
  if (!allowed(CORE(c), "fmi2ExitInitializationMode", S(M_INIT))) return fmi2Error;
  return STATUS(core_exit_init(CORE(c)));
}

fmi2Status fmi2Terminate(fmi2Component c) {
  if (!allowed(CORE(c), "fmi2Terminate", S(M_EVENT) | S(M_CONT) | S(M_STEP))) return fmi2Error;
  CORE(c)->mode = M_TERMINATED;
  return fmi2OK;
}

fmi2Status fmi2Reset(fmi2Component c) {
  if (!allowed(CORE(c), "fmi2Reset", ANY_BUT_ERROR | S(M_ERROR))) return fmi2Error;
  core_defaults(CORE(c));
  return fmi2OK;
}

/* --------------------------------------------------------------------------- get / set */
fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Real value[]) {
  if (!allowed(CORE(c), "fmi2GetReal", ANY_BUT_ERROR)) return fmi2Error;
  return STATUS(core_get(CORE(c), vr, n, value));
}

fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Real value[]) {
  if (!allowed(CORE(c), "fmi2SetReal", S(M_INSTANTIATED) | S(M_INIT) | S(M_EVENT) | S(M_CONT) | S(M_STEP)))
    return fmi2Error;
  return STATUS(core_set(CORE(c), vr, n, value));
}

#define NO_VARIABLES(fn, T, kind)                                                            \
  fmi2Status fn(fmi2Component c, const fmi2ValueReference vr[], size_t n, T v[]) {           \
    (void)vr; (void)v;                                                                       \
    return n ? ERR(c, #fn ": this FMU has no " kind " variables") : fmi2OK;                  \
  }
NO_VARIABLES(fmi2GetInteger, fmi2Integer, "Integer")
NO_VARIABLES(fmi2GetBoolean, fmi2Boolean, "Boolean")
NO_VARIABLES(fmi2GetString, fmi2String, "String")
NO_VARIABLES(fmi2SetInteger, const fmi2Integer, "Integer")
NO_VARIABLES(fmi2SetBoolean, const fmi2Boolean, "Boolean")
NO_VARIABLES(fmi2SetString, const fmi2String, "String")

/* FMU state save/restore is not supported (canGetAndSetFMUstate = false) */
fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate* s) {
  (void)s; return ERR(c, "fmi2GetFMUstate: not supported by this FMU");
}
fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate s) {
  (void)s; return ERR(c, "fmi2SetFMUstate: not supported by this FMU");
}
fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate* s) {
  (void)s; return ERR(c, "fmi2FreeFMUstate: not supported by this FMU");
}
fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate s, size_t* size) {
  (void)s; (void)size; return ERR(c, "fmi2SerializedFMUstateSize: not supported by this FMU");
}
fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate s, fmi2Byte b[], size_t size) {
  (void)s; (void)b; (void)size; return ERR(c, "fmi2SerializeFMUstate: not supported by this FMU");
}
fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte b[], size_t size, fmi2FMUstate* s) {
  (void)s; (void)b; (void)size; return ERR(c, "fmi2DeSerializeFMUstate: not supported by this FMU");
}

fmi2Status fmi2GetDirectionalDerivative(fmi2Component c, const fmi2ValueReference vUnknown[], size_t nUnknown,
                                        const fmi2ValueReference vKnown[], size_t nKnown,
                                        const fmi2Real dvKnown[], fmi2Real dvUnknown[]) {
  if (!allowed(CORE(c), "fmi2GetDirectionalDerivative", S(M_INIT) | S(M_EVENT) | S(M_CONT) | S(M_STEP)))
    return fmi2Error;
  return STATUS(core_directional(CORE(c), vUnknown, nUnknown, vKnown, nKnown, dvKnown, dvUnknown));
}

/* ---------------------------------------------------------------------- model exchange */
fmi2Status fmi2EnterEventMode(fmi2Component c) {
  if (!allowed(CORE(c), "fmi2EnterEventMode", S(M_EVENT) | S(M_CONT))) return fmi2Error;
  CORE(c)->mode = M_EVENT;
  return fmi2OK;
}

fmi2Status fmi2NewDiscreteStates(fmi2Component c, fmi2EventInfo* info) {
  if (!allowed(CORE(c), "fmi2NewDiscreteStates", S(M_EVENT))) return fmi2Error;
  info->newDiscreteStatesNeeded = fmi2False;
  info->terminateSimulation = fmi2False;
  info->nominalsOfContinuousStatesChanged = fmi2False;
  info->valuesOfContinuousStatesChanged = fmi2False;
  info->nextEventTimeDefined = fmi2False;
  info->nextEventTime = 0;
  return fmi2OK;
}

fmi2Status fmi2EnterContinuousTimeMode(fmi2Component c) {
  if (!allowed(CORE(c), "fmi2EnterContinuousTimeMode", S(M_EVENT))) return fmi2Error;
  CORE(c)->mode = M_CONT;
  return fmi2OK;
}

fmi2Status fmi2CompletedIntegratorStep(fmi2Component c, fmi2Boolean noSetFMUStatePriorToCurrentPoint,
                                       fmi2Boolean* enterEventMode, fmi2Boolean* terminateSimulation) {
  (void)noSetFMUStatePriorToCurrentPoint;
  if (!allowed(CORE(c), "fmi2CompletedIntegratorStep", S(M_CONT))) return fmi2Error;
  *enterEventMode = fmi2False;
  *terminateSimulation = fmi2False;
  return fmi2OK;
}

fmi2Status fmi2SetTime(fmi2Component c, fmi2Real time) {
  if (!allowed(CORE(c), "fmi2SetTime", S(M_EVENT) | S(M_CONT))) return fmi2Error;
  if (!isfinite(time)) return ERR(c, "fmi2SetTime: time %g is not finite", time);
  CORE(c)->t = time;
  return fmi2OK;
}

fmi2Status fmi2SetContinuousStates(fmi2Component c, const fmi2Real x[], size_t nx) {
  if (!allowed(CORE(c), "fmi2SetContinuousStates", S(M_CONT))) return fmi2Error;
  return STATUS(core_set_states(CORE(c), x, nx));
}

fmi2Status fmi2GetDerivatives(fmi2Component c, fmi2Real dx[], size_t nx) {
  Core* m = CORE(c);
  if (!allowed(m, "fmi2GetDerivatives", S(M_INIT) | S(M_EVENT) | S(M_CONT) | S(M_TERMINATED))) return fmi2Error;
  if (nx != NX) return ERR(c, "fmi2GetDerivatives: %u derivatives asked, the model has %d", (unsigned)nx, NX);
  if (update(m)) return fmi2Error;
  memcpy(dx, m->dx, sizeof m->dx);
  return fmi2OK;
}

fmi2Status fmi2GetEventIndicators(fmi2Component c, fmi2Real z[], size_t nz) {
  (void)z;
  return nz ? ERR(c, "fmi2GetEventIndicators: the model has no event indicators") : fmi2OK;
}

fmi2Status fmi2GetContinuousStates(fmi2Component c, fmi2Real x[], size_t nx) {
  Core* m = CORE(c);
  if (!allowed(m, "fmi2GetContinuousStates", S(M_INIT) | S(M_EVENT) | S(M_CONT) | S(M_TERMINATED))) return fmi2Error;
  if (nx != NX) return ERR(c, "fmi2GetContinuousStates: %u states asked, the model has %d", (unsigned)nx, NX);
  memcpy(x, m->x, sizeof m->x);
  return fmi2OK;
}

fmi2Status fmi2GetNominalsOfContinuousStates(fmi2Component c, fmi2Real x_nominal[], size_t nx) {
  if (!allowed(CORE(c), "fmi2GetNominalsOfContinuousStates", ANY_BUT_ERROR)) return fmi2Error;
  if (nx != NX) return ERR(c, "fmi2GetNominalsOfContinuousStates: %u asked, the model has %d", (unsigned)nx, NX);
  memcpy(x_nominal, SPIN_FMU_X_NOMINAL, sizeof(double) * NX);
  return fmi2OK;
}

/* ------------------------------------------------------------------------ co-simulation */
static int set_input_derivative(Core* m, unsigned int vr, int order, double value) {
  if (vr < VR_U || vr >= VR_Y) return fail(m, "value reference %u is not an input", vr);
  if (order != 1) return fail(m, "only first derivatives of inputs are used (order %d given)", order);
  if (!isfinite(value)) return fail(m, "derivative of %s = %g is not finite", SPIN_FMU_U_NAMES[vr - VR_U], value);
  m->du[vr - VR_U] = value;
  return 0;
}

fmi2Status fmi2SetRealInputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                                       const fmi2Integer order[], const fmi2Real value[]) {
  Core* m = CORE(c);
  double du[NU];
  size_t i;
  if (!allowed(m, "fmi2SetRealInputDerivatives", S(M_INIT) | S(M_STEP))) return fmi2Error;
  memcpy(du, m->du, sizeof du);
  for (i = 0; i < n; ++i) {
    if (set_input_derivative(m, vr[i], order[i], value[i])) {
      memcpy(m->du, du, sizeof du); /* all or nothing */
      return fmi2Error;
    }
  }
  return fmi2OK;
}

fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                                        const fmi2Integer order[], fmi2Real value[]) {
  (void)vr; (void)order; (void)value;
  return n ? ERR(c, "fmi2GetRealOutputDerivatives: not provided (maxOutputDerivativeOrder = 0)") : fmi2OK;
}

fmi2Status fmi2DoStep(fmi2Component c, fmi2Real t, fmi2Real h, fmi2Boolean noSetFMUStatePriorToCurrentPoint) {
  (void)noSetFMUStatePriorToCurrentPoint;
  if (!allowed(CORE(c), "fmi2DoStep", S(M_STEP))) return fmi2Error;
  if (core_do_step(CORE(c), t, h)) return ERR(c, "fmi2DoStep failed at t = %g s", t);
  return fmi2OK;
}

fmi2Status fmi2CancelStep(fmi2Component c) {
  return ERR(c, "fmi2CancelStep: fmi2DoStep never returns fmi2Pending here");
}

fmi2Status fmi2GetStatus(fmi2Component c, const fmi2StatusKind s, fmi2Status* value) {
  (void)s; (void)value; return ERR(c, "fmi2GetStatus: no asynchronous steps, no status to ask");
}
fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind s, fmi2Real* value) {
  if (s == fmi2LastSuccessfulTime) { *value = CORE(c)->t; return fmi2OK; }
  return ERR(c, "fmi2GetRealStatus: only fmi2LastSuccessfulTime is provided");
}
fmi2Status fmi2GetIntegerStatus(fmi2Component c, const fmi2StatusKind s, fmi2Integer* value) {
  (void)s; (void)value; return ERR(c, "fmi2GetIntegerStatus: not provided");
}
fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind s, fmi2Boolean* value) {
  (void)s; (void)value; return ERR(c, "fmi2GetBooleanStatus: not provided");
}
fmi2Status fmi2GetStringStatus(fmi2Component c, const fmi2StatusKind s, fmi2String* value) {
  (void)s; (void)value; return ERR(c, "fmi2GetStringStatus: not provided");
}
