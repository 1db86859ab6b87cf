"""A randomized sequence of FMI 2.0 or FMI 3.0 API calls (valid and invalid: out of
order, unknown value references, NaN/inf/non-physical values, NULL pointers, wrong
sizes and element counts, corrupted serialized states, directional and adjoint
derivatives of valid and invalid unknowns/knowns, unsupported functions) on two
instances at once, driven by a small C program that dlopens the FMU's binary:

- under valgrind memcheck on the shipped binaries (no error, no definite leak);
- with AddressSanitizer + UndefinedBehaviorSanitizer on binaries rebuilt from the
  FMU's sources/ with -fsanitize.

The program must not crash; every call returns a status. Independent routes: valgrind
memcheck and the compiler's sanitizers (a missing tool fails the test under
RODLIFT_REQUIRE_TOOLS=1).
"""

from __future__ import annotations

import subprocess
import zipfile
from pathlib import Path

import pytest
from fmpy import read_model_description

from fmu_helpers import have, require_tool
from rodlift_fmu.build import export_fmu, fmi_include_dir

#: slow tests (valgrind and AddressSanitizer on every FMU, 5-40 s each), run by
#: .ci/run after the fast suite
pytestmark = pytest.mark.slow

DIAGRAMS = Path(__file__).resolve().parents[1] / "diagrams"
SCENARIO = DIAGRAMS / "paper_manipulator_nominal.yaml"
#: the controller with the robust controller's state (continuous states, RK4 in doStep)
ROBUST = DIAGRAMS / "paper_manipulator_robust.yaml"

