"""The shipped campaigns and their shipped results, without running a case.

- Every campaign of ``diagrams/campaigns/*.yaml`` loads (``load_campaign``), its cases
  are generated and each case's scenario passes ``load_scenario``; its size, varied
  keys and ranges are those of the table in ``diagrams/campaigns/README.md``.
- Each shipped table (``diagrams/campaigns/results/<campaign>/results.parquet``) holds
  exactly the campaign's cases (numbers, names and parameter values), its statuses are
  the campaign's success limits applied to its own metrics, and ``summary.json``
  counts what the table holds, with the Wilson interval written out here.
- Every number the documentation states from these tables (``diagrams/campaigns/
  README.md``, ``docs/guides/campaigns.md``, ``docs/theory/robust.md``, ``README.md``)
  is recomputed from the table with plain Python (pyarrow reads it): the sentence is
  looked up in its file first (a reworded sentence fails here until this test follows
  it), then each number must be the table's value rounded as written, each bound
  ("within", "below", "up to") must hold, and each set ("only", "every") must be the
  table's.

Independent route: the tables themselves, read here, against the prose written from
them by hand (and the campaign files against their README table).
"""

from __future__ import annotations

import functools
import json
import math
import re
from collections.abc import Callable
from pathlib import Path

import pyarrow.parquet as pq
import pytest

from rodlift_drake.campaign import load_campaign
from rodlift_drake.scenario import load_scenario

ROOT = Path(__file__).resolve().parents[1]
CAMPAIGNS = ROOT / "diagrams" / "campaigns"
RESULTS = CAMPAIGNS / "results"
DOCS = {
    "campaigns README": CAMPAIGNS / "README.md",
    "campaigns guide": ROOT / "docs" / "guides" / "campaigns.md",
    "robust theory": ROOT / "docs" / "theory" / "robust.md",
    "README": ROOT / "README.md",
}
M, JXY, UAV = "controller_model.m", "controller_model.jxy", "controller_model.M"
MF, JF = f"{M}:factor", f"{JXY}:factor"
ROD, TILT = "initial_state.rod_tilt_deg", "initial_state.uav_tilt_deg"
VT, VL = "vehicle.rotors.thrust_max_N", "vehicle.rotors.time_constant_s"
POS, ROD_ERR = "position_error_tail_max_m", "rod_attitude_error_tail_max_deg"
Z95 = 1.959963984540054  # the standard normal's 97.5 % quantile


# --- the tables ----------------------------------------------------------------------------


@functools.cache
def table(name: str) -> tuple[dict, ...]:
    return tuple(pq.read_table(RESULTS / name / "results.parquet").to_pylist())


def ok(rows) -> list[dict]:
    return [r for r in rows if r["status"] == "ok"]


def where(rows, **match) -> list[dict]:
    """Rows whose columns equal ``match`` (keys: M, JXY, UAV, MF, JF, ROD, TILT)."""
    names = {"m": M, "jxy": JXY, "uav": UAV, "mf": MF, "jf": JF, "rod": ROD, "tilt": TILT}
    return [r for r in rows if all(r[names[k]] == v for k, v in match.items())]


def one(rows, **match) -> dict:
    (row,) = where(rows, **match)
    return row


def values(rows, column: str) -> list:
    return sorted({r[column] for r in rows})


def wilson(k: int, n: int) -> tuple[float, float]:
    """The 95 % Wilson score interval of k successes in n, written out."""
    p = k / n
    centre = (p + Z95**2 / (2 * n)) / (1 + Z95**2 / n)
    half = Z95 / (1 + Z95**2 / n) * math.sqrt(p * (1 - p) / n + Z95**2 / (4 * n * n))
    return centre - half, centre + half


@functools.cache
def truth(problem: str):
    """The plant's constants of the shipped scenarios (the paper's)."""
    return load_scenario({"problem": problem, "duration": 1.0}).plant_params


# --- the claims ----------------------------------------------------------------------------


def normalized(text: str) -> str:
    return re.sub(r"\s+", " ", text.replace("**", "")).strip()


@functools.cache
def doc(name: str) -> str:
    return normalized(DOCS[name].read_text())


def rounds_to(value: float, stated: str) -> bool:
    """``stated`` is ``value`` rounded to the digits written (either way at a tie)."""
    digits = len(stated.split(".")[1]) if "." in stated else 0
    return abs(value - float(stated)) <= 0.5 * 10.0**-digits * (1 + 1e-9)


class Check:
    """What one sentence states, checked against the tables; every discrepancy is kept
    and reported at the end (so one run names all the wrong numbers of a sentence)."""

    def __init__(self):
        self.wrong: list[str] = []

    def number(self, stated: str, value: float, what: str) -> None:
        if not rounds_to(value, stated):
            self.wrong.append(f"{what}: states {stated}, the table gives {value:.6g}")

    def span(self, stated: str, items: list[float], what: str) -> None:
        """A range "a-b" written from the smallest and largest of ``items``."""
        low, high = stated.split("-") if stated.count("-") == 1 else stated.split("--")
        self.number(low, min(items), f"{what} (smallest)")
        self.number(high, max(items), f"{what} (largest)")

    def below(self, bound: float, items: list[float], what: str) -> None:
        if not max(items) <= bound:
            self.wrong.append(f"{what}: states at most {bound:g}, the table gives {max(items):.6g}")

    def holds(self, condition: bool, what: str) -> None:
        if not condition:
            self.wrong.append(what)

    def same(self, stated: set, found: set, what: str) -> None:
        if stated != found:
            self.wrong.append(f"{what}: states {sorted(stated)}, the table gives {sorted(found)}")


def pct(factor: float) -> float:
    return 100.0 * (factor - 1.0)


def rate_claim(c: Check, name: str, k: str, n: str, rate: str, lo: str, hi: str) -> None:
    rows = table(name)
    good = len(ok(rows))
    c.number(k, good, "successes")
    c.number(n.replace(",", ""), len(rows), "cases")
    c.number(rate, 100 * good / len(rows), "success rate %")
    low, high = wilson(good, len(rows))
    c.number(lo, 100 * low, "95 % CI, low %")
    c.number(hi, 100 * high, "95 % CI, high %")


def mass_rows(name: str, factor: float) -> list[dict]:
    return where(table(name), mf=factor)


