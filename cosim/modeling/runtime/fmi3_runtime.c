/* FMI 3.0 adapter of the generic runtime (Co-Simulation and Model Exchange in
 * one binary) over the model-independent core (cosim_runtime.c).
 *
 * FMI 3.0 numbers all variables in one value-reference space, so the adapter
 * lays the core's per-type spaces end to end, then adds what FMI 3.0 declares
 * as variables of their own:
 *     reals | integers | booleans | strings | time | event indicators | input derivatives
 * Input derivatives (Co-Simulation) are inputs of their own: an importer sets
 * them like any input and the core extrapolates the input over the step, as
 * FMI 2.0's fmi2SetRealInputDerivatives does.  This file must never name a model. */

#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "fmi3Functions.h"
#include "cosim_runtime.h"

#define INFO cosim_model

#define VR_INT0 ((unsigned)INFO.n_real)
#define VR_BOOL0 (VR_INT0 + (unsigned)INFO.n_int)
#define VR_STRING0 (VR_BOOL0 + (unsigned)INFO.n_bool)
#define VR_TIME (VR_STRING0 + (unsigned)INFO.n_string)
#define VR_INDICATOR0 (VR_TIME + 1u)
#define VR_INPUT_DER0 (VR_INDICATOR0 + (unsigned)INFO.n_event_indicators)
#define VR_END (VR_INPUT_DER0 + (unsigned)INFO.n_inputs)

static void emit3(cosim_instance *m, int status, const char *category, const char *message) {
    fmi3LogMessageCallback log = (fmi3LogMessageCallback)(size_t)m->host.logger;
    (void)m;
    if (log) log(m->host.env, (fmi3Status)status, category, message);
}

#define GUARD(fn, states, type) \
    cosim_instance *m = (cosim_instance *)instance; \
    if (!cr_allowed(m, fn, states, type)) return fmi3Error;

#define CS CR_CO_SIMULATION
#define ME CR_MODEL_EXCHANGE
#define SETTABLE (ST_INSTANTIATED | ST_INIT | ST_STEP_COMPLETE | ST_EVENT | ST_CONTINUOUS)

static fmi3Status unknown_vr(cosim_instance *m, const char *fn, fmi3ValueReference vr, const char *type) {
    return (fmi3Status)cr_fail(m, "%s: value reference %u is not a %s variable of %s", fn, (unsigned)vr, type,
                               INFO.model_name);
}

static fmi3Status count_mismatch(cosim_instance *m, const char *fn, size_t nvr, size_t nvalues) {
    if (nvr == nvalues) return fmi3OK;
    return (fmi3Status)cr_fail(m, "%s: %lu values for %lu value references; every variable here is a scalar", fn,
                               (unsigned long)nvalues, (unsigned long)nvr);
}

/* ----------------------------------------------------- instance lifecycle */

const char *fmi3GetVersion(void) { return fmi3Version; }

fmi3Status fmi3SetDebugLogging(fmi3Instance instance, fmi3Boolean loggingOn, size_t nCategories,
                               const fmi3String categories[]) {
    GUARD("fmi3SetDebugLogging", ST_ANY_ALIVE, -1);
    (void)nCategories;
    (void)categories;
    m->logging_on = loggingOn ? 1 : 0;
    return fmi3OK;
}

static cosim_instance *instantiate(const char *fn, int type, fmi3String instanceName, fmi3String token,
                                   fmi3String resourcePath, fmi3Boolean loggingOn, fmi3InstanceEnvironment env,
                                   fmi3LogMessageCallback logMessage) {
    cr_host host;
    memset(&host, 0, sizeof host);
    host.emit = emit3;
    host.env = env;
    host.logger = (void *)(size_t)logMessage;
    return cr_instantiate(&host, fn, instanceName, type, "instantiation token", token, resourcePath, loggingOn);
}

fmi3Instance fmi3InstantiateModelExchange(fmi3String instanceName, fmi3String instantiationToken,
                                          fmi3String resourcePath, fmi3Boolean visible, fmi3Boolean loggingOn,
                                          fmi3InstanceEnvironment instanceEnvironment,
                                          fmi3LogMessageCallback logMessage) {
    (void)visible;
    return instantiate("fmi3InstantiateModelExchange", ME, instanceName, instantiationToken, resourcePath, loggingOn,
                       instanceEnvironment, logMessage);
}

