/* FMI 2.0 glue (Model Exchange and Co-Simulation, no continuous states) around compliance_model.c.
 * Outputs depend on the inputs directly and are computed when read after an input changed. */
#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi2Functions.h"
#include "compliance_model.h"
#include "model_data.h"

typedef enum { ST_INSTANTIATED, ST_INIT, ST_RUNNING, ST_TERMINATED } State;

typedef struct {
    SmValues v;
    fmi2CallbackFunctions cb;
    char *name;
    int logging;
    fmi2Type type;
    double time;
    State state;
} Inst;

static void logf_(Inst *c, fmi2Status st, const char *cat, const char *fmt, ...) {
    if (!c || !c->cb.logger) return;
    if (!c->logging && st < fmi2Warning) return;
    char buf[512];
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(buf, sizeof buf, fmt, ap);
    va_end(ap);
    c->cb.logger(c->cb.componentEnvironment, c->name, st, cat, "%s", buf);
}

#define INST ((Inst *)c)
#define NOT_SUPPORTED(fn) do { logf_(INST, fmi2Error, "logStatusError", fn " is not supported by this FMU"); return fmi2Error; } while (0)

/* an SM_* result as a status, logging its reason when it is new */
static fmi2Status status_of(Inst *c, int result, int fresh, const char *fn) {
    if (result == SM_ERROR) {
        if (fresh) logf_(c, fmi2Error, "logStatusError", "%s: %s", fn, c->v.message);
        return fmi2Error;
    }
    if (result == SM_WARNING) {
        if (fresh) logf_(c, fmi2Warning, "logStatusWarning", "%s: %s", fn, c->v.message);
        return fmi2Warning;
    }
    return fmi2OK;
}

static fmi2Status evaluate(Inst *c, const char *fn) {
    int fresh;
    int r = sm_values_evaluate(&c->v, &fresh);
    return status_of(c, r, fresh, fn);
}

/* ---- inquiry, life cycle --------------------------------------------------------------------- */
const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }
const char *fmi2GetVersion(void) { return fmi2Version; }

fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean loggingOn, size_t n, const fmi2String cats[]) {
    (void)n; (void)cats;
    if (!c) return fmi2Error;
    INST->logging = loggingOn;
    return fmi2OK;
}

fmi2Component fmi2Instantiate(fmi2String name, fmi2Type type, fmi2String guid, fmi2String resources,
                              const fmi2CallbackFunctions *cb, fmi2Boolean visible, fmi2Boolean loggingOn) {
    (void)resources; (void)visible;
    if (!cb || !cb->logger) return NULL;
    if (!guid || strcmp(guid, SM_GUID) != 0) {
        cb->logger(cb->componentEnvironment, name, fmi2Error, "logStatusError",
                   "wrong GUID %s; this FMU is %s", guid ? guid : "(null)", SM_GUID);
        return NULL;
    }
    Inst *c = (Inst *)calloc(1, sizeof(Inst));
    if (!c) return NULL;
    sm_values_reset(&c->v);
    c->cb = *cb;
    const char *n = name ? name : "stiffmill";
    c->name = (char *)malloc(strlen(n) + 1);  /* not strdup: plain C99 */
    if (c->name) memcpy(c->name, n, strlen(n) + 1);
    c->logging = loggingOn;
    c->type = type;
    c->state = ST_INSTANTIATED;
    return c;
}

void fmi2FreeInstance(fmi2Component c) {
    if (!c) return;
    free(INST->name);
    free(c);
}

fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean tolDef, fmi2Real tol, fmi2Real start, fmi2Boolean stopDef,
                               fmi2Real stop) {
    (void)tolDef; (void)tol; (void)stopDef; (void)stop;
    if (!c) return fmi2Error;
    INST->time = start;
    return fmi2OK;
}

