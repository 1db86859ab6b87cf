"""The vehicle-limit campaigns and the answers of ``docs/guides/vehicle-limits.md``,
recomputed from the shipped tables without running a case.

- Each campaign ``diagrams/campaigns/vehicle_*.yaml`` is what the page says it is:
  its base scenario, the ``carrier_1_7kg`` preset set in every case, one varied
  vehicle key, and the success limits (1 cm and 1 deg in problem 1, 1 cm in
  problem 2).
- Each campaign's table on the page is its shipped table (``diagrams/campaigns/
  results/<campaign>/results.parquet``) formatted here row by row: outcome, tracked
  point and rod axis over the last 2 s, the share of the run with a rotor command
  clipped, the largest rotor thrust; T/W is 4 thrust_max / ((m + M) g) with the base
  scenario's plant constants.
- The answers (the smallest thrust_max from which every case of the grid meets the
  limits, the largest time constant up to which every case meets them, and the grid
  value beyond, which does not) are recomputed from the table and must be the page's
  answer rows; the page's sentences are looked up and their numbers recomputed (as in
  ``tests/test_shipped_campaigns.py``).
- The reference's demand on the most loaded rotor, which the page states as the
  check's edge, lies between the largest thrust_max the shipped table records as
  refused and the smallest it records as run.

Independent route: the tables themselves, read here with pyarrow, against the page
written from them; the check's edge in the tables against the demand computed from
the flatness maps (``rodlift_drake.demand``).
"""

from __future__ import annotations

import functools
import math
import re
from pathlib import Path

import numpy as np
import pyarrow.parquet as pq
import pytest
import yaml

from rodlift_drake.campaign import load_campaign
from rodlift_drake.scenario import load_scenario

ROOT = Path(__file__).resolve().parents[1]
CAMPAIGNS = ROOT / "diagrams" / "campaigns"
RESULTS = CAMPAIGNS / "results"
PAGE = ROOT / "docs" / "guides" / "vehicle-limits.md"
THRUST, LAG = "vehicle.rotors.thrust_max_N", "vehicle.rotors.time_constant_s"
POS, ROD = "position_error_tail_max_m", "rod_attitude_error_tail_max_deg"

#: campaign -> (base scenario, varied key, problem number)
VEHICLE = {
    "vehicle_manipulator_thrust": ("paper_manipulator_nominal", THRUST, "1"),
    "vehicle_manipulator_lag": ("paper_manipulator_nominal", LAG, "1"),
    "vehicle_slung_thrust": ("paper_slung_nominal", THRUST, "2"),
    "vehicle_slung_lag": ("paper_slung_nominal", LAG, "2"),
    "vehicle_manipulator_robust_thrust": ("vehicle_manipulator_robust", THRUST, "1"),
    "vehicle_manipulator_robust_lag": ("vehicle_manipulator_robust", LAG, "1"),
    "vehicle_slung_robust_thrust": ("vehicle_slung_robust", THRUST, "2"),
    "vehicle_slung_robust_lag": ("vehicle_slung_robust", LAG, "2"),
}
LIMITS = {
    "1": {POS: {"max": 0.01}, ROD: {"max": 1.0}},
    "2": {POS: {"max": 0.01}},
}
CONTROLLERS = {
    "paper_manipulator_nominal": "paper's, paper's constants",
    "paper_slung_nominal": "paper's, paper's constants",
    "vehicle_manipulator_robust": "robust, paper's mismatch",
    "vehicle_slung_robust": "robust, paper's mismatch",
}


# --- the tables ----------------------------------------------------------------------------


@functools.cache
def table(name: str) -> tuple[dict, ...]:
    rows = pq.read_table(RESULTS / name / "results.parquet").to_pylist()
    return tuple(sorted(rows, key=lambda r: r[VEHICLE[name][1]]))


