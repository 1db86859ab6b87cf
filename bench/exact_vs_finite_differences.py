"""Problem 2: exact derivatives of U_3d^cl (53) against the authors' 1 ms finite
differences, on the same closed-loop run.

The UAV attitude loop tracks U_3d^cl / |U_3d^cl| and needs its first and second
time derivatives along the closed loop. rodlift computes them exactly (Lie
derivatives, reference jet to p*^(6)); the authors used 1 ms finite differences.
On the logged nominal paper run (1 ms samples) this compares, at every sample,
the exact U3d', U3d'' with
  forward differences of the exact U3d along the run (the ideal 1 ms scheme), and
  forward differences of the exact U3d' (the authors' second-derivative scheme).
Writes bench/results/exact_vs_finite_differences.txt.

    python bench/exact_vs_finite_differences.py [--duration 30]
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from rodlift_drake.model.functions import check_laws, controller_function
from rodlift_drake.simulation import simulate

DIAGRAMS = Path(__file__).resolve().parents[1] / "diagrams"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--duration", type=float, default=30.0)
    args = parser.parse_args()
    h = 1e-3
    res = simulate(
        {
            "problem": "slung",
            "duration": args.duration,
            "name": "paper_slung_nominal",
            "output": {"log_period": h},
        }
    )
    sc = res.scenario
    fn = controller_function(
        "slung", check_laws("slung", sc.laws), sc.cascade, outputs=("U3d", "U3d_dot", "U3d_ddot")
    )
    n = len(res.times)
    jets = np.array([sc.reference.jet_vector("slung", t) for t in res.times]).T
    pv = np.tile(sc.controller_params.vector(), (n, 1)).T
    gv = np.tile(sc.gains, (n, 1)).T
    U3d, d1, d2 = (np.asarray(a) for a in fn.map(n)(res.logs["y"], jets, gv, pv))
    fd1 = (U3d[:, 1:] - U3d[:, :-1]) / h
    fd2 = (d1[:, 1:] - d1[:, :-1]) / h
    lines = [
        __doc__.split("\n\n")[0].replace("\n", " "),
        f"run: {n} samples of {h * 1e3:g} ms, {args.duration:g} s, nominal paper scenario",
    ]
    for label, window in (
        ("whole run", slice(None)),
        ("last 10 s", res.times[:-1] >= res.times[-1] - 10),
    ):
        e1 = np.linalg.norm(fd1 - d1[:, :-1], axis=0)[window]
        e2 = np.linalg.norm(fd2 - d2[:, :-1], axis=0)[window]
        s1 = np.linalg.norm(d1[:, :-1], axis=0)[window]
        s2 = np.linalg.norm(d2[:, :-1], axis=0)[window]
        lines += [
            f"{label}: |U3d'| max {s1.max():.4g} N/s; 1 ms FD error max {e1.max():.4g} "
            f"(relative {np.max(e1 / s1):.3g}), rms {np.sqrt(np.mean(e1**2)):.4g}",
            f"{label}: |U3d''| max {s2.max():.4g} N/s^2; 1 ms FD error max {e2.max():.4g} "
            f"(relative {np.max(e2 / s2):.3g}), rms {np.sqrt(np.mean(e2**2)):.4g}",
        ]
    text = "\n".join(lines) + "\n"
    out = Path(__file__).resolve().parent / "results" / "exact_vs_finite_differences.txt"
    out.parent.mkdir(exist_ok=True)
    out.write_text(text)
    print(text)


if __name__ == "__main__":
    main()