fmi3Instance fmi3InstantiateCoSimulation(fmi3String instanceName, fmi3String instantiationToken,
                                         fmi3String resourcePath, fmi3Boolean visible, fmi3Boolean loggingOn,
                                         fmi3Boolean eventModeUsed, fmi3Boolean earlyReturnAllowed,
                                         const fmi3ValueReference requiredIntermediateVariables[],
                                         size_t nRequiredIntermediateVariables,
                                         fmi3InstanceEnvironment instanceEnvironment,
                                         fmi3LogMessageCallback logMessage,
                                         fmi3IntermediateUpdateCallback intermediateUpdate) {
    cosim_instance *m;
    (void)visible;
    (void)earlyReturnAllowed; /* a step never returns early, so allowing it changes nothing */
    (void)requiredIntermediateVariables;
    (void)intermediateUpdate; /* providesIntermediateUpdate is false: never called */
    m = instantiate("fmi3InstantiateCoSimulation", CS, instanceName, instantiationToken, resourcePath, loggingOn,
                    instanceEnvironment, logMessage);
    if (!m) return NULL;
    if (eventModeUsed || nRequiredIntermediateVariables > 0) {
        cr_fail(m, "fmi3InstantiateCoSimulation: %s has no event mode in Co-Simulation and provides no intermediate "
                   "variables (hasEventMode and providesIntermediateUpdate are false)", INFO.model_name);
        cr_free_instance(m);
        return NULL;
    }
    return m;
}

fmi3Instance fmi3InstantiateScheduledExecution(fmi3String instanceName, fmi3String instantiationToken,
                                               fmi3String resourcePath, fmi3Boolean visible, fmi3Boolean loggingOn,
                                               fmi3InstanceEnvironment instanceEnvironment,
                                               fmi3LogMessageCallback logMessage, fmi3ClockUpdateCallback clockUpdate,
                                               fmi3LockPreemptionCallback lockPreemption,
                                               fmi3UnlockPreemptionCallback unlockPreemption) {
    (void)instanceName;
    (void)instantiationToken;
    (void)resourcePath;
    (void)visible;
    (void)loggingOn;
    (void)clockUpdate;
    (void)lockPreemption;
    (void)unlockPreemption;
    if (logMessage)
        logMessage(instanceEnvironment, fmi3Error, "logStatusError",
                   "fmi3InstantiateScheduledExecution: this FMU provides Co-Simulation and Model Exchange only");
    return NULL;
}

void fmi3FreeInstance(fmi3Instance instance) { cr_free_instance((cosim_instance *)instance); }

fmi3Status fmi3EnterInitializationMode(fmi3Instance instance, fmi3Boolean toleranceDefined, fmi3Float64 tolerance,
                                       fmi3Float64 startTime, fmi3Boolean stopTimeDefined, fmi3Float64 stopTime) {
    GUARD("fmi3EnterInitializationMode", ST_INSTANTIATED, -1);
    if (cr_setup(m, "fmi3EnterInitializationMode", toleranceDefined, tolerance, startTime, stopTimeDefined, stopTime) !=
        CR_OK)
        return fmi3Error;
    m->state = ST_INIT;
    return fmi3OK;
}

fmi3Status fmi3ExitInitializationMode(fmi3Instance instance) {
    GUARD("fmi3ExitInitializationMode", ST_INIT, -1);
    return (fmi3Status)cr_exit_initialization(m);
}

fmi3Status fmi3EnterEventMode(fmi3Instance instance) {
    GUARD("fmi3EnterEventMode", ST_EVENT | ST_CONTINUOUS, ME);
    m->state = ST_EVENT;
    return fmi3OK;
}

fmi3Status fmi3Terminate(fmi3Instance instance) {
    GUARD("fmi3Terminate", ST_STEP_COMPLETE | ST_EVENT | ST_CONTINUOUS, -1);
    m->state = ST_TERMINATED;
    return fmi3OK;
}

fmi3Status fmi3Reset(fmi3Instance instance) {
    GUARD("fmi3Reset", ST_ANY_ALIVE, -1);
    cr_reset(m);
    return fmi3OK;
}

/* --------------------------------------------------------- get and set */

/* The entries before the first that is not a core real, from k on: the core reads or sets a
 * run of them in one call, as FMI 2.0's get and set do. */
static size_t real_run(const fmi3ValueReference vr[], size_t k, size_t nvr) {
    size_t j = k;
    while (j < nvr && vr[j] < VR_INT0) j++;
    return j - k;
}

