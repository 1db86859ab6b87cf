/* rodlift FMU core: everything the FMI 2.0 and FMI 3.0 wrappers share (instance,
 * state machine, logging, value checks, work space, FMU state and its
 * serialization, directional and adjoint derivatives, the Co-Simulation step).
 *
 * Included by exactly one wrapper (rodlift_fmi2.c or rodlift_fmi3.c), which
 * first defines `RLHost` (its callbacks) and afterwards the three functions
 * rl_host_log, rl_host_calloc and rl_host_free declared below. The generated
 * rodlift_config.h picks the component (RL_COMPONENT_CONTROLLER or
 * RL_COMPONENT_PLANT), whose model (rodlift_controller.h, rodlift_plant.h)
 * implements:
 *   rl_model_setup    size and allocate the work space (rl_work_need, rl_work_alloc)
 *   rl_model_compute  outputs and state derivatives from inputs, states, parameters
 *   rl_model_check    consistency checks when initialization ends
 *   rl_model_step     advance the continuous states over a Co-Simulation step
 *   rl_model_forward  Jacobian-vector product of the unknowns (outputs, derivatives)
 *   rl_model_reverse  transposed-Jacobian-vector product onto the knowns
 * The core works on RL_N_STATES continuous states of any component (the plant's
 * 20 today; a controller with internal states fits the same way: states and
 * derivatives in the variable table, integration in rl_model_step).
 *
 * Status codes are those of fmi2Status and fmi3Status, which agree from OK to
 * Fatal.
 */
#ifndef RODLIFT_CORE_H
#define RODLIFT_CORE_H

#include <math.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdio.h>
#include <string.h>

#include "rodlift_types.h"
#include "rodlift_config.h"

enum { RL_OK = 0, RL_WARNING = 1, RL_DISCARD = 2, RL_ERROR = 3, RL_FATAL = 4 };

enum {
    RL_MODE_INSTANTIATED = 1 << 0,
    RL_MODE_INIT = 1 << 1,
    RL_MODE_EVENT = 1 << 2,      /* ME; FMI 3 CS with eventModeUsed */
    RL_MODE_CONT = 1 << 3,       /* ME */
    RL_MODE_STEP = 1 << 4,       /* CS: step complete (FMI 2), Step Mode (FMI 3) */
    RL_MODE_TERMINATED = 1 << 5,
    RL_MODE_ERROR = 1 << 6
};
#define RL_MODE_ANY 0x7f
#define RL_MODE_RUNNING (RL_MODE_EVENT | RL_MODE_CONT | RL_MODE_STEP)
#define RL_GET_MODES (RL_MODE_INIT | RL_MODE_RUNNING | RL_MODE_TERMINATED | RL_MODE_ERROR)
#define RL_SET_MODES (RL_MODE_INSTANTIATED | RL_MODE_INIT | RL_MODE_RUNNING)
#define RL_ME_QUERY (RL_MODE_INIT | RL_MODE_EVENT | RL_MODE_CONT | RL_MODE_TERMINATED | RL_MODE_ERROR)
#define RL_DERIVATIVE_MODES (RL_MODE_INIT | RL_MODE_RUNNING | RL_MODE_TERMINATED)

#define RL_MAGIC 0x524c4946u       /* instance */
#define RL_STATE_MAGIC 0x524c5354u /* FMU state */
#define RL_SERIAL_TAG "rodlift-fmu-state-1"

#if RL_N_BOOL > 0
#define RL_N_BOOL_ALLOC RL_N_BOOL
#else
#define RL_N_BOOL_ALLOC 1
#endif

/* The complete, pointer-free state of an instance: what GetFMUstate copies and
 * SerializeFMUstate writes. */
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
    int cs;              /* 1: Co-Simulation, 0: Model Exchange */
    int event_mode_used; /* FMI 3 Co-Simulation: the importer uses Event Mode */
    RLData d;
    char *name;
    RLHost host;
    int log_on[RL_N_CATEGORIES];
    /* model work buffers (allocated by rl_model_setup) */
    const double **arg;
    double **res;
    long long *iw;
    double *w;
    double *scratch;
    /* directional / adjoint derivatives: seed and sensitivity over all Reals */
    double *seed;
    double *sens;
} RLInstance;