def inertias_ok(name: str, factor: float) -> set:
    return {r[JF] for r in ok(mass_rows(name, factor))}


def masses_ok_everywhere(name: str) -> list[float]:
    rows = table(name)
    every = set(values(rows, JF))
    return [f for f in values(rows, MF) if inertias_ok(name, f) == every]


# problem 1, mismatch, random
def _p1_random(c: Check) -> None:
    rate_claim(c, "manipulator_mismatch", "35", "1,000", "3.5", "2.5", "4.8")
    good = ok(table("manipulator_mismatch"))
    c.span("0.980-1.019", [r[MF] for r in good], "mass factors of the successes")
    c.span("0.55-1.48", [r[JF] for r in good], "inertia factors of the successes")


def _p1_random_worst(c: Check) -> None:
    worst = max(table("manipulator_mismatch"), key=lambda r: r["position_error_final_m"])
    c.number("333", worst["case"], "worst case")
    c.number("0.501", worst[MF], "its mass factor")
    c.number("1.24", worst[JF], "its inertia factor")
    c.number("2.08", worst["position_error_final_m"], "its final error, m")
    c.number("44.0", worst[ROD_ERR], "its rod axis error, deg")


def _p1_random_guide(c: Check) -> None:
    rows = table("manipulator_mismatch")
    c.number("3.5", 100 * len(ok(rows)) / len(rows), "success rate %")
    low, high = wilson(len(ok(rows)), len(rows))
    c.span("2.5-4.8", [100 * low, 100 * high], "95 % CI %")
    c.span("0.980-1.019", [r[MF] for r in ok(rows)], "mass factors of the successes")


# problem 1, mismatch, grid
def _p1_grid_mass(c: Check, plus_two_from: str = "10") -> None:
    name = "manipulator_mismatch_grid"
    everywhere = masses_ok_everywhere(name)
    c.number("-2", pct(min(everywhere)), "mass error that succeeds for every inertia, low %")
    c.number("+1", pct(max(everywhere)), "mass error that succeeds for every inertia, high %")
    c.holds(
        all(f in everywhere for f in values(table(name), MF) if 0.98 <= f <= 1.01),
        "the masses between succeed for every inertia",
    )
    at_plus_two = inertias_ok(name, 1.02)
    c.same(
        {f for f in values(table(name), JF) if pct(f) >= float(plus_two_from) - 1e-9},
        at_plus_two,
        "inertia factors for which m x 1.02 succeeds",
    )


def _p1_grid_bounds(c: Check) -> None:
    _p1_grid_mass(c)
    name = "manipulator_mismatch_grid"
    c.holds(not inertias_ok(name, 0.97), "m x 0.97 (-3 %) succeeds for some inertia")
    c.holds(not inertias_ok(name, 1.03), "m x 1.03 (+3 %) succeeds for some inertia")
    inertias = values(table(name), JF)
    c.number("-50", pct(min(inertias)), "inertia error tried, low %")
    c.number("+50", pct(max(inertias)), "inertia error tried, high %")


def _p1_grid_binding(c: Check) -> None:
    rows = table("manipulator_mismatch_grid")
    failed = [r for r in rows if r["status"] != "ok"]
    c.holds(all(r[ROD_ERR] > 5 for r in failed), "every failed case misses the rod axis limit")
    c.holds(
        any(r[POS] > 0.05 for r in failed), "the position is the second criterion: it fails too"
    )
    c.number("5.1", one(rows, mf=1.02, jf=1.0)[ROD_ERR], "rod axis error at m x 1.02, jxy x 1.0")
    worst = max(rows, key=lambda r: r[ROD_ERR])
    c.number("1.05", worst[MF], "worst case's mass factor")
    c.number("0.5", worst[JF], "worst case's inertia factor")
    c.number("14.9", worst[ROD_ERR], "worst case's rod axis error, deg")


def _p1_grid_guide(c: Check) -> None:
    _p1_grid_mass(c)
    inertias = values(table("manipulator_mismatch_grid"), JF)
    c.span("50-50", [-pct(min(inertias)), pct(max(inertias))], "inertia error, +-%")
    failed = [r for r in table("manipulator_mismatch_grid") if r["status"] != "ok"]
    c.holds(all(r[ROD_ERR] > 5 for r in failed), "the rod axis binds")


# problem 1, region of attraction
def _p1_attraction_rate(c: Check) -> None:
    rate_claim(c, "manipulator_attraction", "34", "64", "53.1", "41.1", "64.8")
    rows = table("manipulator_attraction")
    c.holds(all(r["status"] == "ok" for r in rows if r[TILT] <= 90), "UAV up to 90 deg succeeds")
    c.span("0-179", values(rows, ROD), "rod tilts, deg")


def _p1_attraction_far(c: Check) -> None:
    far = [r for r in table("manipulator_attraction") if r[TILT] >= 120]
    c.below(1e-10, [r[ROD_ERR] for r in far], "rod axis error, UAV >= 120 deg")
    c.below(0.26, [r["uav_attitude_error_tail_max_deg"] for r in far], "UAV attitude error")
    c.span("5-18", [100 * r[POS] for r in far], "centre of mass behind, cm")
    passing = ok(far)
    c.number("2", len(passing), "cases passing with the UAV at 120 deg or more")
    c.same({170}, {r[TILT] for r in passing}, "their UAV tilt, deg")
    for stated, row in zip(("4.8", "4.9"), sorted(passing, key=lambda r: r[POS]), strict=False):
        c.number(stated, 100 * row[POS], f"case {row['case']}'s error, cm")


def _p1_attraction_worst(c: Check) -> None:
    rows = table("manipulator_attraction")
    worst = max(rows, key=lambda r: r[POS])
    c.number("60", worst["case"], "worst case")
    c.number("179", worst[ROD], "its rod tilt")
    c.number("120", worst[TILT], "its UAV tilt")
    c.number("17.9", 100 * worst[POS], "its error, cm")
    c.same(set(), {r["status"] for r in rows} & {"aborted", "error"}, "diverged or stopped")


def _p1_attraction_guide(c: Check) -> None:
    rows = table("manipulator_attraction")
    c.number("53", 100 * len(ok(rows)) / len(rows), "success rate %")
    c.holds(all(r["status"] == "ok" for r in rows if r[TILT] <= 90), "UAV up to 90 deg succeeds")
    c.span("0-179", values(rows, ROD), "rod tilts, deg")
    c.span("5-18", [100 * r[POS] for r in rows if r[TILT] >= 120], "error from 120 deg, cm")


