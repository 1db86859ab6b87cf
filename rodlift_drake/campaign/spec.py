"""Campaign files: a base scenario, the parameters to vary and how, and what counts
as success; validated before anything runs, like scenarios.

A campaign is a mapping (YAML)::

    base: ../paper_manipulator_nominal.yaml   # a scenario file (relative to this file) or a mapping
    set: {duration: 10}                       # optional: fixed changes to the base
    cases: 200                                # random samples; grids are crossed with them
    seed: 7
    engine: fused                             # the engine every case runs with
    vary:                                     # dotted paths into the scenario schema
      controller_model.m: {factor: {uniform: [0.5, 1.5]}}
      reference.period: {choice: [6, 8, 10]}
      initial_state.rod_tilt_deg: {grid: [0, 15, 30, 45]}
    success:                                  # all must hold for a case to succeed
      position_error_tail_max_m: {max: 0.05}

Distributions (``DISTRIBUTIONS``): ``uniform: [low, high]``, ``loguniform: [low,
high]`` (0 < low), ``normal: {mean, std, min, max}`` (truncated to [min, max] when
given; ``[mean, std]`` is short for the mapping), ``choice: [values]`` (drawn with
equal probability), ``grid: [values]`` (every value, crossed with every other grid
and with every random sample) and ``factor: DISTRIBUTION`` (the base value
times a number drawn from DISTRIBUTION; elementwise for vectors).

Cases are numbered sample-major: case ``i * G + g`` is random sample ``i`` at
grid point ``g`` of ``G``. The value of a random parameter in sample ``i`` depends
only on (``seed``, ``i``, its dotted path), so adding a parameter or more samples
leaves the others' values unchanged. Each case is the base scenario with the
``set`` and varied values written in (as if written in the scenario file, so keys
whose defaults follow another key still follow it), then validated by
``load_scenario``; its key is a digest of its resolved scenario (everything but
its name), which the results on disk are stored under (the campaign folder
resumes by it).
"""

from __future__ import annotations

import copy
import difflib
import hashlib
import importlib.util
import json
import math
import zlib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from scipy.special import ndtr, ndtri

from rodlift_drake.errors import ScenarioError
from rodlift_drake.schema import (
    Dotted,
    Field,
    Section,
    check_field,
    check_mapping,
    load_yaml,
    plain_data,
    resolve_section,
    walk,
)

#: The distributions of a ``vary`` entry; ``RANDOM`` ones are drawn per sample.
DISTRIBUTIONS = ("uniform", "normal", "loguniform", "choice", "grid", "factor")
RANDOM = ("uniform", "normal", "loguniform", "choice")
#: Bounds of a ``success`` criterion.
BOUNDS = ("max", "min")
#: Scenario keys a campaign may not vary or set: each case's name is the
#: campaign's, and the engine is the campaign's ``engine`` key.
RESERVED = ("name", "engine")
#: Keys ``rodlift sweep`` writes into ``campaign.yaml`` for the record; ignored on load.
RECORD_KEYS = ("versions", "total_cases")

