"""The fused engine with the vehicle against the fused engine on the ideal vehicle.

    python bench/bench_vehicle.py [--repeats 5] [--rounds 3] [--scenarios NAME ...]
                                  # writes bench/results/vehicle.json and vehicle.md

Four cases (``CASES``), each a few runs of the fused engine against its "ideal"
baseline: paper_manipulator and paper_slung on the ideal vehicle (no ``vehicle``
section), with ``vehicle: {preset: carrier_1_7kg}`` (the motors' 30 ms lag with the
controller's lag compensation, the default) and the same with
``lag_compensation: false``; the shipped diagrams/vehicle_manipulator_robust.yaml
(thrust_feedback 5, UAV attitude kp 6) against paper_manipulator_robust.yaml (the
same robust parts on the ideal vehicle), against itself with ``vehicle`` removed
(kp 6 on the ideal vehicle) and with the engine's step cap for motor states off
(``rodlift_drake.engines.fused.STABLE_STEP_FRACTION``); the shipped
diagrams/vehicle_slung_robust.yaml against itself with ``vehicle`` removed (robust
estimation only in both). The integration alone, the runs of a case alternating in
one process, ``--repeats`` runs per round and ``--rounds`` rounds (the machine is
shared: each round's ratios show the spread); the ratios are run time / ideal time
of the medians over all runs. A variant that does not run to the end (a guard stops
it) is reported with its stop and not timed. Each run's accuracy: the largest
deviation of its logged plant state from the same run at integrator.accuracy 1e-12
(CVODES at 1e-15).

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
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from bench_speed import machine  # noqa: E402

import rodlift_drake.engines.fused as fused_engine  # noqa: E402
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

PRESET = "carrier_1_7kg"
COMPENSATED = {"preset": PRESET}
LAGGED = {"preset": PRESET, "lag_compensation": False}
KEEP = "keep"  # the scenario file's own vehicle section
#: Each case: label -> (scenario file, vehicle: None ideal / KEEP / a section, the
#: engine's step cap on). "ideal" is the baseline of the case's ratios.
CASES = {
    "paper_manipulator": {
        "ideal": ("paper_manipulator", None, True),
        "compensated": ("paper_manipulator", COMPENSATED, True),
        "lagged": ("paper_manipulator", LAGGED, True),
    },
    "paper_slung": {
        "ideal": ("paper_slung", None, True),
        "compensated": ("paper_slung", COMPENSATED, True),
        "lagged": ("paper_slung", LAGGED, True),
    },
    "vehicle_manipulator_robust": {
        "ideal": ("paper_manipulator_robust", None, True),
        "ideal, kp 6": ("vehicle_manipulator_robust", None, True),
        "shipped": ("vehicle_manipulator_robust", KEEP, True),
        "shipped, no step cap": ("vehicle_manipulator_robust", KEEP, False),
    },
    "vehicle_slung_robust": {
        "ideal": ("vehicle_slung_robust", None, True),
        "shipped": ("vehicle_slung_robust", KEEP, True),
    },
}
SCENARIOS = tuple(CASES)


NOTES = """
## Why the vehicle runs cost more

(The instruction counts and CVODES settings below were measured with the earlier
robust controller, its bounded integrals and thrust scale; the table above is the
current one. The robust problem-1 loop is now 8,385 instructions with the lead against
3,148 without. With it the step cap no longer saves time on the shipped
vehicle_manipulator_robust, 13,249 right-hand sides against 14,165 without the cap but
0.26 s against 0.21 s in the median run, and it still keeps the run 20 times closer to
its reference, 1.1e-12 against 2.1e-11; the ideal run: 4.6e-12.)

wall ratio = (right-hand sides ratio) x (run time per right-hand side ratio), the
columns above (the column "one compiled rhs", a few microseconds timed alone on a
loaded machine, is noisy; the run time per right-hand side is the steadier measure).
Two causes: the motors' fast poles (the step count) and the lag compensation's lead
(the cost of a right-hand side).

