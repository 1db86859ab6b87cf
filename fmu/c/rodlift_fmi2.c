/* rodlift: hand-written FMI 2.0 wrapper (Model Exchange and Co-Simulation in one
 * binary) over the version-neutral core (rodlift_core.h) and the CasADi-generated
 * model code. rodlift_fmi3.c is the FMI 3.0 wrapper over the same core and model.
 *
 * Build: this file, plus the generated <tag>_model.c; include paths: this
 * directory and the FMI 2.0 headers (taken from the installed fmpy, fmpy/c-code).
 * The component is chosen by the generated rodlift_config.h
 * (RL_COMPONENT_CONTROLLER or RL_COMPONENT_PLANT), which also holds the variable
 * table (names, causality, variability, admissible values, start values).
 *
 * Conventions
 * - Value references of Reals are indices of the Real storage; the Boolean
 *   use_external_reference has Boolean value reference 0.
 * - All state is per instance; no globals, no thread-local storage. One instance
 *   may be called from different threads, one call at a time (as libcosim and
 *   ecos do).
 * - Every FMI 2.0 function is exported. Unsupported ones (input/output
 *   derivatives, asynchronous status, cancel) log and return fmi2Error.
 * - fmi2GetDirectionalDerivative: exact Jacobian-vector products of generated
 *   forward-mode code (no finite differences). Knowns: Real inputs, states and
 *   parameters; unknowns: outputs and state derivatives.
 * - A call in a state where the FMI 2.0 state machine forbids it, an unknown
 *   value reference, a non-finite value, a non-physical parameter: the call logs
 *   (category logStatusError) and returns fmi2Error, and changes nothing (the
 *   instance stays in its state). A failed evaluation of the model (outside its
 *   domain, e.g. r^T n <= min_alignment for the slung controller, or non-finite
 *   results) returns fmi2Discard in Model Exchange (the integrator may retry with
 *   a smaller step) and fmi2Error in Co-Simulation; a failed doStep puts the
 *   instance in the error state (recoverable with fmi2SetFMUstate or fmi2Reset).
 * - Log messages are passed to the logger already formatted (no varargs) and
 *   contain no '%'.
 */
#include "fmi2Functions.h"

typedef struct {
    fmi2CallbackLogger logger;
    fmi2CallbackAllocateMemory alloc;
    fmi2CallbackFreeMemory dealloc;
    fmi2ComponentEnvironment env;
} RLHost;

#include "rodlift_core.h"

static void rl_host_log(RLInstance *c, int status, const char *category, const char *message) {
    if (c->host.logger == NULL) return;
    c->host.logger(c->host.env, c->name ? c->name : "rodlift", (fmi2Status)status, category,
                   message);
}

static void *rl_host_calloc(RLInstance *c, size_t n, size_t size) { return c->host.alloc(n, size); }

static void rl_host_free(RLInstance *c, void *p) { c->host.dealloc(p); }

#define RL_FMI2(c, comp)                 \
    RLInstance *c = rl_instance(comp);   \
    if (c == NULL) return fmi2Error

/* ---------------------------------------------------------------- common API */

FMI2_Export const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }

FMI2_Export const char *fmi2GetVersion(void) { return fmi2Version; }

FMI2_Export fmi2Status fmi2SetDebugLogging(fmi2Component comp, fmi2Boolean loggingOn,
                                           size_t nCategories, const fmi2String categories[]) {
    RL_FMI2(c, comp);
    return (fmi2Status)rl_set_debug_logging(c, "fmi2SetDebugLogging", loggingOn, nCategories,
                                            categories);
}

