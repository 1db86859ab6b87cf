"""A campaign's results as a table, its numbers and its report.

- ``results_table``: one row per case (parameters, metrics, status) as Arrow;
- ``campaign_summary``: the success rate with its Wilson 95 % interval, the status
  counts, the worst cases with the command that re-runs each alone, the largest
  tolerated mismatch of ``factor`` parameters, and the success rate over the grids;
- ``figures`` and ``report_html``: the PNGs (metric distributions, each metric
  against each varied parameter, a region map coloured by success) and the page.
"""

from __future__ import annotations

import html
import io
import math
import shlex
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
import pyarrow as pa

from rodlift_drake.campaign.runner import STATUSES
from rodlift_drake.campaign.spec import Campaign, Case

#: Two-sided 95 % normal quantile of the Wilson interval.
Z95 = 1.959963984540054
STATUS_COLOURS = {"ok": "#2a9d4b", "failed": "#e09b1c", "aborted": "#d1392b", "error": "#6b4aa5"}
#: Columns of a row that are bookkeeping, not metrics.
BOOKKEEPING = ("key", "status", "message", "wall_s")
WORST_SHOWN = 10


def wilson_interval(successes: int, n: int, z: float = Z95) -> tuple[float, float]:
    """Wilson score interval of a binomial proportion (``z`` = 1.96: 95 %).

    Parameters
    ----------
    successes, n
        Successes among ``n`` trials.
    z
        Normal quantile of the two-sided level.

    Returns
    -------
    tuple of float
        (low, high); (0, 1) for n = 0.

    Examples
    --------
    >>> [round(v, 4) for v in wilson_interval(8, 10)]
    [0.4902, 0.9433]
    """
    if n == 0:
        return 0.0, 1.0
    p = successes / n
    centre = (p + z * z / (2 * n)) / (1 + z * z / n)
    half = z / (1 + z * z / n) * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n))
    return max(0.0, centre - half), min(1.0, centre + half)


def metric_names(rows: Sequence[dict[str, Any]]) -> list[str]:
    """The metric columns found in ``rows``, in first-seen order."""
    names: dict[str, None] = {}
    for row in rows:
        for k, v in row.items():
            if k not in BOOKKEEPING and (v is None or isinstance(v, (int, float))):
                names.setdefault(k, None)
    return list(names)


def metric_columns(rows: Sequence[dict[str, Any]], campaign: Campaign) -> list[str]:
    """The metric columns of joined rows (not the case number nor a parameter)."""
    return [
        m
        for m in metric_names(rows)
        if m != "case" and not m.endswith(":factor") and m not in campaign.vary
    ]


def joined_rows(cases: Sequence[Case], finished: dict[str, dict[str, Any]]) -> list[dict]:
    """The current campaign's rows (case order): its cases' columns joined with
    their finished rows."""
    metrics = metric_names([finished[c.key] for c in cases if c.key in finished])
    out = []
    for case in cases:
        row = finished.get(case.key)
        if row is None:
            continue
        out.append(
            {
                "case": case.index,
                "name": case.name,
                "key": case.key,
                **case.columns(),
                **{m: row.get(m) for m in metrics},
                "status": row["status"],
                "message": row.get("message") or "",
                "wall_s": row.get("wall_s"),
            }
        )
    return out


def results_table(rows: Sequence[dict[str, Any]]) -> pa.Table:
    """``rows`` as an Arrow table (metric columns float64)."""
    if not rows:
        return pa.table({"case": pa.array([], pa.int64())})
    columns = list(rows[0])
    data = {}
    for col in columns:
        values = [r.get(col) for r in rows]
        numeric = all(
            v is None or (isinstance(v, (int, float)) and not isinstance(v, bool)) for v in values
        )
        if numeric and col != "case" and any(isinstance(v, float) for v in values):
            data[col] = pa.array(
                [math.nan if v is None else float(v) for v in values], pa.float64()
            )
        else:
            data[col] = pa.array(values)
    return pa.table(data)


# --- numbers --------------------------------------------------------------------------


def _severity(row: dict[str, Any], success: dict[str, dict[str, float]]) -> float:
    """How far a case is from meeting the criteria: max of value/limit (max
    criteria) or limit/value (min criteria); inf when a value is missing."""
    worst = 0.0
    criteria = success or {"position_error_tail_max_m": {"max": 1.0}}
    for name, bounds in criteria.items():
        v = row.get(name)
        if v is None or (isinstance(v, float) and math.isnan(v)):
            return math.inf
        for kind, limit in bounds.items():
            if kind == "max":
                worst = max(worst, v / limit if limit > 0 else (math.inf if v > limit else 0.0))
            else:
                worst = max(worst, limit / v if v > 0 else math.inf)
    return worst