DRIVER = r"""
#include <dlfcn.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include "fmi2Functions.h"

static unsigned long long rng_state;
static unsigned rnd(void) {
    rng_state ^= rng_state << 13; rng_state ^= rng_state >> 7; rng_state ^= rng_state << 17;
    return (unsigned)(rng_state >> 11);
}
static double urand(void) { return (rnd() % 1000001) / 1000000.0; }
static double rvalue(void) {
    switch (rnd() % 12) {
    case 0: return NAN;
    case 1: return INFINITY;
    case 2: return -INFINITY;
    case 3: return 0.0;
    case 4: return -1.0;
    case 5: return 1e300;
    case 6: return 1e-300;
    default: return (urand() - 0.5) * 4.0;
    }
}

static int n_messages = 0;
static void logger(fmi2ComponentEnvironment env, fmi2String name, fmi2Status status,
                   fmi2String category, fmi2String message, ...) {
    (void)env; (void)status;
    /* touch every byte of the strings: memcheck sees uninitialised or freed memory */
    n_messages += (int)(strlen(name) + strlen(category) + strlen(message) > 0);
}
static void *alloc(size_t n, size_t s) { return calloc(n, s); }

static unsigned parse_csv(const char *text, unsigned *out, unsigned max) {
    unsigned n = 0;
    char *end;
    while (*text && n < max) {
        out[n++] = (unsigned)strtoul(text, &end, 10);
        text = *end == ',' ? end + 1 : end;
        if (end == text && *text != '\0') break;
    }
    return n;
}

#define F(name) name##TYPE *name
struct api {
    F(fmi2GetTypesPlatform); F(fmi2GetVersion); F(fmi2SetDebugLogging); F(fmi2Instantiate);
    F(fmi2FreeInstance); F(fmi2SetupExperiment); F(fmi2EnterInitializationMode);
    F(fmi2ExitInitializationMode); F(fmi2Terminate); F(fmi2Reset); F(fmi2GetReal);
    F(fmi2GetInteger); F(fmi2GetBoolean); F(fmi2GetString); F(fmi2SetReal); F(fmi2SetInteger);
    F(fmi2SetBoolean); F(fmi2SetString); F(fmi2GetFMUstate); F(fmi2SetFMUstate);
    F(fmi2FreeFMUstate); F(fmi2SerializedFMUstateSize); F(fmi2SerializeFMUstate);
    F(fmi2DeSerializeFMUstate); F(fmi2GetDirectionalDerivative); F(fmi2EnterEventMode);
    F(fmi2NewDiscreteStates); F(fmi2EnterContinuousTimeMode); F(fmi2CompletedIntegratorStep);
    F(fmi2SetTime); F(fmi2SetContinuousStates); F(fmi2GetDerivatives); F(fmi2GetEventIndicators);
    F(fmi2GetContinuousStates); F(fmi2GetNominalsOfContinuousStates);
    F(fmi2SetRealInputDerivatives); F(fmi2GetRealOutputDerivatives); F(fmi2DoStep);
    F(fmi2CancelStep); F(fmi2GetStatus); F(fmi2GetRealStatus); F(fmi2GetIntegerStatus);
    F(fmi2GetBooleanStatus); F(fmi2GetStringStatus);
};
#define LOAD(name) do { api.name = (name##TYPE *)dlsym(lib, #name); \
    if (!api.name) { fprintf(stderr, "missing %s\n", #name); return 2; } } while (0)

int main(int argc, char **argv) {
    struct api api;
    void *lib;
    const char *guid;
    unsigned nreal, nbool, nstates, iters, it, k;
    fmi2Component inst[2] = {NULL, NULL};
    double tnow[2] = {0.0, 0.0};
    fmi2FMUstate states[3] = {NULL, NULL, NULL};
    fmi2CallbackFunctions cb;
    int counts[8] = {0};
    int n_steps = 0, n_reads = 0, n_derivs = 0;
    unsigned unk[256], kn[256], n_unk, n_kn;
    if (argc != 10) {
        fprintf(stderr, "usage: so guid nreal nbool nstates seed iters unknowns knowns\n");
        return 2;
    }
    n_unk = parse_csv(argv[8], unk, 256);
    n_kn = parse_csv(argv[9], kn, 256);
    guid = argv[2];
    nreal = (unsigned)atoi(argv[3]); nbool = (unsigned)atoi(argv[4]);
    nstates = (unsigned)atoi(argv[5]); rng_state = 88172645463325252ULL + (unsigned)atoi(argv[6]);
    iters = (unsigned)atoi(argv[7]);
    lib = dlopen(argv[1], RTLD_NOW | RTLD_LOCAL);
    if (!lib) { fprintf(stderr, "%s\n", dlerror()); return 2; }
    LOAD(fmi2GetTypesPlatform); LOAD(fmi2GetVersion); LOAD(fmi2SetDebugLogging);
    LOAD(fmi2Instantiate); LOAD(fmi2FreeInstance); LOAD(fmi2SetupExperiment);
    LOAD(fmi2EnterInitializationMode); LOAD(fmi2ExitInitializationMode); LOAD(fmi2Terminate);
    LOAD(fmi2Reset); LOAD(fmi2GetReal); LOAD(fmi2GetInteger); LOAD(fmi2GetBoolean);
    LOAD(fmi2GetString); LOAD(fmi2SetReal); LOAD(fmi2SetInteger); LOAD(fmi2SetBoolean);
    LOAD(fmi2SetString); LOAD(fmi2GetFMUstate); LOAD(fmi2SetFMUstate); LOAD(fmi2FreeFMUstate);
    LOAD(fmi2SerializedFMUstateSize); LOAD(fmi2SerializeFMUstate); LOAD(fmi2DeSerializeFMUstate);
    LOAD(fmi2GetDirectionalDerivative); LOAD(fmi2EnterEventMode); LOAD(fmi2NewDiscreteStates);
    LOAD(fmi2EnterContinuousTimeMode); LOAD(fmi2CompletedIntegratorStep); LOAD(fmi2SetTime);
    LOAD(fmi2SetContinuousStates); LOAD(fmi2GetDerivatives); LOAD(fmi2GetEventIndicators);
    LOAD(fmi2GetContinuousStates); LOAD(fmi2GetNominalsOfContinuousStates);
    LOAD(fmi2SetRealInputDerivatives); LOAD(fmi2GetRealOutputDerivatives); LOAD(fmi2DoStep);
    LOAD(fmi2CancelStep); LOAD(fmi2GetStatus); LOAD(fmi2GetRealStatus);
    LOAD(fmi2GetIntegerStatus); LOAD(fmi2GetBooleanStatus); LOAD(fmi2GetStringStatus);
    memset(&cb, 0, sizeof cb);
    *(fmi2CallbackLogger *)&cb.logger = logger;
    *(fmi2CallbackAllocateMemory *)&cb.allocateMemory = alloc;
    *(fmi2CallbackFreeMemory *)&cb.freeMemory = free;
    if (strcmp(api.fmi2GetVersion(), "2.0") != 0) return 3;
    (void)api.fmi2GetTypesPlatform();
    for (it = 0; it < iters; ++it) {
        int i = (int)(rnd() % 2), op = (int)(rnd() % 30), s = (int)(rnd() % 3);
        fmi2Component c = inst[i];
        fmi2ValueReference vr[8];
        double val[8], buf[64];
        fmi2Boolean bval[4];
        fmi2Status st = fmi2OK;
        unsigned n = rnd() % 8;
        for (k = 0; k < 8; ++k) {
            vr[k] = rnd() % (nreal + 3);
            val[k] = rvalue();
        }
        if (c == NULL) {
            /* mostly valid instantiations; sometimes a wrong GUID or no callbacks */
            int kind = (int)(rnd() % 10);
            inst[i] = api.fmi2Instantiate(kind == 0 ? "" : (i ? "fuzz1" : "fuzz0"),
                                          (rnd() % 2) ? fmi2CoSimulation : fmi2ModelExchange,
                                          kind == 1 ? "{wrong-guid}" : guid, "file:///tmp",
                                          kind == 2 ? NULL : &cb, fmi2False,
                                          (fmi2Boolean)(rnd() % 2));
            tnow[i] = 0.0;
            continue;
        }
        switch (op) {
        case 0: st = api.fmi2SetupExperiment(c, fmi2False, 0.0, rnd() % 5 ? 0.0 : rvalue(),
                                             (fmi2Boolean)(rnd() % 2), 10.0); break;
        case 1: st = api.fmi2EnterInitializationMode(c); break;
        case 2: st = api.fmi2ExitInitializationMode(c); break;
        case 3: if (rnd() % 3 == 0) st = api.fmi2Terminate(c); break;
        case 4: if (rnd() % 4 == 0) { st = api.fmi2Reset(c); tnow[i] = 0.0; } break;
        case 5:
            if (rnd() % 8 == 0) { api.fmi2FreeInstance(c); inst[i] = NULL; }
            break;
        case 6: case 7: case 8:
            st = api.fmi2SetReal(c, rnd() % 10 ? vr : NULL, n, val); break;
        case 9: case 10:
            st = api.fmi2GetReal(c, vr, n, rnd() % 10 ? val : NULL);
            if (st == fmi2OK && n > 0) n_reads++;
            break;
        case 11:
            for (k = 0; k < 4; ++k) {
                bval[k] = (fmi2Boolean)(rnd() % 2);
                vr[k] = rnd() % (nbool + 2);
            }
            st = (rnd() % 2) ? api.fmi2SetBoolean(c, vr, n % 4, bval)
                             : api.fmi2GetBoolean(c, vr, n % 4, bval);
            break;
        case 12: case 13: {
            double h = rnd() % 3 ? 1e-3 : (rnd() % 2 ? 0.0009999999999999985 : rvalue());
            double t = rnd() % 8 ? tnow[i] : rvalue();
            st = api.fmi2DoStep(c, t, h, fmi2True);
            if (st == fmi2OK) { tnow[i] = t + h; n_steps++; }
            break;
        }
        case 14: {
            unsigned nx = rnd() % 4 ? nstates : nstates + 1;
            for (k = 0; k < 64; ++k) buf[k] = (k < 20 && (k == 3 || k == 7)) ? 1.0 : urand() - 0.5;
            switch (rnd() % 7) {
            case 0: st = api.fmi2SetTime(c, rnd() % 6 ? tnow[i] + 1e-3 : rvalue()); break;
            case 1: st = api.fmi2SetContinuousStates(c, rnd() % 8 ? buf : NULL, nx); break;
            case 2: st = api.fmi2GetDerivatives(c, buf, nx); break;
            case 3: st = api.fmi2GetContinuousStates(c, buf, nx); break;
            case 4: st = api.fmi2GetNominalsOfContinuousStates(c, buf, nx); break;
            case 5: st = api.fmi2GetEventIndicators(c, buf, rnd() % 2); break;
            default: st = api.fmi2GetDerivatives(c, NULL, nx); break;
            }
            break;
        }
        case 15: {
            fmi2EventInfo ei;
            fmi2Boolean a, b;
            switch (rnd() % 4) {
            case 0: st = api.fmi2EnterEventMode(c); break;
            case 1: st = api.fmi2NewDiscreteStates(c, rnd() % 8 ? &ei : NULL); break;
            case 2: st = api.fmi2EnterContinuousTimeMode(c); break;
            default:
                st = api.fmi2CompletedIntegratorStep(c, fmi2True, &a, rnd() % 8 ? &b : NULL);
                break;
            }
            break;
        }
        case 16: st = api.fmi2GetFMUstate(c, &states[s]); break;
        case 17: st = api.fmi2SetFMUstate(c, states[s]); break;
        case 18: st = api.fmi2FreeFMUstate(c, &states[s]); break;
        case 19: {
            size_t size = 0;
            if (states[s] == NULL) break;
            st = api.fmi2SerializedFMUstateSize(c, states[s], &size);
            if (st == fmi2OK) {
                fmi2Byte *bytes = (fmi2Byte *)calloc(size, 1);
                size_t use = size;
                st = api.fmi2SerializeFMUstate(c, states[s], bytes, rnd() % 6 ? size : size / 2);
                if (rnd() % 4 == 0) bytes[rnd() % size] ^= 0x5a; /* corrupt */
                if (rnd() % 6 == 0) use = size - 1;
                st = api.fmi2DeSerializeFMUstate(c, bytes, use, &states[(s + 1) % 3]);
                free(bytes);
            }
            break;
        }
        case 20: {
            fmi2Integer order[2] = {1, 1};
            fmi2Status sv;
            fmi2Real rv;
            fmi2Integer iv;
            fmi2Boolean bv;
            fmi2String sv2;
            switch (rnd() % 8) {
            case 0:
                st = api.fmi2GetDirectionalDerivative(c, vr, n % 4 + 1, vr + 4, n % 4 + 1, val,
                                                      buf);
                break;
            case 1: st = api.fmi2SetRealInputDerivatives(c, vr, 1, order, val); break;
            case 2: st = api.fmi2GetRealOutputDerivatives(c, vr, 1, order, val); break;
            case 3: st = api.fmi2CancelStep(c); break;
            case 4: st = api.fmi2GetStatus(c, fmi2DoStepStatus, &sv); break;
            case 5: st = api.fmi2GetRealStatus(c, fmi2LastSuccessfulTime, &rv); break;
            case 6: st = api.fmi2GetIntegerStatus(c, fmi2DoStepStatus, &iv); break;
            default:
                st = api.fmi2GetBooleanStatus(c, fmi2Terminated, &bv);
                st = api.fmi2GetStringStatus(c, fmi2PendingStatus, &sv2);
                break;
            }
            break;
        }
        case 21: {
            fmi2Integer iv[2] = {1, 2};
            fmi2String sv[2] = {"a", "b"};
            switch (rnd() % 4) {
            case 0: st = api.fmi2GetInteger(c, vr, n % 2, iv); break;
            case 1: st = api.fmi2SetInteger(c, vr, n % 2, iv); break;
            case 2: st = api.fmi2GetString(c, vr, n % 2, sv); break;
            default: st = api.fmi2SetString(c, vr, n % 2, sv); break;
            }
            break;
        }
        case 22: {
            const char *cats[3] = {"logCalls", rnd() % 3 ? "logStatusError" : "nonsense",
                                   rnd() % 5 ? "logStatusWarning" : NULL};
            st = api.fmi2SetDebugLogging(c, (fmi2Boolean)(rnd() % 2), rnd() % 4,
                                         rnd() % 10 ? cats : NULL);
            break;
        }
        default:
            /* a plausible simulation step: get running, set inputs to finite values, step, read */
            (void)api.fmi2EnterInitializationMode(c);
            (void)api.fmi2ExitInitializationMode(c);
            for (k = 0; k < 8; ++k) { vr[k] = rnd() % nreal; val[k] = (urand() - 0.5) * 0.2; }
            st = api.fmi2SetReal(c, vr, 8, val);
            if (api.fmi2DoStep(c, tnow[i], 1e-3, fmi2True) == fmi2OK) {
                tnow[i] += 1e-3;
                n_steps++;
            } else if (api.fmi2EnterContinuousTimeMode(c) == fmi2OK ||
                       api.fmi2SetTime(c, tnow[i] + 1e-3) == fmi2OK) {
                tnow[i] += 1e-3;
                (void)api.fmi2SetTime(c, tnow[i]);
                if (api.fmi2GetDerivatives(c, buf, nstates) == fmi2OK) n_steps++;
            }
            st = api.fmi2GetReal(c, vr, 8, val);
            if (st == fmi2OK) n_reads++;
            /* exact derivatives of valid unknowns w.r.t. valid knowns */
            for (k = 0; k < 8; ++k) {
                vr[k] = unk[rnd() % n_unk];
                val[k] = urand() - 0.5;
            }
            {
                fmi2ValueReference kv[4];
                for (k = 0; k < 4; ++k) kv[k] = kn[rnd() % n_kn];
                st = api.fmi2GetDirectionalDerivative(c, vr, 8, kv, 4, val, buf);
                if (st == fmi2OK) n_derivs++;
            }
            break;
        }
        if ((int)st >= 0 && (int)st < 8) counts[st]++;
        else { fprintf(stderr, "invalid status %d\n", (int)st); return 4; }
    }
    for (k = 0; k < 3; ++k) {
        if (states[k] != NULL) {
            fmi2Component c = inst[0] ? inst[0] : inst[1];
            if (c != NULL) api.fmi2FreeFMUstate(c, &states[k]);
        }
    }
    for (k = 0; k < 2; ++k) if (inst[k]) api.fmi2FreeInstance(inst[k]);
    /* states left without an instance to free them: freed by hand (our allocator) */
    for (k = 0; k < 3; ++k) free(states[k]);
    printf("ok %d %d %d %d %d messages %d steps %d reads %d derivatives %d\n", counts[0], counts[1],
           counts[2], counts[3], counts[4], n_messages, n_steps, n_reads, n_derivs);
    dlclose(lib);
    return 0;
}
"""