# problem 2, mismatch, random
def _p2_random(c: Check) -> None:
    rate_claim(c, "slung_mismatch", "76", "1,000", "7.6", "6.1", "9.4")
    good = ok(table("slung_mismatch"))
    c.number("76", len(good), "successes")
    c.span("0.952-1.046", [r[MF] for r in good], "mass factors of the successes")
    c.span("0.50-1.48", [r[JF] for r in good], "inertia factors of the successes")


def _p2_random_worst(c: Check) -> None:
    worst = max(table("slung_mismatch"), key=lambda r: r["position_error_final_m"])
    c.number("333", worst["case"], "worst case")
    c.number("0.501", worst[MF], "its mass factor")
    c.number("1.24", worst[JF], "its inertia factor")
    c.number("7.31", worst["position_error_final_m"], "its final error, m")


def _p2_random_guide(c: Check) -> None:
    rows = table("slung_mismatch")
    c.number("7.6", 100 * len(ok(rows)) / len(rows), "success rate %")
    low, high = wilson(len(ok(rows)), len(rows))
    c.span("6.1-9.4", [100 * low, 100 * high], "95 % CI %")
    c.span("0.952-1.046", [r[MF] for r in ok(rows)], "mass factors of the successes")


# problem 2, mismatch, grid
def _p2_grid_mass(c: Check) -> None:
    name = "slung_mismatch_grid"
    everywhere = masses_ok_everywhere(name)
    c.span("2-2", [-pct(min(everywhere)), pct(max(everywhere))], "mass error for every inertia, %")
    inertias = values(table(name), JF)
    c.same({f for f in inertias if f >= 0.9}, inertias_ok(name, 0.96), "inertias at m x 0.96")
    c.same({f for f in inertias if f <= 1.1}, inertias_ok(name, 1.04), "inertias at m x 1.04")


def _p2_grid_bounds(c: Check) -> None:
    _p2_grid_mass(c)
    name = "slung_mismatch_grid"
    c.span("0.5-1.5", values(table(name), JF), "inertia factors tried")
    c.holds(not inertias_ok(name, 0.94), "m x 0.94 (-6 %) succeeds for some inertia")
    c.holds(not inertias_ok(name, 1.06), "m x 1.06 (+6 %) succeeds for some inertia")


def _p2_grid_inertia(c: Check) -> None:
    name = "slung_mismatch_grid"
    inertias = values(table(name), JF)
    c.number("-50", pct(min(inertias)), "inertia error, low %")
    c.number("+50", pct(max(inertias)), "inertia error, high %")
    within = [f for f in values(table(name), MF) if abs(pct(f)) <= 2 + 1e-9]
    c.holds(
        all(inertias_ok(name, f) == set(inertias) for f in within),
        "every inertia succeeds with the mass within 2 %",
    )


def _p2_grid_binding(c: Check) -> None:
    rows = table("slung_mismatch_grid")
    failed = [r for r in rows if r["status"] != "ok"]
    c.holds(all(r[POS] > 0.05 for r in failed), "every failed case misses the position limit")
    c.number("7.1", 100 * one(rows, mf=0.94, jf=1.0)[POS], "error at m x 0.94, jxy x 1.0, cm")
    c.below(0.1, [r[ROD_ERR] for r in rows], "rod axis error, deg")
    worst = max(rows, key=lambda r: r[POS])
    c.number("0.92", worst[MF], "worst case's mass factor")
    c.number("0.5", worst[JF], "worst case's inertia factor")
    c.number("11.0", 100 * worst[POS], "worst case's error, cm")


def _p2_grid_guide(c: Check) -> None:
    _p2_grid_mass(c)
    failed = [r for r in table("slung_mismatch_grid") if r["status"] != "ok"]
    c.holds(all(r[POS] > 0.05 for r in failed), "the position binds")


def _p1_p2_readme(c: Check) -> None:
    one_ = masses_ok_everywhere("manipulator_mismatch_grid")
    two = masses_ok_everywhere("slung_mismatch_grid")
    c.number("-2", pct(min(one_)), "problem 1's mass error, low %")
    c.number("+1", pct(max(one_)), "problem 1's mass error, high %")
    c.span("2-2", [-pct(min(two)), pct(max(two))], "problem 2's mass error, +-%")
    for name in ("manipulator_mismatch_grid", "slung_mismatch_grid"):
        inertias = values(table(name), JF)
        c.span("50-50", [-pct(min(inertias)), pct(max(inertias))], f"{name}: inertia error, +-%")


# problem 2, region of attraction
def _tilts_ok(rod: float) -> set:
    return {r[TILT] for r in ok(where(table("slung_attraction"), rod=rod))}


def _upto(bound: float) -> set:
    return {t for t in values(table("slung_attraction"), TILT) if t <= bound}


def _p2_attraction_rate(c: Check) -> None:
    rate_claim(c, "slung_attraction", "28", "64", "43.8", "32.3", "55.9")
    rows = table("slung_attraction")
    c.span("0-30", values(rows, ROD) + values(rows, TILT), "the grid, deg")


def _p2_attraction_region(c: Check) -> None:
    rows = table("slung_attraction")
    c.holds(
        all(r["status"] == "ok" for r in rows if r[ROD] <= 5 and r[TILT] <= 15),
        "every start with the rod up to 5 deg and the UAV up to 15 deg succeeds",
    )
    c.same(_upto(30), _tilts_ok(5), "UAV tilts that succeed with the rod at 5 deg")
    c.same(_upto(20), _tilts_ok(2), "UAV tilts that succeed with the rod at 2 deg")
    c.same({30}, _tilts_ok(10), "UAV tilts that succeed with the rod at 10 deg")
    stopped = [r for r in rows if r[ROD] >= 15]
    c.same({"aborted"}, {r["status"] for r in stopped}, "statuses from a rod tilt of 15 deg")
    c.below(1.1, [r["duration_s"] for r in stopped], "stopped within about a second, s")
    c.same(
        {"the integrator's step", "max_speed_m_s"},
        {_guard(r) for r in stopped if r[ROD] == 15},
        "the guards that stop the 15 deg starts",
    )
    c.same({"min_alignment"}, {_guard(r) for r in stopped if r[ROD] >= 20}, "from 20 deg")


