/* spin_fmu.c -- FMI 3.0 wrapper (model exchange and co-simulation) of the spin_ocp spin model.
 *
 * Part of spin_ocp (BSD-3-Clause). Copied unchanged into every FMI 3.0 FMU's sources/ folder by
 * spin_ocp.fmu. The instance, its Float64 variables and the RK4 co-simulation step are in
 * spin_fmu_core.h (shared with the FMI 2.0 wrapper); this file maps the FMI 3.0 calls onto them.
 * No clocks, no event mode in co-simulation, no early return, no scheduled execution; bad use
 * returns fmi3Error with a message through logMessage.
 */
#include "fmi3Functions.h"
#include "spin_fmu_core.h"

typedef struct {
  Core core; /* first member: an Instance* is a Core* */
  fmi3InstanceEnvironment env;
  fmi3LogMessageCallback log;
} Instance;

static void emit(Core* c, const char* msg) {
  Instance* m = (Instance*)c;
  if (m->log) m->log(m->env, fmi3Error, "logStatusError", msg);
}

#define CORE(c) ((Core*)(c))
#define STATUS(expr) ((expr) ? fmi3Error : fmi3OK)
#define ERR(c, ...) (fail(CORE(c), __VA_ARGS__), fmi3Error)

/* ------------------------------------------------------------------------------ common */
const char* fmi3GetVersion(void) { return fmi3Version; }

fmi3Status fmi3SetDebugLogging(fmi3Instance c, fmi3Boolean loggingOn, size_t n, const fmi3String cat[]) {
  (void)n; (void)cat;
  if (!allowed(CORE(c), "fmi3SetDebugLogging", ANY_BUT_ERROR | S(M_ERROR))) return fmi3Error;
  CORE(c)->logging = loggingOn;
  return fmi3OK;
}

static fmi3Instance instantiate(fmi3String name, fmi3String token, int is_me, int has_kind,
                                fmi3Boolean loggingOn, fmi3InstanceEnvironment env, fmi3LogMessageCallback log) {
  Instance* m;
  if (!token || strcmp(token, SPIN_FMU_GUID) != 0) {
    if (log) log(env, fmi3Error, "logStatusError", "instantiate: instantiationToken does not match this FMU's");
    return NULL;
  }
  if (!has_kind) {
    if (log) log(env, fmi3Error, "logStatusError", is_me ? "this FMU was built without model exchange"
                                                         : "this FMU was built without co-simulation");
    return NULL;
  }
  m = calloc(1, sizeof *m);
  if (!m) return NULL;
  m->env = env;
  m->log = log;
  m->core.emit = emit;
  if (core_init(&m->core, name, is_me, loggingOn)) {
    core_free(&m->core);
    free(m);
    return NULL;
  }
  return m;
}

fmi3Instance fmi3InstantiateModelExchange(fmi3String name, fmi3String token, fmi3String resourcePath,
                                          fmi3Boolean visible, fmi3Boolean loggingOn,
                                          fmi3InstanceEnvironment env, fmi3LogMessageCallback log) {
  (void)resourcePath; (void)visible;
  return instantiate(name, token, 1, SPIN_FMU_HAS_ME, loggingOn, env, log);
}

fmi3Instance fmi3InstantiateCoSimulation(fmi3String name, fmi3String token, fmi3String resourcePath,
                                         fmi3Boolean visible, fmi3Boolean loggingOn, fmi3Boolean eventModeUsed,
                                         fmi3Boolean earlyReturnAllowed, const fmi3ValueReference required[],
                                         size_t nRequired, fmi3InstanceEnvironment env,
                                         fmi3LogMessageCallback log, fmi3IntermediateUpdateCallback update_cb) {
  (void)resourcePath; (void)visible; (void)earlyReturnAllowed; (void)required; (void)nRequired; (void)update_cb;
  if (eventModeUsed) {
    if (log) log(env, fmi3Error, "logStatusError", "this FMU has no events: instantiate with eventModeUsed = false");
    return NULL;
  }
  return instantiate(name, token, 0, SPIN_FMU_HAS_CS, loggingOn, env, log);
}

