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

Derivatives (the same controller FMU, FMI 2.0 and 3.0, through ctypes): one
directional derivative du = (du/dx) dx (fmi2GetDirectionalDerivative, 7 unknowns,
36 knowns); the full 7 x 36 Jacobian du/dx by 36 directional derivatives (FMI 2.0) or
by 7 adjoint derivatives (fmi3GetAdjointDerivative); and the closed-loop Jacobian of
``rodlift_fmu.linearize`` at the (+,+) hover equilibrium (20 x 20, from 20 + 7 + 36
directional derivatives; FMUs already built).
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


def _median_us(fn, repeats: int) -> float:
    samples = []
    for _ in range(repeats):
        start = time.perf_counter()
        fn()
        samples.append(time.perf_counter() - start)
    return 1e6 * float(np.median(samples))


def _controller_derivatives(fmu: Path, version: int, repeats: int) -> dict[str, float]:
    from rodlift_fmu.access import FmuInstance

    out = {}
    with FmuInstance(fmu, "cs", "bench") as c:
        c.start()
        f, comp = c.fmu, c.fmu.component
        uv, xv, nu = c.port("u").vrs, c.port("x").vrs, c.port("u").size
        uvs = (ctypes.c_uint * len(uv))(*uv)
        xvs = (ctypes.c_uint * len(xv))(*xv)
        seed = (ctypes.c_double * 36)(*np.linspace(-1, 1, 36))
        sens = (ctypes.c_double * 36)()
        if version == 2:
            dd = f.dll.fmi2GetDirectionalDerivative
            one = (ctypes.c_double * 1)(1.0)
            columns = [(ctypes.c_uint * 1)(v) for v in xv]
            out["FMI 2.0 one directional derivative (ctypes)"] = _median_us(
                lambda: dd(comp, uvs, nu, xvs, 36, seed, sens), repeats
            )

            def full() -> None:
                for col in columns:
                    dd(comp, uvs, nu, col, 1, one, sens)

            out["FMI 2.0 du/dx, 36 directional derivatives"] = _median_us(full, repeats // 20)
        else:
            dd, adj = f.dll.fmi3GetDirectionalDerivative, f.dll.fmi3GetAdjointDerivative
            out["FMI 3.0 one directional derivative (ctypes)"] = _median_us(
                lambda: dd(comp, uvs, 1, xvs, 1, seed, 36, sens, nu), repeats
            )
            rows = [(ctypes.c_double * nu)(*np.eye(nu)[k]) for k in range(nu)]

            def full() -> None:
                for row in rows:
                    adj(comp, uvs, 1, xvs, 1, row, nu, sens, 36)

            out["FMI 3.0 du/dx, 7 adjoint derivatives"] = _median_us(full, repeats // 20)
    return out


def derivative_costs(tmp: Path, repeats: int) -> dict[str, float]:
    import copy

    import yaml

    from rodlift_fmu.build import export_fmu
    from rodlift_fmu.linearize import linearize

    out = {}
    for version in (2, 3):
        fmu = export_fmu(SCENARIO, tmp / f"c{version}.fmu", "controller", fmi_version=version)
        out.update(_controller_derivatives(fmu, version, repeats))
    hover = copy.deepcopy(
        yaml.safe_load((ROOT / "diagrams" / "hover_manipulator_nominal.yaml").read_text())
    )
    hover["initial_state"] = {"type": "equilibrium"}
    plant = export_fmu(hover, tmp / "hp.fmu", "plant")
    ctrl = export_fmu(hover, tmp / "hc.fmu", "controller")
    runs = 5
    start = time.perf_counter()
    for _ in range(runs):
        linearize(plant, ctrl)
    out["rodlift_fmu.linearize, closed loop (20 x 20), hover"] = (
        1e6 * (time.perf_counter() - start) / runs
    )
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
        derivs = derivative_costs(Path(tmp), args.repeats)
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
    lines += ["", "derivatives (medians; the linearization: mean of 5)"]
    for name, us in derivs.items():
        lines.append(f"{name:58s} {us:9.1f} us")
    text = "\n".join(lines) + "\n"
    print(text, end="")
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(text)
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
