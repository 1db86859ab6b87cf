"""Closed loop plant FMU + controller FMU at a 1 ms communication step in three
external masters (fmpy with our own loop, OSP libcosim, ecos) and the SSP file
(libcosim and ecos, and the ``rodlift cosim`` command), against the Drake closed
loop of the paper's nominal UAV-manipulator scenario over 10 s (the transient from
2 m of error down to the mm range).

Independent routes: the Drake closed loop (``rodlift_drake.simulate``), and a
Python model of the sampled-data loop (``discrete_loop``: CasADi model functions,
RK4, the same exchange order), which the engines must reproduce to 1e-9.

Tolerance. A co-simulation is a sampled-data loop: u is held over each 1 ms
step (zero-order hold, an average input delay of h/2), and libcosim and ecos
exchange values Jacobi-style, so the plant integrates [t_k, t_k+1] with the
controller's output computed from x_{k-1} (a further delay h). Both are
first-order effects, |e_h(t) - e_Drake(t)| = C h + O(h^2); this controller
(backstepping with UAV attitude gains kVp = 100, kVd = 200) is delay-sensitive:
measured C = 27 m/s for the Gauss-Seidel loop and 79 m/s for the Jacobi loop.
So we check, per master:
  1. exactness: the master's trajectory equals an independent Python loop
     (CasADi model functions, the same discretisation and exchange order) to
     1e-9: the engines run our FMUs exactly as intended;
  2. agreement with Drake within the first-order bound, with margin:
     max_t |e_h(t) - e_Drake(t)| <= C_tol h, C_tol = 40 m/s (Gauss-Seidel) and
     120 m/s (Jacobi), i.e. 2 % and 6 % of the initial 2.04 m error, and the
     summary metrics (tail max of the position and attitude errors, final error)
     within the same bound;
  3. convergence to Drake: halving h halves the deviation (ratio in [1.8, 2.2]
     over the transient), so the co-simulation reproduces the Drake loop in the
     limit, and the deviation at 1 ms is the sampling, not an error in the FMUs.
"""

from __future__ import annotations

import copy
import json
import shutil
from pathlib import Path

import casadi as ca
import numpy as np
import pytest
import yaml

from fmu_helpers import ecos_available, require_tool
from rodlift_drake.cli import main
from rodlift_drake.metrics import summary_metrics
from rodlift_drake.model.embedding import state_to_internal
from rodlift_drake.model.functions import check_laws, feedback_function, plant_functions
from rodlift_drake.scenario import load_scenario
from rodlift_drake.simulation import simulate
from rodlift_fmu import cosim
from rodlift_fmu.build import export_fmu
from rodlift_fmu.ssp import export_ssp
from rodlift_fmu.variables import state_names

#: slow tests (each master runs the FMUs for the full paper scenario), run by .ci/run
#: after the fast suite
pytestmark = pytest.mark.slow

ROOT = Path(__file__).resolve().parents[1]
SCENARIO = ROOT / "diagrams" / "paper_manipulator_nominal.yaml"
DURATION = 10.0
STEP = 1e-3
LOG_EVERY = 10  # samples every 10 ms, as Drake's log (log_period 0.01)
C_TOL = {"gauss-seidel": 40.0, "jacobi": 120.0}  # m/s, see the module docstring
EXACT = 1e-11  # measured 1e-15 (fmpy, libcosim) and 1.3e-12 (ecos)
TRANSIENT = 6.0  # s: where the deviation is a clean first-order effect


def _scenario_dict() -> dict:
    data = yaml.safe_load(SCENARIO.read_text())
    data = copy.deepcopy(data)
    data["duration"] = DURATION
    return data


@pytest.fixture(scope="module")
def env(tmp_path_factory):
    root = tmp_path_factory.mktemp("cosim")
    data = _scenario_dict()
    sc = load_scenario(data)
    fmus = {
        "controller": export_fmu(sc, root / "controller.fmu", "controller"),
        "plant": export_fmu(sc, root / "plant.fmu", "plant"),
        "ssp": export_ssp(sc, root / "loop.ssp"),
    }
    drake = simulate(sc)
    yield {"sc": sc, "fmus": fmus, "drake": drake, "results": {}}
    shutil.rmtree(root, ignore_errors=True)