DRIVER3 = r"""
#include <dlfcn.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include "fmi3FunctionTypes.h"

static unsigned long long rng_state;
static unsigned rnd(void) {
    rng_state ^= rng_state << 13; rng_state ^= rng_state >> 7; rng_state ^= rng_state << 17;
    return (unsigned)(rng_state >> 11);
}
static double urand(void) { return (rnd() % 1000001) / 1000000.0; }
static double rvalue(void) {
    switch (rnd() % 12) {
    case 0: return NAN;
    case 1: return INFINITY;
    case 2: return -INFINITY;
    case 3: return 0.0;
    case 4: return -1.0;
    case 5: return 1e300;
    case 6: return 1e-300;
    default: return (urand() - 0.5) * 4.0;
    }
}

static int n_messages = 0;
static void logmsg(fmi3InstanceEnvironment env, fmi3Status status, fmi3String category,
                   fmi3String message) {
    (void)env; (void)status;
    n_messages += (int)(strlen(category) + strlen(message) > 0);
}

static unsigned parse_csv(const char *text, unsigned *out, unsigned max) {
    unsigned n = 0;
    char *end;
    while (*text && n < max) {
        out[n++] = (unsigned)strtoul(text, &end, 10);
        text = *end == ',' ? end + 1 : end;
        if (end == text && *text != '\0') break;
    }
    return n;
}

#define F(name) name##TYPE *name
struct api {
    F(fmi3GetVersion); F(fmi3SetDebugLogging); F(fmi3InstantiateModelExchange);
    F(fmi3InstantiateCoSimulation); F(fmi3InstantiateScheduledExecution); F(fmi3FreeInstance);
    F(fmi3EnterInitializationMode); F(fmi3ExitInitializationMode); F(fmi3EnterEventMode);
    F(fmi3Terminate); F(fmi3Reset); F(fmi3GetFloat64); F(fmi3SetFloat64); F(fmi3GetBoolean);
    F(fmi3SetBoolean); F(fmi3GetFloat32); F(fmi3GetInt32); F(fmi3SetUInt64); F(fmi3GetString);
    F(fmi3GetBinary); F(fmi3GetClock); F(fmi3SetClock);
    F(fmi3GetNumberOfVariableDependencies); F(fmi3GetVariableDependencies);
    F(fmi3GetFMUState); F(fmi3SetFMUState); F(fmi3FreeFMUState); F(fmi3SerializedFMUStateSize);
    F(fmi3SerializeFMUState); F(fmi3DeserializeFMUState); F(fmi3GetDirectionalDerivative);
    F(fmi3GetAdjointDerivative); F(fmi3EnterConfigurationMode); F(fmi3ExitConfigurationMode);
    F(fmi3GetIntervalDecimal); F(fmi3SetShiftFraction); F(fmi3EvaluateDiscreteStates);
    F(fmi3UpdateDiscreteStates); F(fmi3EnterContinuousTimeMode); F(fmi3CompletedIntegratorStep);
    F(fmi3SetTime); F(fmi3SetContinuousStates); F(fmi3GetContinuousStateDerivatives);
    F(fmi3GetEventIndicators); F(fmi3GetContinuousStates); F(fmi3GetNominalsOfContinuousStates);
    F(fmi3GetNumberOfEventIndicators); F(fmi3GetNumberOfContinuousStates); F(fmi3EnterStepMode);
    F(fmi3GetOutputDerivatives); F(fmi3DoStep); F(fmi3ActivateModelPartition);
};
#define LOAD(name) do { api.name = (name##TYPE *)dlsym(lib, #name); \
    if (!api.name) { fprintf(stderr, "missing %s\n", #name); return 2; } } while (0)

static unsigned nvars, counts_of[512];
static char types[512];

/* n random value references (some out of range), their element count, sometimes off */
static size_t pick(fmi3ValueReference *vr, unsigned n, char type) {
    size_t total = 0;
    unsigned k;
    for (k = 0; k < n; ++k) {
        unsigned v = rnd() % (nvars + 2);
        if (type && rnd() % 4) { /* mostly of the asked type */
            unsigned tries;
            for (tries = 0; tries < 20 && (v >= nvars || types[v] != type); ++tries)
                v = rnd() % nvars;
        }
        vr[k] = v;
        total += v < nvars ? counts_of[v] : 1;
    }
    if (rnd() % 6 == 0) total += (rnd() % 2) ? 1 : (size_t)-1;
    return total;
}

int main(int argc, char **argv) {
    struct api api;
    void *lib;
    const char *token;
    unsigned nstates, iters, it, k;
    fmi3Instance inst[2] = {NULL, NULL};
    double tnow[2] = {0.0, 0.0};
    int cs[2] = {0, 0};
    fmi3FMUState states[3] = {NULL, NULL, NULL};
    int counts[8] = {0};
    int n_steps = 0, n_reads = 0, n_derivs = 0, n_adjoints = 0;
    unsigned unk[256], kn[256], n_unk, n_kn;
    if (argc != 10) {
        fprintf(stderr, "usage: so token types counts nstates seed iters unknowns knowns\n");
        return 2;
    }
    token = argv[2];
    nvars = (unsigned)strlen(argv[3]);
    memcpy(types, argv[3], nvars);
    if (parse_csv(argv[4], counts_of, 512) != nvars) { fprintf(stderr, "counts\n"); return 2; }
    nstates = (unsigned)atoi(argv[5]);
    rng_state = 88172645463325252ULL + (unsigned)atoi(argv[6]);
    iters = (unsigned)atoi(argv[7]);
    n_unk = parse_csv(argv[8], unk, 256);
    n_kn = parse_csv(argv[9], kn, 256);
    lib = dlopen(argv[1], RTLD_NOW | RTLD_LOCAL);
    if (!lib) { fprintf(stderr, "%s\n", dlerror()); return 2; }
    LOAD(fmi3GetVersion); LOAD(fmi3SetDebugLogging); LOAD(fmi3InstantiateModelExchange);
    LOAD(fmi3InstantiateCoSimulation); LOAD(fmi3InstantiateScheduledExecution);
    LOAD(fmi3FreeInstance); LOAD(fmi3EnterInitializationMode); LOAD(fmi3ExitInitializationMode);
    LOAD(fmi3EnterEventMode); LOAD(fmi3Terminate); LOAD(fmi3Reset); LOAD(fmi3GetFloat64);
    LOAD(fmi3SetFloat64); LOAD(fmi3GetBoolean); LOAD(fmi3SetBoolean); LOAD(fmi3GetFloat32);
    LOAD(fmi3GetInt32); LOAD(fmi3SetUInt64); LOAD(fmi3GetString); LOAD(fmi3GetBinary);
    LOAD(fmi3GetClock); LOAD(fmi3SetClock); LOAD(fmi3GetNumberOfVariableDependencies);
    LOAD(fmi3GetVariableDependencies); LOAD(fmi3GetFMUState); LOAD(fmi3SetFMUState);
    LOAD(fmi3FreeFMUState); LOAD(fmi3SerializedFMUStateSize); LOAD(fmi3SerializeFMUState);
    LOAD(fmi3DeserializeFMUState); LOAD(fmi3GetDirectionalDerivative);
    LOAD(fmi3GetAdjointDerivative); LOAD(fmi3EnterConfigurationMode);
    LOAD(fmi3ExitConfigurationMode); LOAD(fmi3GetIntervalDecimal); LOAD(fmi3SetShiftFraction);
    LOAD(fmi3EvaluateDiscreteStates); LOAD(fmi3UpdateDiscreteStates);
    LOAD(fmi3EnterContinuousTimeMode); LOAD(fmi3CompletedIntegratorStep); LOAD(fmi3SetTime);
    LOAD(fmi3SetContinuousStates); LOAD(fmi3GetContinuousStateDerivatives);
    LOAD(fmi3GetEventIndicators); LOAD(fmi3GetContinuousStates);
    LOAD(fmi3GetNominalsOfContinuousStates); LOAD(fmi3GetNumberOfEventIndicators);
    LOAD(fmi3GetNumberOfContinuousStates); LOAD(fmi3EnterStepMode); LOAD(fmi3GetOutputDerivatives);
    LOAD(fmi3DoStep); LOAD(fmi3ActivateModelPartition);
    if (strcmp(api.fmi3GetVersion(), "3.0") != 0) return 3;
    for (it = 0; it < iters; ++it) {
        int i = (int)(rnd() % 2), op = (int)(rnd() % 30), s = (int)(rnd() % 3);
        fmi3Instance c = inst[i];
        fmi3ValueReference vr[8], vr2[8];
        double val[512], buf[512];
        fmi3Boolean bval[8], b1, b2, b3, b4, b5;
        fmi3Float64 t1;
        fmi3Status st = fmi3OK;
        unsigned n = rnd() % 8;
        size_t nv, nv2;
        for (k = 0; k < 512; ++k) val[k] = rvalue();
        if (c == NULL) {
            int kind = (int)(rnd() % 12);
            const char *name = kind == 0 ? "" : (i ? "fuzz1" : "fuzz0");
            const char *tok = kind == 1 ? "{wrong-token}" : token;
            fmi3LogMessageCallback lg = kind == 2 ? NULL : logmsg;
            cs[i] = (int)(rnd() % 2);
            if (kind == 3) {
                inst[i] = api.fmi3InstantiateScheduledExecution(
                    name, tok, NULL, fmi3False, fmi3False, NULL, lg, NULL, NULL, NULL);
            } else if (cs[i]) {
                inst[i] = api.fmi3InstantiateCoSimulation(name, tok, "/tmp", fmi3False,
                                                          (fmi3Boolean)(rnd() % 2),
                                                          (fmi3Boolean)(rnd() % 2), fmi3False,
                                                          NULL, 0, NULL, lg, NULL);
            } else {
                inst[i] = api.fmi3InstantiateModelExchange(name, tok, NULL, fmi3False,
                                                           (fmi3Boolean)(rnd() % 2), NULL, lg);
            }
            tnow[i] = 0.0;
            continue;
        }
        switch (op) {
        case 0:
            st = api.fmi3EnterInitializationMode(c, fmi3False, 0.0, rnd() % 5 ? 0.0 : rvalue(),
                                                 (fmi3Boolean)(rnd() % 2), 10.0);
            break;
        case 1: st = api.fmi3ExitInitializationMode(c); break;
        case 2: if (rnd() % 3 == 0) st = api.fmi3Terminate(c); break;
        case 3: if (rnd() % 4 == 0) { st = api.fmi3Reset(c); tnow[i] = 0.0; } break;
        case 4: if (rnd() % 8 == 0) { api.fmi3FreeInstance(c); inst[i] = NULL; } break;
        case 5: case 6: case 7:
            nv = pick(vr, n, 'F');
            st = api.fmi3SetFloat64(c, rnd() % 10 ? vr : NULL, n, val, nv);
            break;
        case 8: case 9:
            nv = pick(vr, n, 'F');
            st = api.fmi3GetFloat64(c, vr, n, rnd() % 10 ? buf : NULL, nv);
            if (st == fmi3OK && n > 0) n_reads++;
            break;
        case 10:
            nv = pick(vr, n % 3, 'B');
            for (k = 0; k < 8; ++k) bval[k] = (fmi3Boolean)(rnd() % 2);
            st = (rnd() % 2) ? api.fmi3SetBoolean(c, vr, n % 3, bval, nv)
                             : api.fmi3GetBoolean(c, vr, n % 3, bval, nv);
            break;
        case 11: case 12: {
            double h = rnd() % 3 ? 1e-3 : (rnd() % 2 ? 0.0009999999999999985 : rvalue());
            double t = rnd() % 8 ? tnow[i] : rvalue();
            if (rnd() % 8 == 0) st = api.fmi3DoStep(c, t, h, fmi3True, NULL, &b2, &b3, &t1);
            else st = api.fmi3DoStep(c, t, h, fmi3True, &b1, &b2, &b3, &t1);
            if (st == fmi3OK) { tnow[i] = t + h; n_steps++; }
            break;
        }
        case 13: {
            size_t nx = rnd() % 4 ? nstates : nstates + 1, cnt;
            for (k = 0; k < 64; ++k) buf[k] = (k < 20 && (k == 3 || k == 7)) ? 1.0 : urand() - 0.5;
            switch (rnd() % 9) {
            case 0: st = api.fmi3SetTime(c, rnd() % 6 ? tnow[i] + 1e-3 : rvalue()); break;
            case 1: st = api.fmi3SetContinuousStates(c, rnd() % 8 ? buf : NULL, nx); break;
            case 2: st = api.fmi3GetContinuousStateDerivatives(c, buf, nx); break;
            case 3: st = api.fmi3GetContinuousStates(c, buf, nx); break;
            case 4: st = api.fmi3GetNominalsOfContinuousStates(c, buf, nx); break;
            case 5: st = api.fmi3GetEventIndicators(c, buf, rnd() % 2); break;
            case 6: st = api.fmi3GetNumberOfContinuousStates(c, rnd() % 6 ? &cnt : NULL); break;
            case 7: st = api.fmi3GetNumberOfEventIndicators(c, rnd() % 6 ? &cnt : NULL); break;
            default: st = api.fmi3GetContinuousStateDerivatives(c, NULL, nx); break;
            }
            break;
        }
        case 14:
            switch (rnd() % 6) {
            case 0: st = api.fmi3EnterEventMode(c); break;
            case 1:
                st = api.fmi3UpdateDiscreteStates(c, &b1, &b2, &b3, &b4, rnd() % 8 ? &b5 : NULL,
                                                  &t1);
                break;
            case 2: st = api.fmi3EnterContinuousTimeMode(c); break;
            case 3: st = api.fmi3EnterStepMode(c); break;
            case 4: st = api.fmi3EvaluateDiscreteStates(c); break;
            default:
                st = api.fmi3CompletedIntegratorStep(c, fmi3True, &b1, rnd() % 8 ? &b2 : NULL);
                break;
            }
            break;
        case 15: st = api.fmi3GetFMUState(c, &states[s]); break;
        case 16: st = api.fmi3SetFMUState(c, states[s]); break;
        case 17: st = api.fmi3FreeFMUState(c, &states[s]); break;
        case 18: {
            size_t size = 0;
            if (states[s] == NULL) break;
            st = api.fmi3SerializedFMUStateSize(c, states[s], &size);
            if (st == fmi3OK) {
                fmi3Byte *bytes = (fmi3Byte *)calloc(size, 1);
                size_t use = size;
                st = api.fmi3SerializeFMUState(c, states[s], bytes, rnd() % 6 ? size : size / 2);
                if (rnd() % 4 == 0) bytes[rnd() % size] ^= 0x5a; /* corrupt */
                if (rnd() % 6 == 0) use = size - 1;
                st = api.fmi3DeserializeFMUState(c, bytes, use, &states[(s + 1) % 3]);
                free(bytes);
            }
            break;
        }
        case 19: case 20: {
            /* derivatives: mostly valid unknowns and knowns, sometimes random ones */
            unsigned nu = 1 + rnd() % 3, nk = 1 + rnd() % 3, j;
            int valid = rnd() % 3 != 0;
            nv = 0;
            nv2 = 0;
            for (j = 0; j < nu; ++j) {
                vr[j] = valid ? unk[rnd() % n_unk] : rnd() % (nvars + 2);
                nv += vr[j] < nvars ? counts_of[vr[j]] : 1;
            }
            for (j = 0; j < nk; ++j) {
                vr2[j] = valid ? kn[rnd() % n_kn] : rnd() % (nvars + 2);
                nv2 += vr2[j] < nvars ? counts_of[vr2[j]] : 1;
            }
            if (valid) for (k = 0; k < 512; ++k) val[k] = urand() - 0.5;
            if (rnd() % 8 == 0) nv2 += 1;
            if (op == 19) {
                st = api.fmi3GetDirectionalDerivative(c, vr, nu, vr2, nk, val, nv2, buf, nv);
                if (st == fmi3OK) n_derivs++;
            } else {
                st = api.fmi3GetAdjointDerivative(c, vr, nu, vr2, nk, val, nv, buf, nv2);
                if (st == fmi3OK) n_adjoints++;
            }
            break;
        }
        case 21: {
            fmi3Float32 f32[8];
            fmi3Int32 i32[8];
            fmi3UInt64 u64[8] = {0};
            fmi3String strs[8];
            fmi3Binary bins[8];
            size_t sizes[8];
            fmi3Clock clk[8];
            nv = pick(vr, n % 3, 0);
            switch (rnd() % 7) {
            case 0: st = api.fmi3GetFloat32(c, vr, n % 3, f32, nv); break;
            case 1: st = api.fmi3GetInt32(c, vr, n % 3, i32, nv); break;
            case 2: st = api.fmi3SetUInt64(c, vr, n % 3, u64, nv); break;
            case 3: st = api.fmi3GetString(c, vr, n % 3, strs, nv); break;
            case 4: st = api.fmi3GetBinary(c, vr, n % 3, sizes, bins, nv); break;
            case 5: st = api.fmi3GetClock(c, vr, n % 3, clk); break;
            default: st = api.fmi3SetClock(c, vr, n % 3, clk); break;
            }
            break;
        }
        case 22: {
            size_t nd;
            fmi3IntervalQualifier q[8];
            fmi3UInt64 a64[8] = {1}, b64[8] = {1};
            fmi3Int32 orders[8] = {1};
            switch (rnd() % 8) {
            case 0: st = api.fmi3EnterConfigurationMode(c); break;
            case 1: st = api.fmi3ExitConfigurationMode(c); break;
            case 2: st = api.fmi3GetIntervalDecimal(c, vr, 1, buf, q); break;
            case 3: st = api.fmi3SetShiftFraction(c, vr, 1, a64, b64); break;
            case 4: st = api.fmi3GetOutputDerivatives(c, vr, 1, orders, buf, 1); break;
            case 5: st = api.fmi3GetNumberOfVariableDependencies(c, vr[0], &nd); break;
            case 6:
                st = api.fmi3GetVariableDependencies(c, vr[0], NULL, NULL, NULL, NULL, 0);
                break;
            default: st = api.fmi3ActivateModelPartition(c, vr[0], 0.0); break;
            }
            break;
        }
        case 23: {
            const char *cats[3] = {"logCalls", rnd() % 3 ? "logStatusError" : "nonsense",
                                   rnd() % 5 ? "logStatusWarning" : NULL};
            st = api.fmi3SetDebugLogging(c, (fmi3Boolean)(rnd() % 2), rnd() % 4,
                                         rnd() % 10 ? cats : NULL);
            break;
        }
        default: {
            /* a plausible simulation step: get running, set a Float64 to finite values, step */
            unsigned j, v;
            (void)api.fmi3EnterInitializationMode(c, fmi3False, 0.0, 0.0, fmi3False, 0.0);
            (void)api.fmi3ExitInitializationMode(c);
            (void)api.fmi3EnterStepMode(c);
            (void)api.fmi3UpdateDiscreteStates(c, &b1, &b2, &b3, &b4, &b5, &t1);
            (void)api.fmi3EnterContinuousTimeMode(c);
            v = kn[rnd() % n_kn];
            for (j = 0; j < counts_of[v]; ++j) val[j] = (urand() - 0.5) * 0.2;
            vr[0] = v;
            st = api.fmi3SetFloat64(c, vr, 1, val, counts_of[v]);
            if (api.fmi3DoStep(c, tnow[i], 1e-3, fmi3True, &b1, &b2, &b3, &t1) == fmi3OK) {
                tnow[i] += 1e-3;
                n_steps++;
            } else if (api.fmi3SetTime(c, tnow[i] + 1e-3) == fmi3OK) {
                tnow[i] += 1e-3;
                if (api.fmi3GetContinuousStateDerivatives(c, buf, nstates) == fmi3OK) n_steps++;
            }
            vr[0] = unk[rnd() % n_unk];
            st = api.fmi3GetFloat64(c, vr, 1, buf, counts_of[vr[0]]);
            if (st == fmi3OK) n_reads++;
            break;
        }
        }
        if ((int)st >= 0 && (int)st < 8) counts[st]++;
        else { fprintf(stderr, "invalid status %d\n", (int)st); return 4; }
    }
    for (k = 0; k < 3; ++k) {
        if (states[k] != NULL) {
            fmi3Instance c = inst[0] ? inst[0] : inst[1];
            if (c != NULL) api.fmi3FreeFMUState(c, &states[k]);
        }
    }
    for (k = 0; k < 2; ++k) if (inst[k]) api.fmi3FreeInstance(inst[k]);
    for (k = 0; k < 3; ++k) free(states[k]); /* left without an instance: the FMU's calloc */
    printf("ok %d %d %d %d %d messages %d steps %d reads %d derivatives %d adjoints %d\n",
           counts[0], counts[1], counts[2], counts[3], counts[4], n_messages, n_steps, n_reads,
           n_derivs, n_adjoints);
    dlclose(lib);
    return 0;
}
"""