typedef struct {
    unsigned int magic;
    RLData d;
} RLState;

/* provided by the wrapper */
static void rl_host_log(RLInstance *c, int status, const char *category, const char *message);
static void *rl_host_calloc(RLInstance *c, size_t n, size_t size);
static void rl_host_free(RLInstance *c, void *p);

/* ------------------------------------------------------------ small helpers */

static void rl_vlog(RLInstance *c, int status, int category, const char *fmt, va_list ap) {
    char buf[1024];
    size_t i;
    if (c == NULL || !c->log_on[category]) return;
    vsnprintf(buf, sizeof buf, fmt, ap);
    for (i = 0; buf[i]; ++i)
        if (buf[i] == '%') buf[i] = '#'; /* the logger may treat the message as a format */
    rl_host_log(c, status, RL_CATEGORY_NAMES[category], buf);
}

static void rl_error(RLInstance *c, const char *fmt, ...) {
    va_list ap;
    va_start(ap, fmt);
    rl_vlog(c, RL_ERROR, RL_CAT_ERROR, fmt, ap);
    va_end(ap);
}

static void rl_trace(RLInstance *c, const char *fmt, ...) {
    va_list ap;
    if (!c->log_on[RL_CAT_CALLS]) return;
    va_start(ap, fmt);
    rl_vlog(c, RL_OK, RL_CAT_CALLS, fmt, ap);
    va_end(ap);
}

static void *rl_calloc(RLInstance *c, size_t n, size_t size) {
    if (n == 0) n = 1;
    return rl_host_calloc(c, n, size);
}

static void rl_free(RLInstance *c, void *p) {
    if (p != NULL) rl_host_free(c, p);
}

static const char *rl_mode_name(int mode) {
    switch (mode) {
    case RL_MODE_INSTANTIATED: return "instantiated";
    case RL_MODE_INIT: return "initialization mode";
    case RL_MODE_EVENT: return "event mode";
    case RL_MODE_CONT: return "continuous-time mode";
    case RL_MODE_STEP: return "step mode";
    case RL_MODE_TERMINATED: return "terminated";
    case RL_MODE_ERROR: return "error";
    default: return "unknown";
    }
}

/* The instance behind p, checked; NULL (and no call possible) if p is not one. */
static RLInstance *rl_instance(void *p) {
    RLInstance *inst = (RLInstance *)p;
    if (inst == NULL || inst->magic != RL_MAGIC) return NULL;
    return inst;
}

/* Allowed in the current mode? Logs and returns 0 if not. */
static int rl_allowed(RLInstance *c, const char *function, int modes) {
    if (c->d.mode & modes) return 1;
    rl_error(c, "%s is not allowed in state '%s' (FMI state machine)", function,
             rl_mode_name(c->d.mode));
    return 0;
}

/* cs = 1: a Co-Simulation function; 0: a Model Exchange function */
static int rl_only(RLInstance *c, const char *function, int cs) {
    if (c->cs == cs) return 1;
    rl_error(c, "%s is a %s function; this instance was instantiated for %s", function,
             cs ? "Co-Simulation" : "Model Exchange", c->cs ? "Co-Simulation" : "Model Exchange");
    return 0;
}

static int rl_finite(double v) { return !isnan(v) && !isinf(v); }