def discrete_loop(sc, step: float, n: int, jacobi: bool) -> np.ndarray:
    """The sampled-data loop in Python (CasADi): RK4 over each step with u held,
    quaternions renormalised; u_k = u(t_k, x_k) (Gauss-Seidel) or u(t_k, x_{k-1})
    with x_{-1} = x_0 (Jacobi). Returns x at t_0 .. t_n (36 x (n+1))."""
    fb = feedback_function(sc.problem, check_laws(sc.problem, sc.laws), sc.cascade)
    pf = plant_functions(sc.problem)
    pp = ca.DM(sc.plant_params.vector())
    z = ca.SX.sym("z", 20)
    xprev = ca.SX.sym("xprev", 36)
    t = ca.SX.sym("t")
    x = pf["x_of_z"](z, pp)
    u = fb(
        t,
        xprev if jacobi else x,
        sc.reference.family_vector(),
        sc.gains,
        sc.controller_params.vector(),
    )[0]

    def f(zz):
        return pf["zdot"](zz, u, pp)

    k1 = f(z)
    k2 = f(z + 0.5 * step * k1)
    k3 = f(z + 0.5 * step * k2)
    k4 = f(z + step * k3)
    zn = z + step / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)
    zn = ca.vertcat(
        zn[0:3], zn[3:7] / ca.norm_2(zn[3:7]), zn[7:11] / ca.norm_2(zn[7:11]), zn[11:20]
    )
    carry = ca.vertcat(z, xprev)
    one = ca.Function("one", [carry, t], [ca.vertcat(zn, x), x])
    loop = one.mapaccum("loop", n)
    z0 = state_to_internal(sc.x0, sc.plant_params.l)
    carries, xs = loop(np.concatenate([z0, sc.x0]), np.arange(n) * step)
    x_end = pf["x_of_z"](carries[:20, -1], pp)
    return np.hstack([np.asarray(xs), np.asarray(x_end)])


@pytest.fixture(scope="module")
def references(env):
    n = int(round(DURATION / STEP))
    sc = env["sc"]
    return {
        kind: discrete_loop(sc, STEP, n, kind == "jacobi")[:, ::LOG_EVERY]
        for kind in ("gauss-seidel", "jacobi")
    }


def _exact(result: cosim.CosimResult, reference: np.ndarray) -> None:
    gap = float(np.max(np.abs(result.x - reference)))
    print(f"\n{result.master}: max |x - x_discrete_loop| = {gap:.3g}")
    assert gap <= EXACT


def _metrics(result: cosim.CosimResult) -> dict:
    series, scalars = cosim.metrics(result)
    return {**series, **scalars}


def _compare(env, result: cosim.CosimResult, kind: str, step: float = STEP) -> dict:
    drake = env["drake"]
    metrics = _metrics(result)
    assert result.times.shape == drake.times.shape
    assert np.allclose(result.times, drake.times, atol=1e-9)
    e, e0 = metrics["position_error_norm"], drake.logs["position_error_norm"]
    dev = float(np.max(np.abs(e - e0)))
    bound = C_TOL[kind] * step
    assert dev <= bound, (result.master, dev, bound)
    summary = {"max_position_error_deviation_m": dev}
    for key in ("position_error_tail_max_m", "position_error_final_m"):
        diff = abs(metrics[key] - drake.summary[key])
        assert diff <= bound, (result.master, key, metrics[key], drake.summary[key])
        summary[key] = (metrics[key], drake.summary[key])
    for key in ("rod_attitude_error_tail_max_deg", "uav_attitude_error_tail_max_deg"):
        summary[key] = (metrics[key], drake.summary[key])
        # an angle error from the same O(h) deviation: 1 degree per 2 cm of tracking error
        assert abs(metrics[key] - drake.summary[key]) <= 50.0 * bound, (result.master, key)
    print(
        f"{result.master}: wall {result.wall_time_s:.2f} s, max |e - e_Drake| = {dev:.4g} m "
        f"(bound {bound:.3g}); "
        + ", ".join(
            f"{k} {v[0]:.4g} (Drake {v[1]:.4g})" for k, v in summary.items() if isinstance(v, tuple)
        )
    )
    env["results"][result.master] = summary
    return metrics


def _transient_deviation(env, result) -> float:
    e = _metrics(result)["position_error_norm"]
    mask = result.times <= TRANSIENT
    return float(np.max(np.abs(e[mask] - env["drake"].logs["position_error_norm"][mask])))


def _ecos() -> None:
    ok, what = ecos_available()
    require_tool(ok, what)


