/* FMI 3.0 glue (Model Exchange and Co-Simulation, no continuous states) around compliance_model.c. */
#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi3Functions.h"
#include "compliance_model.h"
#include "model_data.h"

typedef enum { ST_INSTANTIATED, ST_INIT, ST_RUNNING, ST_TERMINATED } State;

typedef struct {
    SmValues v;
    fmi3InstanceEnvironment env;
    fmi3LogMessageCallback log;
    int logging;
    double time;
    State state;
} Inst;

#define TIME_VR SM_N_VARIABLES

static void logf_(Inst *c, fmi3Status st, const char *cat, const char *fmt, ...) {
    if (!c || !c->log) return;
    if (!c->logging && st < fmi3Warning) return;
    char buf[512];
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(buf, sizeof buf, fmt, ap);
    va_end(ap);
    c->log(c->env, st, cat, buf);
}

#define INST ((Inst *)instance)
#define NOT_SUPPORTED(fn) do { logf_(INST, fmi3Error, "logStatusError", fn " is not supported by this FMU"); return fmi3Error; } while (0)

/* an SM_* result as a status, logging its reason when it is new */
static fmi3Status status_of(Inst *c, int result, int fresh, const char *fn) {
    if (result == SM_ERROR) {
        if (fresh) logf_(c, fmi3Error, "logStatusError", "%s: %s", fn, c->v.message);
        return fmi3Error;
    }
    if (result == SM_WARNING) {
        if (fresh) logf_(c, fmi3Warning, "logStatusWarning", "%s: %s", fn, c->v.message);
        return fmi3Warning;
    }
    return fmi3OK;
}

static fmi3Status evaluate(Inst *c, const char *fn) {
    int fresh;
    int r = sm_values_evaluate(&c->v, &fresh);
    return status_of(c, r, fresh, fn);
}

const char *fmi3GetVersion(void) { return fmi3Version; }

fmi3Status fmi3SetDebugLogging(fmi3Instance instance, fmi3Boolean loggingOn, size_t n, const fmi3String cats[]) {
    (void)n; (void)cats;
    if (!instance) return fmi3Error;
    INST->logging = loggingOn;
    return fmi3OK;
}

static fmi3Instance instantiate(fmi3String name, fmi3String token, fmi3Boolean loggingOn, fmi3InstanceEnvironment env,
                                fmi3LogMessageCallback log) {
    if (!token || strcmp(token, SM_GUID) != 0) {
        if (log) log(env, fmi3Error, "logStatusError", "wrong instantiationToken; this FMU is " SM_GUID);
        return NULL;
    }
    (void)name;
    Inst *c = (Inst *)calloc(1, sizeof(Inst));
    if (!c) return NULL;
    sm_values_reset(&c->v);
    c->env = env;
    c->log = log;
    c->logging = loggingOn;
    c->state = ST_INSTANTIATED;
    return c;
}

fmi3Instance fmi3InstantiateModelExchange(fmi3String name, fmi3String token, fmi3String resourcePath, fmi3Boolean visible,
                                          fmi3Boolean loggingOn, fmi3InstanceEnvironment env, fmi3LogMessageCallback log) {
    (void)resourcePath; (void)visible;
    return instantiate(name, token, loggingOn, env, log);
}

fmi3Instance fmi3InstantiateCoSimulation(fmi3String name, fmi3String token, fmi3String resourcePath, fmi3Boolean visible,
                                         fmi3Boolean loggingOn, fmi3Boolean eventModeUsed, fmi3Boolean earlyReturnAllowed,
                                         const fmi3ValueReference req[], size_t nreq, fmi3InstanceEnvironment env,
                                         fmi3LogMessageCallback log, fmi3IntermediateUpdateCallback upd) {
    (void)resourcePath; (void)visible; (void)eventModeUsed; (void)earlyReturnAllowed; (void)req; (void)nreq; (void)upd;
    return instantiate(name, token, loggingOn, env, log);
}