def _compile_driver(root: Path, name: str, source: str, flags: list[str]) -> Path:
    src = root / f"{name}.c"
    src.write_text(source)
    exe = root / name
    proc = subprocess.run(
        ["gcc", *flags, "-Wall", f"-I{fmi_include_dir()}", str(src), "-o", str(exe), "-ldl", "-lm"],
        capture_output=True,
        text=True,
    )
    assert proc.returncode == 0, proc.stderr
    return exe


def _driver_args(md, version: int) -> list[str]:
    """The driver's view of the FMU: sizes, types, and the valid unknowns (outputs,
    derivatives) and knowns (inputs, states, parameters) of derivative calls."""
    mv = md.modelVariables
    if version == 2:
        nreal = sum(v.type == "Real" for v in mv)
        nbool = sum(v.type == "Boolean" for v in mv)
        head = [md.guid, str(nreal), str(nbool), str(md.numberOfContinuousStates)]
    else:
        types = "".join(
            "T" if v.causality == "independent" else ("B" if v.type == "Boolean" else "F")
            for v in mv
        )
        counts = ",".join(str(int(v.dimensions[0].start)) if v.dimensions else "1" for v in mv)
        assert [v.valueReference for v in mv] == list(range(len(mv)))
        nstates = sum(int(d.variable.dimensions[0].start) for d in md.derivatives)
        head = [md.guid, types, counts, str(nstates)]
    real = [v for v in mv if v.type in ("Real", "Float64") and v.causality != "independent"]
    unknowns = [v for v in real if v.causality == "output" or v.derivative is not None]
    states = {v.derivative for v in real if v.derivative is not None}
    knowns = [v for v in real if v.causality in ("input", "parameter") or v in states]
    csv = [",".join(str(v.valueReference) for v in group) for group in (unknowns, knowns)]
    return head, csv


