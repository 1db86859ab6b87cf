"""How long ``rodlift plan`` takes on the shipped tasks, against their 30 s target.

    python bench/bench_plan.py [--repeats 2] [--tasks NAME ...]
                               # writes bench/results/plan.md

Each task of ``diagrams/tasks`` (default: window, slung_gap, slung_slot) is planned by
the whole command a user runs, ``rodlift plan TASK.yaml --out DIR``, in a child
process (Python's start, the imports, the solve, the dense check, the figure and the
animation), the tasks alternating, ``--repeats`` rounds, after one untimed warm-up
round (the compiled code cached on disk, as after a first use). Timed: the child's
wall time and CPU time (user + system, from ``resource.getrusage``), and the solver's
own ``solve_time_s`` from plan.json. The target is absolute, so the load average of
the machine is written beside the numbers: on a shared machine the wall time grows
with it.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
TASKS = ("window", "slung_gap", "slung_slot")
TARGET_S = 30.0


def _children_cpu() -> float:
    usage = resource.getrusage(resource.RUSAGE_CHILDREN)
    return usage.ru_utime + usage.ru_stime


def plan_once(task: str, scratch: Path) -> dict:
    out = scratch / f"{task}-{time.monotonic_ns()}"
    cpu0, start = _children_cpu(), time.perf_counter()
    subprocess.run(
        ["rodlift", "plan", str(ROOT / "diagrams" / "tasks" / f"{task}.yaml"), "--out", str(out)],
        check=True,
        capture_output=True,
    )
    wall, cpu = time.perf_counter() - start, _children_cpu() - cpu0
    summary = json.loads((out / "plan.json").read_text())
    return {"wall": wall, "cpu": cpu, "solve": summary["solve_time_s"], "plan": summary}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=2)
    parser.add_argument("--tasks", nargs="+", default=list(TASKS))
    args = parser.parse_args()
    load_before = os.getloadavg()
    runs: dict[str, list[dict]] = {t: [] for t in args.tasks}
    with tempfile.TemporaryDirectory(prefix="rodlift-bench-plan-") as tmp:
        scratch = Path(tmp)
        for task in args.tasks:  # warm-up: the compiled code cached
            plan_once(task, scratch)
        for _ in range(args.repeats):
            for task in args.tasks:  # alternating
                runs[task].append(plan_once(task, scratch))
    load_after = os.getloadavg()
    lines = [
        "# `rodlift plan` on the shipped tasks",
        "",
        "Written by `python bench/bench_plan.py` (see the module docstring): the whole "
        f"command in a child process, {args.repeats} alternating rounds after one untimed "
        f"warm-up round; medians, with the largest in brackets. Target: at most {TARGET_S:g} s.",
        "",
        f"Machine: {platform.processor() or platform.machine()}, {os.cpu_count()} cores, "
        f"Python {platform.python_version()}; load average (1, 5, 15 min) "
        + ", ".join(f"{v:.1f}" for v in load_before)
        + " at the start, "
        + ", ".join(f"{v:.1f}" for v in load_after)
        + " at the end.",
        "",
        "| task | wall [s] | CPU [s] | solver [s] | duration of the plan [s] | clearance [m] "
        "| rotor margin [N] | within the target |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for task, rs in runs.items():
        wall = [r["wall"] for r in rs]
        cpu = [r["cpu"] for r in rs]
        solve = [r["solve"] for r in rs]
        plan = rs[-1]["plan"]
        lines.append(
            f"| {task} | {np.median(wall):.1f} [{max(wall):.1f}] | {np.median(cpu):.1f} "
            f"[{max(cpu):.1f}] | {np.median(solve):.1f} [{max(solve):.1f}] | "
            f"{plan['duration_s']:.3f} | {plan['min_clearance_m']:.4f} | "
            f"{plan['rotor_margin_N']:.3f} | {'yes' if max(wall) <= TARGET_S else 'no'} |"
        )
    text = "\n".join(lines) + "\n"
    path = ROOT / "bench" / "results" / "plan.md"
    path.write_text(text)
    sys.stdout.write(text)


if __name__ == "__main__":
    main()
