"""The scenario schema: every key the loader accepts is documented, and the
documented keys are exactly those the loader accepts.

Independent route: the loader's behaviour on files built from the reference rows
(``rodlift_drake.schema.reference_rows``, what the documentation shows): each
documented key, set to its resolved value, loads; an undocumented key next to it
is refused with the section named."""

from __future__ import annotations

import pytest

from rodlift_drake.errors import ScenarioError
from rodlift_drake.scenario import SCHEMA, load_scenario
from rodlift_drake.schema import Dotted, reference_rows

ROWS = reference_rows(SCHEMA)


def test_every_key_has_a_type_a_default_and_a_meaning():
    assert len(ROWS) > 60
    for row in ROWS:
        assert row["meaning"] and row["type"] and row["default"], row


@pytest.mark.parametrize("problem", ["manipulator", "slung"])
def test_each_documented_key_loads_and_neighbours_are_refused(problem):
    base = load_scenario({"problem": problem, "duration": 2.0}).resolved
    for row in ROWS:
        key, variant = row["key"], row["variant"]
        if key.endswith(".type") or key in ("problem", "duration"):
            continue
        data = {"problem": problem, "duration": 2.0}
        section = key.rsplit(".", 1)[0] if "." in key else ""
        if variant:  # a key of one `type` of a variant section
            data[section.split(".")[0]] = {"type": variant.removeprefix("type ")}
            if variant == "type full":  # its one key is required
                data["initial_state"]["x"] = load_scenario(base).x0.tolist()
        value = Dotted(load_scenario(data).resolved if variant else base).get(key)
        Dotted(data).set(key, value)
        load_scenario(data)
        if section:
            Dotted(data).set(f"{section}.not_a_key", 1)
            with pytest.raises(ScenarioError, match=r"unknown key\(s\) \['not_a_key'\]"):
                load_scenario(data)