class _Fmus(dict):
    """The FMUs of the cases, exported and unpacked when a test first asks for one."""

    def __init__(self, root: Path):
        super().__init__()
        self.root = root

    def __missing__(self, key):
        version, comp = key
        source, kind = (ROBUST, "controller") if comp == "robust" else (SCENARIO, comp)
        fmu = export_fmu(source, self.root / f"{comp}{version}.fmu", kind, fmi_version=version)
        md = read_model_description(str(fmu))
        unzip = self.root / f"{comp}{version}"
        with zipfile.ZipFile(fmu) as zf:
            zf.extractall(unzip)
        plat = "linux64" if version == 2 else "x86_64-linux"
        so = unzip / "binaries" / plat / f"{md.coSimulation.modelIdentifier}.so"
        head, csv = _driver_args(md, version)
        self[key] = {"so": so, "head": head, "csv": csv, "sources": unzip / "sources", "md": md}
        return self[key]


@pytest.fixture(scope="module")
def built(tmp_path_factory):
    require_tool(have("gcc"), "gcc")
    root = tmp_path_factory.mktemp("memcheck")
    drivers = {
        2: _compile_driver(root, "driver2", DRIVER, ["-g", "-O1"]),
        3: _compile_driver(root, "driver3", DRIVER3, ["-g", "-O1"]),
    }
    return {"root": root, "drivers": drivers, "fmus": _Fmus(root)}


