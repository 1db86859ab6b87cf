"""The fused engine under flight conditions against the fused ideal run.

    python bench/bench_conditions.py [--repeats 5] [--rounds 3]
                                     # writes bench/results/conditions.json and conditions.md

The target: a 20 s problem-1 run at 250 Hz with noise and wind in the fused engine
takes at most 3 times the fused ideal run's wall time. The ideal run is the shipped
diagrams/paper_manipulator.yaml (20 s, the continuous controller, still air); the
conditioned runs are the same scenario with ``CONDITIONS`` (the sampled controller
at 250 Hz, without and with 2 ms of delay, the sensor noise and the wind of the
conditions guide's example: a 3 m/s mean wind, light turbulence, drag on both
bodies), and the continuous controller under the same noise and wind (no target;
for the record). The runs alternate in one process, ``--repeats`` runs per round
and ``--rounds`` rounds (the machine is shared: each round's ratios show the
spread); the ratios are of the medians over all runs. Two times per run: the
integration alone (``RawRun.wall_s``, what bench_speed and bench_vehicle time), and
the whole ``rodlift_drake.engines.run`` call (the schedule of events, the noise
and turbulence samples, the logs' states), each against the ideal run's same time.
Every run is compiled before the timing starts.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from bench_speed import machine  # noqa: E402

from rodlift_drake import engines  # noqa: E402
from rodlift_drake.scenario import load_scenario  # noqa: E402

SENSORS = {
    "seed": 7,
    "position_m": 0.001,
    "velocity_m_s": 0.01,
    "attitude_rad": 0.002,
    "body_rate_rad_s": 0.01,
}
WIND = {
    "mean_m_s": [3.0, 0.0, 0.0],
    "turbulence": "light",
    "seed": 3,
    "drag": {"uav_m2": 0.04, "rod_m2": 0.01},
}
CONDITIONS = {
    "ideal": {},
    "250 Hz, noise, wind": {"control": {"rate_hz": 250}, "sensors": SENSORS, "wind": WIND},
    "250 Hz, 2 ms, noise, wind": {
        "control": {"rate_hz": 250, "delay_s": 0.002},
        "sensors": SENSORS,
        "wind": WIND,
    },
    "continuous, noise, wind": {"sensors": SENSORS, "wind": WIND},
}
TARGET = "250 Hz, noise, wind"


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--scenario", default="paper_manipulator")
    ap.add_argument("--out", default=str(ROOT / "bench" / "results"))
    args = ap.parse_args()
    base = load_scenario(ROOT / "diagrams" / f"{args.scenario}.yaml").replace(engine="fused")
    runs = {label: base.replace(**extra) for label, extra in CONDITIONS.items()}
    info = machine()
    stats = {}
    for label, sc in runs.items():  # compile (once per machine) and warm up
        raw = engines.run(sc)
        stats[label] = {k: v for k, v in raw.stats.items() if k != "integrator_accuracy"}
        stats[label]["stopped"] = raw.aborted
        print(f"warm {label}: {raw.stats}", flush=True)
    inner = {k: [] for k in runs}
    whole = {k: [] for k in runs}
    per_round = []
    for r in range(args.rounds):
        ri = {k: [] for k in runs}
        rw = {k: [] for k in runs}
        for _ in range(args.repeats):
            for label, sc in runs.items():
                t0 = time.perf_counter()
                raw = engines.run(sc)
                total = time.perf_counter() - t0
                ri[label].append(raw.wall_s)
                rw[label].append(total)
        for k in runs:
            inner[k] += ri[k]
            whole[k] += rw[k]
        ideal_i, ideal_w = np.median(ri["ideal"]), np.median(rw["ideal"])
        per_round.append(
            {
                k: (float(np.median(ri[k]) / ideal_i), float(np.median(rw[k]) / ideal_w))
                for k in runs
            }
        )
        print(f"round {r + 1}: {per_round[-1]}", flush=True)
    info["load_average_at_end"] = list(__import__("os").getloadavg())
    med_i = {k: float(np.median(v)) for k, v in inner.items()}
    med_w = {k: float(np.median(v)) for k, v in whole.items()}
    result = {
        "machine": info,
        "scenario": args.scenario,
        "repeats": args.repeats,
        "rounds": args.rounds,
        "median_integration_s": med_i,
        "median_run_s": med_w,
        "ratio_integration": {k: med_i[k] / med_i["ideal"] for k in runs},
        "ratio_run": {k: med_w[k] / med_w["ideal"] for k in runs},
        "per_round": per_round,
        "stats": stats,
        "target": {"case": TARGET, "at_most": 3.0},
    }
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    (out / "conditions.json").write_text(json.dumps(result, indent=2) + "\n")
    (out / "conditions.md").write_text(report(result))
    print(report(result))
    return 0


def report(res: dict) -> str:
    m = res["machine"]
    lines = [
        "# The fused engine under flight conditions against its ideal run",
        "",
        "Written by `python bench/bench_conditions.py` (see its docstring): "
        f"{res['scenario']} (20 s) on the fused engine, {res['rounds']} rounds of "
        f"{res['repeats']} alternating runs in one process; medians over all runs.",
        "",
        f"Machine: {m['cpu']}, {m['cores']} cores (shared with other work), Python "
        f"{m['python']}, drake {m['drake']}, casadi {m['casadi']}; load average "
        f"{', '.join(f'{v:.1f}' for v in m['load_average_at_start'])} at the start, "
        f"{', '.join(f'{v:.1f}' for v in m['load_average_at_end'])} at the end.",
        "",
        "| run | integration [s] | / ideal | whole run [s] | / ideal | per round "
        "(integration; whole) | segments | samples |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for k in res["median_integration_s"]:
        rounds = "; ".join(f"{a:.2f}, {b:.2f}" for a, b in (r[k] for r in res["per_round"]))
        st = res["stats"][k]
        lines.append(
            f"| {k} | {res['median_integration_s'][k]:.4f} | {res['ratio_integration'][k]:.2f} "
            f"| {res['median_run_s'][k]:.4f} | {res['ratio_run'][k]:.2f} | {rounds} "
            f"| {st.get('segments', '-')} | {st.get('samples', '-')} |"
        )
    t = res["target"]
    ri, rw = res["ratio_integration"][t["case"]], res["ratio_run"][t["case"]]
    verdict = "met" if max(ri, rw) <= t["at_most"] else "missed"
    lines += [
        "",
        f"Target: '{t['case']}' at most {t['at_most']:g} times the ideal run: "
        f"{ri:.2f} (integration), {rw:.2f} (whole run): {verdict}.",
        "",
    ]
    return "\n".join(lines)


if __name__ == "__main__":
    raise SystemExit(main())