@functools.cache
def weight(name: str) -> float:
    """(m + M) g of the campaign's plant, N."""
    plant = load_scenario(CAMPAIGNS / f"../{VEHICLE[name][0]}.yaml").plant_params
    return (plant.m + plant.M) * plant.g


def thrust_to_weight(name: str, thrust_max: float) -> float:
    return 4.0 * thrust_max / weight(name)


def smallest_thrust_meeting(rows) -> dict | None:
    """The row of the smallest thrust_max from which every larger one meets the limits."""
    best = None
    for row in reversed(rows):  # by decreasing thrust_max
        if row["status"] != "ok":
            break
        best = row
    return best


def largest_lag_meeting(rows) -> dict | None:
    """The row of the largest time constant up to which every smaller one meets the limits."""
    best = None
    for row in rows:  # by increasing time constant
        if row["status"] != "ok":
            break
        best = row
    return best


# --- formatting, the page's own (its tables were printed with these functions) ---------------


def sci(value: float) -> str:
    mantissa, exponent = f"{value:.1e}".split("e")
    return f"{mantissa}e{int(exponent)}"


def length(value: float) -> str:
    if not math.isfinite(value):
        return "—"
    if value < 1e-4:
        return f"{sci(value)} m"
    if value < 1.0:
        return f"{1e3 * value:.3g} mm"
    return f"{value:.3g} m"


def angle(value: float) -> str:
    if not math.isfinite(value):
        return "—"
    return f"{sci(value)} deg" if value < 1e-2 else f"{value:.3g} deg"


def share(value: float) -> str:
    if not math.isfinite(value):
        return "—"
    return "0" if value == 0 else f"{100 * value:.2g} %"


def newton(value: float) -> str:
    return f"{value:.2f} N" if math.isfinite(value) else "—"


#: the guards' messages (their first words) and the page's name for each
GUARDS = (
    ("r^T n", "r^T n"),
    ("the tracked point is", "50 m off"),
    ("the integrator's step collapsed", "step collapsed"),
)


def outcome(row: dict) -> str:
    status = row["status"]
    if status == "ok":
        return "meets"
    if status == "failed":
        return "misses"
    if status == "error":
        return "refused by the check" if "infeasible reference" in row["message"] else "error"
    message = row["message"]
    why = next((w for start, w in GUARDS if message.startswith(start)), "guard")
    return f"stopped at {row['duration_s']:.3g} s ({why})"


def case_row(name: str, row: dict) -> str:
    key = VEHICLE[name][1]
    cells = [f"{row[key]:g}"]
    if key == THRUST:
        cells.append(f"{thrust_to_weight(name, row[key]):.3f}")
    cells += [
        outcome(row),
        length(row[POS]),
        angle(row[ROD]),
        share(row["rotor_saturated_fraction"]),
        newton(row["rotor_thrust_max_N"]),
    ]
    return "| " + " | ".join(cells) + " |"


def case_table(name: str) -> str:
    """The page's table of one campaign, every case."""
    first = "thrust_max (N) | T/W" if VEHICLE[name][1] == THRUST else "time constant (s)"
    head = (
        f"| {first} | outcome | tracked point | rod axis | rotors saturated "
        "| largest rotor thrust |"
    )
    rule = "|" + "---|" * (head.count("|") - 1)
    return "\n".join([head, rule, *(case_row(name, r) for r in table(name))])


def beyond(row: dict | None, name: str) -> str:
    return f"{row[VEHICLE[name][1]]:g} s" if VEHICLE[name][1] == LAG else f"{row[THRUST]:g} N"


