"""The FMUs rebuilt from their ``sources/`` by an importer (``fmpy compile``, CMake,
Release configuration, on a copy: it overwrites the FMU in place) give the same
outputs as the shipped binaries, and still validate."""

from __future__ import annotations

import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

import numpy as np
import pytest
from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave
from fmpy.validation import validate_fmu

from rodlift_drake.scenario import load_scenario
from rodlift_fmu.build import export_fmu
from rodlift_fmu.variables import input_names, state_names

ROOT = Path(__file__).resolve().parents[1]
SCENARIO = ROOT / "diagrams" / "paper_manipulator_nominal.yaml"


def _open(path: Path, name: str):
    md = read_model_description(str(path))
    d = extract(str(path))
    f = FMU2Slave(
        guid=md.guid,
        unzipDirectory=d,
        modelIdentifier=md.coSimulation.modelIdentifier,
        instanceName=name,
    )
    f.instantiate()
    f.setupExperiment(startTime=0.0)
    f.enterInitializationMode()
    f.exitInitializationMode()
    return f, {v.name: v.valueReference for v in md.modelVariables}, d


@pytest.fixture(scope="module")
def pairs(tmp_path_factory):
    if shutil.which("cmake") is None:
        pytest.skip("cmake is needed by fmpy compile")
    root = tmp_path_factory.mktemp("rebuild")
    out = {}
    for comp in ("controller", "plant"):
        shipped = export_fmu(SCENARIO, root / f"{comp}.fmu", comp)
        copy = root / f"{comp}_rebuilt.fmu"
        shutil.copyfile(shipped, copy)
        # the shipped binary goes, so the rebuilt one is surely the importer's
        with zipfile.ZipFile(shipped) as zin, zipfile.ZipFile(copy, "w") as zout:
            for item in zin.infolist():
                if not item.filename.startswith("binaries/"):
                    zout.writestr(item, zin.read(item))
        proc = subprocess.run(
            [sys.executable, "-m", "fmpy.cli", "compile", str(copy)], capture_output=True, text=True
        )
        assert proc.returncode == 0, proc.stdout + proc.stderr
        with zipfile.ZipFile(copy) as z:
            assert any(
                n.startswith("binaries/linux64/") and n.endswith(".so") for n in z.namelist()
            )
        out[comp] = (shipped, copy)
    return out


def test_rebuilt_fmus_validate(pairs):
    for _, rebuilt in pairs.values():
        assert validate_fmu(str(rebuilt)) == []


def test_rebuilt_controller_gives_the_same_outputs(pairs):
    sc = load_scenario(SCENARIO)
    shipped, rebuilt = pairs["controller"]
    (a, vr, da), (b, _, db) = _open(shipped, "shipped"), _open(rebuilt, "rebuilt")
    outs = [
        vr[n]
        for n in input_names(sc.problem)
        + ["V", "W", "position_error_x", "position_error_y", "position_error_z"]
    ]
    xs = [vr[n] for n in state_names()]
    rng = np.random.default_rng(9)
    t = 0.0
    for _ in range(100):
        x = sc.x0 + rng.normal(0, 0.05, 36)  # near the start (rotations need not be exact)
        a.setReal(xs, list(x))
        b.setReal(xs, list(x))
        ya, yb = np.array(a.getReal(outs)), np.array(b.getReal(outs))
        assert np.allclose(ya, yb, rtol=1e-12, atol=1e-12 * np.max(np.abs(ya)))
        a.doStep(t, 0.01)
        b.doStep(t, 0.01)
        t += 0.01
    for f, d in ((a, da), (b, db)):
        f.terminate()
        f.freeInstance()
        shutil.rmtree(d, ignore_errors=True)


def test_rebuilt_plant_integrates_the_same(pairs):
    sc = load_scenario(SCENARIO)
    shipped, rebuilt = pairs["plant"]
    (a, vr, da), (b, _, db) = _open(shipped, "shipped"), _open(rebuilt, "rebuilt")
    us = [vr[n] for n in input_names(sc.problem)]
    xs = [vr[n] for n in state_names()]
    hover = (sc.plant_params.m + sc.plant_params.M) * sc.plant_params.g
    rng = np.random.default_rng(10)
    for k in range(300):
        u = [hover * (1 + 0.1 * rng.normal())] + list(rng.normal(0, 0.02, len(us) - 1))
        for f in (a, b):
            f.setReal(us, u)
            f.doStep(k * 1e-3, 1e-3)
    xa, xb = np.array(a.getReal(xs)), np.array(b.getReal(xs))
    assert np.allclose(xa, xb, rtol=1e-12, atol=1e-13)
    for f, d in ((a, da), (b, db)):
        f.terminate()
        f.freeInstance()
        shutil.rmtree(d, ignore_errors=True)
