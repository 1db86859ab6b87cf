"""Campaign files without running a case: validation (errors name the key), the
distributions against scipy's, the cases (seeded, crossed, factors against the
base scenario), the Wilson interval against scipy's."""

from __future__ import annotations

import math

import numpy as np
import pytest
import scipy.stats
import yaml

from rodlift_drake.campaign import report as report_mod
from rodlift_drake.campaign import spec as mut
from rodlift_drake.errors import ScenarioError
from rodlift_drake.model.robust import ROBUST_FIELDS
from rodlift_drake.scenario import load_scenario

BASE = {"problem": "manipulator", "duration": 1.0, "reference": {"type": "hover"}}


def campaign(**keys):
    data = {"base": BASE, "engine": "diagram", **keys}
    return mut.load_campaign(data)


@pytest.mark.parametrize(
    ("keys", "match"),
    [
        ({"cases_": 3}, r"unknown key\(s\) \['cases_'\]"),
        ({"cases": 0}, r"^cases: must be >= 1"),
        ({"cases": 2.5}, r"^cases: expected a whole number"),
        ({"seed": "7"}, r"^seed: expected a number"),
        ({"engine": "fast"}, r"^engine: must be one of \['diagram', 'fused'\]"),
        (
            {"vary": {"controller_model.mass": {"uniform": [0.2, 0.4]}}},
            r"^vary\.controller_model\.mass: not a key of the scenario schema; "
            r"did you mean controller_model\.m",
        ),
        (
            {"vary": {"controller_model": {"uniform": [1, 2]}}},
            r"^vary\.controller_model: not a key",
        ),
        ({"vary": {"name": {"choice": ["a"]}}}, r"^vary\.name: set by the campaign"),
        ({"vary": {"engine": {"choice": ["diagram"]}}}, r"^vary\.engine: set by the campaign"),
        ({"vary": {"plant.m": {"uniform": [0.4, 0.2]}}}, r"^vary\.plant\.m\.uniform: .*low < high"),
        (
            {"vary": {"plant.m": {"uniform": [0.2]}}},
            r"^vary\.plant\.m\.uniform: expected 2 numbers",
        ),
        (
            {"vary": {"plant.m": {"uniform": [-0.2, 0.4]}}},
            r"^vary\.plant\.m\.uniform\[0\]: must be > 0",
        ),
        ({"vary": {"plant.m": {"loguniform": [0.0, 0.4]}}}, r"^vary\.plant\.m\.loguniform: .*> 0"),
        (
            {"vary": {"plant.m": {"normal": {"mean": 0.3, "std": 0}}}},
            r"^vary\.plant\.m\.normal\.std: must be > 0",
        ),
        (
            {"vary": {"plant.m": {"normal": {"mean": 0.3}}}},
            r"^vary\.plant\.m\.normal\.std: missing",
        ),
        (
            {"vary": {"plant.m": {"normal": {"mean": 0.3, "std": 0.1, "sd": 1}}}},
            r"normal: unknown key\(s\) \['sd'\]",
        ),
        (
            {"vary": {"plant.m": {"choice": []}}},
            r"^vary\.plant\.m\.choice: expected a non-empty list",
        ),
        ({"vary": {"plant.m": {"grid": [0.3, 0.3]}}}, r"^vary\.plant\.m\.grid: the grid repeats"),
        (
            {"vary": {"plant.m": {"gauss": [0.3, 0.1]}}},
            r"^vary\.plant\.m: expected one of \['uniform'",
        ),
        (
            {"vary": {"plant.m": {"uniform": [0.2, 0.4], "grid": [1]}}},
            r"^vary\.plant\.m: expected one of",
        ),
        (
            {"vary": {"plant.m": {"factor": {"factor": {"uniform": [1, 2]}}}}},
            r"a factor of a factor",
        ),
        (
            {"vary": {"laws.rod_axis": {"uniform": [0, 1]}}},
            r"^vary\.laws\.rod_axis\.uniform: the key takes one of",
        ),
        (
            {"vary": {"laws.rod_axis": {"choice": ["pd", "pid"]}}},
            r"^vary\.laws\.rod_axis\.choice\[1\]: must be one of",
        ),
        (
            {"vary": {"laws.rod_axis": {"factor": {"uniform": [0, 1]}}}},
            r"factor needs a numeric key",
        ),
        (
            {"vary": {"reference.period": {"uniform": [6, 10]}}},
            r"^vary\.reference\.period: a key of reference type paper, but the base scenario's "
            r"reference is of type hover",
        ),
        (
            {"set": {"plant.m": 0.3}, "vary": {"plant.m": {"grid": [0.2, 0.3]}}},
            r"^set\.plant\.m: also varied",
        ),
        ({"set": {"plant.mass": 0.3}}, r"^set\.plant\.mass: not a key"),
        ({"set": {"plant.m": -1}}, r"^base \(with set\): plant\.m: must be > 0"),
        ({"success": {"position_error": {"max": 0.05}}}, r"^success\.position_error: not a metric"),
        (
            {"success": {"position_error_tail_max_m": {"below": 0.05}}},
            r"^success\.position_error_tail_max_m: expected \{max: X\}",
        ),
        (
            {"success": {"position_error_tail_max_m": {"max": "5 cm"}}},
            r"^success\.position_error_tail_max_m\.max: expected a number",
        ),
        (
            {"cases": 3, "vary": {"plant.m": {"grid": [0.2, 0.3]}}},
            r"^cases: 3 random samples, but nothing is drawn",
        ),
    ],
)
def test_bad_campaigns_are_refused_naming_the_key(keys, match):
    """Each malformed key is refused before any case is built, and the message starts
    with the key's dotted path (the route: the schema's own error format)."""
    with pytest.raises(ScenarioError, match=match):
        campaign(**keys)