static int rl_unsupported(void *p, const char *function) {
    RLInstance *c = rl_instance(p);
    if (c != NULL) rl_error(c, "%s is not supported by this FMU", function);
    return RL_ERROR;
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

/* Allocates the work space, ``scratch`` doubles and the derivative buffers; 0 on success. */
static int rl_work_alloc(RLInstance *c, const RLWork *need, size_t scratch) {
    c->arg = (const double **)rl_calloc(c, (size_t)need->arg, sizeof(double *));
    c->res = (double **)rl_calloc(c, (size_t)need->res, sizeof(double *));
    c->iw = (long long *)rl_calloc(c, (size_t)need->iw, sizeof(casadi_int));
    c->w = (double *)rl_calloc(c, (size_t)need->w, sizeof(double));
    c->scratch = (double *)rl_calloc(c, scratch, sizeof(double));
    c->seed = (double *)rl_calloc(c, RL_N_REAL, sizeof(double));
    c->sens = (double *)rl_calloc(c, RL_N_REAL, sizeof(double));
    return (c->arg && c->res && c->iw && c->w && c->scratch && c->seed && c->sens) ? 0 : 1;
}

static void rl_model_teardown(RLInstance *c) {
    rl_free(c, (void *)c->arg);
    rl_free(c, c->res);
    rl_free(c, c->iw);
    rl_free(c, c->w);
    rl_free(c, c->scratch);
    rl_free(c, c->seed);
    rl_free(c, c->sens);
    c->arg = NULL;
    c->res = NULL;
    c->iw = NULL;
    c->w = NULL;
    c->scratch = NULL;
    c->seed = NULL;
    c->sens = NULL;
}

/* ------------------------------------------------------- fixed-step integration */

#define RL_MAX_SUBSTEPS 100000000.0

/* the rate y' = f(t, y) of a component's integrated state */
typedef int (*RLRate)(RLInstance *c, double t, const double *y, double *ydot);

/* The number of equal substeps of doStep's step h, each at most integrator.max_step
 * (max_step): n = max(1, ceil(h / max_step - 1e-6)); 0 (logged) if more than 1e8. */
static long rl_substeps(RLInstance *c, double h, double max_step) {
    double ratio = h / max_step;
    long n;
    if (!(ratio < RL_MAX_SUBSTEPS)) {
        rl_error(c, "doStep: step %g needs more than 1e8 substeps of integrator.max_step = %g",
                 h, max_step);
        return 0;
    }
    n = (long)ceil(ratio - 1e-6);
    return n < 1 ? 1 : n;
}

/* One classical Runge-Kutta 4 substep of y' = rate(t, y) from t over dt, in place on
 * the n numbers y; work holds 5 n doubles. 0 on success, 1 if a rate failed. */
static int rl_rk4_substep(RLInstance *c, RLRate rate, double t, double dt, double *y, int n,
                          double *work) {
    double *yt = work, *k1 = yt + n, *k2 = k1 + n, *k3 = k2 + n, *k4 = k3 + n;
    int i;
    if (rate(c, t, y, k1) != 0) return 1;
    for (i = 0; i < n; ++i) yt[i] = y[i] + 0.5 * dt * k1[i];
    if (rate(c, t + 0.5 * dt, yt, k2) != 0) return 1;
    for (i = 0; i < n; ++i) yt[i] = y[i] + 0.5 * dt * k2[i];
    if (rate(c, t + 0.5 * dt, yt, k3) != 0) return 1;
    for (i = 0; i < n; ++i) yt[i] = y[i] + dt * k3[i];
    if (rate(c, t + dt, yt, k4) != 0) return 1;
    for (i = 0; i < n; ++i) y[i] += dt / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]);
    return 0;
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
 * the interface (Discard in ME: the integrator may retry; Error in CS). */
static int rl_compute(RLInstance *c) {
    if (!c->d.dirty) return RL_OK;
    if (rl_model_compute(c) == 0) {
        c->d.dirty = 0;
        return RL_OK;
    }
    return c->cs ? RL_ERROR : RL_DISCARD;
}

static int rl_is_computed(int causality) {
    return causality == RL_OUTPUT || causality == RL_DERIVATIVE;
}

/* ---------------------------------------------------------- instantiation */

/* Allocates and initialises an instance; NULL (logged through `tmp`) on failure.
 * `tmp` is a zeroed instance whose host is set, used for logging until then. */