FMI2_Export fmi2Component fmi2Instantiate(fmi2String instanceName, fmi2Type fmuType,
                                          fmi2String fmuGUID, fmi2String fmuResourceLocation,
                                          const fmi2CallbackFunctions *functions,
                                          fmi2Boolean visible, fmi2Boolean loggingOn) {
    RLInstance tmp;
    (void)fmuResourceLocation;
    (void)visible;
    if (functions == NULL || functions->allocateMemory == NULL || functions->freeMemory == NULL) {
        if (functions != NULL && functions->logger != NULL)
            functions->logger(functions->componentEnvironment, instanceName ? instanceName : "rodlift",
                              fmi2Error, "logStatusError",
                              "fmi2Instantiate: allocateMemory and freeMemory callbacks are required");
        return NULL;
    }
    /* a temporary instance, for logging before allocation */
    memset(&tmp, 0, sizeof tmp);
    tmp.host.logger = functions->logger;
    tmp.host.alloc = functions->allocateMemory;
    tmp.host.dealloc = functions->freeMemory;
    tmp.host.env = functions->componentEnvironment;
    tmp.name = (char *)(instanceName ? instanceName : "rodlift");
    tmp.log_on[RL_CAT_ERROR] = tmp.log_on[RL_CAT_WARNING] = 1;
    if (instanceName == NULL || instanceName[0] == '\0') {
        rl_error(&tmp, "fmi2Instantiate: instanceName must be a non-empty string");
        return NULL;
    }
    if (fmuType != fmi2ModelExchange && fmuType != fmi2CoSimulation) {
        rl_error(&tmp, "fmi2Instantiate: unknown fmuType %d", (int)fmuType);
        return NULL;
    }
    if (fmuGUID == NULL || strcmp(fmuGUID, RL_GUID) != 0) {
        rl_error(&tmp, "fmi2Instantiate: GUID '%s' does not match this FMU's '%s'",
                 fmuGUID ? fmuGUID : "(null)", RL_GUID);
        return NULL;
    }
    return (fmi2Component)rl_new_instance(&tmp, "fmi2Instantiate", instanceName,
                                          fmuType == fmi2CoSimulation, loggingOn);
}

FMI2_Export void fmi2FreeInstance(fmi2Component comp) {
    RLInstance *c = rl_instance(comp);
    if (c != NULL) rl_free_instance(c, "fmi2FreeInstance");
}

FMI2_Export fmi2Status fmi2SetupExperiment(fmi2Component comp, fmi2Boolean toleranceDefined,
                                           fmi2Real tolerance, fmi2Real startTime,
                                           fmi2Boolean stopTimeDefined, fmi2Real stopTime) {
    RL_FMI2(c, comp);
    (void)toleranceDefined;
    (void)tolerance;
    if (!rl_allowed(c, "fmi2SetupExperiment", RL_MODE_INSTANTIATED)) return fmi2Error;
    return (fmi2Status)rl_setup_experiment(c, "fmi2SetupExperiment", startTime, stopTimeDefined,
                                           stopTime);
}

FMI2_Export fmi2Status fmi2EnterInitializationMode(fmi2Component comp) {
    RL_FMI2(c, comp);
    if (!rl_allowed(c, "fmi2EnterInitializationMode", RL_MODE_INSTANTIATED)) return fmi2Error;
    c->d.mode = RL_MODE_INIT;
    c->d.dirty = 1;
    rl_trace(c, "fmi2EnterInitializationMode");
    return fmi2OK;
}

FMI2_Export fmi2Status fmi2ExitInitializationMode(fmi2Component comp) {
    RL_FMI2(c, comp);
    return (fmi2Status)rl_exit_initialization(c, "fmi2ExitInitializationMode",
                                              c->cs ? RL_MODE_STEP : RL_MODE_EVENT);
}

FMI2_Export fmi2Status fmi2Terminate(fmi2Component comp) {
    RL_FMI2(c, comp);
    if (!rl_allowed(c, "fmi2Terminate", RL_MODE_RUNNING)) return fmi2Error;
    c->d.mode = RL_MODE_TERMINATED;
    rl_trace(c, "fmi2Terminate at t = %g", c->d.time);
    return fmi2OK;
}

FMI2_Export fmi2Status fmi2Reset(fmi2Component comp) {
    RL_FMI2(c, comp);
    rl_reset_data(c);
    rl_trace(c, "fmi2Reset");
    return fmi2OK;
}

/* ------------------------------------------------------------- get and set */

