"""Cost of one controller evaluation through the controller FMU against the Python
controller blocks of the Drake Diagram (paper_manipulator_nominal).

    python bench/bench_fmu.py [--repeats N]     # writes bench/results/fmu.txt

One evaluation = new measured state x and a new time -> u (7 numbers):
- FMU, fmpy: ``setReal(x)``, ``doStep``, ``getReal(u)`` through fmpy's FMU2Slave;
- FMU, ctypes: the same three fmi2 calls through ctypes with preallocated arrays
  (the least Python overhead);
- FMU, C: the same three calls from a C loop (dlopen of the FMU binary), i.e. what
  a native importer pays (needs gcc);
- Drake: a Diagram of the controller blocks of the closed loop, x as an exported
  input: FixValue(x), SetTime, Eval(u), which evaluates StateTransform (f),
  FlatnessReference (the jet), Controller (v_cl) and InputTransform (ubar).
Each figure is the median over ``repeats`` evaluations, in microseconds; the
ratio is Drake / FMU.
"""

from __future__ import annotations

import argparse
import ctypes
import platform
import shutil
import subprocess
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
SCENARIO = ROOT / "diagrams" / "paper_manipulator_nominal.yaml"
RESULTS = Path(__file__).resolve().parent / "results" / "fmu.txt"

C_LOOP = r"""
#include <dlfcn.h>
#include <stdio.h>
#include <stdlib.h>
#include <time.h>
#include "fmi2Functions.h"
static void logger(fmi2ComponentEnvironment e, fmi2String n, fmi2Status s, fmi2String c,
                   fmi2String m, ...) {
    (void)e; (void)n; (void)s; (void)c;
    fprintf(stderr, "%s\n", m);
}
static double now(void) { struct timespec t; clock_gettime(CLOCK_MONOTONIC, &t);
                          return t.tv_sec + 1e-9 * t.tv_nsec; }
int main(int argc, char **argv) {
    void *lib = dlopen(argv[1], RTLD_NOW | RTLD_LOCAL);
    int n = atoi(argv[3]), i, k, nu = atoi(argv[4]), u0 = atoi(argv[5]);
    fmi2CallbackFunctions cb = {logger, calloc, free, NULL, NULL};
    fmi2InstantiateTYPE *inst = (fmi2InstantiateTYPE *)dlsym(lib, "fmi2Instantiate");
    fmi2SetupExperimentTYPE *setup = (fmi2SetupExperimentTYPE *)dlsym(lib, "fmi2SetupExperiment");
    fmi2EnterInitializationModeTYPE *enter =
        (fmi2EnterInitializationModeTYPE *)dlsym(lib, "fmi2EnterInitializationMode");
    fmi2ExitInitializationModeTYPE *exit_ =
        (fmi2ExitInitializationModeTYPE *)dlsym(lib, "fmi2ExitInitializationMode");
    fmi2SetRealTYPE *setr = (fmi2SetRealTYPE *)dlsym(lib, "fmi2SetReal");
    fmi2GetRealTYPE *getr = (fmi2GetRealTYPE *)dlsym(lib, "fmi2GetReal");
    fmi2DoStepTYPE *step = (fmi2DoStepTYPE *)dlsym(lib, "fmi2DoStep");
    fmi2FreeInstanceTYPE *freei = (fmi2FreeInstanceTYPE *)dlsym(lib, "fmi2FreeInstance");
    fmi2Component c = inst("bench", fmi2CoSimulation, argv[2], "", &cb, fmi2False, fmi2False);
    fmi2ValueReference xv[36], uv[8];
    double x[36], u[8], t = 0.0, t0, sum = 0.0;
    for (k = 0; k < 36; ++k) { xv[k] = (fmi2ValueReference)k; x[k] = 0.0; }
    x[3] = x[7] = x[11] = x[15] = x[19] = x[23] = 1.0; x[14] = 0.5;
    for (k = 0; k < nu; ++k) uv[k] = (fmi2ValueReference)(u0 + k);
    setup(c, fmi2False, 0.0, 0.0, fmi2False, 0.0); enter(c); exit_(c);
    t0 = now();
    for (i = 0; i < n; ++i) {
        x[0] = 1e-6 * i;
        setr(c, xv, 36, x);
        step(c, t, 1e-3, fmi2True);
        t += 1e-3;
        getr(c, uv, nu, u);
        sum += u[0];
    }
    printf("%.6f %g\n", (now() - t0) / n * 1e6, sum);
    freei(c);
    return 0;
}
"""


