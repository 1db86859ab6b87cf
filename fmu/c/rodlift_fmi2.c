/* rodlift: hand-written FMI 2.0 wrapper (Model Exchange and Co-Simulation in one
 * binary) around CasADi-generated model code.
 *
 * Build: this file, plus the generated <tag>_model.c; include paths: this
 * directory and the FMI 2.0 headers (taken from the installed fmpy, fmpy/c-code).
 * The component is chosen by the generated rodlift_config.h
 * (RL_COMPONENT_CONTROLLER or RL_COMPONENT_PLANT), which also holds the variable
 * table (names, causality, variability, admissible values, start values).
 *
 * Conventions
 * - All state is per instance; no globals, no thread-local storage. One instance
 *   may be called from different threads, one call at a time (as libcosim and
 *   ecos do).
 * - Every FMI 2.0 function is exported. Unsupported ones (input/output
 *   derivatives, directional derivatives, asynchronous status, cancel) log and
 *   return fmi2Error.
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
#include <math.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdio.h>
#include <string.h>

#include "fmi2Functions.h"
#include "rodlift_fmi2.h"
#include "rodlift_config.h"

/* ---------------------------------------------------------------- instance */

enum {
    RL_MODE_INSTANTIATED = 1 << 0,
    RL_MODE_INIT = 1 << 1,
    RL_MODE_EVENT = 1 << 2,      /* ME */
    RL_MODE_CONT = 1 << 3,       /* ME */
    RL_MODE_STEP = 1 << 4,       /* CS: step complete */
    RL_MODE_TERMINATED = 1 << 5,
    RL_MODE_ERROR = 1 << 6
};
#define RL_MODE_ANY 0x7f
#define RL_MODE_RUNNING (RL_MODE_EVENT | RL_MODE_CONT | RL_MODE_STEP)

#define RL_MAGIC 0x524c4946u       /* instance */
#define RL_STATE_MAGIC 0x524c5354u /* fmi2FMUstate */
#define RL_SERIAL_TAG "rodlift-fmu-state-1"

#if RL_N_BOOL > 0
#define RL_N_BOOL_ALLOC RL_N_BOOL
#else
#define RL_N_BOOL_ALLOC 1
#endif

/* The complete, pointer-free state of an instance: what fmi2GetFMUstate copies
 * and fmi2SerializeFMUstate writes. */
typedef struct {
    int mode;
    int dirty; /* outputs/derivatives must be recomputed */
    int stop_time_defined;
    int pad_;
    double time;
    double start_time;
    double stop_time;
    double r[RL_N_REAL];
    int b[RL_N_BOOL_ALLOC];
} RLData;

enum { RL_CAT_WARNING = 0, RL_CAT_ERROR = 1, RL_CAT_CALLS = 2, RL_N_CATEGORIES = 3 };
static const char *const RL_CATEGORY_NAMES[RL_N_CATEGORIES] = {
    "logStatusWarning", "logStatusError", "logCalls"};

typedef struct {
    unsigned int magic;
    fmi2Type type;
    RLData d;
    char *name;
    fmi2CallbackLogger logger;
    fmi2CallbackAllocateMemory alloc;
    fmi2CallbackFreeMemory dealloc;
    fmi2ComponentEnvironment env;
    int log_on[RL_N_CATEGORIES];
    /* model work buffers (allocated by rl_model_setup) */
    const double **arg;
    double **res;
    long long *iw;
    double *w;
    double *scratch;
} RLInstance;

typedef struct {
    unsigned int magic;
    RLData d;
} RLState;

/* ------------------------------------------------------------ small helpers */

static void rl_vlog(RLInstance *c, fmi2Status status, int category, const char *fmt, va_list ap) {
    char buf[1024];
    size_t i;
    if (c == NULL || c->logger == NULL || !c->log_on[category]) return;
    vsnprintf(buf, sizeof buf, fmt, ap);
    for (i = 0; buf[i]; ++i)
        if (buf[i] == '%') buf[i] = '#'; /* the logger may treat the message as a format */
    c->logger(c->env, c->name ? c->name : "rodlift", status, RL_CATEGORY_NAMES[category], buf);
}

static void rl_error(RLInstance *c, const char *fmt, ...) {
    va_list ap;
    va_start(ap, fmt);
    rl_vlog(c, fmi2Error, RL_CAT_ERROR, fmt, ap);
    va_end(ap);
}

static void rl_warning(RLInstance *c, fmi2Status status, const char *fmt, ...) {
    va_list ap;
    va_start(ap, fmt);
    rl_vlog(c, status, RL_CAT_WARNING, fmt, ap);
    va_end(ap);
}

static void rl_trace(RLInstance *c, const char *fmt, ...) {
    va_list ap;
    if (!c->log_on[RL_CAT_CALLS]) return;
    va_start(ap, fmt);
    rl_vlog(c, fmi2OK, RL_CAT_CALLS, fmt, ap);
    va_end(ap);
}

static void *rl_calloc(RLInstance *c, size_t n, size_t size) {
    if (n == 0) n = 1;
    return c->alloc(n, size);
}

static void rl_free(RLInstance *c, void *p) {
    if (p != NULL) c->dealloc(p);
}

static const char *rl_mode_name(int mode) {
    switch (mode) {
    case RL_MODE_INSTANTIATED: return "instantiated";
    case RL_MODE_INIT: return "initialization mode";
    case RL_MODE_EVENT: return "event mode";
    case RL_MODE_CONT: return "continuous-time mode";
    case RL_MODE_STEP: return "step complete";
    case RL_MODE_TERMINATED: return "terminated";
    case RL_MODE_ERROR: return "error";
    default: return "unknown";
    }
}