FMI2_Export fmi2Status fmi2GetReal(fmi2Component comp, const fmi2ValueReference vr[], size_t nvr,
                                   fmi2Real value[]) {
    int status, need = 0;
    size_t i;
    RL_FMI2(c, comp);
    if (nvr == 0) return fmi2OK;
    if (!rl_allowed(c, "fmi2GetReal", RL_GET_MODES)) return fmi2Error;
    if (vr == NULL || value == NULL) {
        rl_error(c, "fmi2GetReal: NULL vr or value array");
        return fmi2Error;
    }
    for (i = 0; i < nvr; ++i) {
        if (vr[i] >= RL_N_REAL) {
            rl_error(c, "fmi2GetReal: unknown value reference %u", (unsigned)vr[i]);
            return fmi2Error;
        }
        need |= rl_is_computed(RL_REALS[vr[i]].causality);
    }
    status = rl_prepare_read(c, need);
    for (i = 0; i < nvr; ++i) value[i] = rl_read_real(c, vr[i], status);
    return (fmi2Status)status;
}

FMI2_Export fmi2Status fmi2SetReal(fmi2Component comp, const fmi2ValueReference vr[], size_t nvr,
                                   const fmi2Real value[]) {
    size_t i;
    RL_FMI2(c, comp);
    if (nvr == 0) return fmi2OK;
    if (!rl_allowed(c, "fmi2SetReal", RL_SET_MODES)) return fmi2Error;
    if (vr == NULL || value == NULL) {
        rl_error(c, "fmi2SetReal: NULL vr or value array");
        return fmi2Error;
    }
    /* validate everything first: a refused call changes nothing */
    for (i = 0; i < nvr; ++i) {
        if (vr[i] >= RL_N_REAL) {
            rl_error(c, "fmi2SetReal: unknown value reference %u", (unsigned)vr[i]);
            return fmi2Error;
        }
        if (!rl_real_settable(c, vr[i], value[i])) return fmi2Error;
    }
    for (i = 0; i < nvr; ++i) rl_store_real(c, vr[i], value[i]);
    return fmi2OK;
}

static fmi2Status rl_no_variables(fmi2Component comp, const char *function, const char *type,
                                  const fmi2ValueReference vr[], size_t nvr) {
    RL_FMI2(c, comp);
    if (nvr == 0) return fmi2OK;
    rl_error(c, "%s: this FMU has no %s variables (value reference %u)", function, type,
             vr ? (unsigned)vr[0] : 0u);
    return fmi2Error;
}

FMI2_Export fmi2Status fmi2GetInteger(fmi2Component comp, const fmi2ValueReference vr[],
                                      size_t nvr, fmi2Integer value[]) {
    (void)value;
    return rl_no_variables(comp, "fmi2GetInteger", "Integer", vr, nvr);
}

FMI2_Export fmi2Status fmi2SetInteger(fmi2Component comp, const fmi2ValueReference vr[],
                                      size_t nvr, const fmi2Integer value[]) {
    (void)value;
    return rl_no_variables(comp, "fmi2SetInteger", "Integer", vr, nvr);
}

FMI2_Export fmi2Status fmi2GetBoolean(fmi2Component comp, const fmi2ValueReference vr[],
                                      size_t nvr, fmi2Boolean value[]) {
    size_t i;
    RL_FMI2(c, comp);
    if (nvr == 0) return fmi2OK;
    if (!rl_allowed(c, "fmi2GetBoolean", RL_GET_MODES)) return fmi2Error;
    if (vr == NULL || value == NULL) {
        rl_error(c, "fmi2GetBoolean: NULL vr or value array");
        return fmi2Error;
    }
    for (i = 0; i < nvr; ++i) {
        if (vr[i] >= RL_N_BOOL) {
            rl_error(c, "fmi2GetBoolean: unknown value reference %u", (unsigned)vr[i]);
            return fmi2Error;
        }
    }
    for (i = 0; i < nvr; ++i) value[i] = c->d.b[vr[i]] ? fmi2True : fmi2False;
    return fmi2OK;
}

FMI2_Export fmi2Status fmi2SetBoolean(fmi2Component comp, const fmi2ValueReference vr[],
                                      size_t nvr, const fmi2Boolean value[]) {
    size_t i;
    RL_FMI2(c, comp);
    if (nvr == 0) return fmi2OK;
    if (!rl_allowed(c, "fmi2SetBoolean", RL_SET_MODES)) return fmi2Error;
    if (vr == NULL || value == NULL) {
        rl_error(c, "fmi2SetBoolean: NULL vr or value array");
        return fmi2Error;
    }
    for (i = 0; i < nvr; ++i) {
        if (vr[i] >= RL_N_BOOL) {
            rl_error(c, "fmi2SetBoolean: unknown value reference %u", (unsigned)vr[i]);
            return fmi2Error;
        }
        if (!rl_bool_settable(c, vr[i])) return fmi2Error;
    }
    for (i = 0; i < nvr; ++i) rl_store_bool(c, vr[i], value[i]);
    return fmi2OK;
}