CAMPAIGN_SCHEMA = Section(
    {
        "name": Field(
            "string",
            lambda ctx, _s: ctx.get("_name", "campaign"),
            "name of the campaign: its cases are named NAME-0000, NAME-0001, ...; the "
            "report's title and summary.json's `campaign`",
            default_doc="the file's stem (`campaign` for a mapping)",
        ),
        "description": Field(
            "string", "", "free text, shown under the report's title and kept in campaign.yaml"
        ),
        "cases": Field(
            "integer", 1, "number of random samples (grids are crossed with them)", minimum=1
        ),
        "seed": Field("integer", 0, "seed of the random samples", minimum=0),
        "engine": Field(
            "choice",
            "fused",
            "engine of every case (diagram: the Drake Diagram; fused: one compiled function)",
            choices=("diagram", "fused"),
        ),
    },
    "a robustness campaign",
)
#: Keys validated by hand (a path or mapping, and open-ended mappings of dotted
#: paths): name -> (type, meaning), the table the documentation is generated from.
FREE_KEYS: dict[str, tuple[str, str]] = {
    "base": (
        "string or mapping",
        "the scenario every case starts from, a scenario file (relative to the "
        "campaign file) or a scenario mapping",
    ),
    "set": (
        "mapping",
        "fixed changes to the base, dotted scenario path -> value, written into every case "
        "as if into the scenario file (keys whose defaults follow another key still follow "
        "it); a path may not also be varied, and `name` and `engine` are the campaign's",
    ),
    "vary": (
        "mapping",
        "dotted scenario path -> distribution (one of `DISTRIBUTIONS`); `name` and `engine` "
        "may not be varied",
    ),
    "success": (
        "mapping",
        "summary metric -> `{max: X}` and/or `{min: X}`; a case succeeds when every bound "
        "holds (without `success`, every case that runs to its end succeeds)",
    ),
}
_FREE_KEYS = tuple(FREE_KEYS)
#: What each distribution of a ``vary`` entry means, for the documentation.
DISTRIBUTION_DOCS: dict[str, str] = {
    "uniform": "`[low, high]`, low < high: uniform in [low, high]",
    "normal": "`{mean, std, min, max}` (min and max optional; `[mean, std]` is short for the "
    "mapping): normal, truncated to [min, max]",
    "loguniform": "`[low, high]`, 0 < low < high: log-uniform in [low, high]",
    "choice": "`[values]`: one of the values, each with equal probability",
    "grid": "`[values]`: every value, crossed with every other grid and with every random sample",
    "factor": "a distribution: the base scenario's value times a number drawn from it "
    "(elementwise for vectors)",
}

_NORMAL = Section(
    {
        "mean": Field("number", None, "mean", required=True),
        "std": Field("number", None, "standard deviation", above=0.0, required=True),
        "min": Field("number", -math.inf, "lower bound (truncation)", allow_inf=True),
        "max": Field("number", math.inf, "upper bound (truncation)", allow_inf=True),
    }
)

_PAIR = Field("vector", size=2)


def _scenario_fields() -> dict[str, list[tuple[Field, str]]]:
    from rodlift_drake.scenario_schema import SCHEMA

    fields: dict[str, list[tuple[Field, str]]] = {}
    for path, spec, note in walk(SCHEMA):
        fields.setdefault(path, []).append((spec, note))
    return fields


def engine_available(engine: str) -> bool:
    """Whether this installation of rodlift has ``engine`` (``rodlift_drake.engines.<engine>``)."""
    try:
        return importlib.util.find_spec(f"rodlift_drake.engines.{engine}") is not None
    except (ImportError, ValueError):
        return False


@dataclass(frozen=True)
class Distribution:
    """One ``vary`` entry: ``kind`` in ``DISTRIBUTIONS``; ``args`` its validated
    arguments (pair, normal mapping or list of values); ``inner`` for ``factor``."""

    kind: str
    args: Any = None
    inner: Distribution | None = None

    @property
    def is_grid(self) -> bool:
        return self.kind == "grid" or (self.kind == "factor" and self.inner.kind == "grid")

    @property
    def grid_values(self) -> list[Any]:
        return (self.inner if self.kind == "factor" else self).args

    def draw(self, rng: np.random.Generator) -> Any:
        """One random value (``RANDOM`` kinds, or ``factor`` of one)."""
        if self.kind == "factor":
            return self.inner.draw(rng)
        if self.kind == "uniform":
            low, high = self.args
            return float(low + (high - low) * rng.random())
        if self.kind == "loguniform":
            low, high = self.args
            return float(math.exp(math.log(low) + (math.log(high) - math.log(low)) * rng.random()))
        if self.kind == "normal":
            a = self.args
            # inverse CDF of the normal truncated to [min, max]: exact, one uniform draw
            lo, hi = (
                ndtr((a["min"] - a["mean"]) / a["std"]),
                ndtr((a["max"] - a["mean"]) / a["std"]),
            )
            value = a["mean"] + a["std"] * float(ndtri(lo + (hi - lo) * rng.random()))
            return float(min(max(value, a["min"]), a["max"]))
        if self.kind == "choice":
            return copy.deepcopy(self.args[int(rng.integers(len(self.args)))])
        raise AssertionError(f"{self.kind} is not random")

    def as_yaml(self) -> dict[str, Any]:
        if self.kind == "factor":
            return {"factor": self.inner.as_yaml()}
        return {self.kind: copy.deepcopy(self.args)}