static RLInstance *rl_new_instance(RLInstance *tmp, const char *function, const char *name,
                                   int cs, int logging_on) {
    RLInstance *c;
    size_t n;
    tmp->log_on[RL_CAT_ERROR] = tmp->log_on[RL_CAT_WARNING] = 1;
    c = (RLInstance *)rl_host_calloc(tmp, 1, sizeof(RLInstance));
    if (c == NULL) {
        rl_error(tmp, "%s: out of memory", function);
        return NULL;
    }
    memset(c, 0, sizeof *c);
    c->magic = RL_MAGIC;
    c->cs = cs;
    c->host = tmp->host;
    c->log_on[RL_CAT_ERROR] = c->log_on[RL_CAT_WARNING] = 1;
    c->log_on[RL_CAT_CALLS] = logging_on ? 1 : 0;
    n = strlen(name) + 1;
    c->name = (char *)rl_calloc(c, n, 1);
    if (c->name == NULL) {
        rl_error(tmp, "%s: out of memory", function);
        c->magic = 0;
        rl_host_free(tmp, c);
        return NULL;
    }
    memcpy(c->name, name, n);
    rl_reset_data(c);
    if (rl_model_setup(c) != 0) {
        rl_error(tmp, "%s: out of memory for the model's work space", function);
        rl_model_teardown(c);
        rl_free(c, c->name);
        c->magic = 0;
        rl_host_free(tmp, c);
        return NULL;
    }
    rl_trace(c, "%s: %s (%s)", function, RL_MODEL_NAME, cs ? "Co-Simulation" : "Model Exchange");
    return c;
}

static void rl_free_instance(RLInstance *c, const char *function) {
    RLHost host = c->host;
    RLInstance shell;
    rl_trace(c, "%s", function);
    rl_model_teardown(c);
    rl_free(c, c->name);
    c->magic = 0;
    memset(&shell, 0, sizeof shell);
    shell.host = host;
    rl_host_free(&shell, c);
}

static int rl_set_debug_logging(RLInstance *c, const char *function, int on, size_t n,
                                const char *const categories[]) {
    size_t i;
    int k, found;
    if (n == 0) {
        for (k = 0; k < RL_N_CATEGORIES; ++k) c->log_on[k] = on ? 1 : 0;
        return RL_OK;
    }
    if (categories == NULL) {
        rl_error(c, "%s: categories is NULL but nCategories > 0", function);
        return RL_ERROR;
    }
    for (i = 0; i < n; ++i) {
        found = 0;
        for (k = 0; k < RL_N_CATEGORIES; ++k) {
            if (categories[i] != NULL && strcmp(categories[i], RL_CATEGORY_NAMES[k]) == 0) {
                c->log_on[k] = on ? 1 : 0;
                found = 1;
            }
        }
        if (!found) {
            rl_error(c, "%s: unknown log category '%s' (known: logStatusWarning, "
                        "logStatusError, logCalls)", function,
                     categories[i] ? categories[i] : "(null)");
            return RL_ERROR;
        }
    }
    return RL_OK;
}

/* ---------------------------------------------------- experiment and modes */

static int rl_setup_experiment(RLInstance *c, const char *function, double start, int stop_defined,
                               double stop) {
    if (!rl_finite(start) || (stop_defined && !rl_finite(stop))) {
        rl_error(c, "%s: start and stop times must be finite (got %g, %g)", function, start, stop);
        return RL_ERROR;
    }
    if (stop_defined && stop < start) {
        rl_error(c, "%s: stopTime %g < startTime %g", function, stop, start);
        return RL_ERROR;
    }
    c->d.start_time = start;
    c->d.time = start;
    c->d.stop_time_defined = stop_defined ? 1 : 0;
    c->d.stop_time = stop;
    c->d.dirty = 1;
    rl_trace(c, "%s: startTime %g", function, start);
    return RL_OK;
}