def answer_row(thrust_name: str, lag_name: str) -> str:
    """The page's answer row of one problem and controller."""
    base, _, problem = VEHICLE[thrust_name]
    rows = table(thrust_name)
    best = smallest_thrust_meeting(rows)
    if best is None:
        thrust = "none up to " + beyond(rows[-1], thrust_name)
    else:
        below = [r for r in rows if r[THRUST] < best[THRUST]]
        thrust = f"{best[THRUST]:g} N (T/W {thrust_to_weight(thrust_name, best[THRUST]):.2f})"
        if below:
            thrust += f"; {beyond(below[-1], thrust_name)}: {outcome(below[-1])}"
    rows = table(lag_name)
    best = largest_lag_meeting(rows)
    if best is None:
        lag = "none from " + beyond(rows[0], lag_name)
    else:
        above = [r for r in rows if r[LAG] > best[LAG]]
        lag = f"{best[LAG]:g} s ({length(best[POS])})"
        if above:
            lag += f"; {beyond(above[0], lag_name)}: {outcome(above[0])}"
            if above[0]["status"] == "failed":
                lag += f" ({length(above[0][POS])})"
    return f"| {problem} | {CONTROLLERS[base]} | {thrust} | {lag} |"


def answer_table(robust: bool) -> str:
    head = (
        "| problem | controller | smallest thrust_max meeting the limits "
        "| largest motor time constant |"
    )
    keys = ("manipulator_robust", "slung_robust") if robust else ("manipulator", "slung")
    rows = [answer_row(f"vehicle_{k}_thrust", f"vehicle_{k}_lag") for k in keys]
    return "\n".join([head, "|---|---|---|---|", *rows])


def print_tables() -> None:  # pragma: no cover - how the page's tables were written
    for robust in (False, True):
        print(answer_table(robust), end="\n\n")
    for name in VEHICLE:
        print(name, case_table(name), sep="\n", end="\n\n")


# --- the page ------------------------------------------------------------------------------


def normalized(text: str) -> str:
    return re.sub(r"\s+", " ", text.replace("**", "")).strip()


@functools.cache
def page() -> str:
    return PAGE.read_text()


def rounds_to(value: float, stated: str) -> bool:
    digits = len(stated.split(".")[1]) if "." in stated else 0
    return abs(value - float(stated)) <= 0.5 * 10.0**-digits * (1 + 1e-9)


@pytest.mark.parametrize("name", sorted(VEHICLE))
def test_campaign_is_what_the_page_says(name):
    """Base scenario, the preset in every case, the one varied vehicle key and the
    limits, read from the campaign file and its generated cases; the duration of every
    run in the shipped table (20 s in problem 1, 30 s in problem 2)."""
    base, key, problem = VEHICLE[name]
    campaign = load_campaign(CAMPAIGNS / f"{name}.yaml")
    raw = yaml.safe_load((CAMPAIGNS / f"{name}.yaml").read_text())
    assert raw["base"] == f"../{base}.yaml" and raw["engine"] == "fused"
    # the paper's scenarios get the preset from the campaign, the vehicle_* bases carry it
    assert raw.get("set", {}) == (
        {} if base.startswith("vehicle_") else {"vehicle.preset": "carrier_1_7kg"}
    )
    assert set(campaign.vary) == {key}
    assert campaign.success == LIMITS[problem]
    duration = {"1": 20.0, "2": 30.0}[problem]
    assert all(r["requested_duration_s"] == duration for r in table(name) if r["status"] != "error")
    for case in campaign.cases(validate=False):
        sc = load_scenario(case.scenario)
        assert sc.vehicle is not None and sc.problem == campaign.problem
        assert sc.resolved["vehicle"]["preset"] == "carrier_1_7kg"
        assert sc.resolved["vehicle"]["lag_compensation"] is True
        other = "time_constant_s" if key == THRUST else "thrust_max_N"
        assert sc.resolved["vehicle"]["rotors"][other] == (0.03 if key == THRUST else 8.5)


@pytest.mark.parametrize("name", sorted(VEHICLE))
def test_page_table_is_the_shipped_table(name):
    """Every case of the shipped table, formatted here, is a row of the page, and the
    page's table of the campaign has no other row."""
    text = page()
    marker = f"<!-- table: {name} -->"
    assert marker in text, f"{PAGE.name} has no table for {name}"
    block = text.split(marker, 1)[1].strip().split("\n\n", 1)[0].strip()
    assert block == case_table(name), f"{PAGE.name}: the table of {name} is not the shipped one"