FMI2_Export fmi2Status fmi2GetString(fmi2Component comp, const fmi2ValueReference vr[], size_t nvr,
                                     fmi2String value[]) {
    (void)value;
    return rl_no_variables(comp, "fmi2GetString", "String", vr, nvr);
}

FMI2_Export fmi2Status fmi2SetString(fmi2Component comp, const fmi2ValueReference vr[], size_t nvr,
                                     const fmi2String value[]) {
    (void)value;
    return rl_no_variables(comp, "fmi2SetString", "String", vr, nvr);
}

/* --------------------------------------------------------------- FMU state */

FMI2_Export fmi2Status fmi2GetFMUstate(fmi2Component comp, fmi2FMUstate *FMUstate) {
    RL_FMI2(c, comp);
    return (fmi2Status)rl_state_get(c, "fmi2GetFMUstate", (void **)FMUstate);
}

FMI2_Export fmi2Status fmi2SetFMUstate(fmi2Component comp, fmi2FMUstate FMUstate) {
    RL_FMI2(c, comp);
    return (fmi2Status)rl_state_set(c, "fmi2SetFMUstate", FMUstate);
}

FMI2_Export fmi2Status fmi2FreeFMUstate(fmi2Component comp, fmi2FMUstate *FMUstate) {
    RL_FMI2(c, comp);
    return (fmi2Status)rl_state_free(c, "fmi2FreeFMUstate", (void **)FMUstate);
}

FMI2_Export fmi2Status fmi2SerializedFMUstateSize(fmi2Component comp, fmi2FMUstate FMUstate,
                                                  size_t *size) {
    RL_FMI2(c, comp);
    return (fmi2Status)rl_state_size(c, "fmi2SerializedFMUstateSize", FMUstate, size);
}

FMI2_Export fmi2Status fmi2SerializeFMUstate(fmi2Component comp, fmi2FMUstate FMUstate,
                                             fmi2Byte serializedState[], size_t size) {
    RL_FMI2(c, comp);
    return (fmi2Status)rl_state_serialize(c, "fmi2SerializeFMUstate", FMUstate,
                                          (unsigned char *)serializedState, size);
}

FMI2_Export fmi2Status fmi2DeSerializeFMUstate(fmi2Component comp, const fmi2Byte serializedState[],
                                               size_t size, fmi2FMUstate *FMUstate) {
    RL_FMI2(c, comp);
    return (fmi2Status)rl_state_deserialize(c, "fmi2DeSerializeFMUstate",
                                            (const unsigned char *)serializedState, size,
                                            (void **)FMUstate);
}

/* ------------------------------------------------------ directional derivatives */

FMI2_Export fmi2Status fmi2GetDirectionalDerivative(fmi2Component comp,
                                                    const fmi2ValueReference vUnknown_ref[],
                                                    size_t nUnknown,
                                                    const fmi2ValueReference vKnown_ref[],
                                                    size_t nKnown, const fmi2Real dvKnown[],
                                                    fmi2Real dvUnknown[]) {
    static const char *fn = "fmi2GetDirectionalDerivative";
    int status;
    size_t i;
    RL_FMI2(c, comp);
    if (nUnknown == 0) return fmi2OK;
    if (vUnknown_ref == NULL || dvUnknown == NULL || (nKnown > 0 && (vKnown_ref == NULL || dvKnown == NULL))) {
        rl_error(c, "%s: NULL array", fn);
        return fmi2Error;
    }
    for (i = 0; i < nUnknown; ++i)
        if (!rl_unknown_ok(c, fn, vUnknown_ref[i])) return fmi2Error;
    for (i = 0; i < nKnown; ++i) {
        if (!rl_known_ok(c, fn, vKnown_ref[i])) return fmi2Error;
        if (!rl_finite(dvKnown[i])) {
            rl_error(c, "%s: seed %u is not finite", fn, (unsigned)i);
            return fmi2Error;
        }
    }
    status = rl_derivative_begin(c, fn);
    if (status == RL_OK) {
        for (i = 0; i < nKnown; ++i) c->seed[vKnown_ref[i]] += dvKnown[i];
        status = rl_derivative_run(c, fn, 0);
    }
    for (i = 0; i < nUnknown; ++i) dvUnknown[i] = status == RL_OK ? c->sens[vUnknown_ref[i]] : NAN;
    return (fmi2Status)status;
}

