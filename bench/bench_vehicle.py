"""The fused engine with the vehicle against the fused engine on the ideal vehicle.

    python bench/bench_vehicle.py [--repeats 5] [--rounds 3] [--scenarios NAME ...]
                                  # writes bench/results/vehicle.json and vehicle.md

For each scenario (default: paper_manipulator, paper_slung and their robust
variants) three runs of the fused engine: the ideal vehicle (no ``vehicle``
section), ``vehicle: {preset: carrier_1_7kg}`` (the motors' 30 ms lag with the
controller's lag compensation, the default) and the same with
``lag_compensation: false``. The integration alone, the three alternating in one
process, ``--repeats`` runs per round and ``--rounds`` rounds (the machine is
shared: each round's ratios show the spread); the ratios are vehicle time / ideal
time of the medians over all runs. A variant that does not run to the end (a
guard stops it) is reported with its stop and not timed.

The ratio splits into CVODES's work and the cost of one evaluation:
wall ratio = (right-hand sides ratio) x (time per right-hand side ratio). The time
of one call of the compiled right-hand side alone (through a bound buffer, at the
run's last state) is measured separately: if it carries the ratio, the cost is the
compiled function's; if the number of steps does, it is the integration's (the
motors' 30 ms pole, or the lead's).
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from rodlift_drake.engines.fused import (  # noqa: E402
    _parameters,
    fused_loop,
    run_fused,
)
from rodlift_drake.model.embedding import state_to_internal  # noqa: E402
from rodlift_drake.model.functions import check_laws, closed_loop_function  # noqa: E402
from rodlift_drake.model.native import NumericFunction  # noqa: E402
from rodlift_drake.model.vehicle import vehicle_kind  # noqa: E402
from rodlift_drake.scenario import Scenario, load_scenario  # noqa: E402

SCENARIOS = ("paper_manipulator", "paper_slung", "paper_manipulator_robust", "paper_slung_robust")
PRESET = "carrier_1_7kg"
VARIANTS = {
    "ideal": None,
    "compensated": {"preset": PRESET},
    "lagged": {"preset": PRESET, "lag_compensation": False},
}


NOTES = """
## Why the vehicle runs cost more

wall ratio = (right-hand sides ratio) x (run time per right-hand side ratio), the
columns above. Two causes, measured on paper_manipulator unless named otherwise
(diagnostics made with this engine's CVODES settings on the same machine, not by
this script):

**1. The motors' poles make the loop stiff for CVODES's Adams formulas (the step
count).** At t = 6.7 s and 20 s of the ideal run the loop's Jacobian has eigenvalues
of at most 2.7 /s; with the vehicle it has four more near -1/T = -33 /s
(compensated: -33.3 /s, the lag's own pole; lagged: -30 to -32 /s, and a slow pair
becomes poorly damped, -0.16 +- 3.33j /s at t = 6.7 s). The Adams formulas of
orders 6-8 that CVODES uses at this tolerance have small stability regions (on the
negative real axis about |h lambda| < 1.2 at order 6, less at higher orders), so
the vehicle runs' steps average 10 ms (5.8 ms lagged) where the ideal run's average
25 ms. The evidence that this is stability, not accuracy: loosening the tolerance
10,000-fold halves the ideal run's steps (-52 %) but takes only a third off the
compensated run's (-32 %); the lagged run's fall by 42 %, so part of its steps go to
accuracy (its solution has the poorly damped pair), part to stability.

