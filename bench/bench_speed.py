"""Speed of the two engines as ratios to the plain-script baseline, start-up times,
and where the modular Diagram spends its time.

    python bench/bench_speed.py [--repeats 5]   # writes bench/results/speed.json and speed.md

1. For each paper scenario (both problems, nominal and mismatch), the integration
   alone, measured in this one process, alternating baseline / fused / diagram,
   ``--repeats`` times; the medians and the ratios baseline / engine, with the
   metrics of each run (they must match: see tests/test_fused.py and
   tests/test_baseline.py).
2. Start-up: ``rodlift simulate`` as a user runs it (a new process) on an empty
   native-code cache (cold: generating and compiling C) and again (warm), per
   problem and engine.
3. A per-block profile of the Diagram (cProfile on one run, grouped by block).
"""

from __future__ import annotations

import argparse
import cProfile
import json
import os
import platform
import pstats
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "bench"))

from baseline import closed_loop, run_baseline  # noqa: E402

from rodlift_drake.engines.diagram import run_diagram  # noqa: E402
from rodlift_drake.engines.fused import run_fused  # noqa: E402
from rodlift_drake.scenario import load_scenario  # noqa: E402

SCENARIOS = ("paper_manipulator_nominal", "paper_manipulator", "paper_slung_nominal", "paper_slung")
BLOCKS = {
    "plant.py": "Plant",
    "transforms.py": "StateTransform / InputTransform",
    "controller.py": "FlatnessReference / Controller",
    "guards.py": "guards (monitor)",
    "engines/diagram.py": "monitor",
}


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
        "platform": platform.platform(),
        "drake": version("drake"),
        "casadi": version("casadi"),
        "scipy": version("scipy"),
        "load_average_at_start": os.getloadavg(),
    }


def ratios(repeats: int) -> dict:
    out = {}
    for name in SCENARIOS:
        sc = load_scenario(ROOT / "diagrams" / f"{name}.yaml")
        F = closed_loop(sc)
        run_fused(sc), run_diagram(sc), run_baseline(sc, F)  # warm every cache
        walls: dict[str, list[float]] = {"baseline": [], "fused": [], "diagram": []}
        evals = {}
        for _ in range(repeats):
            b = run_baseline(sc, F)
            f = run_fused(sc)
            d = run_diagram(sc)
            walls["baseline"].append(b.wall_s)
            walls["fused"].append(f.wall_s)
            walls["diagram"].append(d.wall_s)
            evals = {
                "baseline": b.evaluations,
                "fused": f.stats["derivative_evaluations"],
                "diagram": d.stats["derivative_evaluations"],
            }
        med = {k: float(np.median(v)) for k, v in walls.items()}
        out[name] = {
            "median_s": med,
            "runs_s": walls,
            "evaluations": evals,
            "baseline_over_fused": med["baseline"] / med["fused"],
            "diagram_over_baseline": med["diagram"] / med["baseline"],
        }
        print(
            f"{name:28s} baseline {med['baseline']:.3f} s  fused {med['fused']:.4f} s "
            f"({out[name]['baseline_over_fused']:.1f}x faster)  diagram {med['diagram']:.3f} s "
            f"({out[name]['diagram_over_baseline']:.2f}x the baseline)",
            flush=True,
        )
    return out


def startup() -> dict:
    out = {}
    for problem, scenario in (("manipulator", "paper_manipulator"), ("slung", "paper_slung")):
        for engine in ("diagram", "fused"):
            with tempfile.TemporaryDirectory() as tmp:
                env = {**os.environ, "RODLIFT_CACHE": str(Path(tmp) / "cache")}
                times = []
                for k in range(2):
                    cmd = [
                        sys.executable, "-m", "rodlift_drake.cli", "simulate",
                        str(ROOT / "diagrams" / f"{scenario}.yaml"),
                        "--out", str(Path(tmp) / f"out{k}"), "--engine", engine, "--quiet",
                    ]  # fmt: skip
                    start = time.perf_counter()
                    subprocess.run(cmd, env=env, check=True, capture_output=True)
                    times.append(time.perf_counter() - start)
            out[f"{problem}/{engine}"] = {"cold_s": times[0], "warm_s": times[1]}
            print(
                f"start-up {problem:11s} {engine:7s} cold {times[0]:6.1f} s  warm {times[1]:5.1f} s"
            )
    return out


def _block(filename: str) -> str:
    for suffix, block in BLOCKS.items():
        if filename.endswith(suffix):
            return block
    if "rodlift_drake" in filename:
        return "rodlift evaluators (casadi_bridge, native)"
    if filename == "~":
        return "built-ins: Drake's simulator and ports, the compiled model (C/C++)"
    return "other Python"


def block_profile(name: str = "paper_manipulator") -> dict:
    sc = load_scenario(ROOT / "diagrams" / f"{name}.yaml")
    run_diagram(sc)
    prof = cProfile.Profile()
    prof.enable()
    raw = run_diagram(sc)
    prof.disable()
    stats = pstats.Stats(prof).stats
    own: dict[str, float] = {}
    for (filename, _, _), (_, _, tottime, _, _) in stats.items():
        key = _block(filename)
        own[key] = own.get(key, 0.0) + tottime
    total = sum(own.values())
    print(f"per-block profile of {name} (cProfile, {raw.stats['derivative_evaluations']} evals):")
    for key, value in sorted(own.items(), key=lambda kv: -kv[1]):
        print(f"  {key:48s} {value:6.3f} s  {100 * value / total:5.1f} %")
    return {
        "scenario": name,
        "derivative_evaluations": raw.stats["derivative_evaluations"],
        "steps": raw.stats["steps"],
        "self_time_s": own,
        "note": "cProfile self time; profiling inflates the Python share",
    }


def table(result: dict) -> str:
    lines = [
        "| scenario | baseline [s] | fused [s] | baseline / fused | diagram [s] "
        "| diagram / baseline |",
        "|---|---|---|---|---|---|",
    ]
    for name, r in result["ratios"].items():
        m = r["median_s"]
        lines.append(
            f"| {name} | {m['baseline']:.3f} | {m['fused']:.4f} | {r['baseline_over_fused']:.1f} | "
            f"{m['diagram']:.3f} | {r['diagram_over_baseline']:.2f} |"
        )
    lines += ["", "| start-up | cold [s] | warm [s] |", "|---|---|---|"]
    for key, v in result["startup"].items():
        lines.append(f"| {key} | {v['cold_s']:.1f} | {v['warm_s']:.1f} |")
    return "\n".join(lines) + "\n"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--no-startup", action="store_true")
    args = parser.parse_args()
    result = {"machine": machine(), "repeats": args.repeats, "ratios": ratios(args.repeats)}
    result["startup"] = {} if args.no_startup else startup()
    result["diagram_profile"] = block_profile()
    result["machine"]["load_average_at_end"] = os.getloadavg()
    out = ROOT / "bench" / "results"
    out.mkdir(parents=True, exist_ok=True)
    (out / "speed.json").write_text(json.dumps(result, indent=2) + "\n")
    (out / "speed.md").write_text(table(result))
    print(table(result))


if __name__ == "__main__":
    main()
