/* rodlift: hand-written FMI 3.0 wrapper (Model Exchange and Co-Simulation in one
 * binary) over the version-neutral core (rodlift_core.h) and the CasADi-generated
 * model code, the same as the FMI 2.0 wrapper rodlift_fmi2.c uses.
 *
 * Build: this file, plus the generated <tag>_model.c; include paths: this
 * directory and the FMI 3.0 headers (taken from the installed fmpy, fmpy/c-code).
 *
 * Variables: the generated rodlift_config.h lists them in RL_VARS, indexed by
 * value reference: 0 is the independent variable `time`, then scalars and
 * arrays (an array is a run of consecutive entries of the Real storage, e.g.
 * the 36-number state x). Get/set functions take and return the elements of
 * each variable in order; nValues must be their total.
 *
 * Conventions (as in FMI 2.0, see rodlift_fmi2.c): all state per instance;
 * every FMI 3.0 function exported, unsupported ones (clocks, intervals,
 * configuration mode, output derivatives, scheduled execution, per-element
 * dependencies) log and return fmi3Error; refused calls log (category
 * logStatusError), return fmi3Error and change nothing; a failed model
 * evaluation returns fmi3Discard in Model Exchange and fmi3Error in
 * Co-Simulation; fmi3GetDirectionalDerivative and fmi3GetAdjointDerivative are
 * exact (generated forward and reverse mode). Memory comes from calloc/free
 * (FMI 3.0 has no memory callbacks).
 */
#include <stdlib.h>

#include "fmi3Functions.h"

typedef struct {
    fmi3LogMessageCallback logger;
    fmi3InstanceEnvironment env;
} RLHost;

#include "rodlift_core.h"

static void rl_host_log(RLInstance *c, int status, const char *category, const char *message) {
    if (c->host.logger == NULL) return;
    c->host.logger(c->host.env, (fmi3Status)status, category, message);
}

static void *rl_host_calloc(RLInstance *c, size_t n, size_t size) {
    (void)c;
    return calloc(n, size);
}

static void rl_host_free(RLInstance *c, void *p) {
    (void)c;
    free(p);
}

#define RL_FMI3(c, inst)                 \
    RLInstance *c = rl_instance(inst);   \
    if (c == NULL) return fmi3Error

/* The variable of value reference vr, if it has one of the `types` (bit mask of
 * 1 << RL_TYPE_*); logs and returns NULL otherwise. */
static const RLVariable *rl_var(RLInstance *c, const char *function, fmi3ValueReference vr,
                                int types) {
    if (vr >= RL_N_VARS) {
        rl_error(c, "%s: unknown value reference %u", function, (unsigned)vr);
        return NULL;
    }
    if (!((1 << RL_VARS[vr].type) & types)) {
        rl_error(c, "%s: %s (value reference %u) is not of this type", function, RL_VARS[vr].name,
                 (unsigned)vr);
        return NULL;
    }
    return &RL_VARS[vr];
}

#define RL_T_REAL ((1 << RL_TYPE_FLOAT64) | (1 << RL_TYPE_TIME))
#define RL_T_FLOAT64 (1 << RL_TYPE_FLOAT64)
#define RL_T_BOOL (1 << RL_TYPE_BOOLEAN)

/* Checks the value references and that nValues is their number of elements. */
static int rl_vars_ok(RLInstance *c, const char *function, const fmi3ValueReference vr[],
                      size_t nvr, int types, size_t n_values, int *need) {
    size_t i, total = 0;
    int k;
    for (i = 0; i < nvr; ++i) {
        const RLVariable *v = rl_var(c, function, vr[i], types);
        if (v == NULL) return 0;
        total += (size_t)v->count;
        if (need != NULL && v->type == RL_TYPE_FLOAT64)
            for (k = 0; k < v->count; ++k) *need |= rl_is_computed(RL_REALS[v->first + k].causality);
    }
    if (total != n_values) {
        rl_error(c, "%s: nValues = %u, but the %u value references have %u elements", function,
                 (unsigned)n_values, (unsigned)nvr, (unsigned)total);
        return 0;
    }
    return 1;
}

/* ---------------------------------------------------------------- common API */

FMI3_Export const char *fmi3GetVersion(void) { return fmi3Version; }

FMI3_Export fmi3Status fmi3SetDebugLogging(fmi3Instance instance, fmi3Boolean loggingOn,
                                           size_t nCategories, const fmi3String categories[]) {
    RL_FMI3(c, instance);
    return (fmi3Status)rl_set_debug_logging(c, "fmi3SetDebugLogging", loggingOn, nCategories,
                                            categories);
}