def worst_rows(rows: Sequence[dict], success: dict, count: int = WORST_SHOWN) -> list[dict]:
    """The ``count`` worst cases: errors, then aborted, failed and ok cases, each
    by decreasing severity."""
    rank = {s: i for i, s in enumerate(STATUSES)}
    return sorted(rows, key=lambda r: (-rank[r["status"]], -_severity(r, success)))[:count]


def criteria_text(metrics: dict[str, Any], success: dict[str, dict[str, float]]) -> str:
    """The values of the success metrics, e.g. ``position_error_tail_max_m = 0.031``."""
    return ", ".join(
        f"{m} = {metrics[m]:.4g}" if isinstance(metrics.get(m), float) else f"{m} missing"
        for m in success
    )


def rerun_command(out: Path, name: str) -> str:
    """The command that re-runs one case alone."""
    case = out / "cases" / f"{name}.yaml"
    return (
        f"rodlift simulate {shlex.quote(str(case))} --out {shlex.quote(str(out / 'rerun' / name))}"
    )


def tolerated_mismatch(rows: Sequence[dict], campaign: Campaign) -> dict[str, Any] | None:
    """For ``factor`` parameters: the largest deviation d = max_k |factor_k - 1| such
    that every case closer than the least-deviating unsuccessful case succeeded."""
    paths = [p for p, d in campaign.vary.items() if d.kind == "factor"]
    if not paths or not rows:
        return None

    def dev(r: dict) -> float:
        return max(abs(r[f"{p}:factor"] - 1.0) for p in paths)

    bad = [r for r in rows if r["status"] != "ok"]
    first_bad = min(bad, key=dev) if bad else None
    limit = dev(first_bad) if first_bad else math.inf
    good = [r for r in rows if r["status"] == "ok" and dev(r) < limit]
    best = max(good, key=dev) if good else None
    ok = [r for r in rows if r["status"] == "ok"]
    return {
        "parameters": paths,
        "ok_factor_range": {
            p: [min(r[f"{p}:factor"] for r in ok), max(r[f"{p}:factor"] for r in ok)] for p in paths
        }
        if ok
        else None,
        "tolerated_deviation": dev(best) if best else None,
        "tolerated_case": best["case"] if best else None,
        "tolerated_factors": {p: best[f"{p}:factor"] for p in paths} if best else None,
        "first_unsuccessful_deviation": None if first_bad is None else dev(first_bad),
        "first_unsuccessful_case": None if first_bad is None else first_bad["case"],
        "first_unsuccessful_factors": None
        if first_bad is None
        else {p: first_bad[f"{p}:factor"] for p in paths},
        "first_unsuccessful_status": None if first_bad is None else first_bad["status"],
        "first_unsuccessful_message": None if first_bad is None else first_bad["message"],
    }


def _grid_rates(rows: Sequence[dict], campaign: Campaign) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for path in campaign.grid_paths:
        col = f"{path}:factor" if campaign.vary[path].kind == "factor" else path
        rates = {}
        for value in campaign.vary[path].grid_values:
            sel = [r for r in rows if r[col] == value]
            if sel:
                rates[str(value)] = sum(r["status"] == "ok" for r in sel) / len(sel)
        out[path] = rates
    return out


def campaign_summary(rows: Sequence[dict], campaign: Campaign, out: Path) -> dict[str, Any]:
    """The campaign's numbers (``summary.json``)."""
    n = len(rows)
    counts = {s: sum(r["status"] == s for r in rows) for s in STATUSES}
    low, high = wilson_interval(counts["ok"], n)
    metrics = metric_columns(rows, campaign)
    worst = []
    for r in worst_rows(rows, campaign.success):
        worst.append(
            {
                "case": r["case"],
                "name": r["name"],
                "status": r["status"],
                "message": r["message"],
                "criteria": criteria_text(r, campaign.success),
                "parameters": {
                    c: r[c] for p in campaign.vary for c in (p, f"{p}:factor") if c in r
                },
                "metrics": {m: r.get(m) for m in metrics if m in r},
                "command": rerun_command(out, r["name"]),
            }
        )
    return {
        "campaign": campaign.name,
        "problem": campaign.problem,
        "engine": campaign.engine,
        "cases": n,
        "total_cases": campaign.total_cases,
        "counts": counts,
        "success_rate": counts["ok"] / n if n else None,
        "success_rate_ci95": [low, high],
        "ci_method": "Wilson score interval, 95 %",
        "success": campaign.success,
        "worst_cases": worst,
        "tolerated_mismatch": tolerated_mismatch(rows, campaign),
        "success_rate_by_grid_value": _grid_rates(rows, campaign),
        "wall_s_total": float(np.nansum([r["wall_s"] for r in rows])) if rows else 0.0,
    }