def _guard(row: dict) -> str:
    """The guard named in an aborted row's message."""
    for guard in ("min_alignment", "max_speed_m_s", "max_position_error_m"):
        if f"guards.{guard}" in row["message"]:
            return guard
    if row["message"].startswith("the integrator's step collapsed"):
        return "the integrator's step"
    return row["message"]


def _p2_attraction_worst(c: Check) -> None:
    rows = table("slung_attraction")
    worst = max(rows, key=lambda r: r[POS] if r[POS] == r[POS] else -1.0)  # NaN: not run
    c.number("32", worst["case"], "worst case")
    c.number("10", worst[ROD], "its rod tilt")
    c.number("0", worst[TILT], "its UAV tilt (upright)")
    c.number("50", worst[POS], "its error, m")
    c.number("8.1", worst["duration_s"], "stopped at, s")
    c.holds(
        worst["status"] == "aborted" and "max_position_error_m" in worst["message"],
        f"stopped by guards.max_position_error_m (status {worst['status']}: {worst['message']})",
    )


def _p2_attraction_guide(c: Check) -> None:
    rows = table("slung_attraction")
    c.number("44", 100 * len(ok(rows)) / len(rows), "success rate %")
    c.holds(
        all(r["status"] == "ok" for r in rows if r[ROD] <= 5 and r[TILT] <= 15),
        "every start with the rod up to 5 deg and the UAV up to 15 deg succeeds",
    )
    c.same(_upto(30), _tilts_ok(5), "UAV tilts that succeed with the rod at 5 deg")
    c.holds(all(r["status"] == "aborted" for r in rows if r[ROD] >= 15), "stopped from 15 deg on")


# the robust controller under mismatches it was not tuned on
def _robust_limits(c: Check) -> None:
    for name, limits in (
        ("manipulator_robust_untuned", {POS: 0.002, ROD_ERR: 0.2}),
        ("slung_robust_untuned", {POS: 0.0035}),
    ):
        success = load_campaign(CAMPAIGNS / f"{name}.yaml").success
        for key, limit in limits.items():
            c.holds(success[key] == {"max": limit}, f"{name}: {key} {success[key]}")
        t = truth(name.split("_")[0])
        for key, value in (("estimated_m", t.m), ("estimated_M", t.M)):
            lim = success[key]
            c.span("2-2", [-pct(lim["min"] / value), pct(lim["max"] / value)], f"{name}: {key}")
        c.number("0.3", t.m, "the true rod mass, kg")
        c.number("1.4", t.M, "the true UAV mass, kg")
    k = truth("slung").jxy / (truth("slung").l * truth("slung").m)  # k = jxy/(l m), by hand
    lim = load_campaign(CAMPAIGNS / "slung_robust_untuned.yaml").success["estimated_k"]
    c.span("2-2", [-pct(lim["min"] / k), pct(lim["max"] / k)], "estimated_k limits, +-%")
    for name in ("manipulator_robust_untuned", "slung_robust_untuned"):
        big_m = truth(name.split("_")[0]).M
        c.span("0.9-1.1", [r[UAV] / big_m for r in table(name)], f"{name}: UAV mass factors")


def _estimate_errors(name: str, key: str, true: float) -> list[float]:
    return [100 * abs(r[key] / true - 1) for r in table(name)]


def _p1_robust(c: Check) -> None:
    name, t = "manipulator_robust_untuned", truth("manipulator")
    rows = table(name)
    c.number("90", len(ok(rows)), "successes")
    c.number("90", len(rows), "cases")
    c.number("0.029", max(1000 * r[POS] for r in rows), "largest position error, mm")
    c.number("0.0075", max(r[ROD_ERR] for r in rows), "largest rod axis error, deg")
    c.number("0.10", max(_estimate_errors(name, "estimated_m", t.m)), "rod mass estimate, %")
    c.number("0.021", max(_estimate_errors(name, "estimated_M", t.M)), "UAV mass estimate, %")
    for key, factor in ((POS, "1.5"), (ROD_ERR, "0.5")):  # the largest errors' inertia
        worst = max(rows, key=lambda r, key=key: r[key])
        c.number(factor, worst[JXY] / t.jxy, f"inertia factor of the largest {key}")


def _p2_robust(c: Check) -> None:
    name, t = "slung_robust_untuned", truth("slung")
    k = t.jxy / (t.l * t.m)
    rows = table(name)
    c.number("90", len(ok(rows)), "successes")
    c.number("90", len(rows), "cases")
    c.number("0.056", max(1000 * r[POS] for r in rows), "largest position error, mm")
    c.number("0.062", max(_estimate_errors(name, "estimated_m", t.m)), "rod mass estimate, %")
    c.number("0.013", max(_estimate_errors(name, "estimated_M", t.M)), "UAV mass estimate, %")
    c.number("0.20", max(_estimate_errors(name, "estimated_k", k)), "offset estimate, %")


def _robust_edge(c: Check) -> None:
    for name in ("manipulator_robust_untuned", "slung_robust_untuned"):
        rows = table(name)
        c.holds(all(r["status"] != "aborted" for r in rows), f"{name}: a case was stopped")
        c.holds(
            all(r["duration_s"] == r["requested_duration_s"] for r in rows),
            f"{name}: a case ended early",
        )


def _paper_limits(c: Check) -> None:
    for path in sorted(CAMPAIGNS.glob("*.yaml")):
        if "robust" in path.stem or path.stem.startswith("vehicle_"):
            continue  # the robust and the vehicle campaigns have their own limits
        success = load_campaign(path).success
        c.same(
            {(POS, 0.05), (ROD_ERR, 5.0)},
            {(k, v["max"]) for k, v in success.items()},
            f"{path.name}: success limits",
        )


def _durations(c: Check) -> None:
    for path in sorted(RESULTS.glob("*/results.parquet")):
        if path.parent.name.startswith("vehicle_"):
            continue  # tests/test_vehicle_campaigns.py
        rows = table(path.parent.name)
        want = 20.0 if path.parent.name.startswith("manipulator") else 30.0
        # a start outside problem 2's domain (r^T n = 0) is not integrated: no duration
        asked = {r["requested_duration_s"] for r in rows}
        asked = {d for d in asked if not math.isnan(d)}
        c.same({want}, asked, f"{path.parent.name}: duration")


