"""``rodlift export-ssp`` + ``rodlift cosim`` of a scenario whose reference is a curve
(``diagrams/waypoints_manipulator.yaml``, cut to 4 s: the hold before the first
point at 1 s, the break there, most of the piece [1, 4] s): the co-simulation reads
the curve's pieces from the controller FMU's start values (``reference.piece_<i>.*``,
``reference.end``) and evaluates the jet function the FMU compiled
(``rodlift_fmu.codegen.controller_reference``) for its metrics.

Independent routes:
- the reference ``rodlift cosim`` rebuilds from the FMU against the scenario's curve
  evaluated in Python (``TrajectoryReference.jet_matrix``: the waypoint curves
  themselves, not their pieces' Taylor coefficients);
- the run against ``rodlift simulate`` of the same scenario (the Drake Diagram):
  summary.json's error measures and log.csv's error series. A co-simulation is a
  sampled-data loop, |e_h - e_Drake| = C h + O(h^2) (tests/test_fmu_cosim.py); on this
  curve, at h = 1 ms, measured C = 0.125 m/s for the Gauss-Seidel loop of the fmpy
  master and 1.52 m/s for the Jacobi loops of ecos and libcosim (one more step of
  delay), and halving h halves it (ratio 2.00 both); the Model Exchange loop (no
  sampling) agrees to 8.0e-9 m. The rod's attitude error, 0 in Drake up to the
  integrator, is O(h) too: 0.062 deg (Gauss-Seidel), 0.17 deg (Jacobi) at 1 ms.

The SSP (both FMUs at -O0: the optimisation level does not change what the code
computes) and the Drake run are made once for the module; fmpy and fmpy-me are in the
fast suite, the Jacobi masters and the halving in the slow one.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
import yaml

from fmu_helpers import built_fmu, scenario
from helpers import require_tool
from rodlift_drake.cli import main
from rodlift_drake.errors import InvalidInput
from rodlift_drake.scenario import load_scenario
from rodlift_fmu import cosim
from rodlift_fmu.build import controller_layout_for, curve_reference
from rodlift_fmu.variables import CurveReference

slow = pytest.mark.slow

DURATION = 4.0
STEP = 1e-3
#: the first-order constants C of |e_h - e_Drake| <= C h (module docstring): measured
#: 0.125 m/s (Gauss-Seidel) and 1.52 m/s (Jacobi), about 3 times that
C_TOL = {"gauss-seidel": 0.4, "jacobi": 4.5}  # m/s
#: the same for the rod's and the UAV's attitude error (tail max): measured 62 deg/s
#: (Gauss-Seidel) and 173 deg/s (Jacobi) for the rod, 1.3 and 6.6 deg/s for the UAV
ANGLE_TOL = {"gauss-seidel": 200.0, "jacobi": 500.0}  # deg/s
#: the Model Exchange loop against Drake (both integrators at 1e-10): measured 8.0e-9 m
#: (series) and 2.0e-8 deg (rod attitude)
ME_TOL = 5e-8
#: the reference cosim rebuilds against the scenario's curve, relative to max(1, |jet|):
#: measured 2.5e-12 (the pieces' Taylor polynomials about their middles against the curves'
#: own evaluation: digits lost in the high derivatives at the pieces' ends)
JET_TOL = 1e-11
MASTER_KIND = {"fmpy": "gauss-seidel", "ecos": "jacobi", "libcosim": "jacobi"}
ERRORS = ("position_error_final_m", "position_error_tail_max_m", "position_error_tail_mean_m")
ANGLES = ("rod_attitude_error_tail_max_deg", "uav_attitude_error_tail_max_deg")


def _data() -> dict:
    return scenario("waypoints_manipulator", duration=DURATION)


def _column(path: Path, name: str) -> np.ndarray:
    header = path.read_text().splitlines()[0].split(",")
    return np.loadtxt(path, delimiter=",", skiprows=1)[:, header.index(name)]


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    """The scenario file, ``rodlift simulate`` of it and ``rodlift export-ssp`` of it."""
    root = tmp_path_factory.mktemp("cosim_curve")
    path = root / "waypoints.yaml"
    path.write_text(yaml.safe_dump(_data()))
    assert main(["simulate", str(path), "--out", str(root / "simulate"), "--quiet"]) == 0
    ssp = root / "loop.ssp"
    assert main(["export-ssp", str(path), "--out", str(ssp), "--opt-level", "0"]) == 0
    return {"root": root, "ssp": ssp, "simulate": root / "simulate", "cache": {}}


def _cosim(run, master: str, step: float = STEP) -> tuple[dict, np.ndarray]:
    """``rodlift cosim`` of the SSP; its summary.json and error series (every 10 ms)."""
    out = run["root"] / f"{master}_{step:g}"
    every = str(int(round(0.01 / step)))
    argv = ["cosim", str(run["ssp"]), "--master", master, "--out", str(out), "--quiet"]
    assert main([*argv, "--step", str(step), "--log-every", every]) == 0
    summary = json.loads((out / "summary.json").read_text())
    return summary, _column(out / "log.csv", "position_error_norm")


def _against_simulate(run, master: str, step: float = STEP) -> dict[str, float]:
    """Deviations of the cosim run from ``rodlift simulate``'s, each checked against the
    master's first-order bound; returns them (the series' max first). Each run once."""
    key = (master, step)
    if key not in run["cache"]:
        run["cache"][key] = _compare(run, master, step)
    return run["cache"][key]


def _compare(run, master: str, step: float) -> dict[str, float]:
    summary, e = _cosim(run, master, step)
    want = json.loads((run["simulate"] / "summary.json").read_text())
    e0 = _column(run["simulate"] / "log.csv", "position_error_norm")
    assert e.shape == e0.shape and summary["duration_s"] == want["duration_s"] == DURATION
    assert summary["reference"].endswith("a curve's pieces)")
    kind = MASTER_KIND.get(master)
    bound = ME_TOL if kind is None else C_TOL[kind] * step
    angle_bound = ME_TOL if kind is None else ANGLE_TOL[kind] * step
    dev = {"series": float(np.max(np.abs(e - e0)))}
    dev |= {k: abs(summary[k] - want[k]) for k in (*ERRORS, *ANGLES)}
    print(f"\n[{master}, h = {step:g}] |cosim - simulate|: "
          + ", ".join(f"{k} {v:.3g}" for k, v in dev.items()))  # fmt: skip
    for key, value in dev.items():
        assert value <= (angle_bound if key in ANGLES else bound), (master, key, value)
    return dev


def test_curve_parameters_read_back_from_their_names():
    """The names cosim reads a curve by (``CurveReference.names``, the shape from the
    names alone) are the controller FMU's reference.* parameters in the layout's order
    (the layout the FMU is built from), for problem 1's waypoints (p* and the axis) and
    problem 2's (p* only, degree 13); values read back by name give the same curve; a
    missing coefficient is refused, naming it."""
    for name in ("waypoints_manipulator", "waypoints_slung"):
        sc = load_scenario(scenario(name))
        curve = curve_reference(sc)
        layout = [v for v in controller_layout_for(sc).variables if v.name.startswith("ref")]
        assert [v.name for v in layout] == curve.names()
        values = {v.name: v.start for v in layout}
        assert CurveReference.from_values(values) == curve
        assert np.array_equal(CurveReference.from_values(values).vector(), curve.vector())
        del values["reference.piece_1.c_p_y_4"]
        with pytest.raises(InvalidInput, match=r"reference\.piece_1\.c_p_y_4"):
            CurveReference.from_values(values)
    assert CurveReference.from_values({"reference.omega": 1.0}) is None  # the family


def test_cosim_reads_the_curve_from_the_controller_fmu(run):
    """``cosim.loop_info`` of the SSP's FMUs finds the curve, and the reference jets it
    computes for the metrics (the FMU's compiled jet function on the FMU's start values)
    are the scenario's curve evaluated in Python, at times in the hold, at the breaks,
    inside every piece and in the hold after the last point."""
    import zipfile

    folder = run["root"] / "unzipped"
    with zipfile.ZipFile(run["ssp"]) as zf:
        zf.extractall(folder)
    loop = cosim.loop_info(folder / "resources/plant.fmu", folder / "resources/controller.fmu")
    sc = load_scenario(_data())
    assert loop.curve == curve_reference(sc) and not loop.vehicle
    times = np.array([0.0, 0.5, 1.0, 2.2, 3.999, 4.0, 5.1, 6.0, 8.7, 9.0, 12.0])
    got = cosim.reference_jets(loop, times)
    want = sc.reference.jet_matrix(sc.problem, times)
    gap = float(np.max(np.abs(got - want)) / max(1.0, np.abs(want).max()))
    print(f"\nreference jets: cosim (from the FMU) vs the scenario's curve {gap:.3g}")
    assert got.shape == want.shape and gap <= JET_TOL


@pytest.mark.parametrize("master", ["fmpy", "fmpy-me"])
def test_cosim_of_the_ssp_follows_rodlift_simulate(run, master):
    """``rodlift cosim`` of the exported SSP (fmpy's Gauss-Seidel co-simulation at 1 ms,
    and fmpy's Model Exchange loop) against ``rodlift simulate`` of the same scenario:
    the error series and the summary's error measures within the loop's first-order
    bound (Model Exchange: within the integrators' accuracy)."""
    _against_simulate(run, master)


@slow
@pytest.mark.parametrize("master", ["ecos", "libcosim"])
def test_cosim_of_the_ssp_in_the_jacobi_masters(run, master):
    """ecos and libcosim read the SSP themselves (their Jacobi exchange: one step of
    delay more): within their first-order bound of ``rodlift simulate``, and halving
    the step halves the deviation (ecos)."""
    module = "ecospy" if master == "ecos" else "libcosimpy"
    require_tool(module, f"the {master} master", module=True)
    dev = _against_simulate(run, master)
    if master == "ecos":
        half = _against_simulate(run, master, STEP / 2)
        ratio = dev["series"] / half["series"]
        print(f"ecos: deviation ratio h / (h/2) = {ratio:.3f}")
        assert 1.8 <= ratio <= 2.2


@slow
def test_gauss_seidel_deviation_is_first_order(run):
    """Halving fmpy's communication step halves its deviation from ``rodlift simulate``
    (measured ratio 2.00): what is left at 1 ms is the sampling."""
    devs = [_against_simulate(run, "fmpy", h)["series"] for h in (STEP, STEP / 2)]
    ratio = devs[0] / devs[1]
    print(f"fmpy: deviation ratio h / (h/2) = {ratio:.3f}")
    assert 1.8 <= ratio <= 2.2


@slow
def test_fmi3_curve_loop_runs_as_fmi2():
    """FMI 3.0 (arrays) plant and controller FMUs of the same curve scenario in fmpy's
    master give the FMI 2.0 pair's trajectory and metrics exactly (the other wrapper,
    the same generated model; the curve read from FMI 3.0 start values)."""
    data = {**_data(), "duration": 1.5}
    runs = {}
    for version in (2, 3):
        pair = [built_fmu(data, c, version, opt="-O0") for c in ("plant", "controller")]
        runs[version] = cosim.cosimulate(*pair, "fmpy")
        assert runs[version].loop.curve == curve_reference(load_scenario(data))
    assert np.array_equal(runs[2].x, runs[3].x)
    assert cosim.metrics(runs[2])[1] == cosim.metrics(runs[3])[1]