# --- figures --------------------------------------------------------------------------


def _png(fig) -> bytes:
    import matplotlib.pyplot as plt

    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=80)
    plt.close(fig)
    return buf.getvalue()


def _values(rows: Sequence[dict], col: str) -> np.ndarray:
    return np.array([np.nan if r.get(col) is None else float(r[col]) for r in rows])


def _logscale(v: np.ndarray) -> bool:
    v = v[np.isfinite(v)]
    return v.size > 1 and np.all(v > 0) and v.max() / v.min() > 100


def _param_column(campaign: Campaign, path: str) -> str:
    return f"{path}:factor" if campaign.vary[path].kind == "factor" else path


def _numeric_param(rows: Sequence[dict], col: str) -> bool:
    return all(isinstance(r[col], (int, float)) and not isinstance(r[col], bool) for r in rows)


def _grid_axes(n: int) -> tuple[int, int]:
    cols = min(4, n)
    return math.ceil(n / cols), cols


def _panels(plt, n: int):
    """A figure of n small panels (fixed margins: tight_layout costs seconds)."""
    nr, nc = _grid_axes(n)
    fig, axes = plt.subplots(nr, nc, figsize=(3.4 * nc, 2.5 * nr + 0.5), squeeze=False)
    fig.subplots_adjust(
        left=0.07, right=0.98, bottom=0.08, top=1 - 0.55 / (2.5 * nr + 0.5), wspace=0.32, hspace=0.5
    )
    for ax in list(axes.flat)[n:]:
        ax.axis("off")
    return fig, axes