# the recovery law's attraction campaigns (docs/theory/recovery.md)
def _tilted(rows, up_to: float) -> list[dict]:
    return [r for r in rows if r[ROD] <= up_to + 1e-9 and r[TILT] <= up_to + 1e-9]


def _p2_recovery(c: Check) -> None:
    name = "slung_attraction_recovery"
    rate_claim(c, name, "89", "100", "89.0", "81.4", "93.7")
    rows = table(name)
    c.same(
        {(0, 90)} | {(90, t) for t in values(rows, TILT)},
        {(r[ROD], r[TILT]) for r in rows if r["status"] != "ok"},
        "the starts that do not succeed",
    )
    c.holds(one(rows, rod=0, tilt=90)["message"].startswith("r^T n = 0 "), "(0, 90) starts at 0")
    c.below(0.0023, [r[POS] for r in ok(rows)], "successes' position error, m")
    c.below(0.006, [r[ROD_ERR] for r in ok(rows)], "successes' rod axis error, deg")
    sub = _tilted(rows, 60)
    c.number("49", len(sub), "starts up to 60 deg")
    c.number("49", len(ok(sub)), "successes up to 60 deg")
    c.below(0.005e-3, [r[POS] for r in sub], "error up to 60 deg, m")
    c.below(0.00003, [r[ROD_ERR] for r in sub], "rod axis error up to 60 deg, deg")
    horizontal = where(rows, rod=90)
    c.holds(all(r["status"] == "aborted" for r in horizontal), "rod at 90 deg: all aborted")
    c.below(0.2, [r["duration_s"] for r in horizontal if r["duration_s"] == r["duration_s"]],
            "rod at 90 deg: stopped within, s")  # fmt: skip


def _p2_recovery_paper(c: Check) -> None:
    name = "slung_attraction_wide"
    rate_claim(c, name, "5", "100", "5.0", "2.2", "11.2")
    c.number("5", len(ok(_tilted(table(name), 60))), "successes among the starts up to 60 deg")
    c.number("49", len(_tilted(table(name), 60)), "starts up to 60 deg")


def _p1_recovery(c: Check) -> None:
    rate_claim(c, "manipulator_attraction_recovery", "64", "64", "100.0", "94.3", "100.0")
    c.number("34", len(ok(table("manipulator_attraction"))), "paper law's successes")
    late = [r for r in table("manipulator_attraction_recovery") if r[TILT] >= 120]
    c.below(0.007e-3, [r[POS] for r in late], "UAV tilted 120 deg or more: error, m")
    rate_claim(c, "manipulator_attraction_recovery_wide", "100", "100", "100.0", "96.3", "100.0")
    c.below(0.006e-3, [r[POS] for r in table("manipulator_attraction_recovery_wide")], "m")
    rate_claim(c, "manipulator_attraction_wide", "100", "100", "100.0", "96.3", "100.0")
    c.number("8.1", 1e3 * max(r[POS] for r in table("manipulator_attraction_wide")), "mm")


def _recovery_guide(c: Check) -> None:
    rows = table("slung_attraction_recovery")
    c.number("89", len(ok(rows)), "problem 2, recovery: successes")
    c.number("100", len(rows), "problem 2, recovery: starts")
    c.number("49", len(ok(_tilted(rows, 60))), "problem 2, recovery: successes up to 60 deg")
    c.number("5", len(ok(table("slung_attraction_wide"))), "problem 2, paper: successes")
    p1 = table("manipulator_attraction_recovery")
    c.holds(len(ok(p1)) == len(p1) == 64, "problem 1, recovery: all 64")


