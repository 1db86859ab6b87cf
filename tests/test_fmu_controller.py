"""The controller FMU (problem 1, the paper's nominal scenario) in fmpy:
outputs equal the Python controller ``feedback_function`` at random states,
external reference, Model Exchange, FMU state get/set/serialize, two
instances, and every kind of bad input (NaN/inf, non-physical parameters,
calls out of order, unsupported functions): fmi2Error with a log message.

Independent route: ``rodlift_drake.model.functions.feedback_function`` evaluated by
CasADi in Python (the FMU runs generated C of the jet-input variant composed with
the reference jet), to 1e-10 relative (measured 0 to 1e-15)."""

from __future__ import annotations

import ctypes
import math
import shutil
from pathlib import Path

import numpy as np
import pytest
from fmpy import extract, read_model_description
from fmpy.fmi1 import FMICallException
from fmpy.fmi2 import (
    FMU2Model,
    FMU2Slave,
)

from fmu_helpers import FMI_ERROR, Logged
from helpers import random_rotation, worst_of
from rodlift_drake.model.functions import (
    check_laws,
    feedback_function,
    reference_jet_function,
)
from rodlift_drake.model.gains import GAIN_FIELDS
from rodlift_drake.model.references import REFERENCE_FIELDS
from rodlift_drake.params import FIELDS
from rodlift_drake.scenario import load_scenario
from rodlift_fmu.build import export_fmu
from rodlift_fmu.variables import jet_names, state_names

ROOT = Path(__file__).resolve().parents[1]
SCENARIO = ROOT / "diagrams" / "paper_manipulator_nominal.yaml"
REL_TOL = 1e-10


class Ctrl:
    """One controller instance (fmpy), addressed by variable names."""

    def __init__(self, fmu: dict, kind: str = "cs", name: str = "ctrl", start: bool = True):
        md = fmu["md"]
        cls = FMU2Slave if kind == "cs" else FMU2Model
        ident = (md.coSimulation if kind == "cs" else md.modelExchange).modelIdentifier
        self.fmu = cls(
            guid=md.guid, unzipDirectory=fmu["dir"], modelIdentifier=ident, instanceName=name
        )
        self.log = Logged()
        self.vr = fmu["vr"]
        self.kind = kind
        self.fmu.instantiate(callbacks=self.log.callbacks)
        if start:
            self.fmu.setupExperiment(startTime=0.0)
            self.fmu.enterInitializationMode()
            self.fmu.exitInitializationMode()
            if kind == "me":
                self.fmu.enterContinuousTimeMode()

    def set(self, names, values):
        self.fmu.setReal([self.vr[n] for n in names], [float(v) for v in values])

    def get(self, names) -> np.ndarray:
        return np.array(self.fmu.getReal([self.vr[n] for n in names]))

    def raw(self, name: str, *args) -> int:
        """An fmi2 function called without fmpy's status check."""
        return self.fmu._functions[name](self.fmu.component, *args)

    def close(self):
        self.fmu.freeInstance()


@pytest.fixture(scope="module")
def fmu(tmp_path_factory):
    root = tmp_path_factory.mktemp("controller_fmu")
    path = export_fmu(SCENARIO, root / "controller.fmu", "controller")
    md = read_model_description(str(path))
    unzip = extract(str(path), unzipdir=str(root / "unzip"))
    sc = load_scenario(SCENARIO)
    key = check_laws(sc.problem, sc.laws)
    yield {
        "path": path,
        "md": md,
        "dir": unzip,
        "sc": sc,
        "vr": {v.name: v.valueReference for v in md.modelVariables},
        "outputs": [v.name for v in md.modelVariables if v.causality == "output"],
        "fb": feedback_function(sc.problem, key, sc.cascade),
        "fb_jet": feedback_function(sc.problem, key, sc.cascade, jet_input=True),
    }
    shutil.rmtree(root, ignore_errors=True)