fmi3Instance fmi3InstantiateScheduledExecution(fmi3String name, fmi3String token, fmi3String resourcePath, fmi3Boolean visible,
                                               fmi3Boolean loggingOn, fmi3InstanceEnvironment env, fmi3LogMessageCallback log,
                                               fmi3ClockUpdateCallback cu, fmi3LockPreemptionCallback lp,
                                               fmi3UnlockPreemptionCallback up) {
    (void)name; (void)token; (void)resourcePath; (void)visible; (void)loggingOn; (void)cu; (void)lp; (void)up;
    if (log) log(env, fmi3Error, "logStatusError", "Scheduled Execution is not supported by this FMU");
    return NULL;
}

void fmi3FreeInstance(fmi3Instance instance) { free(instance); }

fmi3Status fmi3EnterInitializationMode(fmi3Instance instance, fmi3Boolean tolDef, fmi3Float64 tol, fmi3Float64 start,
                                       fmi3Boolean stopDef, fmi3Float64 stop) {
    (void)tolDef; (void)tol; (void)stopDef; (void)stop;
    if (!instance) return fmi3Error;
    INST->time = start;
    INST->state = ST_INIT;
    return fmi3OK;
}
fmi3Status fmi3ExitInitializationMode(fmi3Instance instance) {
    if (!instance) return fmi3Error;
    INST->state = ST_RUNNING;
    INST->v.fixed_locked = 1;
    return evaluate(INST, "fmi3ExitInitializationMode") == fmi3Error ? fmi3Error : fmi3OK;
}
fmi3Status fmi3EnterEventMode(fmi3Instance instance) { return instance ? fmi3OK : fmi3Error; }
fmi3Status fmi3Terminate(fmi3Instance instance) { if (!instance) return fmi3Error; INST->state = ST_TERMINATED; return fmi3OK; }
fmi3Status fmi3Reset(fmi3Instance instance) {
    if (!instance) return fmi3Error;
    sm_values_reset(&INST->v);
    INST->state = ST_INSTANTIATED;
    return fmi3OK;
}

fmi3Status fmi3GetFloat64(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr, fmi3Float64 v[], size_t nv) {
    if (!instance || (nvr > 0 && (!vr || !v)) || nv < nvr) return fmi3Error;
    fmi3Status worst = fmi3OK;
    for (size_t i = 0; i < nvr; i++) {
        if (vr[i] == TIME_VR) { v[i] = INST->time; continue; }
        int fresh;
        fmi3Status s = status_of(INST, sm_values_get(&INST->v, vr[i], &v[i], &fresh), fresh, "fmi3GetFloat64");
        if (s == fmi3Error && vr[i] >= SM_N_INPUTS + SM_N_OUTPUTS) return s;
        if (s > worst) worst = s;
    }
    return worst;
}

fmi3Status fmi3SetFloat64(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr, const fmi3Float64 v[], size_t nv) {
    if (!instance || (nvr > 0 && (!vr || !v)) || nv < nvr) return fmi3Error;
    for (size_t i = 0; i < nvr; i++) {
        if (vr[i] == TIME_VR) {
            logf_(INST, fmi3Error, "logStatusError", "fmi3SetFloat64: time cannot be set");
            return fmi3Error;
        }
        int r = sm_values_set(&INST->v, vr[i], v[i]);
        if (r != SM_OK) return status_of(INST, r, 1, "fmi3SetFloat64");
    }
    return fmi3OK;
}