def _check_numbers(where: str, values: list[Any], spec: Field | None) -> list[Any]:
    if spec is None:
        return values
    return [check_field(f"{where}[{i}]", v, spec) for i, v in enumerate(values)]


def parse_distribution(where: str, value: Any, target: Field | None = None) -> Distribution:
    """Validate one distribution (``{kind: arguments}``); ``target`` is the scenario
    key's field when the values are the key's own (not factors)."""
    data = check_mapping(where, value)
    if len(data) != 1 or next(iter(data)) not in DISTRIBUTIONS:
        raise ScenarioError(
            f"{where}: expected one of {list(DISTRIBUTIONS)} as the only key, e.g. "
            f"{{uniform: [0.2, 0.4]}}, got {value!r}"
        )
    kind, args = next(iter(data.items()))
    at = f"{where}.{kind}"
    numeric = target is None or target.kind in ("number", "integer")
    if kind in ("uniform", "loguniform", "normal") and not numeric:
        raise ScenarioError(
            f"{at}: the key takes {target.type_doc()}, not a number; use choice, grid or factor"
        )
    if kind in ("uniform", "loguniform"):
        low, high = check_field(at, args, _PAIR)
        if not low < high:
            raise ScenarioError(f"{at}: expected [low, high] with low < high, got {args!r}")
        if kind == "loguniform" and not low > 0:
            raise ScenarioError(f"{at}: bounds must be > 0, got {args!r}")
        if target is not None:
            _check_numbers(at, [low, high], target)
        return Distribution(kind, (low, high))
    if kind == "normal":
        if isinstance(args, list):
            mean, std = check_field(at, args, _PAIR)
            args = {"mean": mean, "std": std}
        spec = resolve_section(at, args, _NORMAL, {})
        if not spec["min"] < spec["max"]:
            raise ScenarioError(f"{at}: min must be < max, got {spec['min']!r}, {spec['max']!r}")
        if not spec["min"] <= spec["mean"] + 8 * spec["std"] or not (
            spec["max"] >= spec["mean"] - 8 * spec["std"]
        ):
            raise ScenarioError(f"{at}: [min, max] lies more than 8 std from the mean")
        return Distribution(kind, spec)
    if kind in ("choice", "grid"):
        if not isinstance(args, list) or not args:
            raise ScenarioError(f"{at}: expected a non-empty list of values, got {args!r}")
        values = _check_numbers(at, args, target)
        if kind == "grid" and len({json.dumps(v, sort_keys=True) for v in values}) != len(values):
            raise ScenarioError(f"{at}: the grid repeats a value ({values!r})")
        return Distribution(kind, values)
    # factor
    if target is not None and target.kind not in ("number", "integer", "vector"):
        raise ScenarioError(f"{at}: factor needs a numeric key; this one takes {target.type_doc()}")
    inner = parse_distribution(at, args, Field("number"))
    if inner.kind == "factor":
        raise ScenarioError(f"{at}: a factor of a factor; give the factor's distribution directly")
    return Distribution("factor", inner=inner)


@dataclass
class Case:
    """One run of a campaign."""

    index: int
    name: str
    key: str  # digest of the resolved scenario without its name
    values: dict[str, Any]  # dotted path -> the value written into the scenario
    factors: dict[str, float]  # dotted path -> factor, for ``factor`` parameters
    scenario: dict[str, Any]  # the resolved scenario (``Scenario.resolved``)

    def columns(self) -> dict[str, Any]:
        """The case's parameter columns (a factor's under ``PATH:factor``)."""
        row: dict[str, Any] = {}
        for path, value in self.values.items():
            row[path] = value
            if path in self.factors:
                row[f"{path}:factor"] = self.factors[path]
        return row