fmi3Status fmi3GetFloat64(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr, fmi3Float64 values[],
                          size_t nValues) {
    size_t k, run;
    double *z = NULL;
    GUARD("fmi3GetFloat64", ST_READABLE, -1);
    if (count_mismatch(m, "fmi3GetFloat64", nvr, nValues) != fmi3OK) return fmi3Error;
    for (k = 0; k < nvr; k++) {
        fmi3ValueReference r = vr[k];
        if ((run = real_run(vr, k, nvr)) > 0) { /* only what is asked for, and refused if not finite, as fmi2GetReal */
            if (cr_get_reals(m, "fmi3GetFloat64", vr + k, run, values + k) != CR_OK) {
                free(z);
                return fmi3Error;
            }
            k += run - 1;
        }
        else if (r == VR_TIME) values[k] = m->v.time;
        else if (r >= VR_INDICATOR0 && r < VR_INPUT_DER0) {
            if (!z) {
                z = (double *)calloc((size_t)INFO.n_event_indicators, sizeof(double));
                if (!z) return (fmi3Status)cr_fail(m, "fmi3GetFloat64: out of memory");
                if (cr_get_event_indicators(m, "fmi3GetFloat64", z, (size_t)INFO.n_event_indicators) != CR_OK) {
                    free(z);
                    return fmi3Error;
                }
            }
            values[k] = z[r - VR_INDICATOR0];
        } else if (r >= VR_INPUT_DER0 && r < VR_END) values[k] = m->du[r - VR_INPUT_DER0];
        else {
            free(z);
            return unknown_vr(m, "fmi3GetFloat64", r, "Float64");
        }
    }
    free(z);
    return fmi3OK;
}

fmi3Status fmi3GetInt32(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr, fmi3Int32 values[],
                        size_t nValues) {
    size_t k;
    GUARD("fmi3GetInt32", ST_READABLE, -1);
    if (count_mismatch(m, "fmi3GetInt32", nvr, nValues) != fmi3OK) return fmi3Error;
    if (nvr > 0 && cr_prepare_outputs(m) != CR_OK) return fmi3Error;
    for (k = 0; k < nvr; k++) {
        if (vr[k] < VR_INT0 || vr[k] >= VR_BOOL0) return unknown_vr(m, "fmi3GetInt32", vr[k], "Int32");
        values[k] = m->v.i[vr[k] - VR_INT0];
    }
    return fmi3OK;
}

fmi3Status fmi3GetBoolean(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr, fmi3Boolean values[],
                          size_t nValues) {
    size_t k;
    GUARD("fmi3GetBoolean", ST_READABLE, -1);
    if (count_mismatch(m, "fmi3GetBoolean", nvr, nValues) != fmi3OK) return fmi3Error;
    if (nvr > 0 && cr_prepare_outputs(m) != CR_OK) return fmi3Error;
    for (k = 0; k < nvr; k++) {
        if (vr[k] < VR_BOOL0 || vr[k] >= VR_STRING0) return unknown_vr(m, "fmi3GetBoolean", vr[k], "Boolean");
        values[k] = m->v.b[vr[k] - VR_BOOL0] ? fmi3True : fmi3False;
    }
    return fmi3OK;
}

fmi3Status fmi3GetString(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr, fmi3String values[],
                         size_t nValues) {
    size_t k;
    GUARD("fmi3GetString", ST_READABLE, -1);
    if (count_mismatch(m, "fmi3GetString", nvr, nValues) != fmi3OK) return fmi3Error;
    for (k = 0; k < nvr; k++) {
        if (vr[k] < VR_STRING0 || vr[k] >= VR_TIME) return unknown_vr(m, "fmi3GetString", vr[k], "String");
        values[k] = m->v.s[vr[k] - VR_STRING0];
    }
    return fmi3OK;
}

fmi3Status fmi3SetFloat64(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr, const fmi3Float64 values[],
                          size_t nValues) {
    size_t k, run;
    GUARD("fmi3SetFloat64", SETTABLE, -1);
    if (count_mismatch(m, "fmi3SetFloat64", nvr, nValues) != fmi3OK) return fmi3Error;
    for (k = 0; k < nvr; k++) {
        fmi3ValueReference r = vr[k];
        if ((run = real_run(vr, k, nvr)) > 0) { /* as fmi2SetReal: the values before a refused one stay set */
            if (cr_set_reals(m, "fmi3SetFloat64", vr + k, run, values + k) != CR_OK) return fmi3Error;
            k += run - 1;
        } else if (r >= VR_INPUT_DER0 && r < VR_END) {
            /* an input derivative is an input: settable whenever inputs are, used by the next
             * Co-Simulation step (Model Exchange keeps it and integrates the inputs it is given) */
            if (cr_set_input_rate(m, "fmi3SetFloat64", (int)(r - VR_INPUT_DER0), values[k]) != CR_OK) return fmi3Error;
        } else if (r == VR_TIME || (r >= VR_INDICATOR0 && r < VR_INPUT_DER0)) {
            return (fmi3Status)cr_fail(m, "%s: '%s' is computed by the model and cannot be set", INFO.model_name,
                                       r == VR_TIME ? "time" : "event indicator");
        } else return unknown_vr(m, "fmi3SetFloat64", r, "Float64");
    }
    return fmi3OK;
}