**1. The motors' poles make the loop stiff for CVODES's Adams formulas.** With
motor states the loop's Jacobian gains four real eigenvalues, the rotors' error
modes: -(1 + K)/T while no rotor is at a limit (T = 30 ms, K =
``vehicle.thrust_feedback``: -33 /s for K = 0, -200 /s for the shipped
vehicle_manipulator_robust's K = 5), near -1/T without the compensation; the ideal
loop's are at most 2.7 /s (paper_manipulator at t = 6.7 s and 20 s). The Adams
formulas of orders 6-8 that CVODES uses at this tolerance have small stability
regions (on the negative real axis about |h lambda| < 1.2 at order 6, less at higher
orders). With K = 0 (paper_manipulator) the steps average 10 ms (5.8 ms lagged)
where the ideal run's average 25 ms: loosening the tolerance 10,000-fold halves the
ideal run's steps but takes a third off the compensated run's:

| CVODES tolerance | ideal steps | compensated | lagged |
|---|---|---|---|
| 1e-9 | 389 | 1,306 | 1,994 |
| 1e-11 | 501 | 1,500 | 2,605 |
| 1e-13 (the engine's) | 807 | 1,931 | 3,451 |

With K = 5 the pole is six times faster, and CVODES's step control cycles: h grows
past the stability limit, the functional iteration stops converging or the error
test fails, h is cut and grows again (26 convergence failures, 11,507 steps, 32,567
right-hand sides, and the run farther from its reference, 4.0e-11, than the ideal
run is from its own, 5.5e-12). **The engine now caps the step** at 0.6 T / (1 + K)
when that mode is faster than 100 /s (3 ms here; `STABLE_STEP_FRACTION`,
`FAST_MODE_RATE` in `rodlift_drake/engines/fused.py`): 7,089 steps, 14,031
right-hand sides, 9.2e-12 (the rows "shipped" and "shipped, no step cap" above).
With K = 0 a cap (18 ms) saved nothing (paper_manipulator compensated 4,498
right-hand sides against 4,473, paper_slung compensated 6,659 against 6,118), so K =
0 runs are not capped. Settings tried on vehicle_manipulator_robust at the engine's
tolerance 1e-13 (deviation: the internal state's largest deviation on the log grid
from the run at 1e-15; the ideal paper_manipulator_robust: 1,543 steps, 3,069
right-hand sides, 5.5e-12; * over all states, the controller's and the rotors' thrusts
in N included):

| CVODES setting (K = 5) | steps | right-hand sides | deviation |
|---|---|---|---|
| Adams order <= 8, no cap (the engine before) | 11,507 | 32,567 | 4.0e-11 |
| order <= 5 / <= 6 | 7,085 / 6,688 | 16,212 / 16,022 | 7.0e-11 / 6.0e-11 |
| order <= 6 / <= 7 at tolerance 1e-14 | 7,540 / 7,668 | 17,734 / 18,475 | 3.5e-12 / 2.6e-12 |
| nonlin_conv_coeff 0.003 (0.01 in the engine) | 12,307 | 34,819 | 9.4e-13 |
| step cap 2 / 2.5 ms | 10,139 / 8,197 | 18,612 / 16,828 | 7.9e-12 / 7.4e-12 |
| **step cap 3 ms (the engine)** | 7,089 | 14,031 | 9.2e-12 |
| step cap 3.5 / 4 ms | 6,515 / 6,679 | 14,359 / 15,532 | 4.9e-11 / 5.1e-11 |
| step cap 3 ms, order <= 6 / <= 7 | 7,106 / 7,091 | 14,264 / 14,473 | 1.1e-11 / 9.6e-12 |
| Adams, Newton iteration, exact Jacobian | 4,030 | 5,344 and 361 Jacobians | 4.3e-11 * |
| Adams, Newton, CasADi's finite-difference Jacobian | 4,469 | 5,283 and 438 Jacobians | 1.2e-11 * |
| Adams, Newton, the motor block df'/df of the Jacobian only | 56,628 | 64,039 | 1.4e-11 * |
| BDF (order <= 5), Newton, difference Jacobian | 6,553 | 6,762 and 353 Jacobians | 4.8e-10 * |
| BDF, Newton, exact Jacobian, tol 1e-12 / 1e-11 | 4,490 / 3,250 | 4,653 / 3,359 | 1.9e-9 / 8e-9 * |
| BDF, Newton, the motor block only, tol 1e-13 | 6,841 | 7,091 and 370 Jacobians | 1.8e-10 |
| the same at tolerance 3e-14 / 1e-14 | 7,981 / 9,853 | 8,254 / 10,125 | 7.4e-11 / 2.3e-11 |

Newton iteration takes fewer steps than the cap but does not pay: the exact Jacobian
of the loop with the lead (a derivative of a derivative of the controller) is a
17.9 MB library at -O0, 16 ms a call (361 calls: 5.0 s for the run), with the
finite-difference one the run takes 3.1 s (against 0.6-1.3 s for the capped run on
the same loaded machine); the motor block
alone leaves out df'/dz, (1 + K)/T times the controller's gains, which the
iteration needs. BDF, stable at any step, is limited to order 5: at the engine's
tolerance it needs about as many steps as the capped Adams run and lands 20 times
farther from the reference (with the motor block as its Jacobian, enough for BDF's
iteration, about the capped Adams run's time); at 1e-14 it takes 1.5 times the
capped run's time (5 alternating runs: 0.87 s against 0.59 s) and is still 2.5 times
farther; at looser tolerances, fewer steps, farther still. An
L-stable method of high order (an extrapolation method such as SEULEX, or an
exponential integrator for the motors' linear error mode) is not among CasADi's
integrators. On paper_slung (K = 0) the steps rise less (1.57-1.66 times); its ideal
run's steps are already shorter (18 ms on average against 25 ms); on
vehicle_slung_robust (K = 0) they do not rise at all (1.03).

**2. The lag compensation's right-hand side costs more.** The lead w + T w' needs
w', the controller's wrench's exact rate along the loop: a forward-mode derivative
of the whole controller (``rodlift_drake.model.functions.compensation_function``),
7,219 instructions against 2,504 for problem 1, 24,262 against 8,112 for problem 1's
robust loop, 100,223 against 34,520 for problem 2 and 102,732 against 35,307 for
problem 2's robust loop with estimation. The model's native code compiles sources
over 300 kB at gcc -O0 (``rodlift_drake.model.native``): problem 1's robust loop
with the lead is 584 kB of C, and at -O0 its run took 2.4 times as long as at -O1
(medians of 5 alternating runs, 1.05 s and 0.44 s, the same states to the bit).
**The engine now compiles a vehicle's loop at -O1 up to 30,000 instructions**
(`VEHICLE_OPTIMIZE_MAX_INSTRUCTIONS`; -O1 takes about 13 s of CPU once per machine
on those 584 kB). Problem 2's loops with the lead (2.4 MB of C) stay at -O0: gcc -O1
did not finish them within 10 minutes on this machine (an earlier measurement), and
CasADi's common subexpression elimination
(``casadi.cse``) removes nothing from these graphs (problem 1's robust loop: 24,262
instructions before and after). Hence paper_slung compensated's and
vehicle_slung_robust's 4-5 times the ideal run's time per right-hand side.

**The engine before and after, on the shipped vehicle_manipulator_robust** (7
alternating runs in one process, the old path rebuilt: no cap, the loop at -O0):
1.37 s before, 0.29 s after (0.21 of the time).

**Earlier change.** The fused loop is compiled without the forward derivative
CVODES's functional iteration never evaluates (its C source was 4-5 times as large:
paper_manipulator's compensated loop 723 kB, then over the -O1 limit; now 156 kB at
-O1, 0.70 of its former run time, the same states to the bit).
"""


def variants(name: str) -> dict[str, tuple[Scenario, bool]]:
    out = {}
    for label, (file, vehicle, cap) in CASES[name].items():
        sc = load_scenario(ROOT / "diagrams" / f"{file}.yaml").replace(engine="fused")
        out[label] = (sc if vehicle == KEEP else sc.replace(vehicle=vehicle), cap)
    return out


def timed_run(sc: Scenario, cap: bool):
    """``run_fused``, with the engine's step cap for motor states off if not ``cap``."""
    if cap:
        return run_fused(sc)
    saved = fused_engine.stable_step
    fused_engine.stable_step = lambda _sc: None
    try:
        return run_fused(sc)
    finally:
        fused_engine.stable_step = saved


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


#: The accuracy check's reference: the same run at integrator.accuracy 1e-12, i.e.
#: CVODES at its tolerance floor 1e-15 (the engine's 1e-13 times 100 tighter).
REFERENCE_ACCURACY = 1e-12


def deviation(sc: Scenario, run) -> float:
    """The largest deviation of the run's logged plant state (36 numbers per sample,
    positions in m, rotations, velocities) from the same scenario at
    ``REFERENCE_ACCURACY``."""
    ref = run_fused(sc.replace(integrator={**sc.integrator, "accuracy": REFERENCE_ACCURACY}))
    if ref.x.shape != run.x.shape:
        raise RuntimeError(f"the reference run of {sc.name} stopped at t = {ref.times[-1]:g}")
    return float(np.max(np.abs(run.x - ref.x)))


def measure(names: tuple[str, ...], repeats: int, rounds: int) -> dict:
    cases, out = {}, {}
    for name in names:
        runs = variants(name)
        out[name] = {}
        timed = {}
        for label, (sc, cap) in runs.items():
            start = time.perf_counter()
            raw = timed_run(sc, cap)  # compiles on an empty cache (not in raw.wall_s)
            entry = {
                "scenario": CASES[name][label][0],
                "kind": vehicle_kind(sc.vehicle),
                "step_cap_s": fused_engine.stable_step(sc) if cap else None,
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
                entry["deviation"] = deviation(sc, raw)
                timed[label] = (sc, cap)
            else:
                entry["wall_s"] = raw.wall_s
            out[name][label] = entry
            print(
                f"{name:26s} {label:20s} {raw.stats['steps']:6d} steps "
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
                for label, (sc, cap) in timed.items():
                    walls[label].append(timed_run(sc, cap).wall_s)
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
        "| one compiled rhs [us] (/ ideal) | instructions | step cap [ms] "
        "| deviation from the 1e-15 run |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|",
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
            cap = "" if e["step_cap_s"] is None else f"{1e3 * e['step_cap_s']:.1f}"
            lines.append(
                f"| {name} | {label} | {e['wall_s']:.4f} | **{e['ratio']:.2f}** | {rounds} "
                f"| {e['steps']} ({e['steps_ratio']:.2f}) "
                f"| {e['derivative_evaluations']} ({e['evaluations_ratio']:.2f}) "
                f"| {1e6 * e['run_per_evaluation_s']:.1f} ({e['run_per_evaluation_ratio']:.2f}) "
                f"| {1e6 * e['rhs_call_s']:.1f} ({e['rhs_call_ratio']:.2f}) "
                f"| {e['instructions']} "
                f"| {cap} "
                f"| {e['deviation']:.1e} |"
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
        "engine's integration alone. paper_manipulator and paper_slung: ideal / "
        f"`vehicle: {{preset: {PRESET}}}` (lag compensated) / the same with "
        "`lag_compensation: false`; vehicle_manipulator_robust: the ideal baseline is "
        "paper_manipulator_robust (the same robust parts), then the shipped scenario "
        "without its vehicle (its UAV attitude kp 6 on the ideal vehicle), the shipped "
        "scenario, and the same with the engine's step cap off; vehicle_slung_robust: "
        "without and with its vehicle. The runs of a case alternate in one process, "
        f"{result['repeats']} runs per round, {result['rounds']} rounds; the ratios of "
        "the medians over all runs to the ideal run's, and of each round's. Deviation: "
        "the largest deviation of the logged plant state from the same run at "
        "integrator.accuracy 1e-12 (CVODES at 1e-15).",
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