@dataclass
class Campaign:
    """A validated campaign (see the module doc); ``cases()`` lists its runs."""

    name: str
    description: str
    samples: int
    seed: int
    engine: str
    base: dict[str, Any]  # the base scenario as given (raw mapping)
    base_source: str  # its file, or "inline"
    set: dict[str, Any]
    vary: dict[str, Distribution]
    success: dict[str, dict[str, float]]
    base_resolved: dict[str, Any] = field(default_factory=dict)
    problem: str = ""
    metrics: list[str] = field(default_factory=list)  # the summary's error measures

    @property
    def grid_paths(self) -> list[str]:
        return [p for p, d in self.vary.items() if d.is_grid]

    @property
    def random_paths(self) -> list[str]:
        return [p for p, d in self.vary.items() if not d.is_grid]

    @property
    def grid_size(self) -> int:
        return int(np.prod([len(self.vary[p].grid_values) for p in self.grid_paths], dtype=int))

    @property
    def total_cases(self) -> int:
        return self.samples * self.grid_size

    def resolved(self) -> dict[str, Any]:
        """The campaign as a mapping with everything explicit (the base inline):
        ``load_campaign`` of it gives the same cases."""
        return {
            "name": self.name,
            "description": self.description,
            "base": copy.deepcopy(self.base),
            "set": copy.deepcopy(self.set),
            "cases": self.samples,
            "seed": self.seed,
            "engine": self.engine,
            "vary": {p: d.as_yaml() for p, d in self.vary.items()},
            "success": copy.deepcopy(self.success),
        }

    def _sample(self, i: int) -> dict[str, Any]:
        out = {}
        for path in self.random_paths:
            rng = np.random.default_rng([self.seed, i, zlib.crc32(path.encode())])
            out[path] = self.vary[path].draw(rng)
        return out

    def _grid_points(self) -> list[dict[str, Any]]:
        points: list[dict[str, Any]] = [{}]
        for path in self.grid_paths:
            points = [{**pt, path: v} for pt in points for v in self.vary[path].grid_values]
        return points

    def cases(self, validate: bool = True) -> list[Case]:
        """Every case, in order; with ``validate``, each is checked by
        ``load_scenario`` and a ``ScenarioError`` names the bad ones."""
        from rodlift_drake.scenario import load_scenario

        out, bad = [], []
        width = max(4, len(str(self.total_cases - 1)))
        grid = self._grid_points()
        for i in range(self.samples):
            drawn = self._sample(i)
            for g, point in enumerate(grid):
                index = i * len(grid) + g
                picked = {p: drawn[p] if p in drawn else point[p] for p in self.vary}
                values, factors = {}, {}
                for path, raw in picked.items():
                    if self.vary[path].kind == "factor":
                        factors[path] = float(raw)
                        base = path_get(self.base_resolved, path)
                        values[path] = (
                            [float(raw * b) for b in base]
                            if isinstance(base, list)
                            else float(raw * base)
                        )
                    else:
                        values[path] = raw
                name = f"{self.name}-{index:0{width}d}"
                data = copy.deepcopy(self.base)
                for path, value in {**self.set, **values}.items():
                    path_set(data, path, copy.deepcopy(value))
                data["name"] = name
                data["engine"] = self.engine
                try:
                    resolved = load_scenario(data).resolved if validate else data
                except ScenarioError as exc:
                    shown = ", ".join(f"{p} = {v!r}" for p, v in values.items())
                    bad.append(f"case {index} ({shown}): {exc}")
                    continue
                out.append(Case(index, name, case_key(resolved), values, factors, resolved))
        if bad:
            more = f" (and {len(bad) - 5} more)" if len(bad) > 5 else ""
            raise ScenarioError(
                f"{len(bad)} of {self.total_cases} cases are not valid scenarios{more}: "
                + "; ".join(bad[:5])
            )
        return out


def case_key(resolved: dict[str, Any]) -> str:
    """The key results are stored under: a digest of the resolved scenario without its
    name (the same run has the same key whatever its number in the campaign)."""
    data = {k: v for k, v in resolved.items() if k != "name"}
    text = json.dumps(data, sort_keys=True, separators=(",", ":"), allow_nan=True)
    return hashlib.sha256(text.encode()).hexdigest()[:20]