/* variables of the other types do not exist: reading or writing any is an error, none is fine */
#define NO_VARS_GET(NAME, T) \
    fmi3Status NAME(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr, T v[], size_t nv) { \
        (void)vr; (void)v; (void)nv; if (nvr == 0) return fmi3OK; NOT_SUPPORTED(#NAME " (no such variables)"); }
#define NO_VARS_SET(NAME, T) \
    fmi3Status NAME(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr, const T v[], size_t nv) { \
        (void)vr; (void)v; (void)nv; if (nvr == 0) return fmi3OK; NOT_SUPPORTED(#NAME " (no such variables)"); }
NO_VARS_GET(fmi3GetFloat32, fmi3Float32) NO_VARS_GET(fmi3GetInt8, fmi3Int8) NO_VARS_GET(fmi3GetUInt8, fmi3UInt8)
NO_VARS_GET(fmi3GetInt16, fmi3Int16) NO_VARS_GET(fmi3GetUInt16, fmi3UInt16) NO_VARS_GET(fmi3GetInt32, fmi3Int32)
NO_VARS_GET(fmi3GetUInt32, fmi3UInt32) NO_VARS_GET(fmi3GetInt64, fmi3Int64) NO_VARS_GET(fmi3GetUInt64, fmi3UInt64)
NO_VARS_GET(fmi3GetBoolean, fmi3Boolean) NO_VARS_GET(fmi3GetString, fmi3String)
NO_VARS_SET(fmi3SetFloat32, fmi3Float32) NO_VARS_SET(fmi3SetInt8, fmi3Int8) NO_VARS_SET(fmi3SetUInt8, fmi3UInt8)
NO_VARS_SET(fmi3SetInt16, fmi3Int16) NO_VARS_SET(fmi3SetUInt16, fmi3UInt16) NO_VARS_SET(fmi3SetInt32, fmi3Int32)
NO_VARS_SET(fmi3SetUInt32, fmi3UInt32) NO_VARS_SET(fmi3SetInt64, fmi3Int64) NO_VARS_SET(fmi3SetUInt64, fmi3UInt64)
NO_VARS_SET(fmi3SetBoolean, fmi3Boolean) NO_VARS_SET(fmi3SetString, fmi3String)

fmi3Status fmi3GetBinary(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr, size_t sizes[], fmi3Binary v[], size_t nv) {
    (void)vr; (void)sizes; (void)v; (void)nv; if (nvr == 0) return fmi3OK; NOT_SUPPORTED("fmi3GetBinary");
}
fmi3Status fmi3SetBinary(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr, const size_t sizes[], const fmi3Binary v[], size_t nv) {
    (void)vr; (void)sizes; (void)v; (void)nv; if (nvr == 0) return fmi3OK; NOT_SUPPORTED("fmi3SetBinary");
}
fmi3Status fmi3GetClock(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr, fmi3Clock v[]) { (void)vr; (void)nvr; (void)v; NOT_SUPPORTED("fmi3GetClock"); }
fmi3Status fmi3SetClock(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr, const fmi3Clock v[]) { (void)vr; (void)nvr; (void)v; NOT_SUPPORTED("fmi3SetClock"); }

fmi3Status fmi3GetNumberOfVariableDependencies(fmi3Instance instance, fmi3ValueReference vr, size_t *n) { (void)vr; (void)n; NOT_SUPPORTED("fmi3GetNumberOfVariableDependencies"); }
fmi3Status fmi3GetVariableDependencies(fmi3Instance instance, fmi3ValueReference d, size_t e1[], fmi3ValueReference ind[], size_t e2[],
                                       fmi3DependencyKind k[], size_t n) { (void)d; (void)e1; (void)ind; (void)e2; (void)k; (void)n; NOT_SUPPORTED("fmi3GetVariableDependencies"); }
fmi3Status fmi3GetFMUState(fmi3Instance instance, fmi3FMUState *s) { (void)s; NOT_SUPPORTED("fmi3GetFMUState"); }
fmi3Status fmi3SetFMUState(fmi3Instance instance, fmi3FMUState s) { (void)s; NOT_SUPPORTED("fmi3SetFMUState"); }
fmi3Status fmi3FreeFMUState(fmi3Instance instance, fmi3FMUState *s) { (void)s; NOT_SUPPORTED("fmi3FreeFMUState"); }
fmi3Status fmi3SerializedFMUStateSize(fmi3Instance instance, fmi3FMUState s, size_t *n) { (void)s; (void)n; NOT_SUPPORTED("fmi3SerializedFMUStateSize"); }
fmi3Status fmi3SerializeFMUState(fmi3Instance instance, fmi3FMUState s, fmi3Byte b[], size_t n) { (void)s; (void)b; (void)n; NOT_SUPPORTED("fmi3SerializeFMUState"); }
fmi3Status fmi3DeserializeFMUState(fmi3Instance instance, const fmi3Byte b[], size_t n, fmi3FMUState *s) { (void)b; (void)n; (void)s; NOT_SUPPORTED("fmi3DeserializeFMUState"); }
fmi3Status fmi3GetDirectionalDerivative(fmi3Instance instance, const fmi3ValueReference u[], size_t nu, const fmi3ValueReference k[], size_t nk,
                                        const fmi3Float64 s[], size_t ns, fmi3Float64 o[], size_t no) {
    (void)u; (void)nu; (void)k; (void)nk; (void)s; (void)ns; (void)o; (void)no; NOT_SUPPORTED("fmi3GetDirectionalDerivative");
}
fmi3Status fmi3GetAdjointDerivative(fmi3Instance instance, const fmi3ValueReference u[], size_t nu, const fmi3ValueReference k[], size_t nk,
                                    const fmi3Float64 s[], size_t ns, fmi3Float64 o[], size_t no) {
    (void)u; (void)nu; (void)k; (void)nk; (void)s; (void)ns; (void)o; (void)no; NOT_SUPPORTED("fmi3GetAdjointDerivative");
}
fmi3Status fmi3EnterConfigurationMode(fmi3Instance instance) { NOT_SUPPORTED("fmi3EnterConfigurationMode"); }
fmi3Status fmi3ExitConfigurationMode(fmi3Instance instance) { NOT_SUPPORTED("fmi3ExitConfigurationMode"); }
fmi3Status fmi3GetIntervalDecimal(fmi3Instance instance, const fmi3ValueReference vr[], size_t n, fmi3Float64 i[], fmi3IntervalQualifier q[]) { (void)vr; (void)n; (void)i; (void)q; NOT_SUPPORTED("fmi3GetIntervalDecimal"); }
fmi3Status fmi3GetIntervalFraction(fmi3Instance instance, const fmi3ValueReference vr[], size_t n, fmi3UInt64 c[], fmi3UInt64 r[], fmi3IntervalQualifier q[]) { (void)vr; (void)n; (void)c; (void)r; (void)q; NOT_SUPPORTED("fmi3GetIntervalFraction"); }
fmi3Status fmi3GetShiftDecimal(fmi3Instance instance, const fmi3ValueReference vr[], size_t n, fmi3Float64 s[]) { (void)vr; (void)n; (void)s; NOT_SUPPORTED("fmi3GetShiftDecimal"); }
fmi3Status fmi3GetShiftFraction(fmi3Instance instance, const fmi3ValueReference vr[], size_t n, fmi3UInt64 c[], fmi3UInt64 r[]) { (void)vr; (void)n; (void)c; (void)r; NOT_SUPPORTED("fmi3GetShiftFraction"); }
fmi3Status fmi3SetIntervalDecimal(fmi3Instance instance, const fmi3ValueReference vr[], size_t n, const fmi3Float64 i[]) { (void)vr; (void)n; (void)i; NOT_SUPPORTED("fmi3SetIntervalDecimal"); }
fmi3Status fmi3SetIntervalFraction(fmi3Instance instance, const fmi3ValueReference vr[], size_t n, const fmi3UInt64 c[], const fmi3UInt64 r[]) { (void)vr; (void)n; (void)c; (void)r; NOT_SUPPORTED("fmi3SetIntervalFraction"); }
fmi3Status fmi3SetShiftDecimal(fmi3Instance instance, const fmi3ValueReference vr[], size_t n, const fmi3Float64 s[]) { (void)vr; (void)n; (void)s; NOT_SUPPORTED("fmi3SetShiftDecimal"); }
fmi3Status fmi3SetShiftFraction(fmi3Instance instance, const fmi3ValueReference vr[], size_t n, const fmi3UInt64 c[], const fmi3UInt64 r[]) { (void)vr; (void)n; (void)c; (void)r; NOT_SUPPORTED("fmi3SetShiftFraction"); }
fmi3Status fmi3EvaluateDiscreteStates(fmi3Instance instance) { return instance ? fmi3OK : fmi3Error; }
fmi3Status fmi3UpdateDiscreteStates(fmi3Instance instance, fmi3Boolean *need, fmi3Boolean *term, fmi3Boolean *nom, fmi3Boolean *val,
                                    fmi3Boolean *next, fmi3Float64 *t) {
    if (!instance) return fmi3Error;
    if (need) *need = fmi3False;
    if (term) *term = fmi3False;
    if (nom) *nom = fmi3False;
    if (val) *val = fmi3False;
    if (next) *next = fmi3False;
    if (t) *t = 0.0;
    return fmi3OK;
}
fmi3Status fmi3EnterContinuousTimeMode(fmi3Instance instance) { return instance ? fmi3OK : fmi3Error; }
fmi3Status fmi3CompletedIntegratorStep(fmi3Instance instance, fmi3Boolean noPrior, fmi3Boolean *enter, fmi3Boolean *term) {
    (void)noPrior;
    if (!instance) return fmi3Error;
    if (enter) *enter = fmi3False;
    if (term) *term = fmi3False;
    return fmi3OK;
}
fmi3Status fmi3SetTime(fmi3Instance instance, fmi3Float64 t) { if (!instance) return fmi3Error; INST->time = t; return fmi3OK; }
fmi3Status fmi3SetContinuousStates(fmi3Instance instance, const fmi3Float64 x[], size_t n) { (void)x; return instance && n == 0 ? fmi3OK : fmi3Error; }
fmi3Status fmi3GetContinuousStateDerivatives(fmi3Instance instance, fmi3Float64 d[], size_t n) { (void)d; return instance && n == 0 ? fmi3OK : fmi3Error; }
fmi3Status fmi3GetEventIndicators(fmi3Instance instance, fmi3Float64 z[], size_t n) { (void)z; return instance && n == 0 ? fmi3OK : fmi3Error; }
fmi3Status fmi3GetContinuousStates(fmi3Instance instance, fmi3Float64 x[], size_t n) { (void)x; return instance && n == 0 ? fmi3OK : fmi3Error; }
fmi3Status fmi3GetNominalsOfContinuousStates(fmi3Instance instance, fmi3Float64 x[], size_t n) { (void)x; return instance && n == 0 ? fmi3OK : fmi3Error; }
fmi3Status fmi3GetNumberOfEventIndicators(fmi3Instance instance, size_t *n) { if (!instance || !n) return fmi3Error; *n = 0; return fmi3OK; }
fmi3Status fmi3GetNumberOfContinuousStates(fmi3Instance instance, size_t *n) { if (!instance || !n) return fmi3Error; *n = 0; return fmi3OK; }
fmi3Status fmi3EnterStepMode(fmi3Instance instance) { return instance ? fmi3OK : fmi3Error; }
fmi3Status fmi3GetOutputDerivatives(fmi3Instance instance, const fmi3ValueReference vr[], size_t n, const fmi3Int32 o[], fmi3Float64 v[], size_t nv) {
    (void)vr; (void)n; (void)o; (void)v; (void)nv; NOT_SUPPORTED("fmi3GetOutputDerivatives");
}
fmi3Status fmi3DoStep(fmi3Instance instance, fmi3Float64 t, fmi3Float64 h, fmi3Boolean noPrior, fmi3Boolean *event,
                      fmi3Boolean *term, fmi3Boolean *early, fmi3Float64 *last) {
    (void)noPrior;
    if (!instance) return fmi3Error;
    if (!(h >= 0)) { logf_(INST, fmi3Error, "logStatusError", "fmi3DoStep: step size %g is negative", h); return fmi3Error; }
    INST->time = t + h;
    if (event) *event = fmi3False;
    if (term) *term = fmi3False;
    if (early) *early = fmi3False;
    if (last) *last = INST->time;
    return evaluate(INST, "fmi3DoStep");
}
fmi3Status fmi3ActivateModelPartition(fmi3Instance instance, fmi3ValueReference c, fmi3Float64 t) { (void)c; (void)t; NOT_SUPPORTED("fmi3ActivateModelPartition"); }