def random_state(rng: np.random.Generator, l: float, near_hover: bool = False) -> np.ndarray:  # noqa: E741
    """A joint-consistent random state x (rotations orthonormal)."""
    if near_hover:  # both axes within 0.4 rad of vertical, any yaw
        r = _small_rotation(rng, 0.4) @ _yaw(rng)
        R = _small_rotation(rng, 0.4) @ _yaw(rng)
    else:
        r, R = random_rotation(rng), random_rotation(rng)
    p = rng.uniform(-3, 3, 3)
    v, omega, Omega = rng.normal(0, 1.0, 3), rng.normal(0, 2.0, 3), rng.normal(0, 2.0, 3)
    e3 = np.array([0.0, 0.0, 1.0])
    P = p + l * r @ e3
    V = v + l * r @ np.cross(omega, e3)
    return np.concatenate([p, r.ravel(), P, R.ravel(), v, omega, V, Omega])


def _yaw(rng):
    a = rng.uniform(-math.pi, math.pi)
    return np.array([[math.cos(a), -math.sin(a), 0], [math.sin(a), math.cos(a), 0], [0, 0, 1]])


def _small_rotation(rng, angle):
    axis = rng.normal(size=3)
    axis /= np.linalg.norm(axis)
    a = rng.uniform(0, angle)
    k = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
    return np.eye(3) + math.sin(a) * k + (1 - math.cos(a)) * k @ k


def python_outputs(fb, t, x, rp, gv, pv) -> np.ndarray:
    """u, V, W, position_error of feedback_function (rTn is no output of problem 1)."""
    parts = [np.asarray(o).reshape(-1) for o in fb(t, x, rp, gv, pv)]
    return np.concatenate(parts[:-1])


def relative_error(a: np.ndarray, b: np.ndarray) -> float:
    """Largest |a - b| / |b| over the entries, |b| floored at 1e-6 max|b| (entries that
    are zero only up to round-off)."""
    scale = np.maximum(np.abs(b), 1e-6 * np.max(np.abs(b)))
    return float(np.max(np.abs(a - b) / scale))


P_NAMES = list(FIELDS)
G_NAMES = [f"gains.{g}" for g in GAIN_FIELDS]
R_NAMES = [f"reference.{r}" for r in REFERENCE_FIELDS]


def test_outputs_equal_python_controller_at_random_states(fmu):
    """>= 200 random (t, x), plus 50 with random constants, gains and reference."""
    sc, fb = fmu["sc"], fmu["fb"]
    rng = np.random.default_rng(20240601)
    c = Ctrl(fmu)
    xs = state_names()
    worst = 0.0
    pv, gv, rp = sc.controller_params.vector(), sc.gains.copy(), sc.reference.family_vector()
    t = 0.0
    for k in range(250):
        x = random_state(rng, sc.controller_params.l, near_hover=k % 2 == 0)
        h = float(rng.uniform(1e-4, 0.5))
        if k >= 200:  # tunable parameters, between two communication points
            pv = pv * rng.uniform(0.7, 1.3, pv.size)
            gv = sc.gains * rng.uniform(0.7, 1.3, gv.size)
            rp = (
                sc.reference.family_vector()
                + rng.uniform(-0.3, 0.3, rp.size) * np.r_[1, 1, 1, 1, 0.5, 1, 1, 0.5, 3]
            )
            rp[3], rp[4] = abs(rp[3]), abs(rp[4])
            c.set(P_NAMES + G_NAMES + R_NAMES, np.concatenate([pv, gv, rp]))
        c.set(xs, x)
        got = c.get(fmu["outputs"])
        want = python_outputs(fb, t, x, rp, gv, pv)
        assert np.all(np.isfinite(want))
        err = relative_error(got, want)
        worst = worst_of(worst, err)
        assert err <= REL_TOL, (k, t, err, got, want)
        c.fmu.doStep(t, h)
        t += h
    c.close()
    print(f"\ncontroller FMU vs feedback_function: max relative error {worst:.3g} over 250 states")


