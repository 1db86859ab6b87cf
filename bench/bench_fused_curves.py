"""The fused engine on a curve reference against the Diagram engine.

    python bench/bench_fused_curves.py [--repeats 3] [--scenarios NAME ...]
                                       # writes bench/results/fused_curves.md

The shipped waypoint scenarios (default diagrams/waypoints_manipulator.yaml, 12 s,
five pieces), each run by the fused engine (piece by piece, ``curve_pieces``) and by
the Diagram engine alternating in one process, after one untimed warm-up run of each
(the native code compiled and cached). Timed: the integration alone (``RawRun.wall_s``)
and the whole ``engines.run`` call (with the pieces' coefficients, the guards'
set-up); the ratio is diagram / fused of the medians. Each run's accuracy: the
largest deviation of its logged plant state from the same engine's run at
integrator.accuracy 1e-12.
"""

from __future__ import annotations

import argparse
import os
import platform
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from rodlift_drake import engines  # noqa: E402
from rodlift_drake.scenario import Scenario, load_scenario  # noqa: E402

ENGINES = ("fused", "diagram")


def _timed(sc: Scenario) -> tuple[float, float, engines.RawRun]:
    start = time.perf_counter()
    raw = engines.run(sc, False)
    return time.perf_counter() - start, raw.wall_s, raw


def _at(sc: Scenario, accuracy: float) -> Scenario:
    return sc.replace(integrator={**sc.resolved["integrator"], "accuracy": accuracy})


def bench(name: str, repeats: int) -> dict:
    sc = load_scenario(ROOT / "diagrams" / f"{name}.yaml")
    runs = {e: sc.replace(engine=e) for e in ENGINES}
    raws = {e: _timed(runs[e])[2] for e in ENGINES}  # warm-up: compile, caches
    times: dict[str, list[tuple[float, float]]] = {e: [] for e in ENGINES}
    for _ in range(repeats):
        for e in ENGINES:  # alternating
            total, integ, _raw = _timed(runs[e])
            times[e].append((total, integ))
    fine = {e: engines.run(_at(runs[e], 1e-12), False) for e in ENGINES}
    out = {"scenario": name, "duration_s": sc.duration, "repeats": repeats}
    for e in ENGINES:
        total = float(np.median([t for t, _ in times[e]]))
        integ = float(np.median([i for _, i in times[e]]))
        out[e] = {
            "total_s": total,
            "integration_s": integ,
            "integration_range_s": [min(i for _, i in times[e]), max(i for _, i in times[e])],
            "steps": raws[e].stats.get("steps"),
            "derivative_evaluations": raws[e].stats.get("derivative_evaluations"),
            "cvodes_calls": raws[e].stats.get("cvodes_calls"),
            "error_vs_1e-12": float(np.abs(raws[e].x - fine[e].x).max()),
        }
    out["engines_gap"] = float(np.abs(raws["fused"].x - raws["diagram"].x).max())
    out["ratio_integration"] = out["diagram"]["integration_s"] / out["fused"]["integration_s"]
    out["ratio_total"] = out["diagram"]["total_s"] / out["fused"]["total_s"]
    return out


def report(results: list[dict]) -> str:
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
    lines = [
        "# The fused engine on curve references",
        "",
        "`python bench/bench_fused_curves.py` (bench/bench_fused_curves.py's docstring says "
        "what is timed). Machine: "
        f"{platform.processor() or platform.machine()}, {os.cpu_count()} cores shared "
        f"with other jobs, load average {load:.1f} at the end.",
        "",
        "| scenario | engine | integration (median, range) | whole run | steps | "
        "right-hand sides | CVODES calls | state error vs accuracy 1e-12 |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for r in results:
        for e in ENGINES:
            d = r[e]
            lo, hi = d["integration_range_s"]
            lines.append(
                f"| {r['scenario']} ({r['duration_s']:g} s) | {e} | {d['integration_s']:.3f} s "
                f"({lo:.3f}-{hi:.3f}) | {d['total_s']:.3f} s | {d['steps']} | "
                f"{d['derivative_evaluations']} | {d['cvodes_calls'] or '-'} | "
                f"{d['error_vs_1e-12']:.2g} |"
            )
    lines.append("")
    for r in results:
        lines.append(
            f"- {r['scenario']}: diagram / fused = {r['ratio_integration']:.1f} (integration), "
            f"{r['ratio_total']:.1f} (whole run), medians of {r['repeats']} alternating runs; "
            f"the engines' logged states differ by {r['engines_gap']:.2g} (the Diagram's "
            "error, its RK5 stepping across the breaks)."
        )
    return "\n".join(lines) + "\n"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--scenarios", nargs="+", default=["waypoints_manipulator"])
    args = ap.parse_args()
    results = [bench(name, args.repeats) for name in args.scenarios]
    text = report(results)
    print(text)
    out = ROOT / "bench" / "results" / "fused_curves.md"
    tmp = out.with_suffix(".md.tmp")
    tmp.write_text(text)
    tmp.replace(out)
    print(f"wrote {out}")


if __name__ == "__main__":
    main()
