/* FMI 2.0 adapter of the generic runtime (Co-Simulation and Model Exchange in
 * one binary).  It maps FMI 2.0's calls, types and per-type value references
 * onto the model-independent core (cosim_runtime.c) and decides where each call
 * is allowed by FMI 2.0's state machine.  This file must never name a model. */

#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi2Functions.h"
#include "cosim_runtime.h"

#define INFO cosim_model

/* The core keeps a pointer to the instance's copy of the FMI 2.0 callbacks. */
static void emit2(cosim_instance *m, int status, const char *category, const char *message) {
    const fmi2CallbackFunctions *cb = (const fmi2CallbackFunctions *)m->host.logger;
    if (cb && cb->logger) cb->logger(cb->componentEnvironment, m->instance_name, (fmi2Status)status, category, message); /* the core has replaced every percent sign */
}

#define GUARD(fn, states, type) \
    cosim_instance *m = (cosim_instance *)c; \
    if (!cr_allowed(m, fn, states, type)) return fmi2Error;

#define CS CR_CO_SIMULATION
#define ME CR_MODEL_EXCHANGE

/* ----------------------------------------------------- instance lifecycle */

const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }
const char *fmi2GetVersion(void) { return fmi2Version; }

fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean loggingOn, size_t nCategories, const fmi2String categories[]) {
    GUARD("fmi2SetDebugLogging", ST_ANY_ALIVE, -1);
    (void)nCategories;
    (void)categories;
    m->logging_on = loggingOn ? 1 : 0;
    return fmi2OK;
}

fmi2Component fmi2Instantiate(fmi2String instanceName, fmi2Type fmuType, fmi2String fmuGUID,
                              fmi2String fmuResourceLocation, const fmi2CallbackFunctions *functions,
                              fmi2Boolean visible, fmi2Boolean loggingOn) {
    cr_host host;
    cosim_instance *m;
    fmi2CallbackFunctions *cb;
    (void)visible;
    if (!functions) return NULL;
    memset(&host, 0, sizeof host);
    host.allocate = functions->allocateMemory;
    host.release = functions->freeMemory;
    host.emit = emit2;
    host.env = functions->componentEnvironment;
    host.logger = (void *)functions; /* valid during this call only: replaced by the instance's copy below */
    m = cr_instantiate(&host, "fmi2Instantiate", instanceName, (int)fmuType, "GUID", fmuGUID, fmuResourceLocation,
                       loggingOn);
    if (!m) return NULL;
    cb = (fmi2CallbackFunctions *)(functions->allocateMemory ? functions->allocateMemory(1, sizeof *cb)
                                                              : calloc(1, sizeof *cb));
    if (!cb) {
        cr_fail(m, "fmi2Instantiate: out of memory");
        cr_free_instance(m);
        return NULL;
    }
    *cb = *functions;
    m->host.logger = cb;
    return m;
}

void fmi2FreeInstance(fmi2Component c) {
    cosim_instance *m = (cosim_instance *)c;
    fmi2CallbackFunctions *cb;
    if (!m) return;
    cb = (fmi2CallbackFunctions *)m->host.logger;
    m->host.logger = NULL;
    cr_free_instance(m);
    if (cb) {
        if (cb->freeMemory) cb->freeMemory(cb);
        else free(cb);
    }
}

fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean toleranceDefined, fmi2Real tolerance, fmi2Real startTime,
                               fmi2Boolean stopTimeDefined, fmi2Real stopTime) {
    GUARD("fmi2SetupExperiment", ST_INSTANTIATED, -1);
    return (fmi2Status)cr_setup(m, "fmi2SetupExperiment", toleranceDefined, tolerance, startTime, stopTimeDefined,
                                stopTime);
}

fmi2Status fmi2EnterInitializationMode(fmi2Component c) {
    GUARD("fmi2EnterInitializationMode", ST_INSTANTIATED, -1);
    m->state = ST_INIT;
    return fmi2OK;
}

fmi2Status fmi2ExitInitializationMode(fmi2Component c) {
    GUARD("fmi2ExitInitializationMode", ST_INIT, -1);
    return (fmi2Status)cr_exit_initialization(m);
}

fmi2Status fmi2Terminate(fmi2Component c) {
    GUARD("fmi2Terminate", ST_STEP_COMPLETE | ST_EVENT | ST_CONTINUOUS, -1);
    m->state = ST_TERMINATED;
    return fmi2OK;
}