def test_external_reference_jet_inputs(fmu):
    sc = fmu["sc"]
    rng = np.random.default_rng(7)
    c = Ctrl(fmu, start=False)
    c.fmu.setupExperiment(startTime=0.0)
    c.fmu.enterInitializationMode()
    c.fmu.setBoolean([0], [True])
    c.fmu.exitInitializationMode()
    jets = jet_names(sc.problem)
    jet_fn = reference_jet_function(sc.problem)
    pv, gv = sc.controller_params.vector(), sc.gains
    t = 0.0
    for _ in range(30):
        x = random_state(rng, sc.controller_params.l, near_hover=True)
        # a jet of another member of the family, at another time
        rp = sc.reference.family_vector() * rng.uniform(0.5, 1.5, 9)
        jet = np.asarray(jet_fn(rng.uniform(0, 30), rp)).reshape(-1)
        c.set(xs := state_names(), x)
        c.set(jets, jet)
        got = c.get(fmu["outputs"])
        out = fmu["fb_jet"](x, jet, gv, pv)
        want = np.concatenate([np.asarray(o).reshape(-1) for o in out][:-1])
        assert relative_error(got, want) <= REL_TOL
        c.fmu.doStep(t, 0.01)
        t += 0.01
    # switched back to the built-in reference: the jet inputs no longer matter
    c.fmu.setBoolean([0], [False])
    c.set(xs, sc.x0)
    got = c.get(fmu["outputs"])
    want = python_outputs(fmu["fb"], t, sc.x0, sc.reference.family_vector(), gv, pv)
    assert relative_error(got, want) <= REL_TOL
    c.close()


def test_model_exchange_interface(fmu):
    sc = fmu["sc"]
    rng = np.random.default_rng(3)
    me = Ctrl(fmu, kind="me", name="me")
    for _ in range(20):
        t = float(rng.uniform(0, 20))
        x = random_state(rng, sc.controller_params.l, near_hover=True)
        me.fmu.setTime(t)
        me.set(state_names(), x)
        want = python_outputs(
            fmu["fb"], t, x, sc.reference.family_vector(), sc.gains, sc.controller_params.vector()
        )
        assert relative_error(me.get(fmu["outputs"]), want) <= REL_TOL
    assert me.raw("fmi2GetDerivatives", None, 0) == 0  # no continuous states
    info = me.fmu.completedIntegratorStep()
    assert not info[0] and not info[1]
    me.fmu.enterEventMode()
    assert me.fmu.newDiscreteStates()[0] == 0
    me.fmu.terminate()
    me.close()


def test_start_values_and_initialisation_outputs(fmu):
    sc = fmu["sc"]
    c = Ctrl(fmu)
    assert np.array_equal(c.get(state_names()), sc.x0)
    assert np.array_equal(c.get(P_NAMES), sc.controller_params.vector())
    assert np.array_equal(c.get(G_NAMES), sc.gains)
    assert np.array_equal(c.get(R_NAMES), sc.reference.family_vector())
    want = python_outputs(
        fmu["fb"], 0.0, sc.x0, sc.reference.family_vector(), sc.gains, sc.controller_params.vector()
    )
    assert relative_error(c.get(fmu["outputs"]), want) <= REL_TOL
    c.close()
    # outputs are available in initialization mode already (libcosim reads them there)
    c = Ctrl(fmu, start=False)
    c.fmu.setupExperiment(startTime=2.5)
    c.fmu.enterInitializationMode()
    want = python_outputs(
        fmu["fb"], 2.5, sc.x0, sc.reference.family_vector(), sc.gains, sc.controller_params.vector()
    )
    assert relative_error(c.get(fmu["outputs"]), want) <= REL_TOL
    c.close()