fmi2Status fmi2EnterInitializationMode(fmi2Component c) { if (!c) return fmi2Error; INST->state = ST_INIT; return fmi2OK; }
fmi2Status fmi2ExitInitializationMode(fmi2Component c) {
    if (!c) return fmi2Error;
    INST->state = ST_RUNNING;
    INST->v.fixed_locked = 1;
    return evaluate(INST, "fmi2ExitInitializationMode") == fmi2Error ? fmi2Error : fmi2OK;
}
fmi2Status fmi2Terminate(fmi2Component c) { if (!c) return fmi2Error; INST->state = ST_TERMINATED; return fmi2OK; }
fmi2Status fmi2Reset(fmi2Component c) {
    if (!c) return fmi2Error;
    sm_values_reset(&INST->v);
    INST->state = ST_INSTANTIATED;
    return fmi2OK;
}

/* ---- values ------------------------------------------------------------------------------------ */
fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Real value[]) {
    if (!c) return fmi2Error;
    if (nvr > 0 && (!vr || !value)) return fmi2Error;
    fmi2Status worst = fmi2OK;
    for (size_t i = 0; i < nvr; i++) {
        int fresh;
        fmi2Status s = status_of(INST, sm_values_get(&INST->v, vr[i], &value[i], &fresh), fresh, "fmi2GetReal");
        if (s == fmi2Error && vr[i] >= SM_N_INPUTS + SM_N_OUTPUTS) return s;
        if (s > worst) worst = s;
    }
    return worst;
}

fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Real value[]) {
    if (!c) return fmi2Error;
    if (nvr > 0 && (!vr || !value)) return fmi2Error;
    for (size_t i = 0; i < nvr; i++) {
        int r = sm_values_set(&INST->v, vr[i], value[i]);
        if (r != SM_OK) return status_of(INST, r, 1, "fmi2SetReal");
    }
    return fmi2OK;
}

fmi2Status fmi2GetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Integer v[]) { (void)vr; (void)v; if (n == 0) return fmi2OK; NOT_SUPPORTED("fmi2GetInteger (no Integer variables)"); }
fmi2Status fmi2GetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Boolean v[]) { (void)vr; (void)v; if (n == 0) return fmi2OK; NOT_SUPPORTED("fmi2GetBoolean (no Boolean variables)"); }
fmi2Status fmi2GetString(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2String v[]) { (void)vr; (void)v; if (n == 0) return fmi2OK; NOT_SUPPORTED("fmi2GetString (no String variables)"); }
fmi2Status fmi2SetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Integer v[]) { (void)vr; (void)v; if (n == 0) return fmi2OK; NOT_SUPPORTED("fmi2SetInteger (no Integer variables)"); }
fmi2Status fmi2SetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Boolean v[]) { (void)vr; (void)v; if (n == 0) return fmi2OK; NOT_SUPPORTED("fmi2SetBoolean (no Boolean variables)"); }
fmi2Status fmi2SetString(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2String v[]) { (void)vr; (void)v; if (n == 0) return fmi2OK; NOT_SUPPORTED("fmi2SetString (no String variables)"); }

fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate *s) { (void)s; NOT_SUPPORTED("fmi2GetFMUstate"); }
fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate s) { (void)s; NOT_SUPPORTED("fmi2SetFMUstate"); }
fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate *s) { (void)s; NOT_SUPPORTED("fmi2FreeFMUstate"); }
fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate s, size_t *n) { (void)s; (void)n; NOT_SUPPORTED("fmi2SerializedFMUstateSize"); }
fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate s, fmi2Byte b[], size_t n) { (void)s; (void)b; (void)n; NOT_SUPPORTED("fmi2SerializeFMUstate"); }
fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte b[], size_t n, fmi2FMUstate *s) { (void)b; (void)n; (void)s; NOT_SUPPORTED("fmi2DeSerializeFMUstate"); }
fmi2Status fmi2GetDirectionalDerivative(fmi2Component c, const fmi2ValueReference u[], size_t nu, const fmi2ValueReference z[],
                                        size_t nz, const fmi2Real dv[], fmi2Real dz[]) {
    (void)u; (void)nu; (void)z; (void)nz; (void)dv; (void)dz; NOT_SUPPORTED("fmi2GetDirectionalDerivative");
}