static int rl_exit_initialization(RLInstance *c, const char *function, int next_mode) {
    if (!rl_allowed(c, function, RL_MODE_INIT)) return RL_ERROR;
    if (rl_model_check(c) != 0) return RL_ERROR; /* logged; stays in initialization mode */
    c->d.mode = next_mode;
    c->d.dirty = 1;
    rl_trace(c, "%s", function);
    return RL_OK;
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
    if (c->d.mode & modes) {
        if (c->d.mode == RL_MODE_CONT && causality == RL_PARAMETER) {
            rl_error(c, "%s: parameters cannot be set in continuous-time mode", name);
            return 0;
        }
        return 1;
    }
    rl_error(c, "%s (%s%s) cannot be set in state '%s'", name,
             causality == RL_INPUT ? "input" : causality == RL_STATE ? "state" : "parameter",
             causality == RL_PARAMETER ? (variability == RL_TUNABLE ? ", tunable" : ", fixed") : "",
             rl_mode_name(c->d.mode));
    return 0;
}

/* A Real may be set to v now (causality, mode, admissible value)? Logs if not. */
static int rl_real_settable(RLInstance *c, size_t i, double v) {
    const RLRealInfo *info = &RL_REALS[i];
    return rl_settable(c, info->name, info->causality, info->variability) &&
           rl_check_value(c, info, v);
}

static void rl_store_real(RLInstance *c, size_t i, double v) {
    if (c->d.r[i] != v) c->d.dirty = 1;
    c->d.r[i] = v;
}

static int rl_bool_settable(RLInstance *c, size_t i) {
#if RL_N_BOOL > 0
    return rl_settable(c, RL_BOOLS[i].name, RL_PARAMETER, RL_BOOLS[i].variability);
#else
    (void)c;
    (void)i;
    return 0;
#endif
}

static void rl_store_bool(RLInstance *c, size_t i, int v) {
    v = v ? 1 : 0;
    if (c->d.b[i] != v) c->d.dirty = 1;
    c->d.b[i] = v;
}

/* Before reading Reals: computes if any read is an output or derivative (not in
 * the error state: there the stored values are returned, for inspection). */
static int rl_prepare_read(RLInstance *c, int need) {
    if (need && c->d.mode != RL_MODE_ERROR) return rl_compute(c);
    return RL_OK;
}

static double rl_read_real(const RLInstance *c, size_t i, int status) {
    return (status != RL_OK && rl_is_computed(RL_REALS[i].causality)) ? NAN : c->d.r[i];
}

/* ---------------------------------------------------------- Model Exchange */

static int rl_set_time(RLInstance *c, const char *function, double time) {
    if (!rl_only(c, function, 0)) return RL_ERROR;
    if (!rl_allowed(c, function, RL_MODE_INSTANTIATED | RL_MODE_INIT | RL_MODE_EVENT | RL_MODE_CONT))
        return RL_ERROR;
    if (!rl_finite(time)) {
        rl_error(c, "%s: time %g is not finite", function, time);
        return RL_ERROR;
    }
    if (c->d.time != time) c->d.dirty = 1;
    c->d.time = time;
    return RL_OK;
}

static int rl_check_nx(RLInstance *c, const char *function, size_t nx, const void *array) {
    if (nx != RL_N_STATES) {
        rl_error(c, "%s: nx = %u, but the FMU has %u states", function, (unsigned)nx,
                 (unsigned)RL_N_STATES);
        return 0;
    }
    if (nx > 0 && array == NULL) {
        rl_error(c, "%s: the array is NULL", function);
        return 0;
    }
    return 1;
}

static int rl_set_states(RLInstance *c, const char *function, const double *x, size_t nx) {
    size_t i;
    if (!rl_only(c, function, 0)) return RL_ERROR;
    if (!rl_allowed(c, function, RL_MODE_EVENT | RL_MODE_CONT)) return RL_ERROR;
    if (!rl_check_nx(c, function, nx, x)) return RL_ERROR;
    for (i = 0; i < nx; ++i) {
        if (!rl_finite(x[i])) {
            rl_error(c, "%s: state %u (%s) is not finite", function, (unsigned)i,
                     RL_REALS[RL_VR_STATES + i].name);
            return RL_ERROR;
        }
    }
    for (i = 0; i < nx; ++i) c->d.r[RL_VR_STATES + i] = x[i];
    c->d.dirty = 1;
    return RL_OK;
}