@pytest.mark.parametrize("robust", [False, True], ids=["paper", "robust"])
def test_answers_are_the_shipped_tables(robust):
    """The answer rows (smallest thrust_max and T/W, largest time constant, the grid
    value beyond each) recomputed from the tables."""
    marker = "<!-- answers: robust -->" if robust else "<!-- answers: paper -->"
    text = page()
    assert marker in text
    block = text.split(marker, 1)[1].strip().split("\n\n", 1)[0].strip()
    assert block == answer_table(robust)


def test_check_edge_is_the_reference_demand():
    """The thrust the page states the reference needs of its most loaded rotor (at the
    worst yaw) is the demand computed from the flatness maps, and lies between the
    largest thrust_max the table records as refused and the smallest it ran."""
    from rodlift_drake.demand import demand

    for name, stated in (
        ("vehicle_manipulator_thrust", "6.812"),
        ("vehicle_slung_thrust", "4.409"),
        ("vehicle_manipulator_robust_thrust", "6.495"),
        ("vehicle_slung_robust_thrust", "4.331"),
    ):
        assert f"{stated} N" in page(), (name, stated)
        base = yaml.safe_load((CAMPAIGNS / f"../{VEHICLE[name][0]}.yaml").read_text())
        sc = load_scenario({**base, "vehicle": {"preset": "carrier_1_7kg"}})
        dt = sc.feasibility["dt"]
        times = np.arange(0.0, sc.duration + 0.5 * dt, dt)
        need = demand(
            sc.problem, sc.reference, sc.gains, sc.controller_params.vector(), times, sc.vehicle
        )
        most = float(need["rotor_thrust_range"][1].max())
        assert rounds_to(most, stated), (name, most)
        rows = table(name)
        refused = [r[THRUST] for r in rows if outcome(r) == "refused by the check"]
        ran = [r[THRUST] for r in rows if outcome(r) != "refused by the check"]
        assert max(refused) < most <= min(ran), (name, max(refused), most, min(ran))


def _rows(name: str, low: float = -math.inf, high: float = math.inf) -> list[dict]:
    key = VEHICLE[name][1]
    return [r for r in table(name) if low <= r[key] <= high]


MT, ML = "vehicle_manipulator_thrust", "vehicle_manipulator_lag"
ST, SL = "vehicle_slung_thrust", "vehicle_slung_lag"
MRT = "vehicle_manipulator_robust_thrust"


def _ran(name: str) -> list[dict]:
    return [r for r in table(name) if outcome(r) != "refused by the check"]


def _p1_thrust_all_meet() -> bool:
    ran = _ran(MT)
    return all(r["status"] == "ok" and r["rotor_saturated_fraction"] == 0 for r in ran) and (
        rounds_to(max(r["rotor_thrust_max_N"] for r in ran), "6.68")
    )


def _p2_thrust_start() -> bool:
    free = [r for r in _ran(ST) if r["rotor_saturated_fraction"] == 0]
    return rounds_to(thrust_to_weight(ST, 4.409), "1.06") and rounds_to(
        max(r["rotor_thrust_max_N"] for r in free), "4.77"
    )


def _p2_thrust_stopped() -> bool:
    stopped = [r for r in _ran(ST) if r["status"] == "aborted"]
    fractions = [100 * r["rotor_saturated_fraction"] for r in stopped]
    return (
        {r[THRUST] for r in stopped} == {4.41, 4.42, 4.43, 4.44}
        and all(r["message"].startswith("r^T n") for r in stopped)
        and rounds_to(min(fractions), "27")
        and rounds_to(max(fractions), "57")
    )


def _p2_thrust_first() -> bool:
    first = smallest_thrust_meeting(table(ST))
    return (
        first[THRUST] == 4.45
        and rounds_to(100 * first["rotor_saturated_fraction"], "5.3")
        and rounds_to(1e3 * first[POS], "0.012")
    )