def _argv(built, key, driver: Path, so: Path, seed: str, iters: str) -> list[str]:
    f = built["fmus"][key]
    return [str(driver), str(so), *f["head"], seed, iters, *f["csv"]]


def _check_output(stdout: str, version: int) -> None:
    assert stdout.startswith("ok"), stdout
    words = stdout.split()
    counts = [int(v) for v in words[1:6]]
    assert counts[0] > 100 and counts[3] > 100  # many accepted and many refused calls
    assert int(words[words.index("steps") + 1]) > 50  # and the model did run
    assert int(words[words.index("reads") + 1]) > 50
    assert int(words[words.index("derivatives") + 1]) > 20  # exact derivatives computed
    if version == 3:
        assert int(words[words.index("adjoints") + 1]) > 20


CASES = [(v, c) for v in (2, 3) for c in ("controller", "plant", "robust")]
IDS = [f"fmi{v}-{c}" for v in (2, 3) for c in ("controller", "plant", "robust")]


@pytest.mark.parametrize("key", CASES, ids=IDS)
def test_random_api_calls_under_valgrind(built, key):
    require_tool(have("valgrind"), "valgrind")
    f = built["fmus"][key]
    cmd = [
        "valgrind",
        "--tool=memcheck",
        "--error-exitcode=99",
        "--leak-check=full",
        "--errors-for-leak-kinds=definite",
        "--track-origins=yes",
        "-q",
        *_argv(built, key, built["drivers"][key[0]], f["so"], "7", "10000"),
    ]
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=900)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert "ERROR SUMMARY" not in proc.stderr or "0 errors" in proc.stderr, proc.stderr
    _check_output(proc.stdout, key[0])