def test_fmu_state_get_set_serialize_round_trip(fmu):
    sc = fmu["sc"]
    rng = np.random.default_rng(11)
    c = Ctrl(fmu)
    for k in range(5):
        c.set(state_names(), random_state(rng, sc.controller_params.l, True))
        c.fmu.doStep(k * 0.1, 0.1)
    c.set(["gains.position.kp", "m"], [1.7, 0.31])
    before = c.get(fmu["outputs"])
    all_reals = [v.name for v in fmu["md"].modelVariables if v.type == "Real"]
    snapshot = c.get(all_reals)
    state = c.fmu.getFMUstate()
    blob = c.fmu.serializeFMUstate(state)
    # change everything, then restore
    c.fmu.doStep(0.5, 0.2)
    c.set(state_names(), random_state(rng, sc.controller_params.l, True))
    c.set(["gains.position.kp", "m"], [2.0, 0.5])
    c.fmu.setBoolean([0], [True])
    assert not np.array_equal(c.get(fmu["outputs"]), before)
    c.fmu.setFMUstate(state)
    assert np.array_equal(c.get(fmu["outputs"]), before)
    assert np.array_equal(c.get(all_reals), snapshot)
    assert c.fmu.getBoolean([0]) == [False]
    c.fmu.doStep(0.5, 0.1)  # the restored time is 0.5
    # serialized bytes: exact round trip, into a fresh instance
    other = Ctrl(fmu, name="other")
    restored = other.fmu.deSerializeFMUstate(blob)
    assert other.fmu.serializeFMUstate(restored) == blob
    other.fmu.setFMUstate(restored)
    assert np.array_equal(other.get(fmu["outputs"]), before)
    assert np.array_equal(other.get(all_reals), snapshot)
    other.fmu.doStep(0.5, 0.1)
    c.fmu.setFMUstate(state)
    c.fmu.doStep(0.5, 0.1)
    assert np.array_equal(other.get(fmu["outputs"]), c.get(fmu["outputs"]))
    # a corrupted or truncated blob is refused
    for bad in (blob[:-1], blob[:10] + bytes([blob[10] ^ 0xFF]) + blob[11:], b"x" * len(blob)):
        with pytest.raises(FMICallException, match="status 3"):
            other.fmu.deSerializeFMUstate(bad)
        assert other.log.errors()
        other.log.clear()
    c.fmu.freeFMUstate(state)
    other.fmu.freeFMUstate(restored)
    c.close()
    other.close()


def test_two_instances_do_not_interfere(fmu):
    sc = fmu["sc"]
    rng = np.random.default_rng(5)
    a, b = Ctrl(fmu, name="a"), Ctrl(fmu, kind="me", name="b")
    pa = sc.controller_params.vector()
    pb = pa.copy()
    pb[0] = 0.27  # a mismatched rod mass in b only
    b.fmu.enterEventMode()
    b.set(P_NAMES, pb)
    b.fmu.enterContinuousTimeMode()
    t = 0.0
    for _ in range(40):
        xa = random_state(rng, sc.controller_params.l, True)
        xb = random_state(rng, sc.controller_params.l, True)
        a.set(state_names(), xa)
        b.fmu.setTime(3.0 * t)
        b.set(state_names(), xb)
        ya, yb = a.get(fmu["outputs"]), b.get(fmu["outputs"])
        rp = sc.reference.family_vector()
        assert relative_error(ya, python_outputs(fmu["fb"], t, xa, rp, sc.gains, pa)) <= REL_TOL
        assert relative_error(yb, python_outputs(fmu["fb"], 3 * t, xb, rp, sc.gains, pb)) <= REL_TOL
        a.fmu.doStep(t, 0.01)
        t += 0.01
    b.close()  # freeing one leaves the other working
    a.set(state_names(), sc.x0)
    assert (
        relative_error(
            a.get(fmu["outputs"]),
            python_outputs(fmu["fb"], t, sc.x0, sc.reference.family_vector(), sc.gains, pa),
        )
        <= REL_TOL
    )
    a.close()