/* The instance behind c, checked; NULL (and no call possible) if c is not one. */
static RLInstance *rl_instance(fmi2Component c) {
    RLInstance *inst = (RLInstance *)c;
    if (inst == NULL || inst->magic != RL_MAGIC) return NULL;
    return inst;
}

/* Allowed in the current mode? Logs and returns 0 if not. */
static int rl_allowed(RLInstance *c, const char *function, int modes) {
    if (c->d.mode & modes) return 1;
    rl_error(c, "%s is not allowed in state '%s' (FMI 2.0 state machine)", function,
             rl_mode_name(c->d.mode));
    return 0;
}

static int rl_only(RLInstance *c, const char *function, fmi2Type type) {
    if (c->type == type) return 1;
    rl_error(c, "%s is a %s function; this instance was instantiated for %s", function,
             type == fmi2ModelExchange ? "Model Exchange" : "Co-Simulation",
             c->type == fmi2ModelExchange ? "Model Exchange" : "Co-Simulation");
    return 0;
}

static int rl_finite(double v) { return !isnan(v) && !isinf(v); }

static fmi2Status rl_unsupported(fmi2Component comp, const char *function) {
    RLInstance *c = rl_instance(comp);
    if (c != NULL) rl_error(c, "%s is not supported by this FMU", function);
    return fmi2Error;
}

static void rl_reset_data(RLInstance *c) {
    size_t i;
    memset(&c->d, 0, sizeof c->d);
    c->d.mode = RL_MODE_INSTANTIATED;
    c->d.dirty = 1;
    for (i = 0; i < RL_N_REAL; ++i) c->d.r[i] = RL_REALS[i].start;
#if RL_N_BOOL > 0
    for (i = 0; i < RL_N_BOOL; ++i) c->d.b[i] = RL_BOOLS[i].start;
#endif
}

/* ------------------------------------------------ work space of the model */

/* The generated CasADi functions share one work space, sized for the largest. */
typedef struct {
    casadi_int arg, res, iw, w;
} RLWork;

static void rl_work_need(RLWork *need, casadi_int a, casadi_int r, casadi_int iw, casadi_int w) {
    if (a > need->arg) need->arg = a;
    if (r > need->res) need->res = r;
    if (iw > need->iw) need->iw = iw;
    if (w > need->w) need->w = w;
}

/* Allocates the work space and ``scratch`` doubles; 0 on success. */
static int rl_work_alloc(RLInstance *c, const RLWork *need, size_t scratch) {
    c->arg = (const double **)rl_calloc(c, (size_t)need->arg, sizeof(double *));
    c->res = (double **)rl_calloc(c, (size_t)need->res, sizeof(double *));
    c->iw = (long long *)rl_calloc(c, (size_t)need->iw, sizeof(casadi_int));
    c->w = (double *)rl_calloc(c, (size_t)need->w, sizeof(double));
    c->scratch = (double *)rl_calloc(c, scratch, sizeof(double));
    return (c->arg && c->res && c->iw && c->w && c->scratch) ? 0 : 1;
}

static void rl_model_teardown(RLInstance *c) {
    rl_free(c, (void *)c->arg);
    rl_free(c, c->res);
    rl_free(c, c->iw);
    rl_free(c, c->w);
    rl_free(c, c->scratch);
    c->arg = NULL;
    c->res = NULL;
    c->iw = NULL;
    c->w = NULL;
    c->scratch = NULL;
}

/* ------------------------------------------------------------ the component */

#if defined(RL_COMPONENT_CONTROLLER)
#include "rodlift_controller.h"
#elif defined(RL_COMPONENT_PLANT)
#include "rodlift_plant.h"
#else
#error "rodlift_config.h must define RL_COMPONENT_CONTROLLER or RL_COMPONENT_PLANT"
#endif

/* Bring outputs and derivatives up to date; maps a failure to the status of
 * the interface (fmi2Discard in ME, fmi2Error in CS). */
static fmi2Status rl_compute(RLInstance *c) {
    if (!c->d.dirty) return fmi2OK;
    if (rl_model_compute(c) == 0) {
        c->d.dirty = 0;
        return fmi2OK;
    }
    return c->type == fmi2ModelExchange ? fmi2Discard : fmi2Error;
}

/* ------------------------------------------------------ value validation */

static int rl_check_value(RLInstance *c, const RLRealInfo *info, double v) {
    switch (info->check) {
    case RL_CHECK_NONE: return 1;
    case RL_CHECK_FINITE:
        if (rl_finite(v)) return 1;
        rl_error(c, "%s: value %g rejected (must be finite)", info->name, v);
        return 0;
    case RL_CHECK_POSITIVE:
        if (rl_finite(v) && v > 0.0) return 1;
        rl_error(c, "%s: value %g rejected (non-physical: must be finite and > 0)", info->name, v);
        return 0;
    case RL_CHECK_NONNEG:
        if (rl_finite(v) && v >= 0.0) return 1;
        rl_error(c, "%s: value %g rejected (must be finite and >= 0)", info->name, v);
        return 0;
    case RL_CHECK_UNIT:
        if (rl_finite(v) && v >= 0.0 && v < 1.0) return 1;
        rl_error(c, "%s: value %g rejected (must be in [0, 1))", info->name, v);
        return 0;
    default: return 1;
    }
}