| CVODES tolerance | ideal steps | compensated | lagged |
|---|---|---|---|
| 1e-9 | 389 | 1,306 | 1,994 |
| 1e-11 | 501 | 1,500 | 2,605 |
| 1e-13 (the engine's) | 807 | 1,931 | 3,451 |

An explicit method sees the same (scipy's DOP853 at rtol 1e-10: 236 steps ideal,
1,523 compensated, 1,058 lagged; with the lag set to 3 ms, 10 ms, 30 ms, 100 ms the
lagged run's steps over 5 s at rtol 1e-10 are 1,293, 624, 255, 238). Settings
tried on the compensated run at the engine's tolerance (steps / right-hand sides;
the engine: order <= 8, nonlin_conv_coeff 0.01, functional iteration, 1,931 /
4,473):

| CVODES setting | steps | right-hand sides |
|---|---|---|
| Adams order <= 5 | 4,113 | 8,260 |
| order <= 6 | 2,463 | 5,012 |
| order <= 12 | 4,283 | 9,102 |
| nonlin_conv_coeff 0.1 | 6,086 | 8,825 |
| nonlin_conv_coeff 0.001 | 1,975 | 5,414 |
| nonlin_conv_coeff 1e-4 | 2,809 | 8,472 |
| Newton iteration (exact Jacobian), Adams | 1,858 | 2,417 and 178 Jacobians (1.6x the run time) |
| BDF (order <= 5), Newton | 5,208 | 5,905 (3.1x) |

None takes fewer steps: Newton iteration does not enlarge the Adams formulas'
stability region, and BDF, stable there, is limited to order 5, which needs more
steps at 1e-13 (lagged: 12,320). A stiff method of high order (an extrapolation
method such as SEULEX) is not among CasADi's integrators. On paper_slung the steps
rise less (1.57-1.66 times); its ideal run's steps are already shorter (18 ms on
average against 25 ms).

**2. The lag compensation's right-hand side costs about 3 times as much (the
cost per evaluation).** The lead w + T w' needs w', the controller's wrench's exact
rate along the loop: a forward-mode derivative of the whole controller
(``rodlift_drake.model.functions.compensation_function``), 7,206 instructions
against 2,504 for problem 1, 100,210 against 34,520 for problem 2. Problem 2's loops
are compiled at gcc -O0 (``rodlift_drake.model.native``: the 2.4 MB of C of the
compensated loop did not finish at -O1 within 10 minutes on this machine); the
uncompensated (lagged) loop costs what the ideal one does.