@pytest.mark.parametrize("value", [math.nan, math.inf, -math.inf])
def test_non_finite_inputs_are_refused(fmu, value):
    sc = fmu["sc"]
    c = Ctrl(fmu)
    c.set(state_names(), sc.x0)
    good = c.get(fmu["outputs"])
    for name in ("x.p_x", "x.R_22", "x.Omega_z", "jet.p_star_d0_x"):
        with pytest.raises(FMICallException, match="status 3"):
            c.set([name], [value])
        assert any(name in m and "finite" in m for m in c.log.errors()), c.log.messages
        c.log.clear()
    # nothing was stored: the outputs are those of the last good inputs
    assert np.array_equal(c.get(fmu["outputs"]), good)
    # a vector with one bad entry is refused as a whole
    x = sc.x0.copy()
    x[5] = value
    with pytest.raises(FMICallException, match="status 3"):
        c.set(state_names(), x + 0.1)
    assert np.array_equal(c.get(state_names()), sc.x0)
    c.close()


@pytest.mark.parametrize(
    "name,value",
    [
        ("m", 0.0),
        ("M", -1.4),
        ("jxy", math.nan),
        ("Jzz", math.inf),
        ("l", -0.5),
        ("g", 0.0),
        ("gains.position.kp", math.nan),
        ("reference.radius", -1.0),
        ("reference.z_amplitude", -0.1),
        ("reference.omega", math.inf),
    ],
)
def test_non_physical_parameters_are_refused(fmu, name, value):
    c = Ctrl(fmu, start=False)
    with pytest.raises(FMICallException, match="status 3"):  # before initialization
        c.set([name], [value])
    assert any(name in m for m in c.log.errors()), c.log.messages
    c.fmu.setupExperiment(startTime=0.0)
    c.fmu.enterInitializationMode()
    c.fmu.exitInitializationMode()
    c.log.clear()
    with pytest.raises(
        FMICallException, match="status 3"
    ):  # and while running (the parameters are tunable)
        c.set([name], [value])
    assert any(name in m and "rejected" in m for m in c.log.errors())
    c.close()


def _doubles(*values):
    return [ctypes.c_double(v) for v in values]


def test_calls_out_of_order_are_refused_with_a_message(fmu):
    c = Ctrl(fmu, start=False)
    cases = []
    # before initialization
    cases.append(("fmi2DoStep", c.raw("fmi2DoStep", *_doubles(0.0, 0.001), 1)))
    cases.append(("fmi2ExitInitializationMode", c.raw("fmi2ExitInitializationMode")))
    cases.append(("fmi2Terminate", c.raw("fmi2Terminate")))
    vr = (ctypes.c_uint * 1)(fmu["vr"]["u.U"])
    val = (ctypes.c_double * 1)()
    cases.append(("fmi2GetReal", c.raw("fmi2GetReal", vr, 1, val)))
    c.fmu.setupExperiment(startTime=0.0)
    c.fmu.enterInitializationMode()
    cases.append(("fmi2EnterInitializationMode", c.raw("fmi2EnterInitializationMode")))
    cases.append(
        (
            "fmi2SetupExperiment",
            c.raw("fmi2SetupExperiment", 0, *_doubles(0.0, 0.0), 0, ctypes.c_double(1.0)),
        )
    )
    c.fmu.exitInitializationMode()
    # running
    cases.append(("fmi2DoStep", c.raw("fmi2DoStep", *_doubles(0.5, 0.001), 1)))  # wrong time
    cases.append(("fmi2DoStep", c.raw("fmi2DoStep", *_doubles(0.0, -0.001), 1)))
    cases.append(("fmi2DoStep", c.raw("fmi2DoStep", *_doubles(0.0, math.nan), 1)))
    cases.append(("fmi2SetReal", c.raw("fmi2SetReal", vr, 1, val)))  # an output
    bad_vr = (ctypes.c_uint * 1)(10_000)
    cases.append(("fmi2GetReal", c.raw("fmi2GetReal", bad_vr, 1, val)))
    cases.append(("fmi2GetBoolean", c.raw("fmi2GetBoolean", bad_vr, 1, (ctypes.c_int * 1)())))
    cases.append(("fmi2GetInteger", c.raw("fmi2GetInteger", vr, 1, (ctypes.c_int * 1)())))
    lib = c.fmu.dll
    for fname in ("fmi2EnterEventMode", "fmi2EnterContinuousTimeMode"):
        f = getattr(lib, fname)
        f.argtypes, f.restype = [ctypes.c_void_p], ctypes.c_int
        cases.append((fname, f(c.fmu.component)))  # Model Exchange only
    f = lib.fmi2GetContinuousStates
    f.argtypes, f.restype = [ctypes.c_void_p, ctypes.c_void_p, ctypes.c_size_t], ctypes.c_int
    cases.append(("fmi2GetContinuousStates", f(c.fmu.component, None, 0)))
    c.fmu.terminate()
    cases.append(("fmi2DoStep", c.raw("fmi2DoStep", *_doubles(0.0, 0.001), 1)))
    cases.append(
        ("fmi2SetReal", c.raw("fmi2SetReal", (ctypes.c_uint * 1)(0), 1, (ctypes.c_double * 1)(1.0)))
    )
    for fname, status in cases:
        assert status == FMI_ERROR, (fname, status)
    errors = c.log.errors()
    assert len(errors) >= len(cases), errors
    assert any("not allowed in state 'instantiated'" in m for m in errors)
    assert any("currentCommunicationPoint" in m for m in errors)
    assert any("unknown value reference" in m for m in errors)
    assert any("Model Exchange function" in m for m in errors)
    # reset brings it back
    c.fmu.reset()
    c.fmu.setupExperiment(startTime=0.0)
    c.fmu.enterInitializationMode()
    c.fmu.exitInitializationMode()
    c.fmu.doStep(0.0, 0.001)
    c.close()