/* ---------------------------------------------------------- Model Exchange */

FMI2_Export fmi2Status fmi2EnterEventMode(fmi2Component comp) {
    RL_FMI2(c, comp);
    if (!rl_only(c, "fmi2EnterEventMode", 0)) return fmi2Error;
    if (!rl_allowed(c, "fmi2EnterEventMode", RL_MODE_EVENT | RL_MODE_CONT)) return fmi2Error;
    c->d.mode = RL_MODE_EVENT;
    return fmi2OK;
}

FMI2_Export fmi2Status fmi2NewDiscreteStates(fmi2Component comp, fmi2EventInfo *eventInfo) {
    RL_FMI2(c, comp);
    if (!rl_only(c, "fmi2NewDiscreteStates", 0)) return fmi2Error;
    if (!rl_allowed(c, "fmi2NewDiscreteStates", RL_MODE_EVENT)) return fmi2Error;
    if (eventInfo == NULL) {
        rl_error(c, "fmi2NewDiscreteStates: eventInfo is NULL");
        return fmi2Error;
    }
    eventInfo->newDiscreteStatesNeeded = fmi2False;
    eventInfo->terminateSimulation = fmi2False;
    eventInfo->nominalsOfContinuousStatesChanged = fmi2False;
    eventInfo->valuesOfContinuousStatesChanged = fmi2False;
    eventInfo->nextEventTimeDefined = fmi2False;
    eventInfo->nextEventTime = 0.0;
    return fmi2OK;
}

FMI2_Export fmi2Status fmi2EnterContinuousTimeMode(fmi2Component comp) {
    RL_FMI2(c, comp);
    if (!rl_only(c, "fmi2EnterContinuousTimeMode", 0)) return fmi2Error;
    if (!rl_allowed(c, "fmi2EnterContinuousTimeMode", RL_MODE_EVENT)) return fmi2Error;
    c->d.mode = RL_MODE_CONT;
    return fmi2OK;
}

FMI2_Export fmi2Status fmi2CompletedIntegratorStep(fmi2Component comp,
                                                   fmi2Boolean noSetFMUStatePriorToCurrentPoint,
                                                   fmi2Boolean *enterEventMode,
                                                   fmi2Boolean *terminateSimulation) {
    RL_FMI2(c, comp);
    (void)noSetFMUStatePriorToCurrentPoint;
    if (!rl_only(c, "fmi2CompletedIntegratorStep", 0)) return fmi2Error;
    if (!rl_allowed(c, "fmi2CompletedIntegratorStep", RL_MODE_CONT)) return fmi2Error;
    if (enterEventMode == NULL || terminateSimulation == NULL) {
        rl_error(c, "fmi2CompletedIntegratorStep: NULL argument");
        return fmi2Error;
    }
    *enterEventMode = fmi2False;
    *terminateSimulation = fmi2False;
    return fmi2OK;
}

FMI2_Export fmi2Status fmi2SetTime(fmi2Component comp, fmi2Real time) {
    RL_FMI2(c, comp);
    return (fmi2Status)rl_set_time(c, "fmi2SetTime", time);
}

FMI2_Export fmi2Status fmi2SetContinuousStates(fmi2Component comp, const fmi2Real x[], size_t nx) {
    RL_FMI2(c, comp);
    return (fmi2Status)rl_set_states(c, "fmi2SetContinuousStates", x, nx);
}

FMI2_Export fmi2Status fmi2GetDerivatives(fmi2Component comp, fmi2Real derivatives[], size_t nx) {
    RL_FMI2(c, comp);
    return (fmi2Status)rl_get_derivatives(c, "fmi2GetDerivatives", derivatives, nx);
}

