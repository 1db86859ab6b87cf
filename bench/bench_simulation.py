"""Speed of the closed-loop Diagram: wall time of each shipped scenario, and the cost
of one evaluation of each block (median of repeated calls) in the Drake Diagram.

    python bench/bench_simulation.py        # writes bench/results/simulation.txt
"""

from __future__ import annotations

import platform
import time
from pathlib import Path

import numpy as np

from rodlift_drake.scenario import load_scenario
from rodlift_drake.simulation import simulate
from rodlift_drake.systems.diagram import build_closed_loop

DIAGRAMS = Path(__file__).resolve().parents[1] / "diagrams"
SCENARIOS = ("paper_manipulator_nominal", "paper_manipulator", "paper_slung_nominal", "paper_slung")


def block_costs(name: str, repeats: int = 2000) -> dict[str, float]:
    """Median microseconds per output evaluation of each block with fixed inputs; each
    sample re-fixes the first input (or advances time) to invalidate Drake's cache,
    and that costs about 1-2 us, included."""
    loop = build_closed_loop(
        load_scenario(DIAGRAMS / f"{name}.yaml").closed_loop_config(), with_loggers=False
    )
    diagram = loop.diagram
    root = diagram.CreateDefaultContext()
    costs = {}
    for block, port in (
        ("plant", "tension"),
        ("state_transform", "y"),
        ("flatness_reference", "jet"),
        ("controller", "v"),
        ("input_transform", "u"),
    ):
        system = diagram.GetSubsystemByName(block)
        ctx = system.GetMyContextFromRoot(root)
        fixed = system.CreateDefaultContext()
        fixed.SetTimeStateAndParametersFrom(ctx)
        values = [system.get_input_port(i).Eval(ctx) for i in range(system.num_input_ports())]
        for i, value in enumerate(values):
            system.get_input_port(i).FixValue(fixed, value)
        out = system.GetOutputPort(port)
        samples = []
        for _ in range(repeats):
            start = time.perf_counter()
            if values:
                system.get_input_port(0).FixValue(fixed, values[0])
            else:
                fixed.SetTime(fixed.get_time() + 1e-9)
            out.Eval(fixed)
            samples.append(time.perf_counter() - start)
        costs[f"{block}.{port}"] = 1e6 * float(np.median(samples))
    plant = diagram.GetSubsystemByName("plant")
    fixed = plant.CreateDefaultContext()
    plant.get_input_port(0).FixValue(
        fixed, plant.get_input_port(0).Eval(plant.GetMyContextFromRoot(root))
    )
    samples = []
    for _ in range(repeats):
        start = time.perf_counter()
        plant.EvalTimeDerivatives(fixed)
        samples.append(time.perf_counter() - start)
        fixed.SetTime(fixed.get_time() + 1e-9)
    costs["plant.derivatives"] = 1e6 * float(np.median(samples))
    return costs


def main() -> None:
    lines = [
        f"machine: {platform.processor() or platform.machine()}, python {platform.python_version()}"
    ]
    for name in SCENARIOS:
        res = simulate(DIAGRAMS / f"{name}.yaml")
        s = res.summary
        lines.append(
            f"{name}: {s['duration_s']:g} s simulated in {s['wall_time_s']:.2f} s wall "
            f"({s['wall_time_s'] / s['duration_s']:.3f} s per simulated s), {s['steps']} steps, "
            f"{s['derivative_evaluations']} derivative evaluations, {s['integrator']} "
            f"at {s['integrator_accuracy']:g}"
        )
    for name in ("paper_manipulator_nominal", "paper_slung_nominal"):
        costs = block_costs(name)
        lines.append(
            f"{name} block costs [us per evaluation]: "
            + ", ".join(f"{k} {v:.1f}" for k, v in costs.items())
        )
    text = "\n".join(lines) + "\n"
    out = Path(__file__).resolve().parent / "results" / "simulation.txt"
    out.parent.mkdir(exist_ok=True)
    out.write_text(text)
    print(text)


if __name__ == "__main__":
    main()