#: (id, document, the sentence as written there (whitespace and ** aside), its check)
CLAIMS: list[tuple[str, str, str, Callable[[Check], None]]] = [
    (
        "p1-random",
        "campaigns README",
        "35 / 1,000 succeed, 3.5 % (95 % CI 2.5 % to 4.8 %). All 35 have a mass factor in "
        "0.980-1.019, whatever their inertia factor (0.55-1.48).",
        _p1_random,
    ),
    (
        "p1-random-worst",
        "campaigns README",
        "Worst case: case 333, m x 0.501, jxy x 1.24: the centre of mass ends 2.08 m from its "
        "reference and the rod axis 44.0 deg off",
        _p1_random_worst,
    ),
    (
        "p1-random-guide",
        "campaigns guide",
        "| problem 1, mismatch, random | 3.5 % (2.5-4.8 %) | only mass factors 0.980-1.019 "
        "succeed, whatever the inertia |",
        _p1_random_guide,
    ),
    (
        "p1-grid",
        "campaigns README",
        "the rod mass may be off by -2 % to +1 % (to +2 % when the inertia is overestimated by 10 "
        "% or more); at -3 % or +3 % no inertia value succeeds. The rod inertia may be off by -50 "
        "% to +50 % (the whole range tried) as long as the mass is within those bounds.",
        _p1_grid_bounds,
    ),
    (
        "p1-grid-binding",
        "campaigns README",
        "The binding criterion is the rod axis (5.1 deg at m x 1.02, jxy x 1.0), then the "
        "position; the grid's worst case is m x 1.05, jxy x 0.5 (14.9 deg).",
        _p1_grid_binding,
    ),
    (
        "p1-grid-guide",
        "campaigns guide",
        "the rod mass may be off by -2 % to +1 % (+2 % with the inertia overestimated by 10 % or "
        "more); the inertia by ±50 %. The rod axis binds",
        _p1_grid_guide,
    ),
    (
        "p1-attraction",
        "campaigns README",
        "34 / 64 succeed, 53.1 % (95 % CI 41.1 % to 64.8 %). Every case with the UAV tilted up to "
        "90 deg succeeds, whatever the rod's tilt (0-179 deg,",
        _p1_attraction_rate,
    ),
    (
        "p1-attraction-far",
        "campaigns README",
        "With the UAV tilted 120 deg or more the attitudes converge (rod axis error below 1e-10 "
        "deg, UAV below 0.26 deg over the last 2 s) but the centre of mass is still 5-18 cm behind"
        " its reference after 20 s: the controller recovers, more slowly than the 5 cm test allows"
        " (two cases at 170 deg pass at 4.8 and 4.9 cm).",
        _p1_attraction_far,
    ),
    (
        "p1-attraction-worst",
        "campaigns README",
        "Worst case: case 60, rod tilt 179 deg, UAV tilt 120 deg: 17.9 cm. - No case diverged or "
        "was stopped by a guard.",
        _p1_attraction_worst,
    ),
    (
        "p1-attraction-guide",
        "campaigns guide",
        "| problem 1, initial tilts | 53 % | every start with the UAV tilted up to 90 deg "
        "succeeds, whatever the rod (0-179 deg); from 120 deg the centre of mass is still 5-18 cm "
        "behind after 20 s |",
        _p1_attraction_guide,
    ),
    (
        "p2-random",
        "campaigns README",
        "76 / 1,000 succeed, 7.6 % (95 % CI 6.1 % to 9.4 %); as for problem 1 the mass decides: "
        "the 76 successes have mass factors 0.952-1.046 and inertia factors 0.50-1.48.",
        _p2_random,
    ),
    (
        "p2-random-worst",
        "campaigns README",
        "Worst case: case 333, m x 0.501, jxy x 1.24: the tracked point ends 7.31 m from its "
        "reference.",
        _p2_random_worst,
    ),
    (
        "p2-random-guide",
        "campaigns guide",
        "| problem 2, mismatch, random | 7.6 % (6.1-9.4 %) | mass factors 0.952-1.046 |",
        _p2_random_guide,
    ),
    (
        "p2-grid",
        "campaigns README",
        "the rod mass may be off by -2 % to +2 % for every inertia factor tried (0.5-1.5); by -4 %"
        " when the inertia factor is 0.9 or more, by +4 % when it is 1.1 or less; at -6 % or +6 % "
        "no inertia value succeeds.",
        _p2_grid_bounds,
    ),
    (
        "p2-grid-inertia",
        "campaigns README",
        "The rod inertia may be off by -50 % to +50 % with the mass within 2 %.",
        _p2_grid_inertia,
    ),
    (
        "p2-grid-binding",
        "campaigns README",
        "The binding criterion is the position (at m x 0.94, jxy x 1.0: 7.1 cm; the rod axis stays"
        " within 0.1 deg; the grid's worst case is m x 0.92, jxy x 0.5: 11.0 cm)",
        _p2_grid_binding,
    ),
    (
        "p2-grid-guide",
        "campaigns guide",
        "the mass may be off by ±2 % for any inertia (-4 % with the inertia 0.9× or more, +4 % "
        "with 1.1× or less); the position binds",
        _p2_grid_guide,
    ),
    (
        "p1-p2-readme",
        "README",
        "put the paper controller's tolerance at -2 % to +1 % of rod mass for problem 1 and +-2 % "
        "for problem 2, with any inertia error from -50 % to +50 %.",
        _p1_p2_readme,
    ),
    (
        "p2-attraction",
        "campaigns README",
        "28 / 64 succeed, 43.8 % (95 % CI 32.3 % to 55.9 %) on the grid 0-30 deg.",
        _p2_attraction_rate,
    ),
    (
        "p2-attraction-region",
        "campaigns README",
        "every start with the rod tilted up to 5 deg and the UAV up to 15 deg succeeds (5 deg: up "
        "to 30 deg; 2 deg: up to 20 deg); with the rod tilted 10 deg only the UAV tilted with it "
        "by 30 deg succeeds, and from 15 deg on every start is stopped by the guards within about "
        "a second (at 15 deg the integrator's step collapses, or a body exceeds 50 m/s; from 20 "
        "deg r^T n falls below 0.05).",
        _p2_attraction_region,
    ),
    (
        "p2-attraction-worst",
        "campaigns README",
        "Worst case: case 32, rod tilt 10 deg, UAV upright: the tracked point drifts 50 m from its"
        " reference by t = 8.1 s (guard `max_position_error_m`).",
        _p2_attraction_worst,
    ),
    (
        "p2-attraction-guide",
        "campaigns guide",
        "| problem 2, initial tilts | 44 % | only starts close to upright: the rod tilted up to 5 "
        "deg (UAV up to 15-30 deg); from 15 deg every start is stopped by the guards |",
        _p2_attraction_guide,
    ),
    (
        "robust-limits",
        "campaigns README",
        "success is the robust targets over the last 2 s (problem 1: 2 mm and 0.2 deg; problem 2: "
        "3.5 mm) and the final estimated masses within 2 % of the truth (rod 0.3 kg, UAV 1.4 kg; "
        "problem 2: also the estimated offset jxy/(l m)).",
        _robust_limits,
    ),
    (
        "p1-robust",
        "campaigns README",
        "Problem 1: all 90 of 90 succeed, whatever the UAV's believed mass: the position ends "
        "within 0.029 mm, the rod axis within 0.0075 deg, and the estimates within 0.10 % (rod) "
        "and 0.021 % (UAV) of the truth. The largest errors have the rod inertia 50 % off (the "
        "position's overestimated, the rod axis's underestimated)",
        _p1_robust,
    ),
    (
        "p2-robust",
        "campaigns README",
        "Problem 2: all 90 of 90 succeed: the position ends within 0.056 mm, the estimates "
        "within 0.062 % (rod), 0.013 % (UAV) and 0.20 % (offset) of the truth.",
        _p2_robust,
    ),
    (
        "robust-edge",
        "campaigns README",
        "Edge: every case ran to the end.",
        _robust_edge,
    ),
    (
        "p1-robust-theory",
        "robust theory",
        "problem 1: all 90 cases succeed (the position within 0.029 mm, the rod axis within "
        "0.0075 deg, the estimates within 0.10 % and 0.021 %)",
        _p1_robust,
    ),
    (
        "p2-robust-theory",
        "robust theory",
        "problem 2: all 90 succeed (the position within 0.056 mm, the estimates within 0.062 %, "
        "0.013 % and, for the offset, 0.20 %)",
        _p2_robust,
    ),
    (
        "paper-limits",
        "campaigns README",
        "A case succeeds when, over the last 2 s, the tracked point (problem 1: the centre of "
        "mass; problem 2: p - jxy/(l m) r e3) stays within 5 cm of its reference and the rod axis "
        "within 5 deg",
        _paper_limits,
    ),
    (
        "paper-limits-guide",
        "campaigns guide",
        "Success: 5 cm and 5 deg over the last 2 s.",
        _paper_limits,
    ),
    (
        "durations",
        "campaigns README",
        "Every case tracks the paper's reference (Sec. 7: the 8 s circle with the 4 s vertical "
        "oscillation; 20 s for problem 1, 30 s for problem 2)",
        _durations,
    ),
    (
        "p2-recovery",
        "campaigns README",
        "Problem 2, recovery law: 89 / 100 succeed, 89.0 % (95 % CI 81.4 % to 93.7 %). Every "
        "start with the rod tilted up to 80 deg succeeds, whatever the UAV's tilt (0-90 deg), "
        "except the rod upright with the UAV at 90 deg, which starts with r^T n = 0, outside "
        "the controller's domain; over the last 2 s the successes stay within 2.3 mm and 0.006 "
        "deg. With the rod and the UAV each tilted up to 60 deg, 49 of 49 succeed (within 0.005 "
        "mm and 0.00003 deg). With the rod horizontal (90 deg) every start is stopped within "
        "0.2 s",
        _p2_recovery,
    ),
    (
        "p2-recovery-paper",
        "campaigns README",
        "Problem 2, paper's law, the same grid: 5 / 100 succeed, 5.0 % (95 % CI 2.2 % to 11.2 "
        "%), the 5 all among the 49 starts tilted up to 60 deg.",
        _p2_recovery_paper,
    ),
    (
        "recovery-guide",
        "campaigns guide",
        "problem 2 succeeds from 89 of 100 starts with the rod and the UAV tilted 0-90 deg (all "
        "49 up to 60 deg; the paper's law: 5 of 100), problem 1 from all 64 of its shipped grid.",
        _recovery_guide,
    ),
    (
        "p1-recovery",
        "campaigns README",
        "Problem 1, recovery law, the shipped grid (0-179 deg): 64 / 64 succeed, 100.0 % (95 % "
        "CI 94.3 % to 100.0 %), against 34 / 64 with the paper's law: the starts with the UAV "
        "tilted 120 deg or more now end within 0.007 mm of the reference after 20 s. On the "
        "0-90 deg grid: 100 / 100 (95 % CI 96.3 % to 100.0 %), within 0.006 mm, against 100 / "
        "100 within 8.1 mm with the paper's law (`manipulator_attraction_wide`).",
        _p1_recovery,
    ),
]