/* May a variable of this causality/variability be set in the current mode? */
static int rl_settable(RLInstance *c, const char *name, int causality, int variability) {
    int modes = 0;
    switch (causality) {
    case RL_INPUT:
        modes = RL_MODE_INSTANTIATED | RL_MODE_INIT | RL_MODE_EVENT | RL_MODE_CONT | RL_MODE_STEP;
        break;
    case RL_PARAMETER:
        modes = RL_MODE_INSTANTIATED | RL_MODE_INIT;
        if (variability == RL_TUNABLE) modes |= RL_MODE_EVENT | RL_MODE_STEP;
        break;
    case RL_STATE: modes = RL_MODE_INSTANTIATED | RL_MODE_INIT; break;
    default:
        rl_error(c, "%s is %s and cannot be set", name,
                 causality == RL_OUTPUT ? "an output" : "a computed variable");
        return 0;
    }
    if (c->d.mode & modes) return 1;
    rl_error(c, "%s (%s%s) cannot be set in state '%s'", name,
             causality == RL_INPUT ? "input" : causality == RL_STATE ? "state" : "parameter",
             causality == RL_PARAMETER ? (variability == RL_TUNABLE ? ", tunable" : ", fixed") : "",
             rl_mode_name(c->d.mode));
    return 0;
}

/* ---------------------------------------------------------------- common API */

FMI2_Export const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }

FMI2_Export const char *fmi2GetVersion(void) { return fmi2Version; }

FMI2_Export fmi2Status fmi2SetDebugLogging(fmi2Component comp, fmi2Boolean loggingOn,
                                           size_t nCategories, const fmi2String categories[]) {
    RLInstance *c = rl_instance(comp);
    size_t i;
    int k, found;
    if (c == NULL) return fmi2Error;
    if (nCategories == 0) {
        for (k = 0; k < RL_N_CATEGORIES; ++k) c->log_on[k] = loggingOn ? 1 : 0;
        return fmi2OK;
    }
    if (categories == NULL) {
        rl_error(c, "fmi2SetDebugLogging: categories is NULL but nCategories > 0");
        return fmi2Error;
    }
    for (i = 0; i < nCategories; ++i) {
        found = 0;
        for (k = 0; k < RL_N_CATEGORIES; ++k) {
            if (categories[i] != NULL && strcmp(categories[i], RL_CATEGORY_NAMES[k]) == 0) {
                c->log_on[k] = loggingOn ? 1 : 0;
                found = 1;
            }
        }
        if (!found) {
            rl_error(c, "fmi2SetDebugLogging: unknown log category '%s' (known: logStatusWarning, "
                        "logStatusError, logCalls)", categories[i] ? categories[i] : "(null)");
            return fmi2Error;
        }
    }
    return fmi2OK;
}

FMI2_Export fmi2Component fmi2Instantiate(fmi2String instanceName, fmi2Type fmuType,
                                          fmi2String fmuGUID, fmi2String fmuResourceLocation,
                                          const fmi2CallbackFunctions *functions,
                                          fmi2Boolean visible, fmi2Boolean loggingOn) {
    RLInstance tmp, *c;
    size_t n;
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
    tmp.logger = functions->logger;
    tmp.env = functions->componentEnvironment;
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
    c = (RLInstance *)functions->allocateMemory(1, sizeof(RLInstance));
    if (c == NULL) {
        rl_error(&tmp, "fmi2Instantiate: out of memory");
        return NULL;
    }
    memset(c, 0, sizeof *c);
    c->magic = RL_MAGIC;
    c->type = fmuType;
    c->logger = functions->logger;
    c->alloc = functions->allocateMemory;
    c->dealloc = functions->freeMemory;
    c->env = functions->componentEnvironment;
    c->log_on[RL_CAT_ERROR] = c->log_on[RL_CAT_WARNING] = 1;
    c->log_on[RL_CAT_CALLS] = loggingOn ? 1 : 0;
    n = strlen(instanceName) + 1;
    c->name = (char *)rl_calloc(c, n, 1);
    if (c->name == NULL) {
        rl_error(&tmp, "fmi2Instantiate: out of memory");
        c->magic = 0;
        c->dealloc(c);
        return NULL;
    }
    memcpy(c->name, instanceName, n);
    rl_reset_data(c);
    if (rl_model_setup(c) != 0) {
        rl_error(&tmp, "fmi2Instantiate: out of memory for the model's work space");
        rl_model_teardown(c);
        rl_free(c, c->name);
        c->magic = 0;
        c->dealloc(c);
        return NULL;
    }
    rl_trace(c, "fmi2Instantiate: %s (%s)", RL_MODEL_NAME,
             fmuType == fmi2ModelExchange ? "Model Exchange" : "Co-Simulation");
    return (fmi2Component)c;
}

FMI2_Export void fmi2FreeInstance(fmi2Component comp) {
    RLInstance *c = rl_instance(comp);
    if (c == NULL) return;
    rl_trace(c, "fmi2FreeInstance");
    rl_model_teardown(c);
    rl_free(c, c->name);
    c->magic = 0;
    c->dealloc(c);
}

FMI2_Export fmi2Status fmi2SetupExperiment(fmi2Component comp, fmi2Boolean toleranceDefined,
                                           fmi2Real tolerance, fmi2Real startTime,
                                           fmi2Boolean stopTimeDefined, fmi2Real stopTime) {
    RLInstance *c = rl_instance(comp);
    (void)toleranceDefined;
    (void)tolerance;
    if (c == NULL) return fmi2Error;
    if (!rl_allowed(c, "fmi2SetupExperiment", RL_MODE_INSTANTIATED)) return fmi2Error;
    if (!rl_finite(startTime) || (stopTimeDefined && !rl_finite(stopTime))) {
        rl_error(c, "fmi2SetupExperiment: start and stop times must be finite (got %g, %g)",
                 startTime, stopTime);
        return fmi2Error;
    }
    if (stopTimeDefined && stopTime < startTime) {
        rl_error(c, "fmi2SetupExperiment: stopTime %g < startTime %g", stopTime, startTime);
        return fmi2Error;
    }
    c->d.start_time = startTime;
    c->d.time = startTime;
    c->d.stop_time_defined = stopTimeDefined ? 1 : 0;
    c->d.stop_time = stopTime;
    c->d.dirty = 1;
    rl_trace(c, "fmi2SetupExperiment: startTime %g", startTime);
    return fmi2OK;
}