static int rl_get_derivatives(RLInstance *c, const char *function, double *dx, size_t nx) {
    int status;
    size_t i;
    if (!rl_only(c, function, 0)) return RL_ERROR;
    if (!rl_allowed(c, function, RL_ME_QUERY)) return RL_ERROR;
    if (!rl_check_nx(c, function, nx, dx)) return RL_ERROR;
    if (nx == 0) return RL_OK;
    status = c->d.mode == RL_MODE_ERROR ? RL_OK : rl_compute(c);
    for (i = 0; i < nx; ++i) dx[i] = status == RL_OK ? c->d.r[RL_VR_DERIVATIVES + i] : NAN;
    return status;
}

static int rl_get_states(RLInstance *c, const char *function, double *x, size_t nx) {
    size_t i;
    if (!rl_only(c, function, 0)) return RL_ERROR;
    if (!rl_allowed(c, function, RL_ME_QUERY)) return RL_ERROR;
    if (!rl_check_nx(c, function, nx, x)) return RL_ERROR;
    for (i = 0; i < nx; ++i) x[i] = c->d.r[RL_VR_STATES + i];
    return RL_OK;
}

static int rl_get_nominals(RLInstance *c, const char *function, double *x, size_t nx) {
    size_t i;
    if (!rl_only(c, function, 0)) return RL_ERROR;
    if (!rl_allowed(c, function, RL_MODE_INSTANTIATED | RL_ME_QUERY)) return RL_ERROR;
    if (!rl_check_nx(c, function, nx, x)) return RL_ERROR;
    for (i = 0; i < nx; ++i) x[i] = 1.0;
    return RL_OK;
}

static int rl_get_event_indicators(RLInstance *c, const char *function, size_t ni) {
    if (!rl_only(c, function, 0)) return RL_ERROR;
    if (!rl_allowed(c, function, RL_ME_QUERY)) return RL_ERROR;
    if (ni != 0) {
        rl_error(c, "%s: ni = %u, but the FMU has no event indicators", function, (unsigned)ni);
        return RL_ERROR;
    }
    return RL_OK;
}

/* ------------------------------------------------------------ Co-Simulation */

static int rl_do_step(RLInstance *c, const char *function, double t, double h) {
    double tol;
    if (!rl_only(c, function, 1)) return RL_ERROR;
    if (!rl_allowed(c, function, RL_MODE_STEP)) return RL_ERROR;
    if (!rl_finite(t) || !rl_finite(h) || h < 0.0) {
        rl_error(c, "%s: communication point %g and step size %g must be finite, the step "
                    ">= 0", function, t, h);
        return RL_ERROR;
    }
    /* masters that count time in integer nanoseconds (libcosim) or accumulate it
     * in floating point (ecos) differ from our sum by round-off only */
    tol = 1e-9 * (fabs(c->d.time) > 1.0 ? fabs(c->d.time) : 1.0);
    if (fabs(t - c->d.time) > tol) {
        rl_error(c, "%s: currentCommunicationPoint = %.17g, but the FMU is at t = %.17g", function,
                 t, c->d.time);
        return RL_ERROR;
    }
    if (h == 0.0) return RL_OK;
    if (rl_model_step(c, t, h) != 0) {
        c->d.mode = RL_MODE_ERROR;
        return RL_ERROR; /* logged by the model */
    }
    c->d.time = t + h;
    c->d.dirty = 1;
    return RL_OK;
}

/* ---------------------------------------------- directional and adjoint derivatives */