def test_the_estimate_is_a_success_metric_only_with_estimation_on():
    """``estimated_m`` (the final rod-mass estimate in summary.json) may be a success
    criterion when the base turns estimation on, and is refused naming the key
    otherwise (route: the schema's error format)."""
    success = {"estimated_m": {"min": 0.294, "max": 0.306}}
    with pytest.raises(ScenarioError, match=r"^success\.estimated_m: not a metric"):
        campaign(success=success)
    robust = {**BASE, "robust": {"estimation": True}}
    camp = mut.load_campaign({"base": robust, "engine": "diagram", "success": success})
    assert camp.success == success


def test_keys_of_a_switch_given_as_true_can_be_varied():
    """A base with ``robust: {estimation: true}`` (on, defaults) lets a campaign vary
    ``robust.estimation.gamma_total``, each case carrying its value (route: the cases'
    scenarios); a switch that is off is refused naming it."""
    base = {**BASE, "robust": {"estimation": True}}
    camp = mut.load_campaign(
        {
            "base": base,
            "engine": "diagram",
            "vary": {"robust.estimation.gamma_total": {"grid": [0.01, 0.1]}},
        }
    )
    gammas = [load_scenario(c.scenario).robust_gains for c in camp.cases()]
    index = ROBUST_FIELDS.index("estimation.gamma_total")
    assert [g[index] for g in gammas] == [0.01, 0.1]
    off = {**BASE, "robust": {"estimation": False}}
    with pytest.raises(ScenarioError, match=r"robust\.estimation\.gamma_total: estimation is off"):
        mut.load_campaign(
            {"base": off, "engine": "diagram", "set": {"robust.estimation.gamma_total": 0.1}}
        )


def test_base_is_required_and_files_are_found_relative_to_the_campaign(tmp_path):
    """A relative base is read beside the campaign file, not in the working folder."""
    with pytest.raises(ScenarioError, match=r"^base: missing"):
        mut.load_campaign({"cases": 1})
    (tmp_path / "sub").mkdir()
    (tmp_path / "base.yaml").write_text(yaml.safe_dump(BASE))
    (tmp_path / "sub" / "c.yaml").write_text("base: ../base.yaml\nengine: diagram\n")
    camp = mut.load_campaign(tmp_path / "sub" / "c.yaml")
    assert camp.name == "c" and camp.base_source == str(tmp_path / "sub" / ".." / "base.yaml")
    (tmp_path / "sub" / "d.yaml").write_text("base: base.yaml\nengine: diagram\n")
    with pytest.raises(ScenarioError, match=r"^base: scenario file not found: .*sub/base\.yaml"):
        mut.load_campaign(tmp_path / "sub" / "d.yaml")