FMI2_Export fmi2Status fmi2EnterInitializationMode(fmi2Component comp) {
    RLInstance *c = rl_instance(comp);
    if (c == NULL) return fmi2Error;
    if (!rl_allowed(c, "fmi2EnterInitializationMode", RL_MODE_INSTANTIATED)) return fmi2Error;
    c->d.mode = RL_MODE_INIT;
    c->d.dirty = 1;
    rl_trace(c, "fmi2EnterInitializationMode");
    return fmi2OK;
}

FMI2_Export fmi2Status fmi2ExitInitializationMode(fmi2Component comp) {
    RLInstance *c = rl_instance(comp);
    if (c == NULL) return fmi2Error;
    if (!rl_allowed(c, "fmi2ExitInitializationMode", RL_MODE_INIT)) return fmi2Error;
    if (rl_model_check(c) != 0) return fmi2Error; /* logged; stays in initialization mode */
    c->d.mode = c->type == fmi2ModelExchange ? RL_MODE_EVENT : RL_MODE_STEP;
    c->d.dirty = 1;
    rl_trace(c, "fmi2ExitInitializationMode");
    return fmi2OK;
}

FMI2_Export fmi2Status fmi2Terminate(fmi2Component comp) {
    RLInstance *c = rl_instance(comp);
    if (c == NULL) return fmi2Error;
    if (!rl_allowed(c, "fmi2Terminate", RL_MODE_RUNNING)) return fmi2Error;
    c->d.mode = RL_MODE_TERMINATED;
    rl_trace(c, "fmi2Terminate at t = %g", c->d.time);
    return fmi2OK;
}

FMI2_Export fmi2Status fmi2Reset(fmi2Component comp) {
    RLInstance *c = rl_instance(comp);
    if (c == NULL) return fmi2Error;
    rl_reset_data(c);
    rl_trace(c, "fmi2Reset");
    return fmi2OK;
}

/* ------------------------------------------------------------- get and set */

#define RL_GET_MODES (RL_MODE_INIT | RL_MODE_RUNNING | RL_MODE_TERMINATED | RL_MODE_ERROR)

FMI2_Export fmi2Status fmi2GetReal(fmi2Component comp, const fmi2ValueReference vr[], size_t nvr,
                                   fmi2Real value[]) {
    RLInstance *c = rl_instance(comp);
    fmi2Status status = fmi2OK;
    size_t i;
    int need = 0;
    if (c == NULL) return fmi2Error;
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
        if (RL_REALS[vr[i]].causality == RL_OUTPUT || RL_REALS[vr[i]].causality == RL_DERIVATIVE)
            need = 1;
    }
    /* in the error state: the stored values, for inspection */
    if (need && c->d.mode != RL_MODE_ERROR) status = rl_compute(c);
    for (i = 0; i < nvr; ++i) {
        int cz = RL_REALS[vr[i]].causality;
        value[i] = (status != fmi2OK && (cz == RL_OUTPUT || cz == RL_DERIVATIVE)) ? NAN : c->d.r[vr[i]];
    }
    return status;
}

FMI2_Export fmi2Status fmi2SetReal(fmi2Component comp, const fmi2ValueReference vr[], size_t nvr,
                                   const fmi2Real value[]) {
    RLInstance *c = rl_instance(comp);
    size_t i;
    if (c == NULL) return fmi2Error;
    if (nvr == 0) return fmi2OK;
    if (!rl_allowed(c, "fmi2SetReal", RL_MODE_INSTANTIATED | RL_MODE_INIT | RL_MODE_RUNNING))
        return fmi2Error;
    if (vr == NULL || value == NULL) {
        rl_error(c, "fmi2SetReal: NULL vr or value array");
        return fmi2Error;
    }
    /* validate everything first: a refused call changes nothing */
    for (i = 0; i < nvr; ++i) {
        const RLRealInfo *info;
        if (vr[i] >= RL_N_REAL) {
            rl_error(c, "fmi2SetReal: unknown value reference %u", (unsigned)vr[i]);
            return fmi2Error;
        }
        info = &RL_REALS[vr[i]];
        if (!rl_settable(c, info->name, info->causality, info->variability)) return fmi2Error;
        if (c->d.mode == RL_MODE_CONT && info->causality == RL_PARAMETER) {
            rl_error(c, "%s: parameters cannot be set in continuous-time mode", info->name);
            return fmi2Error;
        }
        if (!rl_check_value(c, info, value[i])) return fmi2Error;
    }
    for (i = 0; i < nvr; ++i) {
        if (c->d.r[vr[i]] != value[i]) c->d.dirty = 1;
        c->d.r[vr[i]] = value[i];
    }
    return fmi2OK;
}

FMI2_Export fmi2Status fmi2GetInteger(fmi2Component comp, const fmi2ValueReference vr[],
                                      size_t nvr, fmi2Integer value[]) {
    RLInstance *c = rl_instance(comp);
    (void)vr;
    (void)value;
    if (c == NULL) return fmi2Error;
    if (nvr == 0) return fmi2OK;
    rl_error(c, "fmi2GetInteger: this FMU has no Integer variables (value reference %u)",
             vr ? (unsigned)vr[0] : 0u);
    return fmi2Error;
}

FMI2_Export fmi2Status fmi2SetInteger(fmi2Component comp, const fmi2ValueReference vr[],
                                      size_t nvr, const fmi2Integer value[]) {
    RLInstance *c = rl_instance(comp);
    (void)vr;
    (void)value;
    if (c == NULL) return fmi2Error;
    if (nvr == 0) return fmi2OK;
    rl_error(c, "fmi2SetInteger: this FMU has no Integer variables (value reference %u)",
             vr ? (unsigned)vr[0] : 0u);
    return fmi2Error;
}