FMI2_Export fmi2Status fmi2GetEventIndicators(fmi2Component comp, fmi2Real eventIndicators[],
                                              size_t ni) {
    RL_FMI2(c, comp);
    (void)eventIndicators;
    return (fmi2Status)rl_get_event_indicators(c, "fmi2GetEventIndicators", ni);
}

FMI2_Export fmi2Status fmi2GetContinuousStates(fmi2Component comp, fmi2Real x[], size_t nx) {
    RL_FMI2(c, comp);
    return (fmi2Status)rl_get_states(c, "fmi2GetContinuousStates", x, nx);
}

FMI2_Export fmi2Status fmi2GetNominalsOfContinuousStates(fmi2Component comp, fmi2Real x_nominal[],
                                                         size_t nx) {
    RL_FMI2(c, comp);
    return (fmi2Status)rl_get_nominals(c, "fmi2GetNominalsOfContinuousStates", x_nominal, nx);
}

/* ------------------------------------------------------------ Co-Simulation */

FMI2_Export fmi2Status fmi2SetRealInputDerivatives(fmi2Component comp,
                                                   const fmi2ValueReference vr[], size_t nvr,
                                                   const fmi2Integer order[],
                                                   const fmi2Real value[]) {
    (void)vr;
    (void)nvr;
    (void)order;
    (void)value;
    return (fmi2Status)rl_unsupported(comp,
                                      "fmi2SetRealInputDerivatives (canInterpolateInputs=false)");
}

FMI2_Export fmi2Status fmi2GetRealOutputDerivatives(fmi2Component comp,
                                                    const fmi2ValueReference vr[], size_t nvr,
                                                    const fmi2Integer order[], fmi2Real value[]) {
    (void)vr;
    (void)nvr;
    (void)order;
    (void)value;
    return (fmi2Status)rl_unsupported(
        comp, "fmi2GetRealOutputDerivatives (maxOutputDerivativeOrder=0)");
}

FMI2_Export fmi2Status fmi2DoStep(fmi2Component comp, fmi2Real currentCommunicationPoint,
                                  fmi2Real communicationStepSize,
                                  fmi2Boolean noSetFMUStatePriorToCurrentCommunicationPoint) {
    RL_FMI2(c, comp);
    (void)noSetFMUStatePriorToCurrentCommunicationPoint;
    return (fmi2Status)rl_do_step(c, "fmi2DoStep", currentCommunicationPoint,
                                  communicationStepSize);
}

FMI2_Export fmi2Status fmi2CancelStep(fmi2Component comp) {
    return (fmi2Status)rl_unsupported(comp, "fmi2CancelStep (canRunAsynchronuously=false)");
}

FMI2_Export fmi2Status fmi2GetStatus(fmi2Component comp, const fmi2StatusKind s, fmi2Status *value) {
    (void)s;
    (void)value;
    return (fmi2Status)rl_unsupported(comp, "fmi2GetStatus (fmi2DoStep never returns fmi2Pending)");
}

FMI2_Export fmi2Status fmi2GetRealStatus(fmi2Component comp, const fmi2StatusKind s, fmi2Real *value) {
    (void)s;
    (void)value;
    return (fmi2Status)rl_unsupported(comp,
                                      "fmi2GetRealStatus (fmi2DoStep never returns fmi2Discard)");
}

FMI2_Export fmi2Status fmi2GetIntegerStatus(fmi2Component comp, const fmi2StatusKind s,
                                            fmi2Integer *value) {
    (void)s;
    (void)value;
    return (fmi2Status)rl_unsupported(comp, "fmi2GetIntegerStatus");
}

FMI2_Export fmi2Status fmi2GetBooleanStatus(fmi2Component comp, const fmi2StatusKind s,
                                            fmi2Boolean *value) {
    (void)s;
    (void)value;
    return (fmi2Status)rl_unsupported(
        comp, "fmi2GetBooleanStatus (fmi2DoStep never returns fmi2Discard)");
}

FMI2_Export fmi2Status fmi2GetStringStatus(fmi2Component comp, const fmi2StatusKind s,
                                           fmi2String *value) {
    (void)s;
    (void)value;
    return (fmi2Status)rl_unsupported(comp, "fmi2GetStringStatus");
}