def test_unsupported_functions_return_error_and_log(fmu):
    c = Ctrl(fmu)
    lib = c.fmu.dll
    vr = (ctypes.c_uint * 1)(0)
    order = (ctypes.c_int * 1)(1)
    val = (ctypes.c_double * 1)(0.0)
    calls = {
        "fmi2SetRealInputDerivatives": (vr, 1, order, val),
        "fmi2GetRealOutputDerivatives": (vr, 1, order, val),
        "fmi2CancelStep": (),
        "fmi2GetStatus": (0, ctypes.byref(ctypes.c_int())),
        "fmi2GetRealStatus": (2, ctypes.byref(ctypes.c_double())),
        "fmi2GetIntegerStatus": (0, ctypes.byref(ctypes.c_int())),
        "fmi2GetBooleanStatus": (3, ctypes.byref(ctypes.c_int())),
        "fmi2GetStringStatus": (1, ctypes.byref(ctypes.c_char_p())),
    }
    for fname, args in calls.items():
        f = getattr(lib, fname)
        f.restype = ctypes.c_int
        status = f(ctypes.c_void_p(c.fmu.component), *args)
        assert status == FMI_ERROR, fname
        assert any(fname in m and "not supported" in m for m in c.log.errors()), fname
    # the instance is still fine
    c.fmu.doStep(0.0, 0.001)
    c.close()


def test_wrong_guid_and_null_callbacks(fmu):
    md = fmu["md"]
    log = Logged()
    f = FMU2Slave(
        guid="{00000000-0000-0000-0000-000000000000}",
        unzipDirectory=fmu["dir"],
        modelIdentifier=md.coSimulation.modelIdentifier,
        instanceName="bad",
    )
    with pytest.raises(Exception, match="instantiate"):
        f.instantiate(callbacks=log.callbacks)
    assert any("GUID" in m for m in log.errors())
    inst = f.dll.fmi2Instantiate
    inst.restype = ctypes.c_void_p
    assert inst(b"x", 1, md.guid.encode(), b"", None, 0, 0) is None  # no callbacks: no crash