fmi3Status fmi3SetInt32(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr, const fmi3Int32 values[],
                        size_t nValues) {
    size_t k;
    GUARD("fmi3SetInt32", SETTABLE, -1);
    if (count_mismatch(m, "fmi3SetInt32", nvr, nValues) != fmi3OK) return fmi3Error;
    for (k = 0; k < nvr; k++) {
        if (vr[k] < VR_INT0 || vr[k] >= VR_BOOL0) return unknown_vr(m, "fmi3SetInt32", vr[k], "Int32");
        if (cr_set_int(m, "fmi3SetInt32", vr[k] - VR_INT0, values[k]) != CR_OK) return fmi3Error;
    }
    return fmi3OK;
}

fmi3Status fmi3SetBoolean(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr, const fmi3Boolean values[],
                          size_t nValues) {
    size_t k;
    GUARD("fmi3SetBoolean", SETTABLE, -1);
    if (count_mismatch(m, "fmi3SetBoolean", nvr, nValues) != fmi3OK) return fmi3Error;
    for (k = 0; k < nvr; k++) {
        if (vr[k] < VR_BOOL0 || vr[k] >= VR_STRING0) return unknown_vr(m, "fmi3SetBoolean", vr[k], "Boolean");
        if (cr_set_bool(m, "fmi3SetBoolean", vr[k] - VR_BOOL0, values[k] ? 1 : 0) != CR_OK) return fmi3Error;
    }
    return fmi3OK;
}

fmi3Status fmi3SetString(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr, const fmi3String values[],
                         size_t nValues) {
    size_t k;
    GUARD("fmi3SetString", ST_INSTANTIATED | ST_INIT, -1);
    if (count_mismatch(m, "fmi3SetString", nvr, nValues) != fmi3OK) return fmi3Error;
    for (k = 0; k < nvr; k++) {
        if (vr[k] < VR_STRING0 || vr[k] >= VR_TIME) return unknown_vr(m, "fmi3SetString", vr[k], "String");
        if (cr_set_string(m, "fmi3SetString", vr[k] - VR_STRING0, values[k]) != CR_OK) return fmi3Error;
    }
    return fmi3OK;
}

/* The model has variables of the four types above only: any other type's call
 * names a value reference that is not of that type. */