static fmi3Instance rl_instantiate(const char *function, fmi3String instanceName,
                                   fmi3String instantiationToken, fmi3Boolean loggingOn,
                                   fmi3InstanceEnvironment env, fmi3LogMessageCallback logMessage,
                                   int cs) {
    RLInstance tmp;
    memset(&tmp, 0, sizeof tmp);
    tmp.host.logger = logMessage;
    tmp.host.env = env;
    tmp.name = (char *)(instanceName ? instanceName : "rodlift");
    tmp.log_on[RL_CAT_ERROR] = tmp.log_on[RL_CAT_WARNING] = 1;
    if (instanceName == NULL || instanceName[0] == '\0') {
        rl_error(&tmp, "%s: instanceName must be a non-empty string", function);
        return NULL;
    }
    if (instantiationToken == NULL || strcmp(instantiationToken, RL_GUID) != 0) {
        rl_error(&tmp, "%s: instantiationToken '%s' does not match this FMU's '%s'", function,
                 instantiationToken ? instantiationToken : "(null)", RL_GUID);
        return NULL;
    }
    return (fmi3Instance)rl_new_instance(&tmp, function, instanceName, cs, loggingOn);
}

FMI3_Export fmi3Instance fmi3InstantiateModelExchange(fmi3String instanceName,
                                                      fmi3String instantiationToken,
                                                      fmi3String resourcePath, fmi3Boolean visible,
                                                      fmi3Boolean loggingOn,
                                                      fmi3InstanceEnvironment instanceEnvironment,
                                                      fmi3LogMessageCallback logMessage) {
    (void)resourcePath;
    (void)visible;
    return rl_instantiate("fmi3InstantiateModelExchange", instanceName, instantiationToken,
                          loggingOn, instanceEnvironment, logMessage, 0);
}

FMI3_Export fmi3Instance fmi3InstantiateCoSimulation(
    fmi3String instanceName, fmi3String instantiationToken, fmi3String resourcePath,
    fmi3Boolean visible, fmi3Boolean loggingOn, fmi3Boolean eventModeUsed,
    fmi3Boolean earlyReturnAllowed, const fmi3ValueReference requiredIntermediateVariables[],
    size_t nRequiredIntermediateVariables, fmi3InstanceEnvironment instanceEnvironment,
    fmi3LogMessageCallback logMessage, fmi3IntermediateUpdateCallback intermediateUpdate) {
    RLInstance *c;
    (void)resourcePath;
    (void)visible;
    (void)earlyReturnAllowed; /* never used: doStep does not return early */
    (void)requiredIntermediateVariables;
    (void)nRequiredIntermediateVariables;
    (void)intermediateUpdate; /* never called: no intermediate update mode */
    c = (RLInstance *)rl_instantiate("fmi3InstantiateCoSimulation", instanceName,
                                     instantiationToken, loggingOn, instanceEnvironment,
                                     logMessage, 1);
    if (c != NULL) c->event_mode_used = eventModeUsed ? 1 : 0;
    return (fmi3Instance)c;
}

FMI3_Export fmi3Instance fmi3InstantiateScheduledExecution(
    fmi3String instanceName, fmi3String instantiationToken, fmi3String resourcePath,
    fmi3Boolean visible, fmi3Boolean loggingOn, fmi3InstanceEnvironment instanceEnvironment,
    fmi3LogMessageCallback logMessage, fmi3ClockUpdateCallback clockUpdate,
    fmi3LockPreemptionCallback lockPreemption, fmi3UnlockPreemptionCallback unlockPreemption) {
    (void)instantiationToken;
    (void)resourcePath;
    (void)visible;
    (void)loggingOn;
    (void)clockUpdate;
    (void)lockPreemption;
    (void)unlockPreemption;
    if (logMessage != NULL)
        logMessage(instanceEnvironment, fmi3Error, "logStatusError",
                   "fmi3InstantiateScheduledExecution: this FMU supports Model Exchange and "
                   "Co-Simulation only");
    (void)instanceName;
    return NULL;
}

FMI3_Export void fmi3FreeInstance(fmi3Instance instance) {
    RLInstance *c = rl_instance(instance);
    if (c != NULL) rl_free_instance(c, "fmi3FreeInstance");
}

FMI3_Export fmi3Status fmi3EnterInitializationMode(fmi3Instance instance,
                                                   fmi3Boolean toleranceDefined,
                                                   fmi3Float64 tolerance, fmi3Float64 startTime,
                                                   fmi3Boolean stopTimeDefined,
                                                   fmi3Float64 stopTime) {
    RL_FMI3(c, instance);
    (void)toleranceDefined;
    (void)tolerance;
    if (!rl_allowed(c, "fmi3EnterInitializationMode", RL_MODE_INSTANTIATED)) return fmi3Error;
    if (rl_setup_experiment(c, "fmi3EnterInitializationMode", startTime, stopTimeDefined,
                            stopTime) != RL_OK)
        return fmi3Error;
    c->d.mode = RL_MODE_INIT;
    return fmi3OK;
}

FMI3_Export fmi3Status fmi3ExitInitializationMode(fmi3Instance instance) {
    RL_FMI3(c, instance);
    return (fmi3Status)rl_exit_initialization(
        c, "fmi3ExitInitializationMode",
        (c->cs && !c->event_mode_used) ? RL_MODE_STEP : RL_MODE_EVENT);
}