def path_get(data: dict[str, Any], path: str) -> Any:
    """The value at a dotted path; a part that is a number indexes a list
    (``reference.points.1.p.0``). ``KeyError`` if there is none."""
    node: Any = data
    for part in path.split("."):
        if isinstance(node, list) and part.isdigit() and int(part) < len(node):
            node = node[int(part)]
        elif isinstance(node, dict) and part in node:
            node = node[part]
        else:
            raise KeyError(path)
    return node


def path_set(data: dict[str, Any], path: str, value: Any) -> None:
    """Write ``value`` at a dotted path, as ``Dotted.set`` does (missing sections are
    created); a part that is a number indexes a list, which must already hold that
    entry (``reference.points.1.p.0``: the second point's x)."""
    parts = path.split(".")
    if not any(part.isdigit() for part in parts):
        Dotted(data).set(path, value)
        return
    node: Any = data
    for i, part in enumerate(parts):
        here, last = ".".join(parts[:i]), i == len(parts) - 1
        if isinstance(node, list):
            if not (part.isdigit() and int(part) < len(node)):
                raise ScenarioError(f"{path}: {here} has {len(node)} entries, none numbered {part}")
            key: Any = int(part)
        elif isinstance(node, dict):
            key = part
            if not last and node.get(part) is None:
                raise ScenarioError(f"{path}: {here}.{part} is not given in the scenario")
        else:
            raise ScenarioError(f"{path}: {here} is neither a section nor a list")
        if last:
            node[key] = value
        else:
            node = node[key]


def _entry_target(path: str, fields: dict[str, list[tuple[Field, str]]]) -> tuple[str, Field]:
    """A path into a list of records (``reference.points.1.p.0``): the records key
    (``reference.points``) and the field of the value the path sets (a number, here)."""
    parts = path.split(".")
    for cut in range(len(parts) - 1, 0, -1):
        head = ".".join(parts[:cut])
        records = next((f for f, _ in fields.get(head, []) if f.kind == "records"), None)
        if records is not None:
            break
    else:
        raise KeyError(path)
    rest = parts[cut:]
    entry = records.item.keys.get(rest[1]) if len(rest) >= 2 and rest[0].isdigit() else None
    form = f"{head}.<index>.<{'|'.join(records.item.keys)}>[.<component>]"
    if entry is None or len(rest) > 3:
        raise ScenarioError(f"{path}: a path into {head} has the form {form}")
    if len(rest) == 2:
        return head, entry
    if entry.kind != "vector" or not (rest[2].isdigit() and int(rest[2]) < entry.size):
        raise ScenarioError(f"{path}: {head}.<index>.{rest[1]} has no component {rest[2]}")
    return head, Field("number")


def _check_path(
    where: str, path: Any, fields: dict[str, list[tuple[Field, str]]]
) -> tuple[str, Field]:
    """The schema key ``path`` names and the field of its value (a path into a list
    of records names the records key; its value is an entry's key or component)."""
    if not isinstance(path, str) or not path:
        raise ScenarioError(f"{where}: keys are dotted scenario paths, got {path!r}")
    if path in RESERVED:
        raise ScenarioError(
            f"{where}.{path}: set by the campaign (each case's name; the campaign's engine key)"
        )
    if path in fields:
        return path, fields[path][0][0]
    try:
        return _entry_target(path, fields)
    except ScenarioError as exc:
        raise ScenarioError(f"{where}.{exc}") from exc
    except KeyError:
        near = difflib.get_close_matches(path, list(fields), n=3)
        hint = f"; did you mean {', '.join(near)}?" if near else ""
        raise ScenarioError(f"{where}.{path}: not a key of the scenario schema{hint}") from None


def _check_variant(
    where: str, path: str, notes: list[str], given: set[str], base: dict, shown: str = ""
) -> None:
    """A key of one variant (``type paper``) needs the base to be of that type (the
    error names ``shown``, the path as given, if it reaches into the key's list)."""
    kinds = {n.split(" ", 1)[1] for n in notes if n.startswith("type ")}
    if not kinds:
        return
    section = path.rsplit(".", 1)[0]
    if f"{section}.type" in given:
        return
    try:
        current = path_get(base, f"{section}.type")
    except KeyError:
        return
    if current not in kinds:
        raise ScenarioError(
            f"{where}.{shown or path}: a key of {section} type {' or '.join(sorted(kinds))}, "
            f"but the base scenario's {section} is of type {current}"
        )