fmi2Status fmi2Reset(fmi2Component c) {
    GUARD("fmi2Reset", ST_ANY_ALIVE, -1);
    cr_reset(m);
    return fmi2OK;
}

/* --------------------------------------------------------- get and set */

fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Real value[]) {
    GUARD("fmi2GetReal", ST_READABLE, -1);
    return (fmi2Status)cr_get_reals(m, "fmi2GetReal", vr, nvr, value);
}

fmi2Status fmi2GetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Integer value[]) {
    size_t k;
    GUARD("fmi2GetInteger", ST_READABLE, -1);
    if (nvr > 0 && cr_prepare_outputs(m) != CR_OK) return fmi2Error;
    for (k = 0; k < nvr; k++) {
        if (cr_check_vr(m, "fmi2GetInteger", vr[k], INFO.n_int) != CR_OK) return fmi2Error;
        value[k] = m->v.i[vr[k]];
    }
    return fmi2OK;
}

fmi2Status fmi2GetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Boolean value[]) {
    size_t k;
    GUARD("fmi2GetBoolean", ST_READABLE, -1);
    if (nvr > 0 && cr_prepare_outputs(m) != CR_OK) return fmi2Error;
    for (k = 0; k < nvr; k++) {
        if (cr_check_vr(m, "fmi2GetBoolean", vr[k], INFO.n_bool) != CR_OK) return fmi2Error;
        value[k] = m->v.b[vr[k]] ? fmi2True : fmi2False;
    }
    return fmi2OK;
}

fmi2Status fmi2GetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2String value[]) {
    size_t k;
    GUARD("fmi2GetString", ST_READABLE, -1);
    for (k = 0; k < nvr; k++) {
        if (cr_check_vr(m, "fmi2GetString", vr[k], INFO.n_string) != CR_OK) return fmi2Error;
        value[k] = m->v.s[vr[k]];
    }
    return fmi2OK;
}

#define SETTABLE (ST_INSTANTIATED | ST_INIT | ST_STEP_COMPLETE | ST_EVENT | ST_CONTINUOUS)

fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Real value[]) {
    GUARD("fmi2SetReal", SETTABLE, -1);
    return (fmi2Status)cr_set_reals(m, "fmi2SetReal", vr, nvr, value);
}

fmi2Status fmi2SetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Integer value[]) {
    size_t k;
    GUARD("fmi2SetInteger", SETTABLE, -1);
    for (k = 0; k < nvr; k++)
        if (cr_set_int(m, "fmi2SetInteger", vr[k], value[k]) != CR_OK) return fmi2Error;
    return fmi2OK;
}

fmi2Status fmi2SetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Boolean value[]) {
    size_t k;
    GUARD("fmi2SetBoolean", SETTABLE, -1);
    for (k = 0; k < nvr; k++)
        if (cr_set_bool(m, "fmi2SetBoolean", vr[k], value[k]) != CR_OK) return fmi2Error;
    return fmi2OK;
}

fmi2Status fmi2SetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2String value[]) {
    size_t k;
    GUARD("fmi2SetString", ST_INSTANTIATED | ST_INIT, -1);
    for (k = 0; k < nvr; k++)
        if (cr_set_string(m, "fmi2SetString", vr[k], value[k]) != CR_OK) return fmi2Error;
    return fmi2OK;
}

/* ------------------------------------------------------------- FMU state */

fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate *FMUstate) {
    GUARD("fmi2GetFMUstate", ST_ANY_ALIVE, -1);
    return (fmi2Status)cr_get_state(m, "fmi2GetFMUstate", FMUstate);
}

fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate FMUstate) {
    GUARD("fmi2SetFMUstate", ST_ANY_ALIVE, -1);
    return (fmi2Status)cr_set_state(m, "fmi2SetFMUstate", FMUstate);
}

fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate *FMUstate) {
    GUARD("fmi2FreeFMUstate", ST_ANY_ALIVE, -1);
    return (fmi2Status)cr_free_state(m, "fmi2FreeFMUstate", FMUstate);
}

fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate FMUstate, size_t *size) {
    GUARD("fmi2SerializedFMUstateSize", ST_ANY_ALIVE, -1);
    return (fmi2Status)cr_serialized_size(m, "fmi2SerializedFMUstateSize", FMUstate, size);
}

fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate FMUstate, fmi2Byte serializedState[], size_t size) {
    GUARD("fmi2SerializeFMUstate", ST_ANY_ALIVE, -1);
    return (fmi2Status)cr_serialize(m, "fmi2SerializeFMUstate", FMUstate, serializedState, size);
}

fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte serializedState[], size_t size,
                                   fmi2FMUstate *FMUstate) {
    GUARD("fmi2DeSerializeFMUstate", ST_ANY_ALIVE, -1);
    return (fmi2Status)cr_deserialize(m, "fmi2DeSerializeFMUstate", serializedState, size, FMUstate);
}

/* -------------------------------------------------- partial derivatives */

fmi2Status fmi2GetDirectionalDerivative(fmi2Component c, const fmi2ValueReference vUnknown_ref[], size_t nUnknown,
                                        const fmi2ValueReference vKnown_ref[], size_t nKnown, const fmi2Real dvKnown[],
                                        fmi2Real dvUnknown[]) {
    GUARD("fmi2GetDirectionalDerivative", ST_READABLE, -1);
    return (fmi2Status)cr_directional(m, "fmi2GetDirectionalDerivative", vUnknown_ref, nUnknown, vKnown_ref, nKnown,
                                      dvKnown, dvUnknown);
}

/* ------------------------------------------------------ Model Exchange */

fmi2Status fmi2EnterEventMode(fmi2Component c) {
    GUARD("fmi2EnterEventMode", ST_EVENT | ST_CONTINUOUS, ME);
    m->state = ST_EVENT;
    return fmi2OK;
}

/* The models have no discrete states: an event changes nothing but the branch
 * the switches take, which the equations evaluate from the states directly. */
fmi2Status fmi2NewDiscreteStates(fmi2Component c, fmi2EventInfo *eventInfo) {
    GUARD("fmi2NewDiscreteStates", ST_EVENT, ME);
    eventInfo->newDiscreteStatesNeeded = fmi2False;
    eventInfo->terminateSimulation = fmi2False;
    eventInfo->nominalsOfContinuousStatesChanged = fmi2False;
    eventInfo->valuesOfContinuousStatesChanged = fmi2False;
    eventInfo->nextEventTimeDefined = fmi2False;
    eventInfo->nextEventTime = 0.0;
    cr_invalidate(m);
    return fmi2OK;
}

fmi2Status fmi2EnterContinuousTimeMode(fmi2Component c) {
    GUARD("fmi2EnterContinuousTimeMode", ST_EVENT, ME);
    m->state = ST_CONTINUOUS;
    return fmi2OK;
}

fmi2Status fmi2CompletedIntegratorStep(fmi2Component c, fmi2Boolean noSetFMUStatePriorToCurrentPoint,
                                       fmi2Boolean *enterEventMode, fmi2Boolean *terminateSimulation) {
    GUARD("fmi2CompletedIntegratorStep", ST_CONTINUOUS, ME);
    (void)noSetFMUStatePriorToCurrentPoint;
    *enterEventMode = fmi2False;
    *terminateSimulation = fmi2False;
    return (fmi2Status)cr_completed_integrator_step(m);
}

fmi2Status fmi2SetTime(fmi2Component c, fmi2Real time) {
    GUARD("fmi2SetTime", ST_INSTANTIATED | ST_INIT | ST_EVENT | ST_CONTINUOUS, ME);
    return (fmi2Status)cr_set_time(m, "fmi2SetTime", time);
}

fmi2Status fmi2SetContinuousStates(fmi2Component c, const fmi2Real x[], size_t nx) {
    GUARD("fmi2SetContinuousStates", ST_CONTINUOUS, ME);
    return (fmi2Status)cr_set_states(m, "fmi2SetContinuousStates", x, nx);
}

fmi2Status fmi2GetDerivatives(fmi2Component c, fmi2Real derivatives[], size_t nx) {
    GUARD("fmi2GetDerivatives", ST_READABLE, ME);
    return (fmi2Status)cr_get_derivatives(m, "fmi2GetDerivatives", derivatives, nx);
}

fmi2Status fmi2GetEventIndicators(fmi2Component c, fmi2Real eventIndicators[], size_t ni) {
    GUARD("fmi2GetEventIndicators", ST_READABLE, ME);
    return (fmi2Status)cr_get_event_indicators(m, "fmi2GetEventIndicators", eventIndicators, ni);
}