FMI3_Export fmi3Status fmi3EnterEventMode(fmi3Instance instance) {
    RL_FMI3(c, instance);
    if (c->cs && !c->event_mode_used) {
        rl_error(c, "fmi3EnterEventMode: this Co-Simulation instance was instantiated with "
                    "eventModeUsed = false");
        return fmi3Error;
    }
    if (!rl_allowed(c, "fmi3EnterEventMode",
                    c->cs ? RL_MODE_STEP : (RL_MODE_EVENT | RL_MODE_CONT)))
        return fmi3Error;
    c->d.mode = RL_MODE_EVENT;
    return fmi3OK;
}

FMI3_Export fmi3Status fmi3Terminate(fmi3Instance instance) {
    RL_FMI3(c, instance);
    if (!rl_allowed(c, "fmi3Terminate", RL_MODE_RUNNING)) return fmi3Error;
    c->d.mode = RL_MODE_TERMINATED;
    rl_trace(c, "fmi3Terminate at t = %g", c->d.time);
    return fmi3OK;
}

FMI3_Export fmi3Status fmi3Reset(fmi3Instance instance) {
    RL_FMI3(c, instance);
    rl_reset_data(c);
    rl_trace(c, "fmi3Reset");
    return fmi3OK;
}

/* ------------------------------------------------------------- get and set */

FMI3_Export fmi3Status fmi3GetFloat64(fmi3Instance instance, const fmi3ValueReference vr[],
                                      size_t nvr, fmi3Float64 values[], size_t nValues) {
    static const char *fn = "fmi3GetFloat64";
    int status, need = 0, j;
    size_t i, k = 0;
    RL_FMI3(c, instance);
    if (nvr == 0) return fmi3OK;
    if (!rl_allowed(c, fn, RL_GET_MODES)) return fmi3Error;
    if (vr == NULL || values == NULL) {
        rl_error(c, "%s: NULL valueReferences or values array", fn);
        return fmi3Error;
    }
    if (!rl_vars_ok(c, fn, vr, nvr, RL_T_REAL, nValues, &need)) return fmi3Error;
    status = rl_prepare_read(c, need);
    for (i = 0; i < nvr; ++i) {
        const RLVariable *v = &RL_VARS[vr[i]];
        if (v->type == RL_TYPE_TIME) {
            values[k++] = c->d.time;
            continue;
        }
        for (j = 0; j < v->count; ++j) values[k++] = rl_read_real(c, (size_t)(v->first + j), status);
    }
    return (fmi3Status)status;
}

FMI3_Export fmi3Status fmi3SetFloat64(fmi3Instance instance, const fmi3ValueReference vr[],
                                      size_t nvr, const fmi3Float64 values[], size_t nValues) {
    static const char *fn = "fmi3SetFloat64";
    size_t i, k;
    int j;
    RL_FMI3(c, instance);
    if (nvr == 0) return fmi3OK;
    if (!rl_allowed(c, fn, RL_SET_MODES)) return fmi3Error;
    if (vr == NULL || values == NULL) {
        rl_error(c, "%s: NULL valueReferences or values array", fn);
        return fmi3Error;
    }
    if (!rl_vars_ok(c, fn, vr, nvr, RL_T_REAL, nValues, NULL)) return fmi3Error;
    /* validate everything first: a refused call changes nothing */
    for (i = 0, k = 0; i < nvr; ++i) {
        const RLVariable *v = &RL_VARS[vr[i]];
        if (v->type == RL_TYPE_TIME) {
            rl_error(c, "%s: time is the independent variable and cannot be set", fn);
            return fmi3Error;
        }
        for (j = 0; j < v->count; ++j, ++k)
            if (!rl_real_settable(c, (size_t)(v->first + j), values[k])) return fmi3Error;
    }
    for (i = 0, k = 0; i < nvr; ++i) {
        const RLVariable *v = &RL_VARS[vr[i]];
        for (j = 0; j < v->count; ++j, ++k) rl_store_real(c, (size_t)(v->first + j), values[k]);
    }
    return fmi3OK;
}

FMI3_Export fmi3Status fmi3GetBoolean(fmi3Instance instance, const fmi3ValueReference vr[],
                                      size_t nvr, fmi3Boolean values[], size_t nValues) {
    static const char *fn = "fmi3GetBoolean";
    size_t i, k = 0;
    int j;
    RL_FMI3(c, instance);
    if (nvr == 0) return fmi3OK;
    if (!rl_allowed(c, fn, RL_GET_MODES)) return fmi3Error;
    if (vr == NULL || values == NULL) {
        rl_error(c, "%s: NULL valueReferences or values array", fn);
        return fmi3Error;
    }
    if (!rl_vars_ok(c, fn, vr, nvr, RL_T_BOOL, nValues, NULL)) return fmi3Error;
    for (i = 0; i < nvr; ++i) {
        const RLVariable *v = &RL_VARS[vr[i]];
        for (j = 0; j < v->count; ++j) values[k++] = c->d.b[v->first + j] ? fmi3True : fmi3False;
    }
    return fmi3OK;
}