def test_every_case_is_validated_and_bad_cases_are_named():
    """A value that each key accepts alone but that breaks a cross-key check of the
    scenario (a log period longer than the run) is found before anything runs, with
    its case number and value."""
    camp = campaign(vary={"output.log_period": {"grid": [0.01, 5.0]}})
    with pytest.raises(
        ScenarioError,
        match=r"^1 of 2 cases are not valid scenarios: case 1 \(output\.log_period = 5\.0\): "
        r"output\.log_period = 5 s is longer than the run",
    ):
        camp.cases()


def test_unavailable_engine_is_a_clear_error(monkeypatch):
    """The default engine (fused) is refused, naming the key and the way out, when this
    installation lacks it (simulated by the availability probe)."""
    monkeypatch.setattr(mut, "engine_available", lambda engine: engine != "fused")
    with pytest.raises(ScenarioError, match=r"^engine: 'fused' is not available .*engine: diagram"):
        mut.load_campaign({"base": BASE})
    assert mut.load_campaign({"base": BASE, "engine": "diagram"}).engine == "diagram"


def test_real_engine_probe_matches_the_engines_package():
    """The probe agrees with importing the engine module (the independent route)."""
    import importlib

    for engine in ("diagram", "fused"):
        try:
            importlib.import_module(f"rodlift_drake.engines.{engine}")
            present = True
        except ModuleNotFoundError:
            present = False
        assert mut.engine_available(engine) is present


SPEC = {
    "cases": 4,
    "seed": 11,
    "vary": {
        "controller_model.m": {"factor": {"uniform": [0.5, 1.5]}},
        "controller_model.jxy": {"normal": {"mean": 0.007, "std": 0.001, "min": 0.005}},
        "gains.position.kp": {"loguniform": [0.5, 3.0]},
        "laws.rod_axis": {"choice": ["pd", "backstepping"]},
        "initial_state.rod_tilt_deg": {"grid": [0, 10, 20]},
        "plant.J": {"factor": {"grid": [0.5, 2.0]}},
    },
}


def test_same_seed_same_cases_and_crossing():
    """Two loads of one spec give identical cases; another seed other values; the grid
    is the full cross product, each random sample repeated at every grid point."""
    a, b = campaign(**SPEC).cases(), campaign(**SPEC).cases()
    assert [c.scenario for c in a] == [c.scenario for c in b]
    assert len(a) == 4 * 3 * 2 and len({c.key for c in a}) == len(a)
    other = campaign(**{**SPEC, "seed": 12}).cases()
    assert all(
        x.values["controller_model.m"] != y.values["controller_model.m"]
        for x, y in zip(a, other, strict=True)
    )
    for i in range(4):
        block = a[6 * i : 6 * (i + 1)]
        grid = {(c.values["initial_state.rod_tilt_deg"], c.factors["plant.J"]) for c in block}
        assert grid == {(t, f) for t in (0, 10, 20) for f in (0.5, 2.0)}
        assert len({c.values["controller_model.m"] for c in block}) == 1
        assert len({c.values["laws.rod_axis"] for c in block}) == 1


def test_samples_do_not_depend_on_other_parameters_or_on_the_count():
    """Adding a parameter or more samples leaves every other drawn value unchanged."""
    base = {p: d for p, d in SPEC["vary"].items() if p != "gains.position.kp"}
    a = campaign(cases=4, seed=11, vary=base).cases()
    b = campaign(**{**SPEC, "cases": 7}).cases()
    for x, y in zip(a, b[: len(a)], strict=True):
        assert x.values["controller_model.m"] == y.values["controller_model.m"]
        assert x.values["controller_model.jxy"] == y.values["controller_model.jxy"]


def test_factors_multiply_the_base_scenarios_values():
    """A factor case's value is the factor times the base's value, read through
    load_scenario's Params (another route than the resolved mapping), elementwise for
    the inertia vector; the case scenario carries exactly that value."""
    camp = campaign(**SPEC)
    base = load_scenario(BASE)
    for case in camp.cases():
        sc = load_scenario(case.scenario)
        f = case.factors["controller_model.m"]
        # one product on either side (and decimal round trips, exact with repr): an ulp
        assert sc.controller_params.m == pytest.approx(f * base.controller_params.m, rel=1e-15)
        fj = case.factors["plant.J"]
        assert list(sc.plant_params.J) == pytest.approx(
            [fj * j for j in base.plant_params.J], rel=1e-15
        )
        assert sc.gains is not None and sc.engine == "diagram" and sc.name == case.name
        assert case.columns()["controller_model.m:factor"] == f


