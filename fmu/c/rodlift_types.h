/* rodlift FMU wrappers: types shared by the version-neutral core (rodlift_core.h),
 * the FMI 2.0 and FMI 3.0 wrappers (rodlift_fmi2.c, rodlift_fmi3.c), the generated
 * configuration (rodlift_config.h) and the component models (rodlift_controller.h,
 * rodlift_plant.h).
 *
 * Everything lives in one translation unit (the wrapper includes the core, the
 * configuration and the component), so that every helper is `static`; the only
 * other translation unit is the CasADi-generated model code, whose symbols
 * carry a prefix unique to the FMU. No global or thread-local mutable state:
 * all state is in the instance.
 */
#ifndef RODLIFT_TYPES_H
#define RODLIFT_TYPES_H

/* causality / role of a Real variable */
enum {
    RL_INPUT = 0,
    RL_OUTPUT = 1,
    RL_PARAMETER = 2,
    RL_STATE = 3,      /* local, continuous, initial="exact" (plant's internal z) */
    RL_DERIVATIVE = 4  /* local, continuous, initial="calculated" */
};

/* variability of a parameter */
enum { RL_CONTINUOUS = 0, RL_FIXED = 1, RL_TUNABLE = 2 };

/* admissible values */
enum {
    RL_CHECK_NONE = 0,
    RL_CHECK_FINITE = 1,    /* finite */
    RL_CHECK_POSITIVE = 2,  /* finite and > 0 (physical constants, step sizes) */
    RL_CHECK_NONNEG = 3,    /* finite and >= 0 */
    RL_CHECK_UNIT = 4       /* finite, 0 <= v < 1 */
};

typedef struct {
    const char *name;
    int causality;
    int variability;
    int check;
    double start;
} RLRealInfo;

typedef struct {
    const char *name;
    int variability;
    int start;
} RLBoolInfo;

/* FMI 3.0: one variable (scalar or array) = a run of `count` consecutive entries
 * of the Real (or Boolean) storage, starting at `first` */
enum { RL_TYPE_TIME = 0, RL_TYPE_FLOAT64 = 1, RL_TYPE_BOOLEAN = 2 };

typedef struct {
    const char *name;
    int type;
    int first;
    int count;
} RLVariable;

#endif