def _read_base(value: Any, folder: Path | None) -> tuple[dict[str, Any], str]:
    if isinstance(value, str):
        path = Path(value)
        if not path.is_absolute() and folder is not None:
            path = folder / path
        if not path.is_file():
            raise ScenarioError(f"base: scenario file not found: {path}")
        data = load_yaml(path)
        if not isinstance(data, dict):
            raise ScenarioError(f"base: {path}: expected a mapping of keys")
        data.setdefault("name", path.stem)
        from rodlift_drake.scenario import anchor_reference_file

        anchor_reference_file(data, path.parent)
        return data, str(path)
    if isinstance(value, dict):
        return copy.deepcopy(value), "inline"
    raise ScenarioError(
        f"base: expected a scenario file (a path) or a scenario mapping, got {value!r}"
    )


def _summary_metric_names(base_resolved: dict[str, Any]) -> list[str]:
    """The numeric metrics every run summary carries, by asking ``summary_metrics``
    on two samples of the base's initial state (no run); with the robust estimate
    on, also the estimates' final values (``estimated_m``, ``estimated_k``)."""
    from rodlift_drake.metrics import summary_metrics
    from rodlift_drake.result import estimate_names
    from rodlift_drake.scenario import load_scenario

    sc = load_scenario(base_resolved)
    times = np.array([0.0, sc.duration])
    x = np.column_stack([sc.x0, sc.x0])
    jets = np.column_stack([sc.reference.jet_vector(sc.problem, float(t)) for t in times])
    _, metrics = summary_metrics(sc.problem, sc.plant_params, times, x, jets)
    return [*metrics, "lyapunov_final", *estimate_names(sc.problem, sc.robust)]