**What changed in the engine.** The fused loop used to be compiled with its
forward derivative, which CVODES's functional iteration never evaluates; it made
the C source 4-5 times as large: 723 kB for paper_manipulator's compensated loop,
over the -O1 limit, so it ran at -O0. Compiled alone (156 kB, -O1) the compensated
paper_manipulator run takes 0.70 of its former time (medians of 21 alternating
runs of the CVODES call alone; the lagged one, -O1 before and after, 1.05;
paper_manipulator_robust's ideal loop, now -O1 too, 0.78), bitwise the same
states (checked for every shipped scenario of the paper's family over 8 s, with and
without the vehicle); the C compiler's work on an empty
cache falls with the source (problem 2 compensated: 10.7 MB of C before, 2.4 MB
now).

**The robust controller with the vehicle** does not yet fly the paper's reference
on this vehicle (a known open problem in the model): paper_manipulator_robust
diverges with and without the lag compensation (position guard at 7.46 s and
8.75 s), paper_slung_robust with it stops at the alignment guard at 2.07 s; these
runs are listed above with their stops and are not timed. paper_slung_robust
without the compensation runs to the end and is timed.
"""


def machine() -> dict:
    cpu = "unknown"
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    from importlib.metadata import version

    return {
        "cpu": cpu,
        "cores": os.cpu_count(),
        "python": platform.python_version(),
        "casadi": version("casadi"),
        "load_average_at_start": os.getloadavg(),
    }


def variants(name: str) -> dict[str, Scenario]:
    sc = load_scenario(ROOT / "diagrams" / f"{name}.yaml").replace(engine="fused")
    return {
        label: sc if vehicle is None else sc.replace(vehicle=vehicle)
        for label, vehicle in VARIANTS.items()
    }


def rhs_call(sc: Scenario, run, repeats: int = 300) -> tuple[float, int]:
    """One call of the fused loop's compiled right-hand side (median of 5 batches) at
    the run's last state, and the loop function's instruction count."""
    kind = vehicle_kind(sc.vehicle)
    laws = check_laws(sc.problem, sc.laws)
    loop = fused_loop(sc.problem, laws, sc.cascade, sc.robust, kind)
    rhs = NumericFunction(loop.dae, native=False, constants={2: [], 4: []})
    p = _parameters(sc)
    parts = [state_to_internal(run.x[:, -1], sc.plant_params.l)]
    parts += [run.xi[:, -1]] if run.xi is not None else []
    parts += [run.motors[:, -1]] if run.motors is not None else []
    z = np.concatenate(parts)
    rhs(0.0, z, p)
    batches = []
    for _ in range(5):
        start = time.perf_counter()
        for _ in range(repeats):
            rhs(sc.duration, z, p)
        batches.append((time.perf_counter() - start) / repeats)
    fn = closed_loop_function(sc.problem, laws, sc.cascade, robust=sc.robust, vehicle=kind)
    return float(np.median(batches)), int(fn.n_instructions())


def measure(names: tuple[str, ...], repeats: int, rounds: int) -> dict:
    cases, out = {}, {}
    for name in names:
        runs = variants(name)
        out[name] = {}
        timed = {}
        for label, sc in runs.items():
            start = time.perf_counter()
            raw = run_fused(sc)  # compiles on an empty cache (not in raw.wall_s)
            entry = {
                "kind": vehicle_kind(sc.vehicle),
                "end_s": float(raw.times[-1]),
                "duration_s": sc.duration,
                "stopped": raw.aborted,
                "steps": raw.stats["steps"],
                "derivative_evaluations": raw.stats["derivative_evaluations"],
                "cvodes_calls": raw.stats["cvodes_calls"],
                "first_run_s": time.perf_counter() - start,
            }
            if raw.aborted is None:
                entry["rhs_call_s"], entry["instructions"] = rhs_call(sc, raw)
                timed[label] = sc
            else:
                entry["wall_s"] = raw.wall_s
            out[name][label] = entry
            print(
                f"{name:26s} {label:12s} {raw.stats['steps']:6d} steps "
                f"{raw.stats['derivative_evaluations']:6d} evaluations, to t = "
                f"{raw.times[-1]:.2f} s" + ("" if raw.aborted is None else f": {raw.aborted}"),
                flush=True,
            )
        cases[name] = timed
    for name in names:
        for label in cases[name]:
            out[name][label]["runs_s"] = []
            out[name][label]["rounds_s"] = []
    for k in range(rounds):
        load = os.getloadavg()
        for name, timed in cases.items():
            if "ideal" not in timed:
                continue
            walls: dict[str, list[float]] = {label: [] for label in timed}
            for _ in range(repeats):
                for label, sc in timed.items():
                    walls[label].append(run_fused(sc).wall_s)
            ideal = float(np.median(walls["ideal"]))
            line = [f"round {k + 1} (load {load[0]:.1f}): {name:26s} ideal {ideal:.4f} s"]
            for label, values in walls.items():
                entry = out[name][label]
                entry["runs_s"] += values
                entry["rounds_s"].append(float(np.median(values)))
                if label != "ideal":
                    line.append(f"{label} {float(np.median(values)) / ideal:.2f}x")
            print("  ".join(line), flush=True)
    for name, timed in cases.items():
        if "ideal" not in timed:
            continue
        base = out[name]["ideal"]
        base["wall_s"] = float(np.median(base["runs_s"]))
        for label in timed:
            e = out[name][label]
            e["wall_s"] = float(np.median(e["runs_s"]))
            e["ratio"] = e["wall_s"] / base["wall_s"]
            e["round_ratios"] = [
                a / b for a, b in zip(e["rounds_s"], base["rounds_s"], strict=True)
            ]
            e["steps_ratio"] = e["steps"] / base["steps"]
            e["evaluations_ratio"] = e["derivative_evaluations"] / base["derivative_evaluations"]
            e["run_per_evaluation_s"] = e["wall_s"] / e["derivative_evaluations"]
            e["run_per_evaluation_ratio"] = e["run_per_evaluation_s"] / (
                base["wall_s"] / base["derivative_evaluations"]
            )
            e["rhs_call_ratio"] = e["rhs_call_s"] / base["rhs_call_s"]
    return out


def tables(result: dict) -> str:
    lines = [
        "| scenario | vehicle | wall [s] | / ideal | per round | steps (/ ideal) "
        "| right-hand sides (/ ideal) | run time per rhs [us] (/ ideal) "
        "| one compiled rhs [us] (/ ideal) | instructions |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for name, entries in result["cases"].items():
        for label, e in entries.items():
            if e["stopped"] is not None:
                lines.append(
                    f"| {name} | {label} | stops at t = {e['end_s']:.2f} of {e['duration_s']:g} s "
                    f"(not timed) | | | {e['steps']} | {e['derivative_evaluations']} | | | |"
                )
                continue
            if "ratio" not in e:
                continue
            rounds = ", ".join(f"{x:.2f}" for x in e["round_ratios"])
            lines.append(
                f"| {name} | {label} | {e['wall_s']:.4f} | **{e['ratio']:.2f}** | {rounds} "
                f"| {e['steps']} ({e['steps_ratio']:.2f}) "
                f"| {e['derivative_evaluations']} ({e['evaluations_ratio']:.2f}) "
                f"| {1e6 * e['run_per_evaluation_s']:.1f} ({e['run_per_evaluation_ratio']:.2f}) "
                f"| {1e6 * e['rhs_call_s']:.1f} ({e['rhs_call_ratio']:.2f}) "
                f"| {e['instructions']} |"
            )
    stops = [
        f"- {name}, {label}: {e['stopped']}"
        for name, entries in result["cases"].items()
        for label, e in entries.items()
        if e["stopped"] is not None
    ]
    if stops:
        lines += ["", "Runs that stop early (not timed):", "", *stops]
    return "\n".join(lines) + "\n"


def report(result: dict, notes: str) -> str:
    m = result["machine"]
    load = ", ".join(f"{x:.1f}" for x in m["load_average_at_start"])
    load_end = ", ".join(f"{x:.1f}" for x in m["load_average_at_end"])
    head = [
        "# The fused engine with the vehicle against the ideal vehicle",
        "",
        "Written by `python bench/bench_vehicle.py` (see `bench/README.md`): the fused "
        f"engine's integration alone, ideal / `vehicle: {{preset: {PRESET}}}` (lag "
        "compensated) / the same with `lag_compensation: false`, alternating in one "
        f"process, {result['repeats']} runs per round, {result['rounds']} rounds; the "
        "ratios of the medians over all runs to the ideal run's, and of each round's.",
        "",
        f"Machine: {m['cpu']}, {m['cores']} cores (shared with other work), Python "
        f"{m['python']}, casadi {m['casadi']}; load average (1, 5, 15 min) {load} at the "
        f"start, {load_end} at the end.",
        "",
    ]
    return "\n".join(head) + "\n" + tables(result) + notes


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--rounds", type=int, default=3)
    parser.add_argument("--scenarios", nargs="*", default=list(SCENARIOS))
    parser.add_argument("--out", type=Path, default=ROOT / "bench" / "results")
    args = parser.parse_args()
    result = {
        "machine": machine(),
        "repeats": args.repeats,
        "rounds": args.rounds,
        "cases": measure(tuple(args.scenarios), args.repeats, args.rounds),
    }
    result["machine"]["load_average_at_end"] = os.getloadavg()
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / "vehicle.json").write_text(json.dumps(result, indent=2) + "\n")
    (args.out / "vehicle.md").write_text(report(result, NOTES))
    print(tables(result))


if __name__ == "__main__":
    main()