def _p1_lag_rod() -> bool:
    return max(r[ROD] for r in table(ML)) < 2e-10


def _p1_lag_no_saturation() -> bool:
    return all(r["rotor_saturated_fraction"] == 0 for r in _rows(ML, high=0.32)) and (
        _rows(ML, low=0.321)[0]["rotor_saturated_fraction"] > 0
    )


def _p2_lag_steep() -> bool:
    (a,), (b,), (c,) = (_rows(SL, t, t) for t in (0.09, 0.093, 0.094))
    return (
        rounds_to(1e6 * a[POS], "0.26")
        and rounds_to(1e3 * b[POS], "0.39")
        and rounds_to(c[POS], "7.08")
        and c["status"] == "failed"
    )


MRL, SRT, SRL = (
    "vehicle_manipulator_robust_lag",
    "vehicle_slung_robust_thrust",
    "vehicle_slung_robust_lag",
)


def _robust_p1_thrust() -> bool:
    stopped = [r for r in _ran(MRT) if r["status"] == "aborted"]
    fractions = [100 * r["rotor_saturated_fraction"] for r in stopped]
    first = smallest_thrust_meeting(table(MRT))
    meeting = [r for r in table(MRT) if r[THRUST] >= first[THRUST]]
    return (
        {r[THRUST] for r in stopped} == {6.5, 6.51, 6.55, 6.6}
        and all(r["message"].startswith("the tracked point is 50") for r in stopped)
        and rounds_to(min(fractions), "40")
        and rounds_to(max(fractions), "55")
        and rounds_to(min(r["duration_s"] for r in stopped), "12.3")
        and rounds_to(max(r["duration_s"] for r in stopped), "18.4")
        and all(rounds_to(r["estimated_m"], "0.300") for r in stopped)
        and first[THRUST] == 6.7
        and all(rounds_to(1e3 * r[POS], "0.080") and rounds_to(r[ROD], "0.0028") for r in meeting)
        and first["rotor_saturated_fraction"] == 0
    )


def _robust_p2_thrust() -> bool:
    ran = _ran(SRT)
    stopped = [r for r in ran if r["status"] == "aborted"]
    fractions = [100 * r["rotor_saturated_fraction"] for r in stopped]
    collapsed = [r for r in stopped if r["message"].startswith("the integrator's step collapsed")]
    first = smallest_thrust_meeting(table(SRT))
    return (
        {r[THRUST] for r in stopped} == {4.34, 4.35, 4.37, 4.4, 4.45}
        and rounds_to(min(fractions), "27")
        and rounds_to(max(fractions), "68")
        and {r[THRUST] for r in collapsed} == {4.34, 4.35, 4.37, 4.4}
        and all(rounds_to(r["estimated_m"], "2.0") for r in collapsed)
        and next(r for r in stopped if r[THRUST] == 4.45)["message"].startswith("r^T n")
        and first[THRUST] == 4.5
        and all(r[POS] < 1e-5 for r in ran if r[THRUST] >= 4.5)
        and rounds_to(1e6 * first[POS], "6.3")
    )


def _robust_lags() -> bool:
    (at_30ms,), (at_100ms,), (edge,) = (_rows(MRL, t, t) for t in (0.03, 0.1, 0.3))
    p1 = (
        all(r["status"] == "ok" for r in table(MRL))
        and max(r[LAG] for r in table(MRL)) == 0.3
        and rounds_to(1e3 * edge[POS], "0.832")
        and all(rounds_to(r[ROD], "0.0028") for r in table(MRL))
        and rounds_to(1e3 * at_30ms[POS], "0.080")
        and rounds_to(1e3 * at_100ms[POS], "0.275")
    )
    return p1 and _robust_p2_lag()