def load_campaign(
    campaign: str | Path | dict[str, Any],
    check_engine: bool = True,
    overrides: dict[str, Any] | None = None,
) -> Campaign:
    """Parse and validate a campaign (a YAML path or a mapping; see the module doc).

    Parameters
    ----------
    campaign
        The campaign file, or its content as a mapping (a relative ``base`` is then
        relative to the working folder).
    check_engine
        Refuse an engine this installation does not have.
    overrides
        Top-level keys (``cases``, ``seed``, ``engine``, ...) that replace the file's.

    Returns
    -------
    Campaign
        The validated campaign; ``Campaign.cases()`` lists (and validates) its runs.

    Raises
    ------
    ScenarioError
        Naming the key at fault: unknown keys, bad distributions, dotted paths
        that are not scenario keys, an unknown success metric, an unavailable engine.

    Examples
    --------
    >>> c = load_campaign({"base": {"problem": "manipulator", "duration": 1.0},
    ...                    "engine": "diagram", "cases": 3,
    ...                    "vary": {"controller_model.m": {"factor": {"uniform": [0.5, 1.5]}},
    ...                             "initial_state.rod_tilt_deg": {"grid": [0, 30]}}})
    >>> c.total_cases
    6
    """
    folder: Path | None = None
    name = "campaign"
    if isinstance(campaign, (str, Path)):
        path = Path(campaign)
        if not path.is_file():
            raise ScenarioError(f"campaign file not found: {path}")
        data = load_yaml(path)
        folder, name = path.parent, path.stem
    else:
        data = plain_data(campaign)
    data = check_mapping("", data)
    data = {k: v for k, v in data.items() if k not in RECORD_KEYS}
    data.update({k: v for k, v in (overrides or {}).items() if v is not None})
    allowed = sorted([*CAMPAIGN_SCHEMA.keys, *_FREE_KEYS])
    unknown = sorted(set(data) - set(allowed))
    if unknown:
        raise ScenarioError(f"unknown key(s) {unknown}; allowed: {allowed}")
    if "base" not in data:
        raise ScenarioError("base: missing (required): a scenario file or mapping")
    plain = {k: v for k, v in data.items() if k in CAMPAIGN_SCHEMA.keys}
    res = resolve_section("", plain, CAMPAIGN_SCHEMA, {"_name": name})
    if check_engine and not engine_available(res["engine"]):
        raise ScenarioError(
            f"engine: {res['engine']!r} is not available in this installation of rodlift "
            f"(no module rodlift_drake.engines.{res['engine']}); use engine: diagram"
        )
    base, source = _read_base(data["base"], folder)
    fields = _scenario_fields()
    settings = check_mapping("set", data.get("set"))
    vary_raw = check_mapping("vary", data.get("vary"))
    given = set(settings) | set(vary_raw)
    for path in settings:
        _check_path("set", path, fields)
        if path in vary_raw:
            raise ScenarioError(f"set.{path}: also varied (vary.{path}); keep one")
    from rodlift_drake.scenario import load_scenario

    base_with_set = copy.deepcopy(base)
    for path, value in settings.items():
        try:
            path_set(base_with_set, path, copy.deepcopy(value))
        except ScenarioError as exc:
            raise ScenarioError(f"set.{exc}") from exc
    base_with_set["engine"] = res["engine"]
    try:
        base_resolved = load_scenario(base_with_set).resolved
    except ScenarioError as exc:
        raise ScenarioError(f"base{' (with set)' if settings else ''}: {exc}") from exc
    vary: dict[str, Distribution] = {}
    for path, spec in vary_raw.items():
        key, target = _check_path("vary", path, fields)
        _check_variant("vary", key, [n for _, n in fields[key]], given, base_resolved, path)
        if key != path:  # into a list: its entry must exist in the base
            try:
                path_get(base_resolved, path)
            except KeyError:
                raise ScenarioError(
                    f"vary.{path}: the base scenario has no such entry (its {key} has "
                    f"{len(path_get(base_resolved, key) or [])} entries; an omitted vector "
                    "is varied whole)"
                ) from None
        dist = parse_distribution(f"vary.{path}", spec, target)
        if dist.kind == "factor":
            base_value = path_get(base_resolved, path)
            if isinstance(base_value, bool) or not isinstance(base_value, (int, float, list)):
                raise ScenarioError(
                    f"vary.{path}.factor: the base scenario's value {base_value!r} is not a number"
                )
        vary[path] = dist
    success_raw = check_mapping("success", data.get("success"))
    metrics = _summary_metric_names(base_resolved)
    success: dict[str, dict[str, float]] = {}
    for metric, bound in success_raw.items():
        if metric not in metrics:
            near = difflib.get_close_matches(str(metric), metrics, n=3)
            hint = f"; did you mean {', '.join(near)}?" if near else f"; known: {metrics}"
            raise ScenarioError(f"success.{metric}: not a metric of the run summary{hint}")
        spec = check_mapping(f"success.{metric}", bound)
        if not spec or set(spec) - set(BOUNDS):
            raise ScenarioError(
                f"success.{metric}: expected {{max: X}} and/or {{min: X}}, got {bound!r}"
            )
        success[metric] = {
            k: float(check_field(f"success.{metric}.{k}", v, Field("number", allow_inf=True)))
            for k, v in spec.items()
        }
    camp = Campaign(
        name=res["name"],
        description=res["description"],
        samples=res["cases"],
        seed=res["seed"],
        engine=res["engine"],
        base=base,
        base_source=source,
        set=settings,
        vary=vary,
        success=success,
        base_resolved=base_resolved,
        problem=base_resolved["problem"],
        metrics=metrics,
    )
    if not camp.random_paths and camp.samples > 1:
        raise ScenarioError(
            f"cases: {camp.samples} random samples, but nothing is drawn at random "
            "(only grids): every sample would repeat the grid; set cases: 1"
        )
    return camp


__all__ = [
    "BOUNDS",
    "CAMPAIGN_SCHEMA",
    "DISTRIBUTIONS",
    "DISTRIBUTION_DOCS",
    "FREE_KEYS",
    "Campaign",
    "Case",
    "Distribution",
    "case_key",
    "engine_available",
    "load_campaign",
    "parse_distribution",
]