@pytest.mark.parametrize("key", CASES, ids=IDS)
def test_random_api_calls_with_address_sanitizer(built, key):
    f = built["fmus"][key]
    root = built["root"] / f"asan_{key[0]}_{key[1]}"
    root.mkdir()
    src = f["sources"]
    if key[0] == 2:
        names = f["md"].buildConfigurations[0].sourceFileSets[0].sourceFiles
    else:
        from fmpy.model_description import read_build_description

        names = read_build_description(str(src.parent))[0].sourceFileSets[0].sourceFiles
    flags = [
        "-g",
        "-O1",
        "-fsanitize=address,undefined",
        "-fno-sanitize-recover=all",
        "-fno-omit-frame-pointer",
    ]
    so = root / "fmu_asan.so"
    build = subprocess.run(
        [
            "gcc",
            "-shared",
            "-fPIC",
            *flags,
            f"-I{src}",
            f"-I{fmi_include_dir()}",
            *[str(src / n) for n in names],
            "-o",
            str(so),
            "-lm",
        ],
        capture_output=True,
        text=True,
    )
    require_tool(
        not (build.returncode != 0 and "sanitize" in build.stderr),
        f"compiler sanitizers ({build.stderr[:200]})",
    )
    assert build.returncode == 0, build.stderr
    driver = _compile_driver(root, "driver_asan", DRIVER if key[0] == 2 else DRIVER3, flags)
    env = {
        "ASAN_OPTIONS": "detect_leaks=1:abort_on_error=0:exitcode=98",
        "UBSAN_OPTIONS": "print_stacktrace=1:halt_on_error=1:exitcode=97",
        "PATH": "/usr/bin:/bin",
    }
    for seed in ("1", "2", "3"):
        proc = subprocess.run(
            _argv(built, key, driver, so, seed, "20000"),
            capture_output=True,
            text=True,
            env=env,
            timeout=600,
        )
        assert proc.returncode == 0, proc.stdout + proc.stderr[-4000:]
        _check_output(proc.stdout, key[0])
