"""Speed of campaigns: cases per second with 1 and 2 Dask workers (and serially, no
Dask), and the wall time of the manipulator mismatch campaign
(``diagrams/campaigns/manipulator_mismatch.yaml``, 1,000 cases) from the command
to its report, on a local cluster of 2 workers.

    python bench/bench_campaign.py                    # the fused engine if installed
    python bench/bench_campaign.py --engine diagram --rate-cases 24 --campaign-cases 60

Writes ``bench/results/campaign_<engine>.txt``. The rate counts from the first
result to the last (cluster start-up and each worker's warm-up excluded, reported
apart); the campaign's wall time includes everything. With fewer than 1,000
campaign cases, the 1,000-case time is also extrapolated from the measured rate.
"""

from __future__ import annotations

import argparse
import os
import platform
import tempfile
import time
from pathlib import Path

from rodlift_drake.campaign import sweep
from rodlift_drake.campaign.runner import Execution, execute, warm_up_scenario
from rodlift_drake.campaign.spec import engine_available, load_campaign

ROOT = Path(__file__).resolve().parents[1]
CAMPAIGN = ROOT / "diagrams" / "campaigns" / "manipulator_mismatch.yaml"


def rate(engine: str, cases: int, how: Execution) -> dict[str, float]:
    """Cases per second between the first and the last result, and the time to the
    first result (start-up, warm-up, first batch)."""
    camp = load_campaign(CAMPAIGN, overrides={"engine": engine, "cases": cases})
    todo = camp.cases()
    stamps: list[tuple[float, int]] = []
    start = time.perf_counter()
    execute(
        todo,
        camp.success,
        how,
        lambda batch, rows: stamps.append((time.perf_counter(), len(rows))),
        warm_up_scenario(camp.base_resolved),
    )
    end = time.perf_counter()
    (t0, n0), (t1, _) = stamps[0], stamps[-1]
    done = sum(n for _, n in stamps)
    return {
        "cases": done,
        "cases_per_s": (done - n0) / (t1 - t0) if t1 > t0 else float("nan"),
        "first_result_s": t0 - start,
        "total_s": end - start,
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--engine", choices=("diagram", "fused"), default=None)
    parser.add_argument(
        "--rate-cases",
        type=int,
        default=None,
        help="cases per rate measurement (default 200 fused, 24 diagram)",
    )
    parser.add_argument(
        "--campaign-cases",
        type=int,
        default=None,
        help="cases of the campaign run (default 1000 fused, 60 diagram)",
    )
    args = parser.parse_args()
    engine = args.engine or ("fused" if engine_available("fused") else "diagram")
    fast = engine == "fused"
    n_rate = args.rate_cases or (200 if fast else 24)
    n_campaign = args.campaign_cases or (1000 if fast else 60)
    lines = [
        f"machine: {platform.processor() or platform.machine()}, {os.cpu_count()} cores, python "
        f"{platform.python_version()}, engine {engine}; load average at start "
        f"{os.getloadavg()[0]:.1f} (a shared machine: other work slows every number)",
        f"campaign: {CAMPAIGN.relative_to(ROOT)} (20 s of the paper reference per case)",
    ]
    for label, how in (
        ("serial (no Dask)", Execution("serial", batch_size=1)),
        ("1 worker", Execution("local", workers=1)),
        ("2 workers", Execution("local", workers=2)),
    ):
        r = rate(engine, n_rate, how)
        lines.append(
            f"{label}: {r['cases_per_s']:.3f} cases/s over {r['cases']} cases "
            f"(first result after {r['first_result_s']:.1f} s, total {r['total_s']:.1f} s)"
        )
        print(lines[-1], flush=True)
        if label == "2 workers":
            rate2, startup2 = r["cases_per_s"], r["first_result_s"]
    with tempfile.TemporaryDirectory() as tmp:
        start = time.perf_counter()
        result = sweep(
            CAMPAIGN,
            Path(tmp) / "out",
            Execution("local", workers=2),
            overrides={"engine": engine, "cases": n_campaign},
        )
        wall = time.perf_counter() - start
    lines.append(
        f"campaign of {len(result.rows)} cases, 2 workers, command to report: {wall:.1f} s "
        f"({len(result.rows) / wall:.3f} cases/s overall; success rate "
        f"{result.summary['success_rate']:.1%})"
    )
    if n_campaign < 1000:
        lines.append(
            f"1000 cases, 2 workers, extrapolated: {startup2 + 1000 / rate2:.0f} s "
            f"(start-up {startup2:.1f} s + 1000 / {rate2:.3f} cases/s; report excluded)"
        )
    lines.append(f"load average at the end {os.getloadavg()[0]:.1f}")
    lines.append("target: 1000 cases under 30 s on 2 cores with the fused engine")
    print("\n".join(lines[-3:]))
    out = ROOT / "bench" / "results" / f"campaign_{engine}.txt"
    out.write_text("\n".join(lines) + "\n")
    print(f"wrote {out}")


if __name__ == "__main__":
    main()
