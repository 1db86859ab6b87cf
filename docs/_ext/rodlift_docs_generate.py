"""Reference fragments generated from the code (see ``rodlift_docs``).

Each function returns Markdown (MyST). Every list of names comes from the
package; the prose describing each name is kept here, and a name the package
has but this file does not describe stops the build, so a new column, key or
variable cannot go undocumented.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

PROBLEMS = ("manipulator", "slung")
TITLE = {"manipulator": "Problem 1 (UAV-manipulator)", "slung": "Problem 2 (UAV-slung-manipulator)"}


class UndocumentedName(RuntimeError):
    pass


def _describe(table: dict[str, str], key: str, where: str) -> str:
    if key not in table:
        raise UndocumentedName(
            f"{key!r} ({where}) has no description in docs/_ext/rodlift_docs_generate.py"
        )
    return table[key]


def _md_table(header: list[str], rows: list[list[str]]) -> str:
    out = ["| " + " | ".join(header) + " |", "|" + "|".join("---" for _ in header) + "|"]
    for row in rows:
        out.append("| " + " | ".join(str(c).replace("|", "\\|") for c in row) + " |")
    return "\n".join(out) + "\n"


def _fmt(value) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        if value == 0.0:
            return "0"
        if math.isfinite(value):
            return f"{value:.6g}"
    return str(value)


# --- log.csv ----------------------------------------------------------------------

LOG_BLOCKS = {
    "x": (
        "the plant state $x$ of (4), rotations row-major (`r_ij` is row $i$, column $j$), "
        "angular velocities in body frames",
        "m, -, m, -, m/s, rad/s, m/s, rad/s",
    ),
    "u": ("the plant input $u$ applied, (5) or its problem-2 form", "N, N m"),
    "y": (
        "the transformed state $y = f([x])$ as the controller computes it (controller constants)",
        "m, m/s, -, rad/s",
    ),
    "y_star": (
        "the stable equilibrium $y^\\star_{+,+}(t)$ (flatness maps, controller constants)",
        "as `y`",
    ),
    "error": ("$y - y^\\star_{+,+}(t)$, controller constants", "as `y`"),
    "lyapunov": (
        "$V$, $W = \\dot V$ along $Y(y, v^{cl})$ (exact), and the backstepping certificate "
        "$W_\\text{stated}$ (NaN when a PD law is used)",
        "-",
    ),
    "tension": ("the internal force $T$ of (6a), inertial frame", "N"),
    "position_error": (
        "the tracked point's error (problem 1: centre of mass minus $p^\\star_{cm}$; "
        "problem 2: $p - \\frac{j_{xy}}{lm} r e_3 - p^\\star$), plant constants",
        "m",
    ),
    "position_error_norm": ("its Euclidean norm", "m"),
    "rod_attitude_error_deg": (
        "$\\arccos((r e_3)^T r^\\star)$ (problem 2: $r^\\star = a/\\lVert a\\rVert$)",
        "deg",
    ),
    "uav_attitude_error_deg": ("$\\arccos((R e_3)^T n^\\star)$", "deg"),
    "distance_x": ("$d_{\\mathbb X\\setminus\\sim}([x], [x]^\\star_{+,+})$ of (14)", "-"),
    "distance_y": ("$d_{\\mathbb Y}(y, y^\\star_{+,+}) = \\lVert y - y^\\star_{+,+}\\rVert$", "-"),
    "alignment": ("$r^T n = (r e_3)^T (R e_3)$; the controller needs it $> 0$ (56)", "-"),
    "xi": (
        "with robust parts on: the controller's state (the observers `z_p`, problem 1's "
        "`z_r`; the mass estimates `mu_m`, `mu_M` as ratios to their "
        "priors and their filter states `zeta_p`, `zeta_P`, `zeta_F`, problem 1's `zeta`, "
        "`zeta_w`, `zeta_tau`; problem 2's offset estimate `kappa` = k_hat / k_c and its "
        "filter states `zeta`, `zeta_w`)",
        "m/s, rad/s, -, m/s2, N, N m",
    ),
    "estimated_m": ("with robust.estimation: the rod mass the controller uses", "kg"),
    "estimated_M": ("with robust.estimation: the UAV mass the controller uses", "kg"),
    "estimated_k": (
        "problem 2 with robust.estimation: the offset jxy/(l m) the controller uses",
        "m",
    ),
}


def log_columns() -> str:
    from rodlift_drake.model.robust import RobustSpec
    from rodlift_drake.simulation import log_labels

    parts = []
    for problem in PROBLEMS:
        labels = log_labels(problem, RobustSpec(integral=True, estimation=True))
        rows = [["`t`", "1", "time", "s"]]
        col = 1
        for key, names in labels.items():
            desc, unit = _describe(LOG_BLOCKS, key, f"log_labels({problem!r})")
            first, last = names[0], names[-1]
            span = f"`{first}`" if len(names) == 1 else f"`{first}` ... `{last}`"
            cols = f"{col + 1}" if len(names) == 1 else f"{col + 1}-{col + len(names)}"
            rows.append([span, cols, desc, unit])
            col += len(names)
        parts.append(
            f"### {TITLE[problem]}: up to {col} columns\n\n(`xi.*` and the estimates only "
            "with robust parts on.)\n\n"
        )
        parts.append(_md_table(["columns", "position", "content", "unit"], rows))
        every = ", ".join(f"`{n}`" for n in ["t"] + [n for v in labels.values() for n in v])
        parts.append(
            f"\n<details><summary>All {col} column names ({problem})</summary>\n\n"
            f"{every}\n\n</details>\n\n"
        )
    return "".join(parts)


# --- summary.json -----------------------------------------------------------------

SUMMARY_KEYS = {
    "problem": "`manipulator` or `slung`",
    "scenario": "the scenario's name (its file name without `.yaml`, or `name`)",
    "duration_s": "the simulated time reached, s (less than requested if a guard stopped the run)",
    "requested_duration_s": "the scenario's `duration`, s",
    "position_error_final_m": "tracked point's error at the last sample, m",
    "position_error_tail_max_m": "its maximum over the last 2 s, m",
    "position_error_tail_mean_m": "its mean over the last 2 s, m",
    "rod_attitude_error_tail_max_deg": "maximum rod attitude error over the last 2 s, deg",
    "uav_attitude_error_tail_max_deg": "maximum UAV attitude error over the last 2 s, deg",
    "distance_x_final": (
        "$d_{\\mathbb X\\setminus\\sim}$ (14) to $[x]^\\star_{+,+}$ at the last sample"
    ),
    "distance_y_final": "$d_{\\mathbb Y}$ to $y^\\star_{+,+}$ at the last sample",
    "min_rTn": "problem 2 only: the smallest $r^T n$ of the run",
    "rod_spin_max": "problem 2 only: the largest $\\lvert e_3^T\\omega\\rvert$ of the run, rad/s",
    "lyapunov_final": "$V$ at the last sample",
    "estimated_m": "with robust.estimation: the rod mass the controller uses at the end, kg",
    "estimated_M": "with robust.estimation: the UAV mass the controller uses at the end, kg",
    "estimated_k": (
        "problem 2 with robust.estimation: the offset jxy/(l m) the controller uses at the end, m"
    ),
    "robust": "which robust parts were on (`integral`, `estimation`)",
    "wall_time_s": "wall-clock time of the simulation proper, s",
    "tracked_point": "which point the position errors refer to (text)",
    "metrics_constants": "which constants the error measures use: always the plant's (text)",
    "engine": "`diagram` (the modular Drake Diagram) or `fused` (one compiled closed loop)",
    "integrator": "the integration scheme",
    "integrator_accuracy": "the scenario's `integrator.accuracy`",
    "cvodes_tolerance": "fused engine: the relative and absolute tolerance given to CVODES",
    "cvodes_calls": "fused engine: CVODES calls (the run goes in chunks, guards between)",
    "steps": "integration steps taken",
    "derivative_evaluations": "evaluations of the closed-loop derivatives",
    "aborted": "`null`, or the reason a guard stopped the run",
    "min_clearance_m": "with `obstacles`: the least signed clearance of the rod and the UAV "
    "to the boxes along the logged true state (m; negative: they overlap)",
    "min_clearance_t_s": "with `obstacles`: when (the log sample)",
    "min_clearance_body": "with `obstacles`: which body (`rod` or `uav`)",
    "min_clearance_obstacle": "with `obstacles`: which box (its index in `obstacles`)",
    "min_clearance_point_m": "with `obstacles`: the body's point nearest the box then",
    "min_clearance_rod_m": "with `obstacles`: the rod's least clearance",
    "min_clearance_uav_m": "with `obstacles`: the UAV's least clearance",
}


def summary_keys() -> str:
    import rodlift_drake

    keys: dict[str, set[str]] = {}
    for problem in PROBLEMS:
        for engine, robust in (("diagram", {}), ("fused", {"integral": True, "estimation": True})):
            short = {"problem": problem, "duration": 0.02, "robust": robust}
            if engine == "diagram":  # the clearance keys: a box far from the bodies
                short["obstacles"] = [{"min": [5.0, 5.0, 0.0], "max": [6.0, 6.0, 1.0]}]
            result = rodlift_drake.simulate(short, engine=engine)
            for k in result.summary:
                keys.setdefault(k, set()).add(problem)
    rows = []
    for k, problems in keys.items():
        both = len(problems) == len(PROBLEMS)
        rows.append(
            [
                f"`{k}`",
                "both" if both else ", ".join(sorted(problems)),
                _describe(SUMMARY_KEYS, k, "summary.json"),
            ]
        )
    return _md_table(["key", "problems", "meaning"], rows)


# --- FMU variables ----------------------------------------------------------------


def _clean(text: str) -> str:
    return text


def _fmu_table(layout, show_start: set[str], only: set[str] | None = None) -> str:
    rows = []
    for v in layout.variables:
        if only is not None and v.name not in only:
            continue
        start = _fmt(v.start) if v.role in show_start and v.start is not None else ""
        rows.append(
            [
                str(v.index),
                f"{v.type} {v.vr}",
                f"`{v.name}`",
                v.causality,
                v.variability,
                v.unit or "",
                start,
                _clean(v.description),
            ]
        )
    return _md_table(
        ["#", "value ref.", "name", "causality", "variability", "unit", "start", "description"],
        rows,
    )


def fmu_variables() -> dict[str, str]:
    import numpy as np

    from rodlift_drake.scenario import load_scenario
    from rodlift_fmu.build import controller_layout_for
    from rodlift_fmu.variables import plant_layout

    out = {}
    for problem in PROBLEMS:
        sc = load_scenario({"problem": problem, "duration": 20.0})
        lay = controller_layout_for(sc)
        out[f"fmu_controller_{problem}.md"] = _fmu_table(lay, {"parameter"})
        both = {"integral": True, "estimation": True}
        lay_r = controller_layout_for(
            load_scenario({"problem": problem, "duration": 20.0, "robust": both})
        )
        added = {v.name for v in lay_r.variables} - {v.name for v in lay.variables}
        out[f"fmu_controller_robust_{problem}.md"] = _fmu_table(
            lay_r, {"parameter", "state"}, added
        )
        nu = 7 if problem == "manipulator" else 4
        lay = plant_layout(problem, np.zeros(20), np.zeros(nu), sc.plant_params.vector(), 1e-3)
        out[f"fmu_plant_{problem}.md"] = _fmu_table(lay, {"parameter"})
        out.update(_fmu_vehicle_variables(problem, controller_layout_for, lay))
    return out


def _fmu_vehicle_variables(problem: str, controller_layout_for, plant_ideal) -> dict[str, str]:
    """The variables a vehicle section (the carrier_1_7kg preset, with its lag
    compensation) adds to the two FMUs of ``problem``."""
    import numpy as np

    from rodlift_drake.scenario import load_scenario
    from rodlift_fmu.variables import plant_layout
    from rodlift_fmu.vehicle import vehicle_layout

    base = {"problem": problem, "duration": 20.0}
    sc = load_scenario({**base, "vehicle": {"preset": "carrier_1_7kg"}})
    ideal = {v.name for v in controller_layout_for(load_scenario(base)).variables}
    lay = controller_layout_for(sc)
    added = {v.name for v in lay.variables} - ideal
    vehicle = vehicle_layout(sc)
    plant = plant_layout(
        problem, np.zeros(20), np.zeros(7), sc.plant_params.vector(), 1e-3, vehicle
    )
    plant_added = {v.name for v in plant.variables} - {v.name for v in plant_ideal.variables}
    return {
        f"fmu_controller_vehicle_{problem}.md": _fmu_table(lay, {"parameter", "input"}, added),
        f"fmu_plant_vehicle_{problem}.md": _fmu_table(plant, {"parameter", "state"}, plant_added),
    }


# --- gains ------------------------------------------------------------------------


def gains() -> str:
    from rodlift_drake.model.gains import LOOP_FIELDS, paper_gains, paper_laws

    parts = []
    for problem in PROBLEMS:
        laws = paper_laws(problem)
        variants = [("authors' choice", laws)]
        other = {k: ("pd" if v == "backstepping" else "backstepping") for k, v in laws.items()}
        variants.append(("alternative laws", other))
        rows = []
        for loop, fields in LOOP_FIELDS.items():
            for name in fields:
                cells = []
                for _, chosen in variants:
                    value = paper_gains(problem, chosen)[loop][name]
                    cells.append(_fmt(float(value)))
                rows.append([f"`{loop}.{name}`", *cells])
        head = ["gain"] + [
            f"{label} ({', '.join(f'{k} {v}' for k, v in sorted(ch.items()))})"
            for label, ch in variants
        ]
        parts.append(f"**{TITLE[problem]}**\n\n" + _md_table(head, rows) + "\n")
    return "".join(parts)


# --- scenario schema --------------------------------------------------------------


def scenario_schema() -> str:
    """One table per top-level section of ``rodlift_drake.scenario_schema.SCHEMA``, the
    table the loader validates against; a key without a meaning stops the build."""
    from rodlift_drake.scenario_schema import SCHEMA
    from rodlift_drake.schema import reference_rows

    sections: dict[str, list[dict[str, str]]] = {}
    for row in reference_rows(SCHEMA):
        top = row["key"].split(".")[0]
        if "." not in row["key"]:
            top = "top level"  # the scalar keys of the file itself
        sections.setdefault(top, []).append(row)
        if not row["meaning"]:
            raise UndocumentedName(f"scenario key {row['key']!r} has no meaning in SCHEMA")
    parts = []
    for top, rows in sections.items():
        doc = SCHEMA.keys[top].doc if top in SCHEMA.keys else ""
        title = top if top == "top level" else f"`{top}`"
        parts.append(f"### {title}\n\n" + (f"{doc[0].upper()}{doc[1:]}.\n\n" if doc else ""))
        table = [
            [f"`{r['key']}`", r["variant"], r["type"], r["default"], r["range"], r["unit"],
             r["meaning"]]
            for r in rows
        ]  # fmt: skip
        parts.append(
            _md_table(["key", "when", "type", "default", "range", "unit", "meaning"], table) + "\n"
        )
    return "".join(parts)


# --- campaign schema --------------------------------------------------------------


def campaign_schema() -> str:
    """The campaign file's keys (``rodlift_drake.campaign.spec.CAMPAIGN_SCHEMA`` and
    ``FREE_KEYS``, which together are every key the loader accepts) and the
    distributions of ``vary`` (``DISTRIBUTIONS``, described by ``DISTRIBUTION_DOCS``)."""
    from rodlift_drake.campaign.spec import (
        CAMPAIGN_SCHEMA,
        DISTRIBUTION_DOCS,
        DISTRIBUTIONS,
        FREE_KEYS,
        RANDOM,
    )
    from rodlift_drake.schema import reference_rows

    order = ("name", "description", "base", "set", "cases", "seed", "engine", "vary", "success")
    rows: dict[str, list[str]] = {}
    for r in reference_rows(CAMPAIGN_SCHEMA):
        if not r["meaning"]:
            raise UndocumentedName(f"campaign key {r['key']!r} has no meaning in CAMPAIGN_SCHEMA")
        rng = f" ({r['range']})" if r["range"] else ""
        rows[r["key"]] = [f"`{r['key']}`", r["type"] + rng, r["default"], r["meaning"]]
    for key, (kind, meaning) in FREE_KEYS.items():
        rows[key] = [f"`{key}`", kind, "required" if key == "base" else "`{}`", meaning]
    missing = set(rows) - set(order)
    if missing:
        raise UndocumentedName(f"campaign key(s) {sorted(missing)} missing from the page's order")
    keys = _md_table(["key", "type", "default", "meaning"], [rows[k] for k in order if k in rows])
    dists = _md_table(
        ["distribution", "drawn", "arguments and meaning"],
        [
            [
                f"`{kind}`",
                "per random sample" if kind in RANDOM else "grid" if kind == "grid" else
                "as its distribution",
                _describe(DISTRIBUTION_DOCS, kind, "campaign distributions"),
            ]
            for kind in DISTRIBUTIONS
        ],
    )  # fmt: skip
    return f"### Keys\n\n{keys}\n### Distributions of `vary`\n\n{dists}"


# --- the paper's runs (shipped results) -------------------------------------------

ROOT = Path(__file__).resolve().parents[2]
#: The shipped runs the guide "Reproduce the paper" shows, and what each is.
PAPER_RUNS = {
    "paper_manipulator": "problem 1, the figures' mismatch (Fig. 8)",
    "paper_manipulator_nominal": "problem 1, no mismatch",
    "paper_slung": "problem 2, the figures' mismatch (Fig. 9)",
    "paper_slung_nominal": "problem 2, no mismatch",
}
#: The summary keys the table shows, with their column headings.
PAPER_COLUMNS = {
    "duration_s": "duration [s]",
    "position_error_tail_max_m": "tracked point, last 2 s [m]",
    "rod_attitude_error_tail_max_deg": "rod axis, last 2 s [deg]",
    "uav_attitude_error_tail_max_deg": "UAV axis, last 2 s [deg]",
    "distance_x_final": "$d_{\\mathbb X\\setminus\\sim}$ at the end",
    "distance_y_final": "$d_{\\mathbb Y}$ at the end",
}


def _sig(value: float) -> str:
    return f"{value:.3g}"


def paper_results(out: Path) -> str:
    """The table of ``diagrams/results/<run>/summary.json`` for ``PAPER_RUNS``, and each
    run's ``figure.png`` copied to ``out/figures/<run>.png`` (the page embeds them):
    the numbers shown are the shipped files', so they cannot go stale."""
    figures = out / "figures"
    figures.mkdir(parents=True, exist_ok=True)
    rows = []
    for name, what in PAPER_RUNS.items():
        folder = ROOT / "diagrams" / "results" / name
        summary = json.loads((folder / "summary.json").read_text())
        if summary["scenario"] != name or summary.get("aborted"):
            raise RuntimeError(f"{folder}/summary.json is not a finished run of {name}")
        rows.append([f"`{name}`", what, *(_sig(summary[k]) for k in PAPER_COLUMNS)])
        figure = (folder / "figure.png").read_bytes()
        target = figures / f"{name}.png"
        if not target.exists() or target.read_bytes() != figure:
            target.write_bytes(figure)
    return _md_table(["scenario", "what", *PAPER_COLUMNS.values()], rows)


def _dedent(text: str) -> str:
    import textwrap

    return textwrap.dedent(text)


# ----------------------------------------------------------------------------------


def generate_all(out: Path) -> list[Path]:
    out.mkdir(parents=True, exist_ok=True)
    pages = {
        "log_columns.md": log_columns(),
        "summary_keys.md": summary_keys(),
        "gains.md": gains(),
        "scenario_schema.md": scenario_schema(),
        "campaign_schema.md": campaign_schema(),
        "paper_results.md": paper_results(out),
        **fmu_variables(),
    }
    written = []
    for name, text in pages.items():
        path = out / name
        if not path.exists() or path.read_text() != text:  # keep mtimes: no needless rebuilds
            path.write_text(text)
        written.append(path)
    return written