FMI2_Export fmi2Status fmi2GetBoolean(fmi2Component comp, const fmi2ValueReference vr[],
                                      size_t nvr, fmi2Boolean value[]) {
    RLInstance *c = rl_instance(comp);
    size_t i;
    if (c == NULL) return fmi2Error;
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
    RLInstance *c = rl_instance(comp);
    size_t i;
    if (c == NULL) return fmi2Error;
    if (nvr == 0) return fmi2OK;
    if (!rl_allowed(c, "fmi2SetBoolean", RL_MODE_INSTANTIATED | RL_MODE_INIT | RL_MODE_RUNNING))
        return fmi2Error;
    if (vr == NULL || value == NULL) {
        rl_error(c, "fmi2SetBoolean: NULL vr or value array");
        return fmi2Error;
    }
    for (i = 0; i < nvr; ++i) {
        if (vr[i] >= RL_N_BOOL) {
            rl_error(c, "fmi2SetBoolean: unknown value reference %u", (unsigned)vr[i]);
            return fmi2Error;
        }
#if RL_N_BOOL > 0
        if (!rl_settable(c, RL_BOOLS[vr[i]].name, RL_PARAMETER, RL_BOOLS[vr[i]].variability))
            return fmi2Error;
        if (c->d.mode == RL_MODE_CONT) {
            rl_error(c, "%s: parameters cannot be set in continuous-time mode", RL_BOOLS[vr[i]].name);
            return fmi2Error;
        }
#endif
    }
    for (i = 0; i < nvr; ++i) {
        int v = value[i] ? 1 : 0;
        if (c->d.b[vr[i]] != v) c->d.dirty = 1;
        c->d.b[vr[i]] = v;
    }
    return fmi2OK;
}

FMI2_Export fmi2Status fmi2GetString(fmi2Component comp, const fmi2ValueReference vr[], size_t nvr,
                                     fmi2String value[]) {
    RLInstance *c = rl_instance(comp);
    (void)value;
    if (c == NULL) return fmi2Error;
    if (nvr == 0) return fmi2OK;
    rl_error(c, "fmi2GetString: this FMU has no String variables (value reference %u)",
             vr ? (unsigned)vr[0] : 0u);
    return fmi2Error;
}

FMI2_Export fmi2Status fmi2SetString(fmi2Component comp, const fmi2ValueReference vr[], size_t nvr,
                                     const fmi2String value[]) {
    RLInstance *c = rl_instance(comp);
    (void)value;
    if (c == NULL) return fmi2Error;
    if (nvr == 0) return fmi2OK;
    rl_error(c, "fmi2SetString: this FMU has no String variables (value reference %u)",
             vr ? (unsigned)vr[0] : 0u);
    return fmi2Error;
}

/* --------------------------------------------------------------- FMU state */

FMI2_Export fmi2Status fmi2GetFMUstate(fmi2Component comp, fmi2FMUstate *FMUstate) {
    RLInstance *c = rl_instance(comp);
    RLState *s;
    if (c == NULL) return fmi2Error;
    if (FMUstate == NULL) {
        rl_error(c, "fmi2GetFMUstate: FMUstate is NULL");
        return fmi2Error;
    }
    s = (RLState *)*FMUstate;
    if (s != NULL && s->magic != RL_STATE_MAGIC) {
        rl_error(c, "fmi2GetFMUstate: *FMUstate is not NULL and not a state of this FMU");
        return fmi2Error;
    }
    if (s == NULL) {
        s = (RLState *)rl_calloc(c, 1, sizeof(RLState));
        if (s == NULL) {
            rl_error(c, "fmi2GetFMUstate: out of memory");
            return fmi2Error;
        }
        s->magic = RL_STATE_MAGIC;
    }
    memcpy(&s->d, &c->d, sizeof c->d);
    *FMUstate = (fmi2FMUstate)s;
    return fmi2OK;
}

FMI2_Export fmi2Status fmi2SetFMUstate(fmi2Component comp, fmi2FMUstate FMUstate) {
    RLInstance *c = rl_instance(comp);
    RLState *s = (RLState *)FMUstate;
    if (c == NULL) return fmi2Error;
    if (s == NULL || s->magic != RL_STATE_MAGIC) {
        rl_error(c, "fmi2SetFMUstate: not a state of this FMU");
        return fmi2Error;
    }
    memcpy(&c->d, &s->d, sizeof c->d);
    return fmi2OK;
}

FMI2_Export fmi2Status fmi2FreeFMUstate(fmi2Component comp, fmi2FMUstate *FMUstate) {
    RLInstance *c = rl_instance(comp);
    RLState *s;
    if (c == NULL) return fmi2Error;
    if (FMUstate == NULL) {
        rl_error(c, "fmi2FreeFMUstate: FMUstate is NULL");
        return fmi2Error;
    }
    s = (RLState *)*FMUstate;
    if (s == NULL) return fmi2OK;
    if (s->magic != RL_STATE_MAGIC) {
        rl_error(c, "fmi2FreeFMUstate: not a state of this FMU");
        return fmi2Error;
    }
    s->magic = 0;
    rl_free(c, s);
    *FMUstate = NULL;
    return fmi2OK;
}

/* serialized layout: tag (20 bytes, NUL padded), GUID (40 bytes, NUL padded),
 * sizeof(RLData) as 8 bytes, then RLData */
#define RL_SER_TAG_LEN 20
#define RL_SER_GUID_LEN 40
#define RL_SER_HEADER (RL_SER_TAG_LEN + RL_SER_GUID_LEN + 8)

