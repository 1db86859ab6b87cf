"""``rodlift stability``: files (stability.json, poles.png, models/*.npz usable in
python-control), the printed table, exit codes, the shipped hover and paper scenarios."""

from __future__ import annotations

import json
from pathlib import Path

import control
import numpy as np
import pytest

from rodlift_drake.cli import main as cli_main

DIAGRAMS = Path(__file__).resolve().parents[1] / "diagrams"
ENTRY_KEYS = {"branch", "residual", "max_real_part", "stable", "poles"}
FLOQUET_KEYS = {"floquet_multipliers", "max_abs_multiplier"}


def run(args: list[str], capsys) -> tuple[int, str]:
    rc = cli_main(["stability", *args])
    return rc, capsys.readouterr().out


def test_hover_scenario_files_and_table(tmp_path, capsys):
    rc, out = run(
        [str(DIAGRAMS / "hover_manipulator_nominal.yaml"), "--out", str(tmp_path), "--quiet"],
        capsys,
    )
    assert rc == 0
    assert "max Re(pole)" in out and "confirmed" in out
    summary = json.loads((tmp_path / "stability.json").read_text())
    assert summary["periodic"] is None
    branches = [e["branch"] for e in summary["equilibria"]]
    assert branches == ["++", "-+", "+-", "--"]
    for e in summary["equilibria"]:
        assert ENTRY_KEYS <= set(e) and not FLOQUET_KEYS & set(e)
        assert e["stable"] == (e["branch"] == "++")
    assert (tmp_path / "poles.png").stat().st_size > 10_000
    model = np.load(tmp_path / "models" / "equilibrium_pp.npz")
    for key in ("A", "B", "C", "D", "P", "Q", "E", "tangent_basis"):
        assert key in model
    sys = control.ss(model["A"], model["B"], model["C"], model["D"])
    assert sys.nstates == 14 and sys.ninputs == 7 and sys.noutputs == 18
    assert np.max(np.real(sys.poles())) == pytest.approx(summary["equilibria"][0]["max_real_part"])
    assert np.allclose(model["P"] @ model["Q"], np.eye(14))
    assert np.abs(model["P"] @ model["E"]).max() < 1e-12


def test_invalid_input_exit_codes(tmp_path, capsys):
    assert cli_main(["stability", str(tmp_path / "missing.yaml"), "--out", str(tmp_path)]) == 2
    rc = cli_main(
        [
            "stability",
            str(DIAGRAMS / "hover_manipulator_nominal.yaml"),
            "--out",
            str(tmp_path),
            "--equilibrium-check-tolerance",
            "0",
            "--quiet",
        ]
    )
    assert rc == 2
    capsys.readouterr()


def test_python_entry_point_returns_the_same(tmp_path):
    from rodlift_drake.analysis.stability import stability

    res = stability(DIAGRAMS / "hover_manipulator_nominal.yaml", out_dir=tmp_path)
    on_disk = json.loads((tmp_path / "stability.json").read_text())
    assert on_disk["equilibria"][0]["poles"] == res.summary["equilibria"][0]["poles"]
    assert set(res.systems) == {"++", "-+", "+-", "--"}


@pytest.mark.slow
@pytest.mark.parametrize("name", ["hover_manipulator", "hover_slung", "hover_slung_nominal"])
def test_shipped_hover_scenarios(name, tmp_path, capsys):
    rc, _ = run([str(DIAGRAMS / f"{name}.yaml"), "--out", str(tmp_path), "--quiet"], capsys)
    assert rc == 0
    summary = json.loads((tmp_path / "stability.json").read_text())
    assert summary["paper_claim"]["hover_confirmed"]
    assert summary["mismatch"] == (not name.endswith("nominal"))
    for e in summary["equilibria"]:
        assert e["residual"] < 1e-10


@pytest.mark.slow
def test_periodic_paper_scenario(tmp_path, capsys):
    rc, out = run(
        [str(DIAGRAMS / "paper_manipulator_nominal.yaml"), "--out", str(tmp_path), "--quiet"],
        capsys,
    )
    assert rc == 0 and "max|mu|" in out
    summary = json.loads((tmp_path / "stability.json").read_text())
    assert summary["periodic"]["period"] == pytest.approx(8.0)
    assert summary["paper_claim"]["orbit_confirmed"]
    for e in summary["equilibria"]:
        assert ENTRY_KEYS | FLOQUET_KEYS <= set(e)
        assert len(e["floquet_multipliers"]) == 14
        assert (e["max_abs_multiplier"] < 1) == (e["branch"] == "++")
    pp = summary["equilibria"][0]
    assert pp["drake_floquet"]["max_relative_difference"] < 1e-5
    assert pp["perturbation_check"]["relative_error"] < 1e-3
    floquet = np.load(tmp_path / "models" / "floquet_pp.npz")
    assert floquet["monodromy"].shape == (14, 14)