#define NO_SUCH_TYPE(NAME, TYPE, CONST)                                                                              \
    fmi3Status fmi3Get##NAME(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr, TYPE values[],        \
                             size_t nValues) {                                                                       \
        GUARD("fmi3Get" #NAME, ST_READABLE, -1);                                                                     \
        (void)values;                                                                                                \
        (void)nValues;                                                                                               \
        return nvr ? unknown_vr(m, "fmi3Get" #NAME, vr[0], #NAME) : fmi3OK;                                          \
    }                                                                                                                \
    fmi3Status fmi3Set##NAME(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr, CONST TYPE values[],  \
                             size_t nValues) {                                                                       \
        GUARD("fmi3Set" #NAME, SETTABLE, -1);                                                                        \
        (void)values;                                                                                                \
        (void)nValues;                                                                                               \
        return nvr ? unknown_vr(m, "fmi3Set" #NAME, vr[0], #NAME) : fmi3OK;                                          \
    }

NO_SUCH_TYPE(Float32, fmi3Float32, const)
NO_SUCH_TYPE(Int8, fmi3Int8, const)
NO_SUCH_TYPE(UInt8, fmi3UInt8, const)
NO_SUCH_TYPE(Int16, fmi3Int16, const)
NO_SUCH_TYPE(UInt16, fmi3UInt16, const)
NO_SUCH_TYPE(UInt32, fmi3UInt32, const)
NO_SUCH_TYPE(Int64, fmi3Int64, const)
NO_SUCH_TYPE(UInt64, fmi3UInt64, const)

fmi3Status fmi3GetBinary(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr, size_t valueSizes[],
                         fmi3Binary values[], size_t nValues) {
    GUARD("fmi3GetBinary", ST_READABLE, -1);
    (void)valueSizes;
    (void)values;
    (void)nValues;
    return nvr ? unknown_vr(m, "fmi3GetBinary", vr[0], "Binary") : fmi3OK;
}

fmi3Status fmi3SetBinary(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr, const size_t valueSizes[],
                         const fmi3Binary values[], size_t nValues) {
    GUARD("fmi3SetBinary", SETTABLE, -1);
    (void)valueSizes;
    (void)values;
    (void)nValues;
    return nvr ? unknown_vr(m, "fmi3SetBinary", vr[0], "Binary") : fmi3OK;
}

fmi3Status fmi3GetClock(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr, fmi3Clock values[]) {
    GUARD("fmi3GetClock", ST_READABLE, -1);
    (void)values;
    return nvr ? unknown_vr(m, "fmi3GetClock", vr[0], "Clock") : fmi3OK;
}

fmi3Status fmi3SetClock(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr, const fmi3Clock values[]) {
    GUARD("fmi3SetClock", SETTABLE, -1);
    (void)values;
    return nvr ? unknown_vr(m, "fmi3SetClock", vr[0], "Clock") : fmi3OK;
}

/* ------------------------------------------------ variable dependencies */

/* The ModelStructure of modelDescription.xml again, generated beside model.c
 * (model_fmi3.c): per unknown, sorted by value reference, the knowns it uses. */
extern const int cosim_fmi3_deps_n, cosim_fmi3_init_deps_n;
extern const unsigned cosim_fmi3_deps_unknown[], cosim_fmi3_deps_known[];
extern const unsigned cosim_fmi3_init_deps_unknown[], cosim_fmi3_init_deps_known[];
extern const int cosim_fmi3_deps_start[], cosim_fmi3_init_deps_start[];

/* Knowns of ``vr`` in the current mode (initialization: the InitialUnknown dependencies). */
static fmi3Status dependencies_of(cosim_instance *m, const char *fn, fmi3ValueReference vr, const unsigned **known,
                                  size_t *n) {
    int init = (m->state & (ST_INSTANTIATED | ST_INIT)) != 0;
    int count = init ? cosim_fmi3_init_deps_n : cosim_fmi3_deps_n, k;
    const unsigned *unknown = init ? cosim_fmi3_init_deps_unknown : cosim_fmi3_deps_unknown;
    const int *start = init ? cosim_fmi3_init_deps_start : cosim_fmi3_deps_start;
    for (k = 0; k < count; k++)
        if (unknown[k] == vr) {
            *known = (init ? cosim_fmi3_init_deps_known : cosim_fmi3_deps_known) + start[k];
            *n = (size_t)(start[k + 1] - start[k]);
            return fmi3OK;
        }
    return (fmi3Status)cr_fail(m, "%s: value reference %u is not an unknown of %s in %s (see ModelStructure)", fn,
                               (unsigned)vr, INFO.model_name, init ? "initialization mode" : "this mode");
}

fmi3Status fmi3GetNumberOfVariableDependencies(fmi3Instance instance, fmi3ValueReference valueReference,
                                               size_t *nDependencies) {
    const unsigned *known;
    GUARD("fmi3GetNumberOfVariableDependencies", ST_ANY_ALIVE, -1);
    return dependencies_of(m, "fmi3GetNumberOfVariableDependencies", valueReference, &known, nDependencies);
}

/* Every variable is a scalar (element index 0); the dependency kind is never claimed finer than
 * fmi3Dependent, as in ModelStructure. */
fmi3Status fmi3GetVariableDependencies(fmi3Instance instance, fmi3ValueReference dependent,
                                       size_t elementIndicesOfDependent[], fmi3ValueReference independents[],
                                       size_t elementIndicesOfIndependents[], fmi3DependencyKind dependencyKinds[],
                                       size_t nDependencies) {
    const unsigned *known;
    size_t n, k;
    GUARD("fmi3GetVariableDependencies", ST_ANY_ALIVE, -1);
    if (dependencies_of(m, "fmi3GetVariableDependencies", dependent, &known, &n) != fmi3OK) return fmi3Error;
    if (nDependencies != n)
        return (fmi3Status)cr_fail(m, "fmi3GetVariableDependencies: value reference %u has %lu dependencies, room "
                                      "for %lu given", (unsigned)dependent, (unsigned long)n,
                                   (unsigned long)nDependencies);
    for (k = 0; k < n; k++) {
        elementIndicesOfDependent[k] = 0;
        independents[k] = known[k];
        elementIndicesOfIndependents[k] = 0;
        dependencyKinds[k] = fmi3Dependent;
    }
    return fmi3OK;
}

/* ------------------------------------------------------------- FMU state */

fmi3Status fmi3GetFMUState(fmi3Instance instance, fmi3FMUState *FMUState) {
    GUARD("fmi3GetFMUState", ST_ANY_ALIVE, -1);
    return (fmi3Status)cr_get_state(m, "fmi3GetFMUState", FMUState);
}

fmi3Status fmi3SetFMUState(fmi3Instance instance, fmi3FMUState FMUState) {
    GUARD("fmi3SetFMUState", ST_ANY_ALIVE, -1);
    return (fmi3Status)cr_set_state(m, "fmi3SetFMUState", FMUState);
}

fmi3Status fmi3FreeFMUState(fmi3Instance instance, fmi3FMUState *FMUState) {
    GUARD("fmi3FreeFMUState", ST_ANY_ALIVE, -1);
    return (fmi3Status)cr_free_state(m, "fmi3FreeFMUState", FMUState);
}

fmi3Status fmi3SerializedFMUStateSize(fmi3Instance instance, fmi3FMUState FMUState, size_t *size) {
    GUARD("fmi3SerializedFMUStateSize", ST_ANY_ALIVE, -1);
    return (fmi3Status)cr_serialized_size(m, "fmi3SerializedFMUStateSize", FMUState, size);
}

fmi3Status fmi3SerializeFMUState(fmi3Instance instance, fmi3FMUState FMUState, fmi3Byte serializedState[],
                                 size_t size) {
    GUARD("fmi3SerializeFMUState", ST_ANY_ALIVE, -1);
    return (fmi3Status)cr_serialize(m, "fmi3SerializeFMUState", FMUState, (char *)serializedState, size);
}

fmi3Status fmi3DeserializeFMUState(fmi3Instance instance, const fmi3Byte serializedState[], size_t size,
                                   fmi3FMUState *FMUState) {
    GUARD("fmi3DeserializeFMUState", ST_ANY_ALIVE, -1);
    return (fmi3Status)cr_deserialize(m, "fmi3DeserializeFMUState", (const char *)serializedState, size, FMUState);
}

/* -------------------------------------------------- partial derivatives */

/* Knowns and unknowns are reals (states, inputs, derivatives, outputs), whose
 * FMI 3.0 value references are the core's. */
fmi3Status fmi3GetDirectionalDerivative(fmi3Instance instance, const fmi3ValueReference unknowns[], size_t nUnknowns,
                                        const fmi3ValueReference knowns[], size_t nKnowns, const fmi3Float64 seed[],
                                        size_t nSeed, fmi3Float64 sensitivity[], size_t nSensitivity) {
    GUARD("fmi3GetDirectionalDerivative", ST_READABLE, -1);
    if (nSeed != nKnowns || nSensitivity != nUnknowns)
        return (fmi3Status)cr_fail(m, "fmi3GetDirectionalDerivative: %lu seeds for %lu knowns and %lu sensitivities "
                                      "for %lu unknowns; they must be equal", (unsigned long)nSeed,
                                   (unsigned long)nKnowns, (unsigned long)nSensitivity, (unsigned long)nUnknowns);
    return (fmi3Status)cr_directional(m, "fmi3GetDirectionalDerivative", unknowns, nUnknowns, knowns, nKnowns, seed,
                                      sensitivity);
}

fmi3Status fmi3GetAdjointDerivative(fmi3Instance instance, const fmi3ValueReference unknowns[], size_t nUnknowns,
                                    const fmi3ValueReference knowns[], size_t nKnowns, const fmi3Float64 seed[],
                                    size_t nSeed, fmi3Float64 sensitivity[], size_t nSensitivity) {
    GUARD("fmi3GetAdjointDerivative", ST_READABLE, -1);
    if (nSeed != nUnknowns || nSensitivity != nKnowns)
        return (fmi3Status)cr_fail(m, "fmi3GetAdjointDerivative: %lu seeds for %lu unknowns and %lu sensitivities for "
                                      "%lu knowns; they must be equal", (unsigned long)nSeed, (unsigned long)nUnknowns,
                                   (unsigned long)nSensitivity, (unsigned long)nKnowns);
    return (fmi3Status)cr_adjoint(m, "fmi3GetAdjointDerivative", unknowns, nUnknowns, knowns, nKnowns, seed,
                                  sensitivity);
}

/* ------------------------------------------------ configuration, clocks */

fmi3Status fmi3EnterConfigurationMode(fmi3Instance instance) {
    GUARD("fmi3EnterConfigurationMode", ST_ANY_ALIVE, -1);
    return (fmi3Status)cr_fail(m, "fmi3EnterConfigurationMode: %s has no structural parameters", INFO.model_name);
}

fmi3Status fmi3ExitConfigurationMode(fmi3Instance instance) {
    GUARD("fmi3ExitConfigurationMode", ST_ANY_ALIVE, -1);
    return (fmi3Status)cr_fail(m, "fmi3ExitConfigurationMode: %s has no structural parameters", INFO.model_name);
}

#define NO_CLOCKS(NAME, ...)                                                                                         \
    fmi3Status fmi3##NAME(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr, __VA_ARGS__) {          \
        GUARD("fmi3" #NAME, ST_ANY_ALIVE, -1);                                                                       \
        return nvr ? unknown_vr(m, "fmi3" #NAME, vr[0], "Clock") : fmi3OK;                                           \
    }

NO_CLOCKS(GetIntervalDecimal, fmi3Float64 intervals[], fmi3IntervalQualifier qualifiers[])
NO_CLOCKS(GetIntervalFraction, fmi3UInt64 counters[], fmi3UInt64 resolutions[], fmi3IntervalQualifier qualifiers[])
NO_CLOCKS(GetShiftDecimal, fmi3Float64 shifts[])
NO_CLOCKS(GetShiftFraction, fmi3UInt64 counters[], fmi3UInt64 resolutions[])
NO_CLOCKS(SetIntervalDecimal, const fmi3Float64 intervals[])
NO_CLOCKS(SetIntervalFraction, const fmi3UInt64 counters[], const fmi3UInt64 resolutions[])
NO_CLOCKS(SetShiftDecimal, const fmi3Float64 shifts[])
NO_CLOCKS(SetShiftFraction, const fmi3UInt64 counters[], const fmi3UInt64 resolutions[])

fmi3Status fmi3EvaluateDiscreteStates(fmi3Instance instance) {
    GUARD("fmi3EvaluateDiscreteStates", ST_ANY_ALIVE, -1);
    return (fmi3Status)cr_fail(m, "fmi3EvaluateDiscreteStates: not provided (providesEvaluateDiscreteStates is false)");
}

fmi3Status fmi3ActivateModelPartition(fmi3Instance instance, fmi3ValueReference clockReference,
                                      fmi3Float64 activationTime) {
    GUARD("fmi3ActivateModelPartition", ST_ANY_ALIVE, -1);
    (void)clockReference;
    (void)activationTime;
    return (fmi3Status)cr_fail(m, "fmi3ActivateModelPartition: this FMU provides no Scheduled Execution");
}

/* ------------------------------------------------------ Model Exchange */

/* The models have no discrete states an event could change: an event changes
 * nothing but the branch the switches take, which the equations evaluate from
 * the states directly. */
fmi3Status fmi3UpdateDiscreteStates(fmi3Instance instance, fmi3Boolean *discreteStatesNeedUpdate,
                                    fmi3Boolean *terminateSimulation, fmi3Boolean *nominalsOfContinuousStatesChanged,
                                    fmi3Boolean *valuesOfContinuousStatesChanged, fmi3Boolean *nextEventTimeDefined,
                                    fmi3Float64 *nextEventTime) {
    GUARD("fmi3UpdateDiscreteStates", ST_EVENT, ME);
    *discreteStatesNeedUpdate = fmi3False;
    *terminateSimulation = fmi3False;
    *nominalsOfContinuousStatesChanged = fmi3False;
    *valuesOfContinuousStatesChanged = fmi3False;
    *nextEventTimeDefined = fmi3False;
    *nextEventTime = 0.0;
    cr_invalidate(m);
    return fmi3OK;
}

fmi3Status fmi3EnterContinuousTimeMode(fmi3Instance instance) {
    GUARD("fmi3EnterContinuousTimeMode", ST_EVENT, ME);
    m->state = ST_CONTINUOUS;
    return fmi3OK;
}

fmi3Status fmi3CompletedIntegratorStep(fmi3Instance instance, fmi3Boolean noSetFMUStatePriorToCurrentPoint,
                                       fmi3Boolean *enterEventMode, fmi3Boolean *terminateSimulation) {
    GUARD("fmi3CompletedIntegratorStep", ST_CONTINUOUS, ME);
    (void)noSetFMUStatePriorToCurrentPoint;
    *enterEventMode = fmi3False;
    *terminateSimulation = fmi3False;
    return (fmi3Status)cr_completed_integrator_step(m);
}

fmi3Status fmi3SetTime(fmi3Instance instance, fmi3Float64 time) {
    GUARD("fmi3SetTime", ST_EVENT | ST_CONTINUOUS, ME);
    return (fmi3Status)cr_set_time(m, "fmi3SetTime", time);
}

fmi3Status fmi3SetContinuousStates(fmi3Instance instance, const fmi3Float64 continuousStates[],
                                   size_t nContinuousStates) {
    GUARD("fmi3SetContinuousStates", ST_CONTINUOUS, ME);
    return (fmi3Status)cr_set_states(m, "fmi3SetContinuousStates", continuousStates, nContinuousStates);
}

fmi3Status fmi3GetContinuousStateDerivatives(fmi3Instance instance, fmi3Float64 derivatives[],
                                             size_t nContinuousStates) {
    GUARD("fmi3GetContinuousStateDerivatives", ST_READABLE, ME);
    return (fmi3Status)cr_get_derivatives(m, "fmi3GetContinuousStateDerivatives", derivatives, nContinuousStates);
}

fmi3Status fmi3GetEventIndicators(fmi3Instance instance, fmi3Float64 eventIndicators[], size_t nEventIndicators) {
    GUARD("fmi3GetEventIndicators", ST_READABLE, ME);
    return (fmi3Status)cr_get_event_indicators(m, "fmi3GetEventIndicators", eventIndicators, nEventIndicators);
}

fmi3Status fmi3GetContinuousStates(fmi3Instance instance, fmi3Float64 continuousStates[], size_t nContinuousStates) {
    GUARD("fmi3GetContinuousStates", ST_READABLE, ME);
    return (fmi3Status)cr_get_states(m, "fmi3GetContinuousStates", continuousStates, nContinuousStates);
}

fmi3Status fmi3GetNominalsOfContinuousStates(fmi3Instance instance, fmi3Float64 nominals[], size_t nContinuousStates) {
    GUARD("fmi3GetNominalsOfContinuousStates", ST_ANY_ALIVE, ME);
    return (fmi3Status)cr_get_nominals(m, "fmi3GetNominalsOfContinuousStates", nominals, nContinuousStates);
}

fmi3Status fmi3GetNumberOfEventIndicators(fmi3Instance instance, size_t *nEventIndicators) {
    GUARD("fmi3GetNumberOfEventIndicators", ST_ANY_ALIVE, -1);
    *nEventIndicators = (size_t)INFO.n_event_indicators;
    return fmi3OK;
}

fmi3Status fmi3GetNumberOfContinuousStates(fmi3Instance instance, size_t *nContinuousStates) {
    GUARD("fmi3GetNumberOfContinuousStates", ST_ANY_ALIVE, -1);
    *nContinuousStates = (size_t)INFO.n_states;
    return fmi3OK;
}

/* --------------------------------------------------------- Co-Simulation */

fmi3Status fmi3EnterStepMode(fmi3Instance instance) {
    GUARD("fmi3EnterStepMode", ST_ANY_ALIVE, CS);
    return (fmi3Status)cr_fail(m, "fmi3EnterStepMode: %s has no event mode in Co-Simulation (hasEventMode is "
                                  "false): it is in step mode from fmi3ExitInitializationMode on", INFO.model_name);
}

fmi3Status fmi3GetOutputDerivatives(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                                    const fmi3Int32 orders[], fmi3Float64 values[], size_t nValues) {
    GUARD("fmi3GetOutputDerivatives", ST_STEP_COMPLETE | ST_TERMINATED | ST_ERROR, CS);
    if (count_mismatch(m, "fmi3GetOutputDerivatives", nvr, nValues) != fmi3OK) return fmi3Error;
    return (fmi3Status)cr_output_derivatives(m, "fmi3GetOutputDerivatives", vr, nvr, orders, values);
}

fmi3Status fmi3DoStep(fmi3Instance instance, fmi3Float64 currentCommunicationPoint, fmi3Float64 communicationStepSize,
                      fmi3Boolean noSetFMUStatePriorToCurrentPoint, fmi3Boolean *eventHandlingNeeded,
                      fmi3Boolean *terminateSimulation, fmi3Boolean *earlyReturn, fmi3Float64 *lastSuccessfulTime) {
    fmi3Status status;
    GUARD("fmi3DoStep", ST_STEP_COMPLETE, CS);
    (void)noSetFMUStatePriorToCurrentPoint;
    status = (fmi3Status)cr_do_step(m, "fmi3DoStep", currentCommunicationPoint, communicationStepSize);
    if (eventHandlingNeeded) *eventHandlingNeeded = fmi3False;
    if (terminateSimulation) *terminateSimulation = fmi3False;
    if (earlyReturn) *earlyReturn = fmi3False;
    if (lastSuccessfulTime) *lastSuccessfulTime = m->v.time;
    return status;
}