static void rl_ser_header(char *h) {
    unsigned long long n = (unsigned long long)sizeof(RLData);
    int i;
    memset(h, 0, RL_SER_HEADER);
    strncpy(h, RL_SERIAL_TAG, RL_SER_TAG_LEN - 1);
    strncpy(h + RL_SER_TAG_LEN, RL_GUID, RL_SER_GUID_LEN - 1);
    for (i = 0; i < 8; ++i) h[RL_SER_TAG_LEN + RL_SER_GUID_LEN + i] = (char)((n >> (8 * i)) & 0xff);
}

FMI2_Export fmi2Status fmi2SerializedFMUstateSize(fmi2Component comp, fmi2FMUstate FMUstate,
                                                  size_t *size) {
    RLInstance *c = rl_instance(comp);
    RLState *s = (RLState *)FMUstate;
    if (c == NULL) return fmi2Error;
    if (s == NULL || s->magic != RL_STATE_MAGIC || size == NULL) {
        rl_error(c, "fmi2SerializedFMUstateSize: not a state of this FMU (or size is NULL)");
        return fmi2Error;
    }
    *size = RL_SER_HEADER + sizeof(RLData);
    return fmi2OK;
}

FMI2_Export fmi2Status fmi2SerializeFMUstate(fmi2Component comp, fmi2FMUstate FMUstate,
                                             fmi2Byte serializedState[], size_t size) {
    RLInstance *c = rl_instance(comp);
    RLState *s = (RLState *)FMUstate;
    if (c == NULL) return fmi2Error;
    if (s == NULL || s->magic != RL_STATE_MAGIC || serializedState == NULL) {
        rl_error(c, "fmi2SerializeFMUstate: not a state of this FMU (or buffer is NULL)");
        return fmi2Error;
    }
    if (size < RL_SER_HEADER + sizeof(RLData)) {
        rl_error(c, "fmi2SerializeFMUstate: buffer of %u bytes is too small (need %u)",
                 (unsigned)size, (unsigned)(RL_SER_HEADER + sizeof(RLData)));
        return fmi2Error;
    }
    rl_ser_header((char *)serializedState);
    memcpy(serializedState + RL_SER_HEADER, &s->d, sizeof(RLData));
    return fmi2OK;
}

FMI2_Export fmi2Status fmi2DeSerializeFMUstate(fmi2Component comp, const fmi2Byte serializedState[],
                                               size_t size, fmi2FMUstate *FMUstate) {
    RLInstance *c = rl_instance(comp);
    char header[RL_SER_HEADER];
    RLState *s;
    RLData d;
    if (c == NULL) return fmi2Error;
    if (serializedState == NULL || FMUstate == NULL) {
        rl_error(c, "fmi2DeSerializeFMUstate: NULL argument");
        return fmi2Error;
    }
    rl_ser_header(header);
    if (size != RL_SER_HEADER + sizeof(RLData) ||
        memcmp(serializedState, header, RL_SER_HEADER) != 0) {
        rl_error(c, "fmi2DeSerializeFMUstate: the %u bytes are not a serialized state of this FMU "
                    "(wrong size, format or GUID)", (unsigned)size);
        return fmi2Error;
    }
    memcpy(&d, serializedState + RL_SER_HEADER, sizeof d);
    if (d.mode != RL_MODE_INSTANTIATED && d.mode != RL_MODE_INIT && d.mode != RL_MODE_EVENT &&
        d.mode != RL_MODE_CONT && d.mode != RL_MODE_STEP && d.mode != RL_MODE_TERMINATED &&
        d.mode != RL_MODE_ERROR) {
        rl_error(c, "fmi2DeSerializeFMUstate: corrupt state (mode %d)", d.mode);
        return fmi2Error;
    }
    s = (RLState *)*FMUstate;
    if (s != NULL && s->magic != RL_STATE_MAGIC) {
        rl_error(c, "fmi2DeSerializeFMUstate: *FMUstate is not NULL and not a state of this FMU");
        return fmi2Error;
    }
    if (s == NULL) {
        s = (RLState *)rl_calloc(c, 1, sizeof(RLState));
        if (s == NULL) {
            rl_error(c, "fmi2DeSerializeFMUstate: out of memory");
            return fmi2Error;
        }
        s->magic = RL_STATE_MAGIC;
    }
    memcpy(&s->d, &d, sizeof d);
    *FMUstate = (fmi2FMUstate)s;
    return fmi2OK;
}

FMI2_Export fmi2Status fmi2GetDirectionalDerivative(fmi2Component comp,
                                                    const fmi2ValueReference vUnknown_ref[],
                                                    size_t nUnknown,
                                                    const fmi2ValueReference vKnown_ref[],
                                                    size_t nKnown, const fmi2Real dvKnown[],
                                                    fmi2Real dvUnknown[]) {
    (void)vUnknown_ref;
    (void)nUnknown;
    (void)vKnown_ref;
    (void)nKnown;
    (void)dvKnown;
    (void)dvUnknown;
    return rl_unsupported(comp, "fmi2GetDirectionalDerivative (providesDirectionalDerivative=false)");
}

/* ---------------------------------------------------------- Model Exchange */

FMI2_Export fmi2Status fmi2EnterEventMode(fmi2Component comp) {
    RLInstance *c = rl_instance(comp);
    if (c == NULL) return fmi2Error;
    if (!rl_only(c, "fmi2EnterEventMode", fmi2ModelExchange)) return fmi2Error;
    if (!rl_allowed(c, "fmi2EnterEventMode", RL_MODE_EVENT | RL_MODE_CONT)) return fmi2Error;
    c->d.mode = RL_MODE_EVENT;
    return fmi2OK;
}