def figures(rows: Sequence[dict], campaign: Campaign) -> dict[str, bytes]:
    """The report's PNGs by file name."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out: dict[str, bytes] = {}
    present = set(metric_columns(rows, campaign))
    metrics = [m for m in campaign.metrics if m in present]
    if any(r["status"] == "aborted" for r in rows) and "duration_s" in present:
        metrics.append("duration_s")  # when the guards stopped the aborted runs
    statuses = [r["status"] for r in rows]
    colours = [STATUS_COLOURS[s] for s in statuses]
    # status counts
    fig, ax = plt.subplots(figsize=(5, 3))
    counts = [statuses.count(s) for s in STATUSES]
    ax.bar(STATUSES, counts, color=[STATUS_COLOURS[s] for s in STATUSES])
    ax.set_ylabel("cases")
    ax.set_title(f"{campaign.name}: status of {len(rows)} cases")
    fig.tight_layout()
    out["status.png"] = _png(fig)
    # distributions
    if metrics:
        fig, axes = _panels(plt, len(metrics))
        for ax, m in zip(axes.flat, metrics, strict=False):
            v = _values(rows, m)
            v = v[np.isfinite(v)]
            if v.size:
                if _logscale(v):
                    ax.hist(v, bins=np.geomspace(v.min(), v.max(), 25), color="#4a78a8")
                    ax.set_xscale("log")
                else:
                    ax.hist(v, bins=25, color="#4a78a8")
                for bounds in campaign.success.get(m, {}).values():
                    ax.axvline(bounds, color="k", ls="--", lw=1)
            ax.set_title(m, fontsize=8)
            ax.tick_params(labelsize=7)
        fig.suptitle("distribution of each metric (dashed: success limit)", fontsize=9)
        out["distributions.png"] = _png(fig)
    # each metric against each varied parameter
    for path in campaign.vary:
        col = _param_column(campaign, path)
        if not metrics:
            break
        numeric = _numeric_param(rows, col)
        labels = sorted({str(r[col]) for r in rows}) if not numeric else []
        x = _values(rows, col) if numeric else np.array([labels.index(str(r[col])) for r in rows])
        fig, axes = _panels(plt, len(metrics))
        for ax, m in zip(axes.flat, metrics, strict=False):
            y = _values(rows, m)
            ax.scatter(x, y, c=colours, s=12)
            if _logscale(y):
                ax.set_yscale("log")
            for bound in campaign.success.get(m, {}).values():
                ax.axhline(bound, color="k", ls="--", lw=1)
            if labels:
                ax.set_xticks(range(len(labels)), labels, fontsize=7)
            ax.set_title(m, fontsize=8)
            ax.tick_params(labelsize=7)
        fig.suptitle(f"metrics against {col} (colour: status; dashed: success limit)", fontsize=9)
        out[f"vs_{_safe(col)}.png"] = _png(fig)
    region = _region_map(rows, campaign, plt)
    if region is not None:
        out["region.png"] = region
    return out


def _safe(name: str) -> str:
    return "".join(ch if ch.isalnum() or ch in "._-" else "_" for ch in name)


def _region_map(rows: Sequence[dict], campaign: Campaign, plt) -> bytes | None:
    """Two grid parameters: each cell's success rate over the other parameters;
    else two numeric random parameters: a scatter coloured by status."""
    grids = [p for p in campaign.grid_paths if _numeric_param(rows, _param_column(campaign, p))]
    if len(grids) >= 2:
        px, py = grids[0], grids[1]
        cx, cy = _param_column(campaign, px), _param_column(campaign, py)
        xs, ys = campaign.vary[px].grid_values, campaign.vary[py].grid_values
        rate = np.full((len(ys), len(xs)), np.nan)
        count = np.zeros((len(ys), len(xs)), dtype=int)
        for i, yv in enumerate(ys):
            for j, xv in enumerate(xs):
                sel = [r for r in rows if r[cx] == xv and r[cy] == yv]
                count[i, j] = len(sel)
                if sel:
                    rate[i, j] = sum(r["status"] == "ok" for r in sel) / len(sel)
        fig, ax = plt.subplots(figsize=(1.0 + 0.55 * len(xs) + 1.5, 1.0 + 0.45 * len(ys) + 1.0))
        img = ax.imshow(rate, origin="lower", cmap="RdYlGn", vmin=0, vmax=1, aspect="auto")
        ax.set_xticks(range(len(xs)), [f"{v:g}" for v in xs], fontsize=7)
        ax.set_yticks(range(len(ys)), [f"{v:g}" for v in ys], fontsize=7)
        for i in range(len(ys)):
            for j in range(len(xs)):
                if count[i, j] and not np.isnan(rate[i, j]):
                    ax.text(
                        j,
                        i,
                        f"{rate[i, j]:.0%}" if count[i, j] > 1 else ("ok" if rate[i, j] else "x"),
                        ha="center",
                        va="center",
                        fontsize=6,
                    )
        ax.set_xlabel(cx)
        ax.set_ylabel(cy)
        fig.colorbar(img, ax=ax, label="success rate")
        ax.set_title(f"{campaign.name}: region map", fontsize=9)
        fig.tight_layout()
        return _png(fig)
    numeric = [p for p in campaign.vary if _numeric_param(rows, _param_column(campaign, p))]
    if len(numeric) >= 2:
        cx, cy = (_param_column(campaign, p) for p in numeric[:2])
        fig, ax = plt.subplots(figsize=(5.5, 4.5))
        for s in STATUSES:
            sel = [r for r in rows if r["status"] == s]
            if sel:
                ax.scatter(_values(sel, cx), _values(sel, cy), c=STATUS_COLOURS[s], s=14, label=s)
        ax.set_xlabel(cx)
        ax.set_ylabel(cy)
        ax.legend(fontsize=7)
        ax.set_title(f"{campaign.name}: cases by status", fontsize=9)
        fig.tight_layout()
        return _png(fig)
    return None


# --- the page -------------------------------------------------------------------------


def _fmt(v: Any) -> str:
    if isinstance(v, float):
        return f"{v:.4g}"
    return html.escape(str(v))


def report_html(
    summary: dict[str, Any], campaign: Campaign, pngs: Sequence[str], versions: dict[str, str]
) -> str:
    """The report page; figures are referenced as ``figures/NAME.png``."""
    e = html.escape
    s = summary
    rate = s["success_rate"]
    lo, hi = s["success_rate_ci95"]
    parts = [
        "<!doctype html><html><head><meta charset='utf-8'>",
        f"<title>{e(campaign.name)}: campaign report</title>",
        "<style>body{font-family:sans-serif;max-width:1100px;margin:1em auto;padding:0 1em}"
        "table{border-collapse:collapse;font-size:13px}td,th{border:1px solid #ccc;"
        "padding:2px 6px;text-align:left}code{font-size:12px}img{max-width:100%}</style>",
        "</head><body>",
        f"<h1>Campaign {e(campaign.name)}</h1>",
        f"<p>{e(campaign.description)}</p>" if campaign.description else "",
        f"<p>Problem <b>{e(campaign.problem)}</b>, engine <b>{e(campaign.engine)}</b>, "
        f"base {e(campaign.base_source)}, seed {campaign.seed}, {s['cases']} of "
        f"{s['total_cases']} cases.</p>",
        "<h2>Success rate</h2>",
        (
            f"<p><b>{s['counts']['ok']} / {s['cases']} = {rate:.1%}</b> succeeded "
            f"(95 % Wilson interval {lo:.1%} to {hi:.1%}).</p>"
            if rate is not None
            else "<p>No case finished.</p>"
        ),
        "<p>Success: "
        + (
            ", ".join(
                f"{e(m)} {'&le;' if k == 'max' else '&ge;'} {v:g}"
                for m, b in campaign.success.items()
                for k, v in b.items()
            )
            or "the run reached its end (no criteria)"
        )
        + "; a run stopped by a guard is <i>aborted</i>, one that raised is <i>error</i>.</p>",
        "<table><tr>"
        + "".join(f"<th>{st}</th>" for st in STATUSES)
        + "</tr><tr>"
        + "".join(f"<td>{s['counts'][st]}</td>" for st in STATUSES)
        + "</tr></table>",
    ]
    tol = s.get("tolerated_mismatch")
    if tol:
        parts.append("<h2>Tolerated mismatch</h2>")
        if tol["tolerated_deviation"] is None:
            parts.append("<p>No case closer than the first unsuccessful one succeeded.</p>")
        else:
            facs = ", ".join(f"{e(p)} &times; {v:.3f}" for p, v in tol["tolerated_factors"].items())
            parts.append(
                f"<p>Every case with all factors within &plusmn;{tol['tolerated_deviation']:.3f} "
                f"of 1 succeeded (the farthest: case {tol['tolerated_case']}, {facs}).</p>"
            )
        if tol["ok_factor_range"]:
            spans = ", ".join(
                f"{e(p)} &times; {lo:.3f} to {hi:.3f}"
                for p, (lo, hi) in tol["ok_factor_range"].items()
            )
            parts.append(f"<p>The successful cases span {spans}.</p>")
        if tol["first_unsuccessful_case"] is not None:
            facs = ", ".join(
                f"{e(p)} &times; {v:.3f}" for p, v in tol["first_unsuccessful_factors"].items()
            )
            parts.append(
                f"<p>The least mismatched unsuccessful case: case "
                f"{tol['first_unsuccessful_case']} ({facs}; deviation "
                f"{tol['first_unsuccessful_deviation']:.3f}), "
                f"{e(tol['first_unsuccessful_status'])}: "
                f"{e(tol['first_unsuccessful_message'])}.</p>"
            )
    parts.append(
        "<h2>Worst cases</h2><table><tr><th>case</th><th>status</th>"
        "<th>parameters</th><th>why</th><th>re-run alone</th></tr>"
    )
    for w in s["worst_cases"]:
        params = "<br>".join(f"{e(p)} = {_fmt(v)}" for p, v in w["parameters"].items())
        parts.append(
            f"<tr><td>{w['case']}</td><td>{e(w['status'])}</td><td>{params}</td>"
            f"<td>{e(w['message']) or 'met the criteria: ' + e(w['criteria'])}</td>"
            f"<td><code>{e(w['command'])}</code></td></tr>"
        )
    parts.append("</table>")
    titles = {
        "region.png": "Region map",
        "status.png": "Status of the cases",
        "distributions.png": "Distribution of each metric",
    }
    for name in ("region.png", "status.png", "distributions.png"):
        if name in pngs:
            parts.append(f"<h2>{titles[name]}</h2><img src='figures/{name}' alt='{name}'>")
    if not pngs:
        parts.append("<p>(Figures not drawn.)</p>")
    others = [p for p in pngs if p.startswith("vs_")]
    if others:
        parts.append("<h2>Each metric against each varied parameter</h2>")
        parts += [f"<img src='figures/{p}' alt='{p}'>" for p in others]
    parts.append(
        "<h2>Versions</h2><p>"
        + ", ".join(f"{e(k)} {e(v)}" for k, v in versions.items())
        + "</p></body></html>"
    )
    return "\n".join(p for p in parts if p)