@pytest.mark.parametrize(
    ("where_", "sentence", "check"), [c[1:] for c in CLAIMS], ids=[c[0] for c in CLAIMS]
)
def test_documented_numbers_are_the_shipped_tables(where_, sentence, check):  # fmt: skip
    """The sentence is in the document, and the tables give what it states."""
    assert normalized(sentence) in doc(where_), (
        f"{DOCS[where_].relative_to(ROOT)} no longer says {sentence!r}: update this test"
    )
    c = Check()
    check(c)
    assert not c.wrong, f"{DOCS[where_].relative_to(ROOT)}: {sentence!r}\n  " + "\n  ".join(c.wrong)


# --- the campaign files and the tables' consistency -----------------------------------------

#: the README table: (cases, {varied key: (low, high) as a factor of the truth}); None: a
#: tilt in degrees
TABLE = {
    "manipulator_mismatch": (1000, {M: (0.5, 1.5), JXY: (0.5, 1.5)}),
    "manipulator_mismatch_grid": (121, {M: (0.95, 1.05), JXY: (0.5, 1.5)}),
    "manipulator_attraction": (64, {ROD: (0, 179), TILT: (0, 179)}),
    "slung_mismatch": (1000, {M: (0.5, 1.5), JXY: (0.5, 1.5)}),
    "slung_mismatch_grid": (121, {M: (0.92, 1.08), JXY: (0.5, 1.5)}),
    "slung_attraction": (64, {ROD: (0, 30), TILT: (0, 30)}),
    "slung_attraction_wide": (100, {ROD: (0, 90), TILT: (0, 90)}),
    "slung_attraction_recovery": (100, {ROD: (0, 90), TILT: (0, 90)}),
    "manipulator_attraction_recovery": (64, {ROD: (0, 179), TILT: (0, 179)}),
    "manipulator_attraction_recovery_wide": (100, {ROD: (0, 90), TILT: (0, 90)}),
    "manipulator_attraction_wide": (100, {ROD: (0, 90), TILT: (0, 90)}),
    "manipulator_robust_untuned": (90, {M: (0.5, 1.5), JXY: (0.5, 1.5), UAV: (0.9, 1.1)}),
    "slung_robust_untuned": (90, {M: (0.5, 1.5), JXY: (0.5, 1.5), UAV: (0.9, 1.1)}),
    # the vehicle campaigns (tests/test_vehicle_campaigns.py): vehicle keys in N and s
    "vehicle_manipulator_thrust": (11, {VT: (6.5, 8.5)}),
    "vehicle_manipulator_lag": (19, {VL: (0.0, 0.4)}),
    "vehicle_slung_thrust": (14, {VT: (4.3, 8.5)}),
    "vehicle_slung_lag": (15, {VL: (0.0, 0.1)}),
    "vehicle_manipulator_robust_thrust": (12, {VT: (6.3, 8.5)}),
    "vehicle_manipulator_robust_lag": (10, {VL: (0.005, 0.3)}),
    "vehicle_slung_robust_thrust": (13, {VT: (4.3, 8.5)}),
    "vehicle_slung_robust_lag": (11, {VL: (0.0, 0.3)}),
}
#: each campaign's row of the README table, after its file name
README_ROWS = {
    "manipulator_mismatch": "| 1 (manipulator) | believed rod mass `m` and transverse inertia "
    "`jxy`, each 0.5x-1.5x the truth, uniform | 1000 random |",
    "manipulator_mismatch_grid": "| 1 | `m` 0.95x-1.05x, `jxy` 0.5x-1.5x, grid | 11 x 11 |",
    "manipulator_attraction": "| 1 | initial rod tilt and UAV tilt, 0-179 deg, grid | 8 x 8 |",
    "slung_mismatch": "| 2 (slung) | `m`, `jxy` each 0.5x-1.5x, uniform | 1000 random |",
    "slung_mismatch_grid": "| 2 | `m` 0.92x-1.08x, `jxy` 0.5x-1.5x, grid | 11 x 11 |",
    "slung_attraction": "| 2 | initial rod tilt and UAV tilt, 0-30 deg (0, 1, 2, 5, 10, 15, 20, "
    "30), grid | 8 x 8 |",
    "slung_attraction_wide": "| 2 | initial rod tilt and UAV tilt, 0-90 deg, grid | 10 x 10 |",
    "slung_attraction_recovery": "| 2, recovery law | initial rod tilt and UAV tilt, 0-90 deg, "
    "grid | 10 x 10 |",
    "manipulator_attraction_recovery": "| 1, recovery law | initial rod tilt and UAV tilt, "
    "0-179 deg, grid | 8 x 8 |",
    "manipulator_attraction_recovery_wide": "| 1, recovery law | initial rod tilt and UAV "
    "tilt, 0-90 deg, grid | 10 x 10 |",
    "manipulator_attraction_wide": "| 1 | initial rod tilt and UAV tilt, 0-90 deg, grid | 10 x "
    "10 |",
    "manipulator_robust_untuned": "| 1, robust controller | `m` 0.5x-1.5x, `jxy` 0.5x-1.5x, UAV "
    "mass `M` 0.9x-1.1x, grid | 6 x 5 x 3 |",
    "slung_robust_untuned": "| 2, robust controller | the same | 6 x 5 x 3 |",
    "vehicle_manipulator_thrust": "| 1, paper controller (paper's constants), `carrier_1_7kg` "
    "vehicle | rotor `thrust_max_N` 6.5-8.5 N, grid | 11 |",
    "vehicle_manipulator_lag": "| 1, the same | motor `time_constant_s` 0-0.4 s, grid | 19 |",
    "vehicle_slung_thrust": "| 2, paper controller (paper's constants), `carrier_1_7kg` vehicle "
    "| `thrust_max_N` 4.3-8.5 N, grid | 14 |",
    "vehicle_slung_lag": "| 2, the same | `time_constant_s` 0-0.1 s, grid | 15 |",
    "vehicle_manipulator_robust_thrust": "| 1, robust controller (paper's mismatch) as "
    "`vehicle_manipulator_robust.yaml` | `thrust_max_N` 6.3-8.5 N, grid | 12 |",
    "vehicle_manipulator_robust_lag": "| 1, the same | `time_constant_s` 0.005-0.3 s, grid | 10 |",
    "vehicle_slung_robust_thrust": "| 2, robust controller (paper's mismatch) as "
    "`vehicle_slung_robust.yaml` | `thrust_max_N` 4.3-8.5 N, grid | 13 |",
    "vehicle_slung_robust_lag": "| 2, the same | `time_constant_s` 0-0.3 s, grid | 11 |",
}
NAMES = sorted(p.stem for p in CAMPAIGNS.glob("*.yaml"))