def _robust_p2_lag() -> bool:
    (first_out,) = _rows(SRL, 0.1, 0.1)
    return (
        all(r["status"] == "ok" for r in _rows(SRL, high=0.07))
        and rounds_to(1e6 * max(r[POS] for r in _rows(SRL, high=0.07)), "6.4")
        and all(r["status"] == "aborted" for r in _rows(SRL, low=0.08))
        and first_out["message"].startswith("r^T n")
        and first_out["duration_s"] < 2.25
    )


#: (id, sentence, the check of what it states against the tables)
CLAIMS = [
    (
        "p1-thrust-all-meet",
        "Every case the check admits meets the limits, with the rotors never saturated: "
        "they peak at 6.68 N, below the check's 6.812 N",
        _p1_thrust_all_meet,
    ),
    (
        "p2-thrust-start",
        "the reference's most loaded rotor needs 4.409 N (T/W 1.06), but the start from the "
        "paper's x(0) asks up to 4.77 N",
        _p2_thrust_start,
    ),
    (
        "p2-thrust-stopped",
        "From 4.41 to 4.44 N the check admits the reference, but the start transient clips "
        "a rotor command during 27-57 % of the run and the rod leaves the controller's "
        "domain r^T n > 0 (the guard stops the run)",
        _p2_thrust_stopped,
    ),
    (
        "p2-thrust-first",
        "at 4.45 N a rotor command is still clipped during 5.3 % of the run, and the tracked "
        "point ends within 0.012 mm",
        _p2_thrust_first,
    ),
    (
        "p1-lag-rod",
        "the rod axis stays within 2e-10 deg in every case (the joint motor has no lag)",
        _p1_lag_rod,
    ),
    ("p1-lag-no-saturation", "no rotor saturates up to 0.32 s", _p1_lag_no_saturation),
    (
        "p2-lag-steep",
        "the error climbs from 0.26 µm at 0.09 s to 0.39 mm at 0.093 s and 7.08 m at 0.094 s",
        _p2_lag_steep,
    ),
    (
        "robust-p1-thrust",
        "In problem 1, from 6.5 to 6.6 N the rotors saturate during 40-55 % of the run and "
        "the guard stops the run 50 m off (between 12.3 and 18.4 s), the estimates staying "
        "near the truth (m̂ 0.300 kg): the rotors, not the estimation, lose the run; from "
        "6.7 N (T/W 1.61) every case ends 0.080 mm and 0.0028° off, as with 8.5 N, with no "
        "rotor command clipped.",
        _robust_p1_thrust,
    ),
    (
        "robust-p2-thrust",
        "In problem 2, from 4.34 to 4.45 N the start saturates the rotors during 27-68 % of "
        "the run and the runs stop (the integrator's step collapses up to 4.4 N, with m̂ "
        "near 2 kg; at 4.45 N the rod leaves r^T n > 0); from 4.5 N (T/W 1.08) every case "
        "meets the limits by three orders of magnitude (6.3 µm at 4.5 N).",
        _robust_p2_thrust,
    ),
    (
        "robust-lags",
        "In problem 1 every case of the grid meets the limits, up to 0.3 s (0.832 mm, "
        "0.0028°): the error grows about in proportion to the time constant (0.080 mm at "
        "30 ms, 0.275 mm at 0.1 s), so the grid's end is not a limit found. In problem 2 "
        "the estimates hold the tracked point within 6.4 µm up to 70 ms; at 0.1 s the start "
        "transient takes the rod out of r^T n > 0 within 2.2 s.",
        _robust_lags,
    ),
]


@pytest.mark.parametrize(("sentence", "check"), [c[1:] for c in CLAIMS], ids=[c[0] for c in CLAIMS])
def test_page_sentences_are_the_shipped_tables(sentence, check):
    """The sentence is on the page, and the tables give what it states."""
    assert normalized(sentence) in normalized(page()), f"{PAGE.name} no longer says {sentence!r}"
    assert check(), f"{PAGE.name}: {sentence!r} is not what the tables give"