FMI2_Export fmi2Status fmi2NewDiscreteStates(fmi2Component comp, fmi2EventInfo *eventInfo) {
    RLInstance *c = rl_instance(comp);
    if (c == NULL) return fmi2Error;
    if (!rl_only(c, "fmi2NewDiscreteStates", fmi2ModelExchange)) return fmi2Error;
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
    RLInstance *c = rl_instance(comp);
    if (c == NULL) return fmi2Error;
    if (!rl_only(c, "fmi2EnterContinuousTimeMode", fmi2ModelExchange)) return fmi2Error;
    if (!rl_allowed(c, "fmi2EnterContinuousTimeMode", RL_MODE_EVENT)) return fmi2Error;
    c->d.mode = RL_MODE_CONT;
    return fmi2OK;
}

FMI2_Export fmi2Status fmi2CompletedIntegratorStep(fmi2Component comp,
                                                   fmi2Boolean noSetFMUStatePriorToCurrentPoint,
                                                   fmi2Boolean *enterEventMode,
                                                   fmi2Boolean *terminateSimulation) {
    RLInstance *c = rl_instance(comp);
    (void)noSetFMUStatePriorToCurrentPoint;
    if (c == NULL) return fmi2Error;
    if (!rl_only(c, "fmi2CompletedIntegratorStep", fmi2ModelExchange)) return fmi2Error;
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
    RLInstance *c = rl_instance(comp);
    if (c == NULL) return fmi2Error;
    if (!rl_only(c, "fmi2SetTime", fmi2ModelExchange)) return fmi2Error;
    if (!rl_allowed(c, "fmi2SetTime", RL_MODE_INSTANTIATED | RL_MODE_INIT | RL_MODE_EVENT | RL_MODE_CONT))
        return fmi2Error;
    if (!rl_finite(time)) {
        rl_error(c, "fmi2SetTime: time %g is not finite", time);
        return fmi2Error;
    }
    if (c->d.time != time) c->d.dirty = 1;
    c->d.time = time;
    return fmi2OK;
}

FMI2_Export fmi2Status fmi2SetContinuousStates(fmi2Component comp, const fmi2Real x[], size_t nx) {
    RLInstance *c = rl_instance(comp);
    size_t i;
    if (c == NULL) return fmi2Error;
    if (!rl_only(c, "fmi2SetContinuousStates", fmi2ModelExchange)) return fmi2Error;
    if (!rl_allowed(c, "fmi2SetContinuousStates", RL_MODE_EVENT | RL_MODE_CONT)) return fmi2Error;
    if (nx != RL_N_STATES) {
        rl_error(c, "fmi2SetContinuousStates: nx = %u, but the FMU has %u states", (unsigned)nx,
                 (unsigned)RL_N_STATES);
        return fmi2Error;
    }
    if (nx == 0) return fmi2OK;
    if (x == NULL) {
        rl_error(c, "fmi2SetContinuousStates: x is NULL");
        return fmi2Error;
    }
    for (i = 0; i < nx; ++i) {
        if (!rl_finite(x[i])) {
            rl_error(c, "fmi2SetContinuousStates: state %u (%s) is not finite", (unsigned)i,
                     RL_REALS[RL_VR_STATES + i].name);
            return fmi2Error;
        }
    }
    for (i = 0; i < nx; ++i) c->d.r[RL_VR_STATES + i] = x[i];
    c->d.dirty = 1;
    return fmi2OK;
}

#define RL_ME_QUERY (RL_MODE_INIT | RL_MODE_EVENT | RL_MODE_CONT | RL_MODE_TERMINATED | RL_MODE_ERROR)

FMI2_Export fmi2Status fmi2GetDerivatives(fmi2Component comp, fmi2Real derivatives[], size_t nx) {
    RLInstance *c = rl_instance(comp);
    fmi2Status status;
    size_t i;
    if (c == NULL) return fmi2Error;
    if (!rl_only(c, "fmi2GetDerivatives", fmi2ModelExchange)) return fmi2Error;
    if (!rl_allowed(c, "fmi2GetDerivatives", RL_ME_QUERY)) return fmi2Error;
    if (nx != RL_N_STATES) {
        rl_error(c, "fmi2GetDerivatives: nx = %u, but the FMU has %u states", (unsigned)nx,
                 (unsigned)RL_N_STATES);
        return fmi2Error;
    }
    if (nx == 0) return fmi2OK;
    if (derivatives == NULL) {
        rl_error(c, "fmi2GetDerivatives: derivatives is NULL");
        return fmi2Error;
    }
    status = c->d.mode == RL_MODE_ERROR ? fmi2OK : rl_compute(c);
    for (i = 0; i < nx; ++i) derivatives[i] = status == fmi2OK ? c->d.r[RL_VR_DERIVATIVES + i] : NAN;
    return status;
}

FMI2_Export fmi2Status fmi2GetEventIndicators(fmi2Component comp, fmi2Real eventIndicators[],
                                              size_t ni) {
    RLInstance *c = rl_instance(comp);
    (void)eventIndicators;
    if (c == NULL) return fmi2Error;
    if (!rl_only(c, "fmi2GetEventIndicators", fmi2ModelExchange)) return fmi2Error;
    if (!rl_allowed(c, "fmi2GetEventIndicators", RL_ME_QUERY)) return fmi2Error;
    if (ni != 0) {
        rl_error(c, "fmi2GetEventIndicators: ni = %u, but the FMU has no event indicators",
                 (unsigned)ni);
        return fmi2Error;
    }
    return fmi2OK;
}