def test_fmpy_master(env, references):
    f = env["fmus"]
    r = cosim.cosimulate(f["plant"], f["controller"], "fmpy", DURATION, STEP, LOG_EVERY)
    _exact(r, references["gauss-seidel"])
    _compare(env, r, "gauss-seidel")
    half = cosim.cosimulate(f["plant"], f["controller"], "fmpy", DURATION, STEP / 2, 2 * LOG_EVERY)
    ratio = _transient_deviation(env, r) / _transient_deviation(env, half)
    print(f"fmpy: deviation ratio h / (h/2) = {ratio:.3f}")
    assert 1.8 <= ratio <= 2.2


def test_libcosim_master(env, references):
    f = env["fmus"]
    r = cosim.cosimulate(f["plant"], f["controller"], "libcosim", DURATION, STEP, LOG_EVERY)
    _exact(r, references["jacobi"])
    _compare(env, r, "jacobi")
    env["libcosim"] = r


def test_ecos_master(env, references):
    _ecos()
    f = env["fmus"]
    r = cosim.cosimulate(f["plant"], f["controller"], "ecos", DURATION, STEP, LOG_EVERY)
    _exact(r, references["jacobi"])
    _compare(env, r, "jacobi")
    if "libcosim" in env:
        assert np.max(np.abs(r.x[:, 1:] - env["libcosim"].x[:, 1:])) <= EXACT
    half = cosim.cosimulate(f["plant"], f["controller"], "ecos", DURATION, STEP / 2, 2 * LOG_EVERY)
    ratio = _transient_deviation(env, r) / _transient_deviation(env, half)
    print(f"ecos: deviation ratio h / (h/2) = {ratio:.3f}")
    assert 1.8 <= ratio <= 2.2


@pytest.mark.parametrize("master", ["libcosim", "ecos"])
def test_ssp(env, references, master):
    if master == "ecos":
        _ecos()
    r = cosim.cosimulate_ssp(env["fmus"]["ssp"], master, DURATION, STEP, LOG_EVERY)
    _exact(r, references["jacobi"])
    _compare(env, r, "jacobi")


def test_cosim_command_writes_log_and_summary(env, tmp_path, capsys):
    """`rodlift cosim LOOP.ssp --master fmpy --out DIR`: log.csv holds the run of
    cosimulate_ssp, summary.json the metrics that summary_metrics gives with the
    scenario's own constants and reference (not the FMUs' start values the command
    reads); the folder is written whole, and a folder of someone else's files is refused."""
    out = tmp_path / "run"
    rc = main(
        [
            "cosim",
            str(env["fmus"]["ssp"]),
            "--master",
            "fmpy",
            "--out",
            str(out),
            "--duration",
            "2",
            "--quiet",
        ]
    )
    assert rc == 0, capsys.readouterr().err
    assert sorted(p.name for p in out.iterdir()) == [
        ".rodlift-output.json",
        "log.csv",
        "summary.json",
    ]
    header = (out / "log.csv").read_text().splitlines()[0].split(",")
    data = np.loadtxt(out / "log.csv", delimiter=",", skiprows=1)
    r = cosim.cosimulate_ssp(env["fmus"]["ssp"], "fmpy", 2.0)
    assert np.allclose(data[:, header.index("t")], r.times, atol=1e-12)
    for k, name in enumerate(state_names()):
        col = data[:, header.index(name)]
        assert np.allclose(col, r.x[k], rtol=1e-11, atol=1e-12), name  # written with %.12g
    series, _ = cosim.metrics(r)
    assert np.allclose(data[:, header.index("position_error_norm")], series["position_error_norm"])
    summary = json.loads((out / "summary.json").read_text())
    sc = env["sc"]
    jets = np.array([sc.reference.jet_vector(sc.problem, t) for t in r.times]).T
    _, want = summary_metrics(sc.problem, sc.plant_params, r.times, r.x, jets)
    for key, value in want.items():
        assert summary[key] == pytest.approx(value, rel=1e-12, abs=1e-15), key
    assert summary["master"] == "fmpy" and summary["fmi_version"] == 2
    foreign = tmp_path / "foreign"
    foreign.mkdir()
    (foreign / "data.txt").write_text("mine")
    rc = main(["cosim", str(env["fmus"]["ssp"]), "--out", str(foreign), "--quiet"])
    err = capsys.readouterr().err
    assert rc == 2 and "rodlift did not write" in err, err
    assert [p.name for p in foreign.iterdir()] == ["data.txt"]
    assert main(["cosim", str(tmp_path / "none.ssp"), "--out", str(tmp_path / "o")]) == 2
    assert "SSP file not found" in capsys.readouterr().err
    assert not (tmp_path / "o").exists()