FMI3_Export fmi3Status fmi3SetBoolean(fmi3Instance instance, const fmi3ValueReference vr[],
                                      size_t nvr, const fmi3Boolean values[], size_t nValues) {
    static const char *fn = "fmi3SetBoolean";
    size_t i, k;
    int j;
    RL_FMI3(c, instance);
    if (nvr == 0) return fmi3OK;
    if (!rl_allowed(c, fn, RL_SET_MODES)) return fmi3Error;
    if (vr == NULL || values == NULL) {
        rl_error(c, "%s: NULL valueReferences or values array", fn);
        return fmi3Error;
    }
    if (!rl_vars_ok(c, fn, vr, nvr, RL_T_BOOL, nValues, NULL)) return fmi3Error;
    for (i = 0; i < nvr; ++i) {
        const RLVariable *v = &RL_VARS[vr[i]];
        for (j = 0; j < v->count; ++j)
            if (!rl_bool_settable(c, (size_t)(v->first + j))) return fmi3Error;
    }
    for (i = 0, k = 0; i < nvr; ++i) {
        const RLVariable *v = &RL_VARS[vr[i]];
        for (j = 0; j < v->count; ++j, ++k) rl_store_bool(c, (size_t)(v->first + j), values[k]);
    }
    return fmi3OK;
}

static fmi3Status rl_no_variables(fmi3Instance instance, const char *function, const char *type,
                                  const fmi3ValueReference vr[], size_t nvr) {
    RL_FMI3(c, instance);
    if (nvr == 0) return fmi3OK;
    rl_error(c, "%s: this FMU has no %s variables (value reference %u)", function, type,
             vr ? (unsigned)vr[0] : 0u);
    return fmi3Error;
}

