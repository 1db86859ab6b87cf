"""Verdicts (python-control) and the files of ``rodlift stability``.

- ``verdict``: ``control.ss`` of a reduced linear model, its poles, damping
  ratios and natural frequencies, the largest real part, stable or not;
- ``match``: largest distance between two eigenvalue sets, optimally paired;
- ``table``: the printed summary; ``plot_poles``: ``poles.png`` (left: the
  quotient poles of the four hover equilibria; right, periodic references:
  the Floquet multipliers as log10|mu| against arg(mu), the unit circle at 0);
- ``write_outputs``: ``stability.json``, ``poles.png``, and the linear models
  (``models/equilibrium_<branch>.npz``: reduced A, B, C, D and the basis, plus
  the full Drake matrices; ``models/floquet_<branch>.npz``: the reduced
  monodromy, its segment maps and the orbit's nodes).

Complex numbers are written to JSON as [re, im] pairs.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import control
import numpy as np
from scipy.optimize import linear_sum_assignment

from rodlift_drake.model.problems import problem_of
from rodlift_drake.outputs import output_directory

#: A pole counts as stable when its real part is below -STABILITY_MARGIN, a
#: multiplier when |mu| < 1 - STABILITY_MARGIN (round-off of exact zeros / ones).
STABILITY_MARGIN = 1e-9
BRANCH_FILE = {"++": "pp", "-+": "mp", "+-": "pm", "--": "mm"}


def complex_pairs(values: np.ndarray) -> list[list[float]]:
    vals = np.asarray(values, dtype=complex)
    order = np.lexsort((vals.imag, -vals.real))
    return [[float(v.real), float(v.imag)] for v in vals[order]]


def verdict(A: np.ndarray, B: np.ndarray, C: np.ndarray, D: np.ndarray) -> dict[str, Any]:
    """python-control's view of the reduced model: poles (sorted by decreasing
    real part), their damping ratios and natural frequencies, stability."""
    sys = control.ss(A, B, C, D)
    poles = np.asarray(sys.poles(), dtype=complex)
    wn, zeta, damp_poles = control.damp(sys, doprint=False)
    order = np.lexsort((damp_poles.imag, -damp_poles.real))
    max_re = float(poles.real.max())
    return {
        "max_real_part": max_re,
        "stable": bool(max_re < -STABILITY_MARGIN),
        "poles": complex_pairs(poles),
        "damping": [float(zeta[i]) for i in order],
        "natural_frequency": [float(wn[i]) for i in order],
        "unstable_poles": int(np.sum(poles.real > STABILITY_MARGIN)),
        "system": sys,
    }


def match(a: np.ndarray, b: np.ndarray, relative: bool = False) -> float:
    """max |a_i - b_pi(i)| over the optimal pairing (relative to max(1e-300, |a_i|))."""
    a, b = np.asarray(a, complex), np.asarray(b, complex)
    if a.size != b.size:
        return float("inf")
    cost = np.abs(a[:, None] - b[None, :])
    if relative:
        cost = cost / np.maximum(np.abs(a)[:, None], 1e-300)
    rows, cols = linear_sum_assignment(cost)
    return float(cost[rows, cols].max()) if a.size else 0.0


def _clean(value: float) -> float:
    return 0.0 if abs(value) < 1e-12 else value


def json_safe(value: Any) -> Any:
    """Non-finite floats become None (strict JSON)."""
    if isinstance(value, float):
        return value if np.isfinite(value) else None
    if isinstance(value, dict):
        return {k: json_safe(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [json_safe(v) for v in value]
    return value


def table(summary: dict[str, Any]) -> str:
    """The printed table: one row per branch."""
    periodic = summary.get("periodic") is not None
    hover = summary["hover"]
    lines = [
        f"rodlift stability: {summary['scenario']} (problem {summary['problem']}, "
        f"{'parameter mismatch' if summary['mismatch'] else 'nominal constants'})",
        f"  hover equilibria for the constant reference p* = {np.round(hover['position'], 4)}"
        + (
            f", r* = {np.round(hover['axis'], 4)}"
            if problem_of(summary["problem"]).has_axis_reference
            else ""
        )
        + f" ({hover['source']})",
    ]
    if periodic:
        lines.append(
            f"  periodic orbits of the reference, period T = {summary['periodic']['period']:g} s"
        )
    head = f"  {'branch':6} {'residual':>9} {'max Re(pole)':>13} {'stable':>7}"
    if periodic:
        head += f" {'max|mu|':>11} {'orbit stable':>13}"
    vehicle = summary.get("vehicle")
    check = "y_tangent_check" if vehicle is None else "vehicle_check"
    head += f" {'Y-tangent diff' if vehicle is None else 'CasADi diff':>15}"
    lines.append(head)
    for e in summary["equilibria"]:
        if not e.get("exists", True):
            lines.append(f"  {e['branch']:6} no equilibrium with the vehicle (see its reason)")
            continue
        row = (
            f"  {e['branch']:6} {e['residual']:9.1e} {e['max_real_part']:13.4f} "
            f"{'yes' if e['stable'] else 'NO':>7}"
        )
        if periodic:
            row += f" {e['max_abs_multiplier']:11.3e} {'yes' if e['orbit_stable'] else 'NO':>13}"
        row += f" {e[check]['eigenvalue_difference']:15.1e}"
        lines.append(row)
    claim = summary["paper_claim"]
    lines.append(
        f"  paper (Theorems 14/16/21): only (+,+) stable -> "
        f"{'confirmed' if claim['hover_confirmed'] else 'NOT confirmed'} at hover"
        + (
            f", {'confirmed' if claim['orbit_confirmed'] else 'NOT confirmed'} "
            "for the periodic orbits"
            if periodic
            else ""
        )
    )
    plus = summary["equilibria"][0]
    if plus.get("exists", True):
        lines.append(
            "  removed (neutral) eigenvalues at (+,+): "
            + ", ".join(f"{r['direction']} {_clean(r['eigenvalue']):.3g}" for r in plus["removed"])
        )
    if vehicle is not None:
        lines.append(
            f"  vehicle: {vehicle['kind']}, rotors [{vehicle['thrust_min_N']:g}, "
            f"{vehicle['thrust_max_N']:g}] N, motor time constant {vehicle['time_constant_s']:g} s"
        )
        info = plus.get("vehicle", {})
        if plus.get("exists", True):
            lines.append(
                f"  (+,+) rotor thrusts {np.round(info['rotor_thrusts_N'], 4).tolist()} N "
                f"({info['allocation']['piece']}); ideal max Re {info['ideal_max_real_part']:.4f}"
                f", prediction difference {info['prediction']['max_difference']:.2e}"
            )
        critical = info.get("critical", {})
        if critical.get("critical_time_constant_s") is not None:
            lines.append(
                "  (+,+) loses stability at a motor time constant of "
                f"{critical['critical_time_constant_s']:.6g} s"
            )
        elif critical:
            lines.append(f"  (+,+) critical time constant: {critical['note']}")
    if plus.get("controller_state"):
        values = ", ".join(f"{k} {_clean(v):.6g}" for k, v in plus["controller_state"].items())
        estimate = (
            f"; estimated m {plus['estimated_m']:.6g} kg, M {plus['estimated_M']:.6g} kg"
            if "estimated_m" in plus
            else ""
        )
        lines.append(f"  robust controller state at (+,+): {values}{estimate}")
    if summary.get("floquet_skipped"):
        lines.append(f"  Floquet skipped: {summary['floquet_skipped']}")
    for e in summary["equilibria"]:
        for warning in e.get("warnings", []):
            lines.append(f"  warning ({e['branch']}): {warning}")
        for note in e.get("notes", []):
            lines.append(f"  note ({e['branch']}): {note}")
    lines.append(f"  wall time {summary['wall_time_s']:.1f} s")
    return "\n".join(lines)


def _style(color: str, hollow: bool) -> dict[str, str]:
    return {"facecolors": "none", "edgecolors": color} if hollow else {"c": color}


def plot_poles(summary: dict[str, Any], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    periodic = summary.get("periodic") is not None
    fig, axes = plt.subplots(1, 2 if periodic else 1, figsize=(12 if periodic else 6.5, 5))
    axes = np.atleast_1d(axes)
    markers = {"++": "o", "-+": "s", "+-": "^", "--": "x"}
    colors = {"++": "tab:blue", "-+": "tab:orange", "+-": "tab:green", "--": "tab:red"}
    sizes = {"++": 70, "-+": 50, "+-": 35, "--": 25}
    ax = axes[0]
    for e in summary["equilibria"]:
        if not e.get("exists", True):
            continue
        p = np.array(e["poles"])
        b = e["branch"]
        hollow = markers[b] != "x"
        ax.scatter(
            p[:, 0],
            p[:, 1],
            marker=markers[b],
            s=sizes[b],
            **_style(colors[b], hollow),
            label=f"({b[0]},{b[1]}) max Re {e['max_real_part']:.3f}",
        )
    ax.axvline(0.0, color="k", lw=0.8)
    ax.set_xlabel("Re")
    ax.set_ylabel("Im")
    size = summary["reduction"]["quotient_dimension"]
    ax.set_title(f"{summary['problem']}: quotient poles at the hover equilibria ({size} each)")
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3)
    if periodic:
        ax = axes[1]
        for e in summary["equilibria"]:
            mu = np.array(e["floquet_multipliers"])
            mu = mu[:, 0] + 1j * mu[:, 1]
            b = e["branch"]
            hollow = markers[b] != "x"
            ax.scatter(
                np.degrees(np.angle(mu)),
                np.log10(np.abs(mu)),
                marker=markers[b],
                s=sizes[b],
                **_style(colors[b], hollow),
                label=f"({b[0]},{b[1]}) max|mu| {e['max_abs_multiplier']:.2e}",
            )
        ax.axhline(0.0, color="k", lw=0.8)
        ax.set_xlabel("arg(mu) [deg]")
        ax.set_ylabel("log10 |mu|  (0: unit circle)")
        ax.set_title(f"Floquet multipliers, T = {summary['periodic']['period']:g} s")
        ax.legend(fontsize=8)
        ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def write_outputs(
    summary: dict[str, Any],
    models: dict[str, dict[str, np.ndarray]],
    floquet: dict[str, dict[str, np.ndarray]],
    out_dir: Path,
) -> list[str]:
    """The files of ``rodlift stability`` in ``out_dir``, written as one set; returns
    their names relative to ``out_dir``."""
    written = []
    with output_directory(out_dir) as stage:
        (stage / "models").mkdir()
        for kind, arrays_of in (("equilibrium", models), ("floquet", floquet)):
            for branch, arrays in arrays_of.items():
                name = f"models/{kind}_{BRANCH_FILE[branch]}.npz"
                np.savez(stage / name, **arrays)
                written.append(name)
        text = json.dumps(json_safe(summary), indent=2, allow_nan=False)
        (stage / "stability.json").write_text(text + "\n")
        plot_poles(summary, stage / "poles.png")
        written += ["stability.json", "poles.png"]
    return written