fmi2Status fmi2GetContinuousStates(fmi2Component c, fmi2Real x[], size_t nx) {
    GUARD("fmi2GetContinuousStates", ST_READABLE, ME);
    return (fmi2Status)cr_get_states(m, "fmi2GetContinuousStates", x, nx);
}

fmi2Status fmi2GetNominalsOfContinuousStates(fmi2Component c, fmi2Real x_nominal[], size_t nx) {
    GUARD("fmi2GetNominalsOfContinuousStates", ST_ANY_ALIVE, ME);
    return (fmi2Status)cr_get_nominals(m, "fmi2GetNominalsOfContinuousStates", x_nominal, nx);
}

/* --------------------------------------------------------- Co-Simulation */

fmi2Status fmi2SetRealInputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                       const fmi2Integer order[], const fmi2Real value[]) {
    GUARD("fmi2SetRealInputDerivatives", ST_INSTANTIATED | ST_INIT | ST_STEP_COMPLETE, CS);
    return (fmi2Status)cr_set_input_derivatives(m, "fmi2SetRealInputDerivatives", vr, nvr, order, value);
}

fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                        const fmi2Integer order[], fmi2Real value[]) {
    GUARD("fmi2GetRealOutputDerivatives", ST_STEP_COMPLETE | ST_TERMINATED | ST_ERROR, CS);
    return (fmi2Status)cr_output_derivatives(m, "fmi2GetRealOutputDerivatives", vr, nvr, order, value);
}

fmi2Status fmi2DoStep(fmi2Component c, fmi2Real currentCommunicationPoint, fmi2Real communicationStepSize,
                      fmi2Boolean noSetFMUStatePriorToCurrentPoint) {
    GUARD("fmi2DoStep", ST_STEP_COMPLETE, CS);
    (void)noSetFMUStatePriorToCurrentPoint;
    return (fmi2Status)cr_do_step(m, "fmi2DoStep", currentCommunicationPoint, communicationStepSize);
}

fmi2Status fmi2CancelStep(fmi2Component c) {
    GUARD("fmi2CancelStep", ST_ANY_ALIVE, CS);
    return (fmi2Status)cr_fail(m, "fmi2CancelStep: steps run synchronously, there is no pending step to cancel");
}

fmi2Status fmi2GetStatus(fmi2Component c, const fmi2StatusKind s, fmi2Status *value) {
    GUARD("fmi2GetStatus", ST_STEP_COMPLETE | ST_TERMINATED | ST_ERROR, CS);
    if (s == fmi2DoStepStatus) {
        *value = fmi2OK; /* steps are synchronous: never pending */
        return fmi2OK;
    }
    return (fmi2Status)cr_fail(m, "fmi2GetStatus: status kind %d is not provided", (int)s);
}

fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind s, fmi2Real *value) {
    GUARD("fmi2GetRealStatus", ST_STEP_COMPLETE | ST_TERMINATED | ST_ERROR, CS);
    if (s == fmi2LastSuccessfulTime) {
        *value = m->v.time;
        return fmi2OK;
    }
    return (fmi2Status)cr_fail(m, "fmi2GetRealStatus: status kind %d is not provided", (int)s);
}

fmi2Status fmi2GetIntegerStatus(fmi2Component c, const fmi2StatusKind s, fmi2Integer *value) {
    GUARD("fmi2GetIntegerStatus", ST_STEP_COMPLETE | ST_TERMINATED | ST_ERROR, CS);
    (void)value;
    return (fmi2Status)cr_fail(m, "fmi2GetIntegerStatus: status kind %d is not provided", (int)s);
}

fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind s, fmi2Boolean *value) {
    GUARD("fmi2GetBooleanStatus", ST_STEP_COMPLETE | ST_TERMINATED | ST_ERROR, CS);
    if (s == fmi2Terminated) {
        *value = fmi2False;
        return fmi2OK;
    }
    return (fmi2Status)cr_fail(m, "fmi2GetBooleanStatus: status kind %d is not provided", (int)s);
}

fmi2Status fmi2GetStringStatus(fmi2Component c, const fmi2StatusKind s, fmi2String *value) {
    GUARD("fmi2GetStringStatus", ST_STEP_COMPLETE | ST_TERMINATED | ST_ERROR, CS);
    (void)value;
    return (fmi2Status)cr_fail(m, "fmi2GetStringStatus: status kind %d is not provided", (int)s);
}