fmi3Instance fmi3InstantiateScheduledExecution(fmi3String name, fmi3String token, fmi3String resourcePath,
                                               fmi3Boolean visible, fmi3Boolean loggingOn,
                                               fmi3InstanceEnvironment env, fmi3LogMessageCallback log,
                                               fmi3ClockUpdateCallback clockUpdate,
                                               fmi3LockPreemptionCallback lock, fmi3UnlockPreemptionCallback unlock) {
  (void)name; (void)token; (void)resourcePath; (void)visible; (void)loggingOn; (void)clockUpdate; (void)lock; (void)unlock;
  if (log) log(env, fmi3Error, "logStatusError", "scheduled execution is not provided by this FMU");
  return NULL;
}

void fmi3FreeInstance(fmi3Instance c) {
  if (!c) return;
  core_free(CORE(c));
  free(c);
}

fmi3Status fmi3EnterInitializationMode(fmi3Instance c, fmi3Boolean tolDefined, fmi3Float64 tol, fmi3Float64 t0,
                                       fmi3Boolean stopDefined, fmi3Float64 tStop) {
  (void)tolDefined; (void)tol; (void)stopDefined; (void)tStop;
  if (!allowed(CORE(c), "fmi3EnterInitializationMode", S(M_INSTANTIATED))) return fmi3Error;
  if (!isfinite(t0)) return ERR(c, "fmi3EnterInitializationMode: start time %g is not finite", t0);
  CORE(c)->t = t0;
  CORE(c)->mode = M_INIT;
  return fmi3OK;
}

fmi3Status fmi3ExitInitializationMode(fmi3Instance c) {
  if (!allowed(CORE(c), "fmi3ExitInitializationMode", S(M_INIT))) return fmi3Error;
  return STATUS(core_exit_init(CORE(c)));
}

fmi3Status fmi3EnterEventMode(fmi3Instance c) {
  if (!allowed(CORE(c), "fmi3EnterEventMode", S(M_EVENT) | S(M_CONT))) return fmi3Error;
  CORE(c)->mode = M_EVENT;
  return fmi3OK;
}

fmi3Status fmi3Terminate(fmi3Instance c) {
  if (!allowed(CORE(c), "fmi3Terminate", S(M_EVENT) | S(M_CONT) | S(M_STEP))) return fmi3Error;
  CORE(c)->mode = M_TERMINATED;
  return fmi3OK;
}

fmi3Status fmi3Reset(fmi3Instance c) {
  if (!allowed(CORE(c), "fmi3Reset", ANY_BUT_ERROR | S(M_ERROR))) return fmi3Error;
  core_defaults(CORE(c));
  return fmi3OK;
}

/* --------------------------------------------------------------------------- get / set */
fmi3Status fmi3GetFloat64(fmi3Instance c, const fmi3ValueReference vr[], size_t n, fmi3Float64 v[], size_t nv) {
  if (!allowed(CORE(c), "fmi3GetFloat64", ANY_BUT_ERROR)) return fmi3Error;
  if (nv != n) return ERR(c, "fmi3GetFloat64: %u values for %u scalar variables", (unsigned)nv, (unsigned)n);
  return STATUS(core_get(CORE(c), vr, n, v));
}

fmi3Status fmi3SetFloat64(fmi3Instance c, const fmi3ValueReference vr[], size_t n, const fmi3Float64 v[], size_t nv) {
  if (!allowed(CORE(c), "fmi3SetFloat64", S(M_INSTANTIATED) | S(M_INIT) | S(M_EVENT) | S(M_CONT) | S(M_STEP)))
    return fmi3Error;
  if (nv != n) return ERR(c, "fmi3SetFloat64: %u values for %u scalar variables", (unsigned)nv, (unsigned)n);
  return STATUS(core_set(CORE(c), vr, n, v));
}