/* Knowns: Real inputs, parameters and states; unknowns: outputs and state derivatives. */
static int rl_known_ok(RLInstance *c, const char *function, size_t i) {
    int cz;
    if (i >= RL_N_REAL) {
        rl_error(c, "%s: unknown value reference of a known", function);
        return 0;
    }
    cz = RL_REALS[i].causality;
    if (cz == RL_INPUT || cz == RL_PARAMETER || cz == RL_STATE) return 1;
    rl_error(c, "%s: %s cannot be a known (only inputs, parameters and states)", function,
             RL_REALS[i].name);
    return 0;
}

static int rl_unknown_ok(RLInstance *c, const char *function, size_t i) {
    if (i >= RL_N_REAL) {
        rl_error(c, "%s: unknown value reference of an unknown", function);
        return 0;
    }
    if (rl_is_computed(RL_REALS[i].causality)) return 1;
    rl_error(c, "%s: %s cannot be an unknown (only outputs and state derivatives)", function,
             RL_REALS[i].name);
    return 0;
}

/* Mode check, model evaluation (its domain checks included) and zeroed seed. */
static int rl_derivative_begin(RLInstance *c, const char *function) {
    int status;
    if (!rl_allowed(c, function, RL_DERIVATIVE_MODES)) return RL_ERROR;
    status = rl_compute(c);
    if (status != RL_OK) return status; /* logged by the model */
    memset(c->seed, 0, RL_N_REAL * sizeof(double));
    memset(c->sens, 0, RL_N_REAL * sizeof(double));
    return RL_OK;
}

/* sens = J seed (forward) or J^T seed (reverse), over all Reals. */
static int rl_derivative_run(RLInstance *c, const char *function, int reverse) {
    int fail = reverse ? rl_model_reverse(c, c->seed, c->sens) : rl_model_forward(c, c->seed, c->sens);
    if (fail) {
        rl_error(c, "%s: the %s derivative could not be evaluated at t = %g", function,
                 reverse ? "adjoint" : "directional", c->d.time);
        return c->cs ? RL_ERROR : RL_DISCARD;
    }
    return RL_OK;
}

/* ------------------------------------------------------------- FMU state */

static int rl_state_get(RLInstance *c, const char *function, void **state) {
    RLState *s;
    if (state == NULL) {
        rl_error(c, "%s: FMUstate is NULL", function);
        return RL_ERROR;
    }
    s = (RLState *)*state;
    if (s != NULL && s->magic != RL_STATE_MAGIC) {
        rl_error(c, "%s: *FMUstate is not NULL and not a state of this FMU", function);
        return RL_ERROR;
    }
    if (s == NULL) {
        s = (RLState *)rl_calloc(c, 1, sizeof(RLState));
        if (s == NULL) {
            rl_error(c, "%s: out of memory", function);
            return RL_ERROR;
        }
        s->magic = RL_STATE_MAGIC;
    }
    memcpy(&s->d, &c->d, sizeof c->d);
    *state = s;
    return RL_OK;
}

static int rl_state_set(RLInstance *c, const char *function, void *state) {
    RLState *s = (RLState *)state;
    if (s == NULL || s->magic != RL_STATE_MAGIC) {
        rl_error(c, "%s: not a state of this FMU", function);
        return RL_ERROR;
    }
    memcpy(&c->d, &s->d, sizeof c->d);
    c->d.dirty = 1; /* the model's work buffers belong to the instance, not the state */
    return RL_OK;
}

static int rl_state_free(RLInstance *c, const char *function, void **state) {
    RLState *s;
    if (state == NULL) {
        rl_error(c, "%s: FMUstate is NULL", function);
        return RL_ERROR;
    }
    s = (RLState *)*state;
    if (s == NULL) return RL_OK;
    if (s->magic != RL_STATE_MAGIC) {
        rl_error(c, "%s: not a state of this FMU", function);
        return RL_ERROR;
    }
    s->magic = 0;
    rl_free(c, s);
    *state = NULL;
    return RL_OK;
}

