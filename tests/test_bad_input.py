"""Every bad input a user can give gets one clear line naming the problem, exit code
2, no traceback, and nothing written; runs that go wrong stop by themselves.

The independent route here is the specification of each input: each case states
the expected key and condition in the message (a regex) and the exit code, and
checks the file system before and after."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from rodlift_drake.cli import main as cli_main
from rodlift_drake.errors import ScenarioError
from rodlift_drake.scenario import load_scenario

DIAGRAMS = Path(__file__).resolve().parents[1] / "diagrams"


def base(problem: str = "manipulator", **extra) -> dict:
    return {"problem": problem, "duration": 2.0, **extra}


BAD_SCENARIOS = [
    # wrong types anywhere in the schema
    (base(problem=["manipulator"]), r"^problem: must be one of .*got a list"),
    (base(reference={"type": "paper", "center_xy": [0]}), r"reference.center_xy: expected 2"),
    (base(laws={"cascade": "false"}), r"laws.cascade: expected true or false, got a string"),
    (base(output={"animation": "no"}), r"output.animation: expected true or false"),
    (base(output={"animation": 1}), r"output.animation: expected true or false, got int"),
    (base(duration="20"), r"^duration: expected a number, got a string"),
    (base(duration=True), r"^duration: expected a number, got a boolean"),
    (base(plant={"J": [0.01, "a", 0.2]}), r"plant.J\[1\]: expected a number"),
    (base(plant={"J": 0.01}), r"plant.J: expected a list of 3 numbers"),
    (base(gains={"position": [1, 2]}), r"gains.position: expected a mapping, got a list"),
    (base(gains={"position": {"kp": {"a": 1}}}), r"gains.position.kp: expected a number"),
    (base(reference={"type": ["paper"]}), r"reference.type: must be one of"),
    (base(reference={"type": "hover", "radius": 1}), r"reference \(type hover\): unknown key"),
    (base(initial_state="paper"), r"initial_state: expected a mapping, got a string"),
    (base(integrator={"scheme": 5}), r"integrator.scheme: must be one of"),
    (base(colour="red"), r"unknown key\(s\) \['colour'\]"),
    ({"problem": "manipulator"}, r"^duration: missing \(required\)"),
    # NaN and infinity in numbers
    (base(duration=float("nan")), r"^duration: must be a number, got NaN"),
    (base(duration=float("inf")), r"^duration: must be finite"),
    (base(plant={"m": float("nan")}), r"plant.m: must be a number, got NaN"),
    (base(gains={"rod_axis": {"kd": float("-inf")}}), r"gains.rod_axis.kd: must be finite"),
    (base(reference={"type": "hover", "position": [0, float("nan"), 0]}), r"position\[1\]"),
    (base(initial_state={"type": "rest", "rod_spin": float("inf")}), r"rod_spin: must be fin"),
    # non-physical constants
    (base(plant={"m": -0.3}), r"plant.m: must be > 0, got -0.3"),
    (base(controller_model={"l": 0}), r"controller_model.l: must be > 0, got 0"),
    (base(plant={"J": [0.01, -0.01, 0.2]}), r"plant: .*Jyy"),
    # several keys together
    (base(output={"log_period": 5.0}), r"output.log_period = 5 s is longer than the run"),
    (base(feasibility={"dt": 3.0}), r"feasibility.dt = 3 s is longer than the run"),
    (base(feasibility={"dt": 0.5}), r"feasibility.dt = 0.5 s is too coarse .* 4 s"),
    (
        base(integrator={"scheme": "runge_kutta2", "accuracy": 1e-6}),
        r"integrator.accuracy: runge_kutta2 is a fixed-step scheme without error control",
    ),
    (base(initial_state={"type": "rest", "rod_axis": [0, 0, 0]}), r"rod_axis: must be a non-zero"),
    (
        base("slung", initial_state={"type": "full", "x": [0] * 36}),
        r"initial_state: state rotation r is not orthonormal",
    ),
    (base(engine="fast"), r"engine: must be one of \['diagram', 'fused'\]"),
    (base(guards={"min_alignment": 1.5}), r"guards.min_alignment: must be < 1"),
]


@pytest.mark.parametrize("bad,match", BAD_SCENARIOS)
def test_bad_scenario_one_line_exit_2_nothing_written(tmp_path, capsys, bad, match):
    """Each malformed scenario raises ScenarioError with the key in the message, and
    the CLI prints exactly that one line (exit 2) and writes nothing."""
    with pytest.raises(ScenarioError, match=match):
        load_scenario(bad)
    path = tmp_path / "bad.yaml"
    path.write_text(json.dumps(bad).replace("NaN", ".nan").replace("Infinity", ".inf"))
    out = tmp_path / "out"
    assert cli_main(["simulate", str(path), "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("rodlift simulate: "), err
    assert "Traceback" not in err[0]
    assert not out.exists() and sorted(p.name for p in tmp_path.iterdir()) == ["bad.yaml"]


def test_yaml_scalars_are_strict(tmp_path):
    """YAML 1.1's yes/no/on/off are not booleans here (refused where a boolean is
    expected) and 1e-10 is a number, as in JSON and YAML 1.2."""
    path = tmp_path / "s.yaml"
    path.write_text("problem: slung\nduration: 2\noutput: {animation: no}\n")
    with pytest.raises(ScenarioError, match=r"output.animation: expected true or false.*'no'"):
        load_scenario(path)
    path.write_text("problem: slung\nduration: 2\nintegrator: {accuracy: 1e-8}\n")
    assert load_scenario(path).integrator["accuracy"] == 1e-8


def test_runge_kutta2_without_accuracy_runs():
    """A fixed-step scheme runs at max_step when no accuracy is given."""
    from rodlift_drake.simulation import simulate

    res = simulate(base(duration=0.2, integrator={"scheme": "runge_kutta2", "max_step": 0.001}))
    assert res.summary["integrator"] == "runge_kutta2" and res.summary["steps"] == 200
    assert res.summary["aborted"] is None


def test_out_naming_a_file_or_an_unwritable_place(tmp_path, capsys):
    """--out naming an existing file, a folder with foreign files, or a read-only
    place: one line, exit 2, and the existing things untouched."""
    scenario = str(DIAGRAMS / "paper_manipulator_nominal.yaml")
    existing = tmp_path / "notes.txt"
    existing.write_text("mine")
    assert cli_main(["simulate", scenario, "--out", str(existing)]) == 2
    assert "is an existing file; give a folder" in capsys.readouterr().err
    assert existing.read_text() == "mine"
    folder = tmp_path / "data"
    folder.mkdir()
    (folder / "thesis.tex").write_text("precious")
    assert cli_main(["simulate", scenario, "--out", str(folder)]) == 2
    assert "holds 1 file(s) rodlift did not write (thesis.tex)" in capsys.readouterr().err
    assert sorted(p.name for p in folder.iterdir()) == ["thesis.tex"]
    assert cli_main(["simulate", scenario, "--out", str(existing / "out")]) == 2
    assert f"{existing} is not a folder" in capsys.readouterr().err  # a place no one can write
    assert cli_main(["diagram", scenario, "--out", str(tmp_path / "x.foo")]) == 2
    assert "unsupported file type '.foo'" in capsys.readouterr().err
    assert not (tmp_path / "x.foo").exists()


def test_stability_refuses_an_infeasible_reference_before_any_work(tmp_path, capsys):
    """`rodlift stability` runs the same reference check as simulate, first."""
    bad = base(
        "slung", duration=5.0, reference={"radius": 0.0, "z_amplitude": 1.0, "z_period": 1.0}
    )
    path = tmp_path / "bad.yaml"
    path.write_text(json.dumps(bad))
    assert cli_main(["stability", str(path), "--out", str(tmp_path / "out"), "--quiet"]) == 2
    err = capsys.readouterr().err
    assert "infeasible reference: (62b)" in err and "at t = " in err
    assert not (tmp_path / "out").exists()


def test_usage_errors_are_one_line(capsys):
    """argparse's errors (bad option values) are one line with exit code 2."""
    rc = cli_main(["stability", "x.yaml", "--out", "o", "--segments", "0"])
    assert rc == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err == ["rodlift stability: argument --segments: must be >= 1, got '0' "
                   "(see rodlift stability --help)"]  # fmt: skip


def test_internal_errors_say_so_and_show_the_traceback_only_under_debug(monkeypatch, capsys):
    """An exception that is not the project's own is reported as an internal error."""
    import rodlift_drake.simulation as sim

    def broken(*_args, **_kwargs):
        raise ZeroDivisionError("boom")

    monkeypatch.setattr(sim, "simulate", broken)
    assert cli_main(["simulate", "--out", "unused"]) == 1
    err = capsys.readouterr().err
    assert "internal error (ZeroDivisionError: boom); please report it" in err
    assert "Traceback" not in err
    assert cli_main(["--debug", "simulate", "--out", "unused"]) == 1
    assert "Traceback" in capsys.readouterr().err
    assert not Path("unused").exists()


def test_version(capsys):
    assert cli_main(["--version"]) == 0
    assert capsys.readouterr().out.startswith("rodlift ")