#define RL_NO_TYPE(NAME, CTYPE, TYPE)                                                           \
    FMI3_Export fmi3Status fmi3Get##NAME(fmi3Instance instance, const fmi3ValueReference vr[], \
                                         size_t nvr, CTYPE values[], size_t nValues) {         \
        (void)values;                                                                           \
        (void)nValues;                                                                          \
        return rl_no_variables(instance, "fmi3Get" #NAME, TYPE, vr, nvr);                       \
    }                                                                                           \
    FMI3_Export fmi3Status fmi3Set##NAME(fmi3Instance instance, const fmi3ValueReference vr[], \
                                         size_t nvr, const CTYPE values[], size_t nValues) {   \
        (void)values;                                                                           \
        (void)nValues;                                                                          \
        return rl_no_variables(instance, "fmi3Set" #NAME, TYPE, vr, nvr);                       \
    }

RL_NO_TYPE(Float32, fmi3Float32, "Float32")
RL_NO_TYPE(Int8, fmi3Int8, "Int8")
RL_NO_TYPE(UInt8, fmi3UInt8, "UInt8")
RL_NO_TYPE(Int16, fmi3Int16, "Int16")
RL_NO_TYPE(UInt16, fmi3UInt16, "UInt16")
RL_NO_TYPE(Int32, fmi3Int32, "Int32")
RL_NO_TYPE(UInt32, fmi3UInt32, "UInt32")
RL_NO_TYPE(Int64, fmi3Int64, "Int64")
RL_NO_TYPE(UInt64, fmi3UInt64, "UInt64")
RL_NO_TYPE(String, fmi3String, "String")

FMI3_Export fmi3Status fmi3GetBinary(fmi3Instance instance, const fmi3ValueReference vr[],
                                     size_t nvr, size_t valueSizes[], fmi3Binary values[],
                                     size_t nValues) {
    (void)valueSizes;
    (void)values;
    (void)nValues;
    return rl_no_variables(instance, "fmi3GetBinary", "Binary", vr, nvr);
}

FMI3_Export fmi3Status fmi3SetBinary(fmi3Instance instance, const fmi3ValueReference vr[],
                                     size_t nvr, const size_t valueSizes[],
                                     const fmi3Binary values[], size_t nValues) {
    (void)valueSizes;
    (void)values;
    (void)nValues;
    return rl_no_variables(instance, "fmi3SetBinary", "Binary", vr, nvr);
}

FMI3_Export fmi3Status fmi3GetClock(fmi3Instance instance, const fmi3ValueReference vr[],
                                    size_t nvr, fmi3Clock values[]) {
    (void)values;
    return rl_no_variables(instance, "fmi3GetClock", "Clock", vr, nvr);
}

FMI3_Export fmi3Status fmi3SetClock(fmi3Instance instance, const fmi3ValueReference vr[],
                                    size_t nvr, const fmi3Clock values[]) {
    (void)values;
    return rl_no_variables(instance, "fmi3SetClock", "Clock", vr, nvr);
}

/* ------------------------------------------------------ variable dependencies */

FMI3_Export fmi3Status fmi3GetNumberOfVariableDependencies(fmi3Instance instance,
                                                           fmi3ValueReference valueReference,
                                                           size_t *nDependencies) {
    (void)valueReference;
    (void)nDependencies;
    return (fmi3Status)rl_unsupported(
        instance, "fmi3GetNumberOfVariableDependencies (providesPerElementDependencies=false; "
                  "see ModelStructure)");
}

FMI3_Export fmi3Status fmi3GetVariableDependencies(fmi3Instance instance,
                                                   fmi3ValueReference dependent,
                                                   size_t elementIndicesOfDependent[],
                                                   fmi3ValueReference independents[],
                                                   size_t elementIndicesOfIndependents[],
                                                   fmi3DependencyKind dependencyKinds[],
                                                   size_t nDependencies) {
    (void)dependent;
    (void)elementIndicesOfDependent;
    (void)independents;
    (void)elementIndicesOfIndependents;
    (void)dependencyKinds;
    (void)nDependencies;
    return (fmi3Status)rl_unsupported(
        instance, "fmi3GetVariableDependencies (providesPerElementDependencies=false; see "
                  "ModelStructure)");
}

/* --------------------------------------------------------------- FMU state */

FMI3_Export fmi3Status fmi3GetFMUState(fmi3Instance instance, fmi3FMUState *FMUState) {
    RL_FMI3(c, instance);
    return (fmi3Status)rl_state_get(c, "fmi3GetFMUState", (void **)FMUState);
}

FMI3_Export fmi3Status fmi3SetFMUState(fmi3Instance instance, fmi3FMUState FMUState) {
    RL_FMI3(c, instance);
    return (fmi3Status)rl_state_set(c, "fmi3SetFMUState", FMUState);
}

FMI3_Export fmi3Status fmi3FreeFMUState(fmi3Instance instance, fmi3FMUState *FMUState) {
    RL_FMI3(c, instance);
    return (fmi3Status)rl_state_free(c, "fmi3FreeFMUState", (void **)FMUState);
}

FMI3_Export fmi3Status fmi3SerializedFMUStateSize(fmi3Instance instance, fmi3FMUState FMUState,
                                                  size_t *size) {
    RL_FMI3(c, instance);
    return (fmi3Status)rl_state_size(c, "fmi3SerializedFMUStateSize", FMUState, size);
}

FMI3_Export fmi3Status fmi3SerializeFMUState(fmi3Instance instance, fmi3FMUState FMUState,
                                             fmi3Byte serializedState[], size_t size) {
    RL_FMI3(c, instance);
    return (fmi3Status)rl_state_serialize(c, "fmi3SerializeFMUState", FMUState, serializedState,
                                          size);
}

FMI3_Export fmi3Status fmi3DeserializeFMUState(fmi3Instance instance,
                                               const fmi3Byte serializedState[], size_t size,
                                               fmi3FMUState *FMUState) {
    RL_FMI3(c, instance);
    return (fmi3Status)rl_state_deserialize(c, "fmi3DeserializeFMUState", serializedState, size,
                                            (void **)FMUState);
}

/* ------------------------------------------- directional and adjoint derivatives */

/* Checks unknowns (outputs, derivatives) and knowns (inputs, parameters, states),
 * and that nUnknownElements / nKnownElements match. */
static int rl_derivative_args(RLInstance *c, const char *function, const fmi3ValueReference unk[],
                              size_t n_unk, const fmi3ValueReference kn[], size_t n_kn,
                              size_t n_unk_elements, size_t n_kn_elements, const double *seed,
                              size_t n_seed, const double *sens) {
    size_t i, total;
    int j;
    if ((n_unk > 0 && unk == NULL) || (n_kn > 0 && kn == NULL) || (n_seed > 0 && seed == NULL) ||
        sens == NULL) {
        rl_error(c, "%s: NULL array", function);
        return 0;
    }
    for (i = 0, total = 0; i < n_unk; ++i) {
        const RLVariable *v = rl_var(c, function, unk[i], RL_T_FLOAT64);
        if (v == NULL) return 0;
        for (j = 0; j < v->count; ++j)
            if (!rl_unknown_ok(c, function, (size_t)(v->first + j))) return 0;
        total += (size_t)v->count;
    }
    if (total != n_unk_elements) {
        rl_error(c, "%s: the unknowns have %u elements, but the sizes say %u", function,
                 (unsigned)total, (unsigned)n_unk_elements);
        return 0;
    }
    for (i = 0, total = 0; i < n_kn; ++i) {
        const RLVariable *v = rl_var(c, function, kn[i], RL_T_FLOAT64);
        if (v == NULL) return 0;
        for (j = 0; j < v->count; ++j)
            if (!rl_known_ok(c, function, (size_t)(v->first + j))) return 0;
        total += (size_t)v->count;
    }
    if (total != n_kn_elements) {
        rl_error(c, "%s: the knowns have %u elements, but the sizes say %u", function,
                 (unsigned)total, (unsigned)n_kn_elements);
        return 0;
    }
    for (i = 0; i < n_seed; ++i) {
        if (!rl_finite(seed[i])) {
            rl_error(c, "%s: seed %u is not finite", function, (unsigned)i);
            return 0;
        }
    }
    return 1;
}

FMI3_Export fmi3Status fmi3GetDirectionalDerivative(fmi3Instance instance,
                                                    const fmi3ValueReference unknowns[],
                                                    size_t nUnknowns,
                                                    const fmi3ValueReference knowns[],
                                                    size_t nKnowns, const fmi3Float64 seed[],
                                                    size_t nSeed, fmi3Float64 sensitivity[],
                                                    size_t nSensitivity) {
    static const char *fn = "fmi3GetDirectionalDerivative";
    int status, j;
    size_t i, k;
    RL_FMI3(c, instance);
    if (nUnknowns == 0 && nSensitivity == 0) return fmi3OK;
    if (!rl_derivative_args(c, fn, unknowns, nUnknowns, knowns, nKnowns, nSensitivity, nSeed,
                            seed, nSeed, sensitivity))
        return fmi3Error;
    status = rl_derivative_begin(c, fn);
    if (status == RL_OK) {
        for (i = 0, k = 0; i < nKnowns; ++i) {
            const RLVariable *v = &RL_VARS[knowns[i]];
            for (j = 0; j < v->count; ++j) c->seed[v->first + j] += seed[k++];
        }
        status = rl_derivative_run(c, fn, 0);
    }
    for (i = 0, k = 0; i < nUnknowns; ++i) {
        const RLVariable *v = &RL_VARS[unknowns[i]];
        for (j = 0; j < v->count; ++j)
            sensitivity[k++] = status == RL_OK ? c->sens[v->first + j] : NAN;
    }
    return (fmi3Status)status;
}

FMI3_Export fmi3Status fmi3GetAdjointDerivative(fmi3Instance instance,
                                                const fmi3ValueReference unknowns[],
                                                size_t nUnknowns,
                                                const fmi3ValueReference knowns[], size_t nKnowns,
                                                const fmi3Float64 seed[], size_t nSeed,
                                                fmi3Float64 sensitivity[], size_t nSensitivity) {
    static const char *fn = "fmi3GetAdjointDerivative";
    int status, j;
    size_t i, k;
    RL_FMI3(c, instance);
    if (nKnowns == 0 && nSensitivity == 0) return fmi3OK;
    if (!rl_derivative_args(c, fn, unknowns, nUnknowns, knowns, nKnowns, nSeed, nSensitivity,
                            seed, nSeed, sensitivity))
        return fmi3Error;
    status = rl_derivative_begin(c, fn);
    if (status == RL_OK) {
        for (i = 0, k = 0; i < nUnknowns; ++i) {
            const RLVariable *v = &RL_VARS[unknowns[i]];
            for (j = 0; j < v->count; ++j) c->seed[v->first + j] += seed[k++];
        }
        status = rl_derivative_run(c, fn, 1);
    }
    for (i = 0, k = 0; i < nKnowns; ++i) {
        const RLVariable *v = &RL_VARS[knowns[i]];
        for (j = 0; j < v->count; ++j)
            sensitivity[k++] = status == RL_OK ? c->sens[v->first + j] : NAN;
    }
    return (fmi3Status)status;
}

/* ----------------------------------------------------- configuration, clocks */

FMI3_Export fmi3Status fmi3EnterConfigurationMode(fmi3Instance instance) {
    return (fmi3Status)rl_unsupported(instance,
                                      "fmi3EnterConfigurationMode (no structural parameters)");
}

FMI3_Export fmi3Status fmi3ExitConfigurationMode(fmi3Instance instance) {
    return (fmi3Status)rl_unsupported(instance,
                                      "fmi3ExitConfigurationMode (no structural parameters)");
}

FMI3_Export fmi3Status fmi3GetIntervalDecimal(fmi3Instance instance,
                                              const fmi3ValueReference vr[], size_t nvr,
                                              fmi3Float64 intervals[],
                                              fmi3IntervalQualifier qualifiers[]) {
    (void)intervals;
    (void)qualifiers;
    return rl_no_variables(instance, "fmi3GetIntervalDecimal", "Clock", vr, nvr);
}

FMI3_Export fmi3Status fmi3GetIntervalFraction(fmi3Instance instance,
                                               const fmi3ValueReference vr[], size_t nvr,
                                               fmi3UInt64 counters[], fmi3UInt64 resolutions[],
                                               fmi3IntervalQualifier qualifiers[]) {
    (void)counters;
    (void)resolutions;
    (void)qualifiers;
    return rl_no_variables(instance, "fmi3GetIntervalFraction", "Clock", vr, nvr);
}

FMI3_Export fmi3Status fmi3GetShiftDecimal(fmi3Instance instance, const fmi3ValueReference vr[],
                                           size_t nvr, fmi3Float64 shifts[]) {
    (void)shifts;
    return rl_no_variables(instance, "fmi3GetShiftDecimal", "Clock", vr, nvr);
}

FMI3_Export fmi3Status fmi3GetShiftFraction(fmi3Instance instance, const fmi3ValueReference vr[],
                                            size_t nvr, fmi3UInt64 counters[],
                                            fmi3UInt64 resolutions[]) {
    (void)counters;
    (void)resolutions;
    return rl_no_variables(instance, "fmi3GetShiftFraction", "Clock", vr, nvr);
}

FMI3_Export fmi3Status fmi3SetIntervalDecimal(fmi3Instance instance,
                                              const fmi3ValueReference vr[], size_t nvr,
                                              const fmi3Float64 intervals[]) {
    (void)intervals;
    return rl_no_variables(instance, "fmi3SetIntervalDecimal", "Clock", vr, nvr);
}

FMI3_Export fmi3Status fmi3SetIntervalFraction(fmi3Instance instance,
                                               const fmi3ValueReference vr[], size_t nvr,
                                               const fmi3UInt64 counters[],
                                               const fmi3UInt64 resolutions[]) {
    (void)counters;
    (void)resolutions;
    return rl_no_variables(instance, "fmi3SetIntervalFraction", "Clock", vr, nvr);
}

FMI3_Export fmi3Status fmi3SetShiftDecimal(fmi3Instance instance, const fmi3ValueReference vr[],
                                           size_t nvr, const fmi3Float64 shifts[]) {
    (void)shifts;
    return rl_no_variables(instance, "fmi3SetShiftDecimal", "Clock", vr, nvr);
}

FMI3_Export fmi3Status fmi3SetShiftFraction(fmi3Instance instance, const fmi3ValueReference vr[],
                                            size_t nvr, const fmi3UInt64 counters[],
                                            const fmi3UInt64 resolutions[]) {
    (void)counters;
    (void)resolutions;
    return rl_no_variables(instance, "fmi3SetShiftFraction", "Clock", vr, nvr);
}

FMI3_Export fmi3Status fmi3EvaluateDiscreteStates(fmi3Instance instance) {
    RL_FMI3(c, instance);
    if (!rl_allowed(c, "fmi3EvaluateDiscreteStates", RL_MODE_INIT | RL_MODE_RUNNING))
        return fmi3Error;
    return fmi3OK; /* no discrete states */
}

FMI3_Export fmi3Status fmi3UpdateDiscreteStates(fmi3Instance instance,
                                                fmi3Boolean *discreteStatesNeedUpdate,
                                                fmi3Boolean *terminateSimulation,
                                                fmi3Boolean *nominalsOfContinuousStatesChanged,
                                                fmi3Boolean *valuesOfContinuousStatesChanged,
                                                fmi3Boolean *nextEventTimeDefined,
                                                fmi3Float64 *nextEventTime) {
    RL_FMI3(c, instance);
    if (!rl_allowed(c, "fmi3UpdateDiscreteStates", RL_MODE_EVENT)) return fmi3Error;
    if (discreteStatesNeedUpdate == NULL || terminateSimulation == NULL ||
        nominalsOfContinuousStatesChanged == NULL || valuesOfContinuousStatesChanged == NULL ||
        nextEventTimeDefined == NULL || nextEventTime == NULL) {
        rl_error(c, "fmi3UpdateDiscreteStates: NULL argument");
        return fmi3Error;
    }
    *discreteStatesNeedUpdate = fmi3False;
    *terminateSimulation = fmi3False;
    *nominalsOfContinuousStatesChanged = fmi3False;
    *valuesOfContinuousStatesChanged = fmi3False;
    *nextEventTimeDefined = fmi3False;
    *nextEventTime = 0.0;
    return fmi3OK;
}

/* ---------------------------------------------------------- Model Exchange */

FMI3_Export fmi3Status fmi3EnterContinuousTimeMode(fmi3Instance instance) {
    RL_FMI3(c, instance);
    if (!rl_only(c, "fmi3EnterContinuousTimeMode", 0)) return fmi3Error;
    if (!rl_allowed(c, "fmi3EnterContinuousTimeMode", RL_MODE_EVENT)) return fmi3Error;
    c->d.mode = RL_MODE_CONT;
    return fmi3OK;
}

FMI3_Export fmi3Status fmi3CompletedIntegratorStep(fmi3Instance instance,
                                                   fmi3Boolean noSetFMUStatePriorToCurrentPoint,
                                                   fmi3Boolean *enterEventMode,
                                                   fmi3Boolean *terminateSimulation) {
    RL_FMI3(c, instance);
    (void)noSetFMUStatePriorToCurrentPoint;
    if (!rl_only(c, "fmi3CompletedIntegratorStep", 0)) return fmi3Error;
    if (!rl_allowed(c, "fmi3CompletedIntegratorStep", RL_MODE_CONT)) return fmi3Error;
    if (enterEventMode == NULL || terminateSimulation == NULL) {
        rl_error(c, "fmi3CompletedIntegratorStep: NULL argument");
        return fmi3Error;
    }
    *enterEventMode = fmi3False;
    *terminateSimulation = fmi3False;
    return fmi3OK;
}

FMI3_Export fmi3Status fmi3SetTime(fmi3Instance instance, fmi3Float64 time) {
    RL_FMI3(c, instance);
    return (fmi3Status)rl_set_time(c, "fmi3SetTime", time);
}

FMI3_Export fmi3Status fmi3SetContinuousStates(fmi3Instance instance,
                                               const fmi3Float64 continuousStates[],
                                               size_t nContinuousStates) {
    RL_FMI3(c, instance);
    return (fmi3Status)rl_set_states(c, "fmi3SetContinuousStates", continuousStates,
                                     nContinuousStates);
}

FMI3_Export fmi3Status fmi3GetContinuousStateDerivatives(fmi3Instance instance,
                                                         fmi3Float64 derivatives[],
                                                         size_t nContinuousStates) {
    RL_FMI3(c, instance);
    return (fmi3Status)rl_get_derivatives(c, "fmi3GetContinuousStateDerivatives", derivatives,
                                          nContinuousStates);
}

FMI3_Export fmi3Status fmi3GetEventIndicators(fmi3Instance instance,
                                              fmi3Float64 eventIndicators[],
                                              size_t nEventIndicators) {
    RL_FMI3(c, instance);
    (void)eventIndicators;
    return (fmi3Status)rl_get_event_indicators(c, "fmi3GetEventIndicators", nEventIndicators);
}

FMI3_Export fmi3Status fmi3GetContinuousStates(fmi3Instance instance,
                                               fmi3Float64 continuousStates[],
                                               size_t nContinuousStates) {
    RL_FMI3(c, instance);
    return (fmi3Status)rl_get_states(c, "fmi3GetContinuousStates", continuousStates,
                                     nContinuousStates);
}

FMI3_Export fmi3Status fmi3GetNominalsOfContinuousStates(fmi3Instance instance,
                                                         fmi3Float64 nominals[],
                                                         size_t nContinuousStates) {
    RL_FMI3(c, instance);
    return (fmi3Status)rl_get_nominals(c, "fmi3GetNominalsOfContinuousStates", nominals,
                                       nContinuousStates);
}

FMI3_Export fmi3Status fmi3GetNumberOfEventIndicators(fmi3Instance instance,
                                                      size_t *nEventIndicators) {
    RL_FMI3(c, instance);
    if (nEventIndicators == NULL) {
        rl_error(c, "fmi3GetNumberOfEventIndicators: NULL argument");
        return fmi3Error;
    }
    *nEventIndicators = 0;
    return fmi3OK;
}

FMI3_Export fmi3Status fmi3GetNumberOfContinuousStates(fmi3Instance instance,
                                                       size_t *nContinuousStates) {
    RL_FMI3(c, instance);
    if (nContinuousStates == NULL) {
        rl_error(c, "fmi3GetNumberOfContinuousStates: NULL argument");
        return fmi3Error;
    }
    *nContinuousStates = RL_N_STATES;
    return fmi3OK;
}

/* ------------------------------------------------------------ Co-Simulation */

FMI3_Export fmi3Status fmi3EnterStepMode(fmi3Instance instance) {
    RL_FMI3(c, instance);
    if (!rl_only(c, "fmi3EnterStepMode", 1)) return fmi3Error;
    if (!rl_allowed(c, "fmi3EnterStepMode", RL_MODE_EVENT)) return fmi3Error;
    c->d.mode = RL_MODE_STEP;
    return fmi3OK;
}

FMI3_Export fmi3Status fmi3GetOutputDerivatives(fmi3Instance instance,
                                                const fmi3ValueReference vr[], size_t nvr,
                                                const fmi3Int32 orders[], fmi3Float64 values[],
                                                size_t nValues) {
    (void)vr;
    (void)nvr;
    (void)orders;
    (void)values;
    (void)nValues;
    return (fmi3Status)rl_unsupported(instance,
                                      "fmi3GetOutputDerivatives (maxOutputDerivativeOrder=0)");
}

FMI3_Export fmi3Status fmi3DoStep(fmi3Instance instance, fmi3Float64 currentCommunicationPoint,
                                  fmi3Float64 communicationStepSize,
                                  fmi3Boolean noSetFMUStatePriorToCurrentPoint,
                                  fmi3Boolean *eventHandlingNeeded,
                                  fmi3Boolean *terminateSimulation, fmi3Boolean *earlyReturn,
                                  fmi3Float64 *lastSuccessfulTime) {
    int status;
    RL_FMI3(c, instance);
    (void)noSetFMUStatePriorToCurrentPoint;
    if (eventHandlingNeeded == NULL || terminateSimulation == NULL || earlyReturn == NULL ||
        lastSuccessfulTime == NULL) {
        rl_error(c, "fmi3DoStep: NULL argument");
        return fmi3Error;
    }
    status = rl_do_step(c, "fmi3DoStep", currentCommunicationPoint, communicationStepSize);
    *eventHandlingNeeded = fmi3False;
    *terminateSimulation = fmi3False;
    *earlyReturn = fmi3False;
    *lastSuccessfulTime = c->d.time;
    return (fmi3Status)status;
}

FMI3_Export fmi3Status fmi3ActivateModelPartition(fmi3Instance instance,
                                                  fmi3ValueReference clockReference,
                                                  fmi3Float64 activationTime) {
    (void)clockReference;
    (void)activationTime;
    return (fmi3Status)rl_unsupported(instance,
                                      "fmi3ActivateModelPartition (no Scheduled Execution)");
}