/* serialized layout: tag (20 bytes, NUL padded), GUID (40 bytes, NUL padded),
 * sizeof(RLData) as 8 bytes, then RLData */
#define RL_SER_TAG_LEN 20
#define RL_SER_GUID_LEN 40
#define RL_SER_HEADER (RL_SER_TAG_LEN + RL_SER_GUID_LEN + 8)
#define RL_SER_SIZE (RL_SER_HEADER + sizeof(RLData))

static void rl_ser_header(char *h) {
    unsigned long long n = (unsigned long long)sizeof(RLData);
    int i;
    memset(h, 0, RL_SER_HEADER);
    strncpy(h, RL_SERIAL_TAG, RL_SER_TAG_LEN - 1);
    strncpy(h + RL_SER_TAG_LEN, RL_GUID, RL_SER_GUID_LEN - 1);
    for (i = 0; i < 8; ++i) h[RL_SER_TAG_LEN + RL_SER_GUID_LEN + i] = (char)((n >> (8 * i)) & 0xff);
}

static int rl_state_size(RLInstance *c, const char *function, void *state, size_t *size) {
    RLState *s = (RLState *)state;
    if (s == NULL || s->magic != RL_STATE_MAGIC || size == NULL) {
        rl_error(c, "%s: not a state of this FMU (or size is NULL)", function);
        return RL_ERROR;
    }
    *size = RL_SER_SIZE;
    return RL_OK;
}

static int rl_state_serialize(RLInstance *c, const char *function, void *state,
                              unsigned char *bytes, size_t size) {
    RLState *s = (RLState *)state;
    if (s == NULL || s->magic != RL_STATE_MAGIC || bytes == NULL) {
        rl_error(c, "%s: not a state of this FMU (or buffer is NULL)", function);
        return RL_ERROR;
    }
    if (size < RL_SER_SIZE) {
        rl_error(c, "%s: buffer of %u bytes is too small (need %u)", function, (unsigned)size,
                 (unsigned)RL_SER_SIZE);
        return RL_ERROR;
    }
    rl_ser_header((char *)bytes);
    memcpy(bytes + RL_SER_HEADER, &s->d, sizeof(RLData));
    return RL_OK;
}

static int rl_state_deserialize(RLInstance *c, const char *function, const unsigned char *bytes,
                                size_t size, void **state) {
    char header[RL_SER_HEADER];
    RLState *s;
    RLData d;
    if (bytes == NULL || state == NULL) {
        rl_error(c, "%s: NULL argument", function);
        return RL_ERROR;
    }
    rl_ser_header(header);
    if (size != RL_SER_SIZE || memcmp(bytes, header, RL_SER_HEADER) != 0) {
        rl_error(c, "%s: the %u bytes are not a serialized state of this FMU (wrong size, format "
                    "or GUID)", function, (unsigned)size);
        return RL_ERROR;
    }
    memcpy(&d, bytes + RL_SER_HEADER, sizeof d);
    if (d.mode != RL_MODE_INSTANTIATED && d.mode != RL_MODE_INIT && d.mode != RL_MODE_EVENT &&
        d.mode != RL_MODE_CONT && d.mode != RL_MODE_STEP && d.mode != RL_MODE_TERMINATED &&
        d.mode != RL_MODE_ERROR) {
        rl_error(c, "%s: corrupt state (mode %d)", function, d.mode);
        return RL_ERROR;
    }
    s = (RLState *)*state;
    if (s != NULL && s->magic != RL_STATE_MAGIC) {
        rl_error(c, "%s: *FMUstate is not NULL and not a state of this FMU", function);
        return RL_ERROR;
    }
    if (s == NULL) {
        s = (RLState *)rl_calloc(c, 1, sizeof(RLState));
        if (s == NULL) {
            rl_error(c, "%s: out of memory", function);
            return RL_ERROR;
        }
        s->magic = RL_STATE_MAGIC;
    }
    memcpy(&s->d, &d, sizeof d);
    *state = s;
    return RL_OK;
}

#endif