def fmu_costs(fmu: Path, repeats: int) -> dict[str, float]:
    from fmpy import extract, read_model_description
    from fmpy.fmi2 import FMU2Slave

    from rodlift_fmu.build import fmi_include_dir
    from rodlift_fmu.variables import input_names, state_names

    md = read_model_description(str(fmu))
    vr = {v.name: v.valueReference for v in md.modelVariables}
    xs = [vr[n] for n in state_names()]
    us = [vr[n] for n in input_names("manipulator")]
    unzip = extract(str(fmu))
    out = {}
    try:
        f = FMU2Slave(
            guid=md.guid,
            unzipDirectory=unzip,
            modelIdentifier=md.coSimulation.modelIdentifier,
            instanceName="bench",
        )
        f.instantiate()
        f.setupExperiment(startTime=0.0)
        f.enterInitializationMode()
        f.exitInitializationMode()
        x0 = [float(md.modelVariables[i].start) for i in range(36)]
        samples, t = [], 0.0
        for i in range(repeats):
            x0[0] = 1e-6 * i
            start = time.perf_counter()
            f.setReal(xs, x0)
            f.doStep(t, 1e-3)
            f.getReal(us)
            samples.append(time.perf_counter() - start)
            t += 1e-3
        out["FMU via fmpy (setReal + doStep + getReal)"] = 1e6 * float(np.median(samples))
        # raw ctypes, preallocated
        setr, getr, step = (f._functions[n] for n in ("fmi2SetReal", "fmi2GetReal", "fmi2DoStep"))
        xv = (ctypes.c_uint * 36)(*xs)
        uv = (ctypes.c_uint * len(us))(*us)
        xa = (ctypes.c_double * 36)(*x0)
        ua = (ctypes.c_double * len(us))()
        comp = f.component
        samples = []
        for i in range(repeats):
            xa[0] = 1e-6 * i
            start = time.perf_counter()
            setr(comp, xv, 36, xa)
            step(comp, t, 1e-3, 1)
            getr(comp, uv, len(us), ua)
            samples.append(time.perf_counter() - start)
            t += 1e-3
        out["FMU via ctypes (same calls, preallocated arrays)"] = 1e6 * float(np.median(samples))
        f.terminate()
        f.freeInstance()
        gcc = shutil.which("gcc")
        if gcc is not None:
            with tempfile.TemporaryDirectory() as tmp:
                src = Path(tmp) / "loop.c"
                src.write_text(C_LOOP)
                exe = Path(tmp) / "loop"
                subprocess.run(
                    [gcc, "-O2", f"-I{fmi_include_dir()}", str(src), "-o", str(exe), "-ldl"],
                    check=True,
                )
                so = Path(unzip) / "binaries" / "linux64" / f"{md.coSimulation.modelIdentifier}.so"
                res = subprocess.run(
                    [str(exe), str(so), md.guid, str(repeats * 5), str(len(us)), str(us[0])],
                    capture_output=True,
                    text=True,
                    check=True,
                )
                out["FMU from C (same calls, mean)"] = float(res.stdout.split()[0])
    finally:
        shutil.rmtree(unzip, ignore_errors=True)
    return out


def drake_cost(repeats: int) -> float:
    from pydrake.systems.framework import DiagramBuilder

    from rodlift_drake.scenario import load_scenario
    from rodlift_drake.systems.controller import Controller, FlatnessReference
    from rodlift_drake.systems.transforms import InputTransform, StateTransform

    sc = load_scenario(SCENARIO)
    pc = sc.controller_params
    b = DiagramBuilder()
    f = b.AddNamedSystem("state_transform", StateTransform(sc.problem, pc))
    ref = b.AddNamedSystem("flatness_reference", FlatnessReference(sc.problem, sc.reference, pc))
    ctrl = b.AddNamedSystem("controller", Controller(sc.problem, pc, sc.gains, sc.laws, sc.cascade))
    ubar = b.AddNamedSystem("input_transform", InputTransform(sc.problem, pc, sc.gains))
    b.ExportInput(f.GetInputPort("x"), "x")
    b.ConnectInput("x", ubar.GetInputPort("x"))
    b.Connect(f.GetOutputPort("y"), ctrl.GetInputPort("y"))
    b.Connect(ref.GetOutputPort("jet"), ctrl.GetInputPort("jet"))
    b.Connect(ctrl.GetOutputPort("v"), ubar.GetInputPort("v"))
    b.ExportOutput(ubar.GetOutputPort("u"), "u")
    diagram = b.Build()
    ctx = diagram.CreateDefaultContext()
    xin, uout = diagram.get_input_port(0), diagram.get_output_port(0)
    x = sc.x0.copy()
    samples, t = [], 0.0
    for i in range(repeats):
        x[0] = 1e-6 * i
        start = time.perf_counter()
        xin.FixValue(ctx, x)
        ctx.SetTime(t)
        uout.Eval(ctx)
        samples.append(time.perf_counter() - start)
        t += 1e-3
    return 1e6 * float(np.median(samples))


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=5000)
    parser.add_argument("--out", type=Path, default=RESULTS)
    args = parser.parse_args(argv)

    from rodlift_fmu.build import export_fmu

    with tempfile.TemporaryDirectory() as tmp:
        fmu = export_fmu(SCENARIO, Path(tmp) / "controller.fmu", "controller")
        costs = fmu_costs(fmu, args.repeats)
    drake = drake_cost(args.repeats)
    fmpy_us = costs["FMU via fmpy (setReal + doStep + getReal)"]
    lines = [
        "rodlift controller: one evaluation (new x and t -> u), paper_manipulator_nominal",
        f"python {platform.python_version()}, {platform.machine()}, {platform.processor() or ''}",
        f"repeats {args.repeats} (medians; the C loop: mean of {5 * args.repeats})",
        "",
    ]
    for name, us in costs.items():
        lines.append(f"{name:58s} {us:9.2f} us")
    lines.append("Drake Diagram (StateTransform, FlatnessReference,")
    lines.append(
        f"{'  Controller, InputTransform: FixValue x, SetTime, Eval u)':58s} {drake:9.2f} us"
    )
    lines += [
        "",
        f"ratio Drake / FMU via fmpy   = {drake / fmpy_us:8.1f}",
        f"ratio Drake / FMU via ctypes = "
        f"{drake / costs['FMU via ctypes (same calls, preallocated arrays)']:8.1f}",
    ]
    if "FMU from C (same calls, mean)" in costs:
        lines.append(
            f"ratio Drake / FMU from C     = {drake / costs['FMU from C (same calls, mean)']:8.1f}"
        )
    text = "\n".join(lines) + "\n"
    print(text, end="")
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(text)
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