FMI2_Export fmi2Status fmi2GetContinuousStates(fmi2Component comp, fmi2Real x[], size_t nx) {
    RLInstance *c = rl_instance(comp);
    size_t i;
    if (c == NULL) return fmi2Error;
    if (!rl_only(c, "fmi2GetContinuousStates", fmi2ModelExchange)) return fmi2Error;
    if (!rl_allowed(c, "fmi2GetContinuousStates", RL_ME_QUERY)) return fmi2Error;
    if (nx != RL_N_STATES) {
        rl_error(c, "fmi2GetContinuousStates: nx = %u, but the FMU has %u states", (unsigned)nx,
                 (unsigned)RL_N_STATES);
        return fmi2Error;
    }
    if (nx == 0) return fmi2OK;
    if (x == NULL) {
        rl_error(c, "fmi2GetContinuousStates: x is NULL");
        return fmi2Error;
    }
    for (i = 0; i < nx; ++i) x[i] = c->d.r[RL_VR_STATES + i];
    return fmi2OK;
}

FMI2_Export fmi2Status fmi2GetNominalsOfContinuousStates(fmi2Component comp, fmi2Real x_nominal[],
                                                         size_t nx) {
    RLInstance *c = rl_instance(comp);
    size_t i;
    if (c == NULL) return fmi2Error;
    if (!rl_only(c, "fmi2GetNominalsOfContinuousStates", fmi2ModelExchange)) return fmi2Error;
    if (!rl_allowed(c, "fmi2GetNominalsOfContinuousStates", RL_MODE_INSTANTIATED | RL_ME_QUERY))
        return fmi2Error;
    if (nx != RL_N_STATES) {
        rl_error(c, "fmi2GetNominalsOfContinuousStates: nx = %u, but the FMU has %u states",
                 (unsigned)nx, (unsigned)RL_N_STATES);
        return fmi2Error;
    }
    if (nx == 0) return fmi2OK;
    if (x_nominal == NULL) {
        rl_error(c, "fmi2GetNominalsOfContinuousStates: x_nominal is NULL");
        return fmi2Error;
    }
    for (i = 0; i < nx; ++i) x_nominal[i] = 1.0;
    return fmi2OK;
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
    return rl_unsupported(comp, "fmi2SetRealInputDerivatives (canInterpolateInputs=false)");
}

FMI2_Export fmi2Status fmi2GetRealOutputDerivatives(fmi2Component comp,
                                                    const fmi2ValueReference vr[], size_t nvr,
                                                    const fmi2Integer order[], fmi2Real value[]) {
    (void)vr;
    (void)nvr;
    (void)order;
    (void)value;
    return rl_unsupported(comp, "fmi2GetRealOutputDerivatives (maxOutputDerivativeOrder=0)");
}

FMI2_Export fmi2Status fmi2DoStep(fmi2Component comp, fmi2Real currentCommunicationPoint,
                                  fmi2Real communicationStepSize,
                                  fmi2Boolean noSetFMUStatePriorToCurrentCommunicationPoint) {
    RLInstance *c = rl_instance(comp);
    double t = currentCommunicationPoint, h = communicationStepSize, tol;
    (void)noSetFMUStatePriorToCurrentCommunicationPoint;
    if (c == NULL) return fmi2Error;
    if (!rl_only(c, "fmi2DoStep", fmi2CoSimulation)) return fmi2Error;
    if (!rl_allowed(c, "fmi2DoStep", RL_MODE_STEP)) return fmi2Error;
    if (!rl_finite(t) || !rl_finite(h) || h < 0.0) {
        rl_error(c, "fmi2DoStep: communication point %g and step size %g must be finite, the step "
                    ">= 0", t, h);
        return fmi2Error;
    }
    /* masters that count time in integer nanoseconds (libcosim) or accumulate it
     * in floating point (ecos) differ from our sum by round-off only */
    tol = 1e-9 * (fabs(c->d.time) > 1.0 ? fabs(c->d.time) : 1.0);
    if (fabs(t - c->d.time) > tol) {
        rl_error(c, "fmi2DoStep: currentCommunicationPoint = %.17g, but the FMU is at t = %.17g",
                 t, c->d.time);
        return fmi2Error;
    }
    if (h == 0.0) return fmi2OK;
    if (rl_model_step(c, t, h) != 0) {
        c->d.mode = RL_MODE_ERROR;
        return fmi2Error; /* logged by the model */
    }
    c->d.time = t + h;
    c->d.dirty = 1;
    return fmi2OK;
}

FMI2_Export fmi2Status fmi2CancelStep(fmi2Component comp) {
    return rl_unsupported(comp, "fmi2CancelStep (canRunAsynchronuously=false)");
}

FMI2_Export fmi2Status fmi2GetStatus(fmi2Component comp, const fmi2StatusKind s, fmi2Status *value) {
    (void)s;
    (void)value;
    return rl_unsupported(comp, "fmi2GetStatus (fmi2DoStep never returns fmi2Pending)");
}

FMI2_Export fmi2Status fmi2GetRealStatus(fmi2Component comp, const fmi2StatusKind s, fmi2Real *value) {
    (void)s;
    (void)value;
    return rl_unsupported(comp, "fmi2GetRealStatus (fmi2DoStep never returns fmi2Discard)");
}

FMI2_Export fmi2Status fmi2GetIntegerStatus(fmi2Component comp, const fmi2StatusKind s,
                                            fmi2Integer *value) {
    (void)s;
    (void)value;
    return rl_unsupported(comp, "fmi2GetIntegerStatus");
}

FMI2_Export fmi2Status fmi2GetBooleanStatus(fmi2Component comp, const fmi2StatusKind s,
                                            fmi2Boolean *value) {
    (void)s;
    (void)value;
    return rl_unsupported(comp, "fmi2GetBooleanStatus (fmi2DoStep never returns fmi2Discard)");
}

FMI2_Export fmi2Status fmi2GetStringStatus(fmi2Component comp, const fmi2StatusKind s,
                                           fmi2String *value) {
    (void)s;
    (void)value;
    return rl_unsupported(comp, "fmi2GetStringStatus");
}
