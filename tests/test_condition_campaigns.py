"""The flight-condition campaigns (``diagrams/campaigns/conditions/``) and their shipped
results, without running a case.

- Every campaign file loads and its cases pass ``load_scenario``.
- Each shipped table (``results/<name>/results.parquet``) holds the first cases of
  the campaign as it was run (``results/<name>/campaign.yaml``: a run of fewer random
  samples than the file's, ``rodlift sweep --cases N``, keeps the file's first N), the
  statuses are the campaign's limits applied to the rows' metrics, and summary.json
  counts the table with the Wilson interval written out here.
- The answers table of ``docs/guides/conditions.md`` ("Campaigns") is recomputed from
  the tables with plain Python: the lowest rate from which every higher one succeeds,
  the largest delay and the strongest wind up to which every smaller one does, the
  success counts and their Wilson intervals.

Independent route: the tables read here with pyarrow against the prose written from
them by hand, and the campaign files against the runs' own record.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import pyarrow.parquet as pq
import pytest

from rodlift_drake.campaign import load_campaign
from rodlift_drake.scenario import load_scenario

ROOT = Path(__file__).resolve().parents[1]
FOLDER = ROOT / "diagrams" / "campaigns" / "conditions"
RESULTS = FOLDER / "results"
GUIDE = ROOT / "docs" / "guides" / "conditions.md"
NAMES = sorted(p.stem for p in FOLDER.glob("*.yaml"))
SHIPPED = sorted(p.name for p in RESULTS.iterdir() if p.is_dir()) if RESULTS.is_dir() else []
Z95 = 1.959963984540054


def wilson(k: int, n: int) -> tuple[float, float]:
    p, z2 = k / n, Z95**2
    centre = (p + z2 / (2 * n)) / (1 + z2 / n)
    half = Z95 * math.sqrt(p * (1 - p) / n + z2 / (4 * n * n)) / (1 + z2 / n)
    return max(0.0, centre - half), min(1.0, centre + half)


def rows(name: str) -> list[dict]:
    return pq.read_table(RESULTS / name / "results.parquet").to_pylist()


@pytest.mark.parametrize("name", NAMES)
def test_condition_campaign_loads(name):
    """Each campaign file loads and every case is a valid scenario."""
    campaign = load_campaign(FOLDER / f"{name}.yaml")
    for case in campaign.cases(validate=False):
        assert load_scenario(case.scenario).problem == campaign.problem


@pytest.mark.parametrize("name", SHIPPED)
def test_condition_table_is_the_campaign_as_run(name):
    """The shipped rows are the first cases of the campaign file, as many as the run's
    record says; statuses are the limits applied here; summary.json counts them."""
    campaign = load_campaign(FOLDER / f"{name}.yaml")
    ran = load_campaign(RESULTS / name / "campaign.yaml")
    assert ran.samples <= campaign.samples and ran.success == campaign.success
    cases = campaign.cases(validate=False)[: ran.total_cases]
    table = rows(name)
    assert [r["name"] for r in table] == [c.name for c in cases]
    for row, case in zip(table, cases, strict=True):
        for path, value in case.values.items():
            assert row[path] == value, (case.name, path)
        if row["status"] in ("aborted", "error"):
            continue
        met = all(row[k] <= lim["max"] for k, lim in campaign.success.items())
        assert row["status"] == ("ok" if met else "failed"), row["name"]
    summary = json.loads((RESULTS / name / "summary.json").read_text())
    ok = sum(r["status"] == "ok" for r in table)
    assert summary["cases"] == len(table) and summary["counts"]["ok"] == ok
    assert summary["success_rate_ci95"] == pytest.approx(wilson(ok, len(table)), abs=1e-12)


def _grid_answer(name: str, key: str, lowest: bool) -> str:
    """The edge of the grid: with ``lowest`` the smallest value from which every larger
    one succeeds (else the largest up to which every smaller one does), as written in
    the guide; "none" when the edge value itself fails."""
    table = sorted(rows(name), key=lambda r: _size(r[key]))
    seq = table[::-1] if lowest else table
    edge = None
    for r in seq:
        if r["status"] != "ok":
            break
        edge = r
    if edge is None:
        return "none"
    return _fmt(key, edge[key])


def _size(value) -> float:
    return math.hypot(*value) if isinstance(value, list) else float(value)


def _fmt(key: str, value) -> str:
    if key == "control.rate_hz":
        return f"{value:g} Hz"
    if key == "control.delay_s":
        return f"{1000 * value:g} ms"
    return f"{_size(value):g} m/s"


#: (campaign, varied key, lowest?) of the guide's answers table
GRID_ANSWERS = [
    (f"{problem}{robust}_{what}", key, what == "rate")
    for problem in ("manipulator", "slung")
    for robust in ("", "_robust")
    for what, key in (
        ("rate", "control.rate_hz"),
        ("delay", "control.delay_s"),
        ("wind", "wind.mean_m_s"),
    )
    if f"{problem}{robust}_{what}" in SHIPPED
]


@pytest.mark.parametrize(("name", "key", "lowest"), GRID_ANSWERS)
def test_guide_answers_are_the_tables(name, key, lowest):
    """The guide's answer for each shipped grid campaign is the table's edge,
    written as "| `name` | answer |" in its answers table (the campaigns not run
    are listed there as such, and have no table here)."""
    answer = _grid_answer(name, key, lowest)
    line = f"| `{name}` | {answer} |"
    assert line in GUIDE.read_text(), line


@pytest.mark.parametrize("name", [n for n in SHIPPED if n.endswith("_turbulence")])
def test_guide_turbulence_rates_are_the_tables(name):
    """Per turbulence level: k / n succeed, and the Wilson interval in percent, as the
    guide's answers table writes them."""
    table = rows(name)
    for level in ("light", "moderate"):
        sel = [r for r in table if r["wind.turbulence"] == level]
        k, n = sum(r["status"] == "ok" for r in sel), len(sel)
        lo, hi = wilson(k, n)
        line = f"| `{name}` {level} | {k} / {n} ({100 * lo:.1f} % to {100 * hi:.1f} %) |"
        assert line in GUIDE.read_text(), line