def test_every_shipped_campaign_has_a_row_and_results():
    """The README table lists every campaign file, and each has its results folder."""
    assert NAMES == sorted(TABLE) == sorted(README_ROWS)
    assert sorted(p.name for p in RESULTS.iterdir() if p.is_dir()) == NAMES


@functools.cache
def generated(name: str):
    campaign = load_campaign(CAMPAIGNS / f"{name}.yaml")
    return campaign, campaign.cases(validate=False)


@pytest.mark.parametrize("name", NAMES)
def test_shipped_campaign_loads_and_every_case_is_a_valid_scenario(name):
    """``load_campaign``, the cases generated without validation, then each case's
    scenario through ``load_scenario`` here; the count and the varied ranges of the
    README's row (factors of the base scenario's plant constants, tilts in degrees)."""
    row = f"| `{name}.yaml` {README_ROWS[name]}"
    assert normalized(row) in doc("campaigns README"), f"the README no longer has the row {row}"
    campaign, cases = generated(name)
    count, ranges = TABLE[name]
    assert campaign.total_cases == len(cases) == count
    plant = load_scenario(campaign.base_resolved).plant_params
    for case in cases:
        sc = load_scenario(case.scenario)
        assert sc.problem == campaign.problem and sc.name == case.name
    assert set(campaign.vary) == set(ranges)
    for path, (low, high) in ranges.items():
        if path in (ROD, TILT, VT, VL):
            got = [case.values[path] for case in cases]
        else:
            truth_value = getattr(plant, path.split(".")[1])
            got = [case.values[path] / truth_value for case in cases]
        assert min(got) >= low - 1e-9 and max(got) <= high + 1e-9, (path, min(got), max(got))
        assert min(got) == pytest.approx(low, abs=6e-3) and max(got) == pytest.approx(
            high, abs=6e-3
        ), (path, min(got), max(got))  # random draws reach within 0.6 % of the ends


@pytest.mark.parametrize("name", NAMES)
def test_shipped_table_is_the_campaign_judged_by_its_limits(name):
    """The shipped rows are the campaign's cases (number, name, parameter values); each
    status is the success limits applied to the row's metrics here (a row without a
    finished run is ``aborted`` or ``error``); summary.json counts the table, with the
    Wilson interval written out here."""
    campaign, cases = generated(name)
    rows = table(name)
    assert [r["case"] for r in rows] == [c.index for c in cases]
    assert [r["name"] for r in rows] == [c.name for c in cases]
    for row, case in zip(rows, cases, strict=True):
        for path, value in case.values.items():
            assert row[path] == value, (case.name, path)
    for row in rows:
        if row["status"] in ("aborted", "error"):
            continue
        met = all(
            row[key] <= limit.get("max", math.inf) and row[key] >= limit.get("min", -math.inf)
            for key, limit in campaign.success.items()
        )
        assert row["status"] == ("ok" if met else "failed"), (row["name"], row["status"])
    summary = json.loads((RESULTS / name / "summary.json").read_text())
    counts = {s: sum(r["status"] == s for r in rows) for s in ("ok", "failed", "aborted", "error")}
    assert summary["counts"] == counts and summary["cases"] == len(rows)
    assert summary["success"] == campaign.success
    assert summary["success_rate"] == counts["ok"] / len(rows)
    assert summary["success_rate_ci95"] == pytest.approx(wilson(counts["ok"], len(rows)), abs=1e-12)