/* ---- Model Exchange (no states, no event indicators) ------------------------------------------- */
fmi2Status fmi2EnterEventMode(fmi2Component c) { return c ? fmi2OK : fmi2Error; }
fmi2Status fmi2NewDiscreteStates(fmi2Component c, fmi2EventInfo *e) {
    if (!c || !e) return fmi2Error;
    e->newDiscreteStatesNeeded = fmi2False;
    e->terminateSimulation = fmi2False;
    e->nominalsOfContinuousStatesChanged = fmi2False;
    e->valuesOfContinuousStatesChanged = fmi2False;
    e->nextEventTimeDefined = fmi2False;
    e->nextEventTime = 0.0;
    return fmi2OK;
}
fmi2Status fmi2EnterContinuousTimeMode(fmi2Component c) { return c ? fmi2OK : fmi2Error; }
fmi2Status fmi2CompletedIntegratorStep(fmi2Component c, fmi2Boolean noPrior, fmi2Boolean *enter, fmi2Boolean *term) {
    (void)noPrior;
    if (!c) return fmi2Error;
    if (enter) *enter = fmi2False;
    if (term) *term = fmi2False;
    return fmi2OK;
}
fmi2Status fmi2SetTime(fmi2Component c, fmi2Real t) { if (!c) return fmi2Error; INST->time = t; return fmi2OK; }
fmi2Status fmi2SetContinuousStates(fmi2Component c, const fmi2Real x[], size_t nx) { (void)x; return c && nx == 0 ? fmi2OK : fmi2Error; }
fmi2Status fmi2GetDerivatives(fmi2Component c, fmi2Real dx[], size_t nx) { (void)dx; return c && nx == 0 ? fmi2OK : fmi2Error; }
fmi2Status fmi2GetEventIndicators(fmi2Component c, fmi2Real z[], size_t nz) { (void)z; return c && nz == 0 ? fmi2OK : fmi2Error; }
fmi2Status fmi2GetContinuousStates(fmi2Component c, fmi2Real x[], size_t nx) { (void)x; return c && nx == 0 ? fmi2OK : fmi2Error; }
fmi2Status fmi2GetNominalsOfContinuousStates(fmi2Component c, fmi2Real x[], size_t nx) { (void)x; return c && nx == 0 ? fmi2OK : fmi2Error; }

/* ---- Co-Simulation ------------------------------------------------------------------------------- */
fmi2Status fmi2SetRealInputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Integer o[], const fmi2Real v[]) {
    (void)vr; (void)n; (void)o; (void)v; NOT_SUPPORTED("fmi2SetRealInputDerivatives");
}
fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Integer o[], fmi2Real v[]) {
    (void)vr; (void)n; (void)o; (void)v; NOT_SUPPORTED("fmi2GetRealOutputDerivatives");
}
fmi2Status fmi2DoStep(fmi2Component c, fmi2Real t, fmi2Real h, fmi2Boolean noPrior) {
    (void)noPrior;
    if (!c) return fmi2Error;
    if (!(h >= 0)) { logf_(INST, fmi2Error, "logStatusError", "fmi2DoStep: step size %g is negative", h); return fmi2Error; }
    INST->time = t + h;
    return evaluate(INST, "fmi2DoStep");
}
fmi2Status fmi2CancelStep(fmi2Component c) { NOT_SUPPORTED("fmi2CancelStep"); }
fmi2Status fmi2GetStatus(fmi2Component c, const fmi2StatusKind k, fmi2Status *v) { (void)k; (void)v; NOT_SUPPORTED("fmi2GetStatus"); }
fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind k, fmi2Real *v) {
    if (!c) return fmi2Error;
    if (k == fmi2LastSuccessfulTime && v) { *v = INST->time; return fmi2OK; }
    NOT_SUPPORTED("fmi2GetRealStatus");
}
fmi2Status fmi2GetIntegerStatus(fmi2Component c, const fmi2StatusKind k, fmi2Integer *v) { (void)k; (void)v; NOT_SUPPORTED("fmi2GetIntegerStatus"); }
fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind k, fmi2Boolean *v) {
    if (!c) return fmi2Error;
    if (k == fmi2Terminated && v) { *v = fmi2False; return fmi2OK; }
    NOT_SUPPORTED("fmi2GetBooleanStatus");
}
fmi2Status fmi2GetStringStatus(fmi2Component c, const fmi2StatusKind k, fmi2String *v) { (void)k; (void)v; NOT_SUPPORTED("fmi2GetStringStatus"); }