def test_a_varied_key_whose_default_follows_another_key_still_follows_it():
    """Varying the plant's mass moves the controller's belief too when the base leaves
    controller_model unset, exactly as writing plant.m in the scenario file does."""
    camp = campaign(vary={"plant.m": {"grid": [0.2, 0.4]}})
    for case in camp.cases():
        direct = load_scenario({**BASE, "plant": {"m": case.values["plant.m"]}})
        assert case.scenario["controller_model"]["m"] == direct.controller_params.m


def test_resolved_campaign_gives_the_same_cases():
    """campaign.yaml's content (resolved(), base inline) reloads to identical keys."""
    camp = campaign(**SPEC)
    again = mut.load_campaign(yaml.safe_load(yaml.safe_dump(camp.resolved())))
    assert [c.key for c in again.cases()] == [c.key for c in camp.cases()]


def test_truncated_normal_matches_scipy():
    """The sample mean and standard deviation of 4000 draws of a normal truncated to
    [mean - std, mean + 2 std] agree with scipy.stats.truncnorm's within 4 standard
    errors, and every draw is within the bounds."""
    dist = mut.parse_distribution(
        "x", {"normal": {"mean": 2.0, "std": 0.5, "min": 1.5, "max": 3.0}}
    )
    draws = np.array([dist.draw(np.random.default_rng([5, i])) for i in range(4000)])
    ref = scipy.stats.truncnorm(-1.0, 2.0, loc=2.0, scale=0.5)
    assert draws.min() >= 1.5 and draws.max() <= 3.0
    se = ref.std() / math.sqrt(draws.size)
    assert abs(draws.mean() - ref.mean()) < 4 * se
    assert abs(draws.std() - ref.std()) < 4 * se * 1.5
    assert scipy.stats.kstest(draws, ref.cdf).pvalue > 1e-3


def test_loguniform_and_uniform_match_scipy():
    """Kolmogorov-Smirnov against scipy's loguniform and uniform (p > 1e-3)."""
    for spec, ref in (
        ({"loguniform": [0.01, 10.0]}, scipy.stats.loguniform(0.01, 10.0)),
        ({"uniform": [-2.0, 3.0]}, scipy.stats.uniform(-2.0, 5.0)),
    ):
        dist = mut.parse_distribution("x", spec)
        draws = [dist.draw(np.random.default_rng([9, i])) for i in range(3000)]
        assert scipy.stats.kstest(draws, ref.cdf).pvalue > 1e-3


def test_uniform_cases_stay_in_bounds_and_repeat():
    """Any bounds and seed: every case's value lies in [low, high] and a second build
    gives the same values (hypothesis over the input space)."""
    import hypothesis

    st = hypothesis.strategies

    @hypothesis.settings(max_examples=40, deadline=None)
    @hypothesis.given(
        low=st.floats(-1e3, 1e3),
        width=st.floats(1e-6, 1e3),
        seed=st.integers(0, 2**32 - 1),
        n=st.integers(1, 6),
    )
    def check(low, width, seed, n):
        vary = {"initial_state.tilt_azimuth_deg": {"uniform": [low, low + width]}}
        camp = campaign(cases=n, seed=seed, vary=vary)
        values = [c.values["initial_state.tilt_azimuth_deg"] for c in camp.cases(validate=False)]
        assert all(low <= v <= low + width for v in values)
        again = [c.values["initial_state.tilt_azimuth_deg"] for c in camp.cases(validate=False)]
        assert values == again

    check()


@pytest.mark.parametrize(("k", "n"), [(0, 1), (0, 20), (3, 10), (10, 10), (57, 100), (999, 1000)])
def test_wilson_interval_matches_scipy(k, n):
    """Against scipy.stats.binomtest(...).proportion_ci(method='wilson')."""
    ref = scipy.stats.binomtest(k, n).proportion_ci(confidence_level=0.95, method="wilson")
    low, high = report_mod.wilson_interval(k, n)
    # ~10 roundings of values <= 1, a square root and z's last bit: ~10 eps = 2.2e-15
    # (measured 1.1e-16)
    assert low == pytest.approx(ref.low, abs=5e-15) and high == pytest.approx(ref.high, abs=5e-15)