#define NO_VARIABLES(fn, T, kind)                                                                      \
  fmi3Status fn(fmi3Instance c, const fmi3ValueReference vr[], size_t n, T v[], size_t nv) {           \
    (void)vr; (void)v; (void)nv;                                                                       \
    return n ? ERR(c, #fn ": this FMU has no " kind " variables") : fmi3OK;                            \
  }
NO_VARIABLES(fmi3GetFloat32, fmi3Float32, "Float32")
NO_VARIABLES(fmi3GetInt8, fmi3Int8, "Int8")
NO_VARIABLES(fmi3GetUInt8, fmi3UInt8, "UInt8")
NO_VARIABLES(fmi3GetInt16, fmi3Int16, "Int16")
NO_VARIABLES(fmi3GetUInt16, fmi3UInt16, "UInt16")
NO_VARIABLES(fmi3GetInt32, fmi3Int32, "Int32")
NO_VARIABLES(fmi3GetUInt32, fmi3UInt32, "UInt32")
NO_VARIABLES(fmi3GetInt64, fmi3Int64, "Int64")
NO_VARIABLES(fmi3GetUInt64, fmi3UInt64, "UInt64")
NO_VARIABLES(fmi3GetBoolean, fmi3Boolean, "Boolean")
NO_VARIABLES(fmi3GetString, fmi3String, "String")
NO_VARIABLES(fmi3SetFloat32, const fmi3Float32, "Float32")
NO_VARIABLES(fmi3SetInt8, const fmi3Int8, "Int8")
NO_VARIABLES(fmi3SetUInt8, const fmi3UInt8, "UInt8")
NO_VARIABLES(fmi3SetInt16, const fmi3Int16, "Int16")
NO_VARIABLES(fmi3SetUInt16, const fmi3UInt16, "UInt16")
NO_VARIABLES(fmi3SetInt32, const fmi3Int32, "Int32")
NO_VARIABLES(fmi3SetUInt32, const fmi3UInt32, "UInt32")
NO_VARIABLES(fmi3SetInt64, const fmi3Int64, "Int64")
NO_VARIABLES(fmi3SetUInt64, const fmi3UInt64, "UInt64")
NO_VARIABLES(fmi3SetBoolean, const fmi3Boolean, "Boolean")
NO_VARIABLES(fmi3SetString, const fmi3String, "String")

fmi3Status fmi3GetBinary(fmi3Instance c, const fmi3ValueReference vr[], size_t n, size_t sizes[],
                         fmi3Binary v[], size_t nv) {
  (void)vr; (void)sizes; (void)v; (void)nv;
  return n ? ERR(c, "fmi3GetBinary: this FMU has no Binary variables") : fmi3OK;
}
fmi3Status fmi3SetBinary(fmi3Instance c, const fmi3ValueReference vr[], size_t n, const size_t sizes[],
                         const fmi3Binary v[], size_t nv) {
  (void)vr; (void)sizes; (void)v; (void)nv;
  return n ? ERR(c, "fmi3SetBinary: this FMU has no Binary variables") : fmi3OK;
}
fmi3Status fmi3GetClock(fmi3Instance c, const fmi3ValueReference vr[], size_t n, fmi3Clock v[]) {
  (void)vr; (void)v;
  return n ? ERR(c, "fmi3GetClock: this FMU has no clocks") : fmi3OK;
}
fmi3Status fmi3SetClock(fmi3Instance c, const fmi3ValueReference vr[], size_t n, const fmi3Clock v[]) {
  (void)vr; (void)v;
  return n ? ERR(c, "fmi3SetClock: this FMU has no clocks") : fmi3OK;
}

/* ---------------------------------------------------------- not provided by this FMU */
#define NOT_PROVIDED(c, fn) ERR(c, fn ": not provided by this FMU")
fmi3Status fmi3GetNumberOfVariableDependencies(fmi3Instance c, fmi3ValueReference vr, size_t* n) {
  (void)vr; (void)n; return NOT_PROVIDED(c, "fmi3GetNumberOfVariableDependencies");
}
fmi3Status fmi3GetVariableDependencies(fmi3Instance c, fmi3ValueReference dep, size_t ei[], fmi3ValueReference ind[],
                                       size_t eii[], fmi3DependencyKind kinds[], size_t n) {
  (void)dep; (void)ei; (void)ind; (void)eii; (void)kinds; (void)n;
  return NOT_PROVIDED(c, "fmi3GetVariableDependencies");
}
fmi3Status fmi3GetFMUState(fmi3Instance c, fmi3FMUState* s) { (void)s; return NOT_PROVIDED(c, "fmi3GetFMUState"); }
fmi3Status fmi3SetFMUState(fmi3Instance c, fmi3FMUState s) { (void)s; return NOT_PROVIDED(c, "fmi3SetFMUState"); }
fmi3Status fmi3FreeFMUState(fmi3Instance c, fmi3FMUState* s) { (void)s; return NOT_PROVIDED(c, "fmi3FreeFMUState"); }
fmi3Status fmi3SerializedFMUStateSize(fmi3Instance c, fmi3FMUState s, size_t* size) {
  (void)s; (void)size; return NOT_PROVIDED(c, "fmi3SerializedFMUStateSize");
}
fmi3Status fmi3SerializeFMUState(fmi3Instance c, fmi3FMUState s, fmi3Byte b[], size_t size) {
  (void)s; (void)b; (void)size; return NOT_PROVIDED(c, "fmi3SerializeFMUState");
}
fmi3Status fmi3DeserializeFMUState(fmi3Instance c, const fmi3Byte b[], size_t size, fmi3FMUState* s) {
  (void)s; (void)b; (void)size; return NOT_PROVIDED(c, "fmi3DeserializeFMUState");
}
fmi3Status fmi3GetAdjointDerivative(fmi3Instance c, const fmi3ValueReference u[], size_t nu, const fmi3ValueReference k[],
                                    size_t nk, const fmi3Float64 seed[], size_t ns, fmi3Float64 sens[], size_t nsens) {
  (void)u; (void)nu; (void)k; (void)nk; (void)seed; (void)ns; (void)sens; (void)nsens;
  return NOT_PROVIDED(c, "fmi3GetAdjointDerivative");
}
fmi3Status fmi3EnterConfigurationMode(fmi3Instance c) { return NOT_PROVIDED(c, "fmi3EnterConfigurationMode"); }
fmi3Status fmi3ExitConfigurationMode(fmi3Instance c) { return NOT_PROVIDED(c, "fmi3ExitConfigurationMode"); }
fmi3Status fmi3GetIntervalDecimal(fmi3Instance c, const fmi3ValueReference vr[], size_t n, fmi3Float64 iv[],
                                  fmi3IntervalQualifier q[]) {
  (void)vr; (void)n; (void)iv; (void)q; return NOT_PROVIDED(c, "fmi3GetIntervalDecimal");
}
fmi3Status fmi3GetIntervalFraction(fmi3Instance c, const fmi3ValueReference vr[], size_t n, fmi3UInt64 cnt[],
                                   fmi3UInt64 res[], fmi3IntervalQualifier q[]) {
  (void)vr; (void)n; (void)cnt; (void)res; (void)q; return NOT_PROVIDED(c, "fmi3GetIntervalFraction");
}
fmi3Status fmi3GetShiftDecimal(fmi3Instance c, const fmi3ValueReference vr[], size_t n, fmi3Float64 s[]) {
  (void)vr; (void)n; (void)s; return NOT_PROVIDED(c, "fmi3GetShiftDecimal");
}
fmi3Status fmi3GetShiftFraction(fmi3Instance c, const fmi3ValueReference vr[], size_t n, fmi3UInt64 cnt[],
                                fmi3UInt64 res[]) {
  (void)vr; (void)n; (void)cnt; (void)res; return NOT_PROVIDED(c, "fmi3GetShiftFraction");
}
fmi3Status fmi3SetIntervalDecimal(fmi3Instance c, const fmi3ValueReference vr[], size_t n, const fmi3Float64 iv[]) {
  (void)vr; (void)n; (void)iv; return NOT_PROVIDED(c, "fmi3SetIntervalDecimal");
}
fmi3Status fmi3SetIntervalFraction(fmi3Instance c, const fmi3ValueReference vr[], size_t n, const fmi3UInt64 cnt[],
                                   const fmi3UInt64 res[]) {
  (void)vr; (void)n; (void)cnt; (void)res; return NOT_PROVIDED(c, "fmi3SetIntervalFraction");
}
fmi3Status fmi3SetShiftDecimal(fmi3Instance c, const fmi3ValueReference vr[], size_t n, const fmi3Float64 s[]) {
  (void)vr; (void)n; (void)s; return NOT_PROVIDED(c, "fmi3SetShiftDecimal");
}
fmi3Status fmi3SetShiftFraction(fmi3Instance c, const fmi3ValueReference vr[], size_t n, const fmi3UInt64 cnt[],
                                const fmi3UInt64 res[]) {
  (void)vr; (void)n; (void)cnt; (void)res; return NOT_PROVIDED(c, "fmi3SetShiftFraction");
}
fmi3Status fmi3EvaluateDiscreteStates(fmi3Instance c) { return NOT_PROVIDED(c, "fmi3EvaluateDiscreteStates"); }
fmi3Status fmi3ActivateModelPartition(fmi3Instance c, fmi3ValueReference clock, fmi3Float64 t) {
  (void)clock; (void)t; return NOT_PROVIDED(c, "fmi3ActivateModelPartition");
}

fmi3Status fmi3GetDirectionalDerivative(fmi3Instance c, const fmi3ValueReference unknowns[], size_t nUnknowns,
                                        const fmi3ValueReference knowns[], size_t nKnowns, const fmi3Float64 seed[],
                                        size_t nSeed, fmi3Float64 sensitivity[], size_t nSensitivity) {
  if (!allowed(CORE(c), "fmi3GetDirectionalDerivative", S(M_INIT) | S(M_EVENT) | S(M_CONT) | S(M_STEP)))
    return fmi3Error;
  if (nSeed != nKnowns || nSensitivity != nUnknowns)
    return ERR(c, "fmi3GetDirectionalDerivative: seed/sensitivity sizes must equal the numbers of knowns/unknowns");
  return STATUS(core_directional(CORE(c), unknowns, nUnknowns, knowns, nKnowns, seed, sensitivity));
}

fmi3Status fmi3UpdateDiscreteStates(fmi3Instance c, fmi3Boolean* needUpdate, fmi3Boolean* terminate,
                                    fmi3Boolean* nominalsChanged, fmi3Boolean* valuesChanged,
                                    fmi3Boolean* nextEventTimeDefined, fmi3Float64* nextEventTime) {
  if (!allowed(CORE(c), "fmi3UpdateDiscreteStates", S(M_EVENT))) return fmi3Error;
  *needUpdate = fmi3False;
  *terminate = fmi3False;
  *nominalsChanged = fmi3False;
  *valuesChanged = fmi3False;
  *nextEventTimeDefined = fmi3False;
  *nextEventTime = 0;
  return fmi3OK;
}

/* ---------------------------------------------------------------------- model exchange */
fmi3Status fmi3EnterContinuousTimeMode(fmi3Instance c) {
  if (!allowed(CORE(c), "fmi3EnterContinuousTimeMode", S(M_EVENT))) return fmi3Error;
  CORE(c)->mode = M_CONT;
  return fmi3OK;
}

fmi3Status fmi3CompletedIntegratorStep(fmi3Instance c, fmi3Boolean noSetFMUStatePriorToCurrentPoint,
                                       fmi3Boolean* enterEventMode, fmi3Boolean* terminateSimulation) {
  (void)noSetFMUStatePriorToCurrentPoint;
  if (!allowed(CORE(c), "fmi3CompletedIntegratorStep", S(M_CONT))) return fmi3Error;
  *enterEventMode = fmi3False;
  *terminateSimulation = fmi3False;
  return fmi3OK;
}

fmi3Status fmi3SetTime(fmi3Instance c, fmi3Float64 time) {
  if (!allowed(CORE(c), "fmi3SetTime", S(M_EVENT) | S(M_CONT))) return fmi3Error;
  if (!isfinite(time)) return ERR(c, "fmi3SetTime: time %g is not finite", time);
  CORE(c)->t = time;
  return fmi3OK;
}

fmi3Status fmi3SetContinuousStates(fmi3Instance c, const fmi3Float64 x[], size_t nx) {
  if (!allowed(CORE(c), "fmi3SetContinuousStates", S(M_CONT))) return fmi3Error;
  return STATUS(core_set_states(CORE(c), x, nx));
}

fmi3Status fmi3GetContinuousStateDerivatives(fmi3Instance c, fmi3Float64 dx[], size_t nx) {
  Core* m = CORE(c);
  if (!allowed(m, "fmi3GetContinuousStateDerivatives", S(M_INIT) | S(M_EVENT) | S(M_CONT) | S(M_TERMINATED)))
    return fmi3Error;
  if (nx != NX) return ERR(c, "fmi3GetContinuousStateDerivatives: %u asked, the model has %d", (unsigned)nx, NX);
  if (update(m)) return fmi3Error;
  memcpy(dx, m->dx, sizeof m->dx);
  return fmi3OK;
}

fmi3Status fmi3GetEventIndicators(fmi3Instance c, fmi3Float64 z[], size_t nz) {
  (void)z;
  return nz ? ERR(c, "fmi3GetEventIndicators: the model has no event indicators") : fmi3OK;
}

fmi3Status fmi3GetContinuousStates(fmi3Instance c, fmi3Float64 x[], size_t nx) {
  Core* m = CORE(c);
  if (!allowed(m, "fmi3GetContinuousStates", S(M_INIT) | S(M_EVENT) | S(M_CONT) | S(M_TERMINATED))) return fmi3Error;
  if (nx != NX) return ERR(c, "fmi3GetContinuousStates: %u asked, the model has %d", (unsigned)nx, NX);
  memcpy(x, m->x, sizeof m->x);
  return fmi3OK;
}

fmi3Status fmi3GetNominalsOfContinuousStates(fmi3Instance c, fmi3Float64 nominals[], size_t nx) {
  if (!allowed(CORE(c), "fmi3GetNominalsOfContinuousStates", ANY_BUT_ERROR)) return fmi3Error;
  if (nx != NX) return ERR(c, "fmi3GetNominalsOfContinuousStates: %u asked, the model has %d", (unsigned)nx, NX);
  memcpy(nominals, SPIN_FMU_X_NOMINAL, sizeof(double) * NX);
  return fmi3OK;
}

fmi3Status fmi3GetNumberOfEventIndicators(fmi3Instance c, size_t* n) {
  (void)c; *n = 0; return fmi3OK;
}

fmi3Status fmi3GetNumberOfContinuousStates(fmi3Instance c, size_t* n) {
  (void)c; *n = NX; return fmi3OK;
}

/* ------------------------------------------------------------------------ co-simulation */
fmi3Status fmi3EnterStepMode(fmi3Instance c) {
  if (!allowed(CORE(c), "fmi3EnterStepMode", S(M_STEP))) return fmi3Error;
  return fmi3OK;
}

fmi3Status fmi3GetOutputDerivatives(fmi3Instance c, const fmi3ValueReference vr[], size_t n, const fmi3Int32 orders[],
                                    fmi3Float64 v[], size_t nv) {
  (void)vr; (void)orders; (void)v; (void)nv;
  return n ? ERR(c, "fmi3GetOutputDerivatives: not provided (maxOutputDerivativeOrder = 0)") : fmi3OK;
}

fmi3Status fmi3DoStep(fmi3Instance c, fmi3Float64 t, fmi3Float64 h, fmi3Boolean noSetFMUStatePriorToCurrentPoint,
                      fmi3Boolean* eventHandlingNeeded, fmi3Boolean* terminateSimulation, fmi3Boolean* earlyReturn,
                      fmi3Float64* lastSuccessfulTime) {
  Core* m = CORE(c);
  (void)noSetFMUStatePriorToCurrentPoint;
  if (!allowed(m, "fmi3DoStep", S(M_STEP))) return fmi3Error;
  *eventHandlingNeeded = fmi3False;
  *terminateSimulation = fmi3False;
  *earlyReturn = fmi3False;
  if (core_do_step(m, t, h)) {
    *lastSuccessfulTime = m->t;
    return ERR(c, "fmi3DoStep failed at t = %g s", t);
  }
  *lastSuccessfulTime = m->t;
  return fmi3OK;
}
