"""A small declarative schema for YAML files (scenarios, campaigns): each key's type,
default, unit, allowed values and meaning, in one table that the loader validates
against and the documentation is generated from.

Types are strict: a boolean is ``true``/``false`` (never the strings ``"false"`` or
``"no"``, never a number), a number is an integer or a float (never a boolean or a
string), no number may be NaN, and infinity only where a key allows it. Unknown
keys are errors. Every error is a ``ScenarioError`` whose message starts with the
dotted path of the key at fault.
"""

from __future__ import annotations

import math
import re
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml

from rodlift_drake.errors import ScenarioError


class _Loader(yaml.SafeLoader):
    """YAML with the 1.2 core schema's scalars: only ``true``/``false`` are booleans
    (``yes``, ``no``, ``on``, ``off`` stay strings, so they are refused where a
    boolean is expected), and ``1e-10`` is a number as in JSON."""


_Loader.yaml_implicit_resolvers = {
    k: [(tag, rx) for tag, rx in v if tag != "tag:yaml.org,2002:bool"]
    for k, v in yaml.SafeLoader.yaml_implicit_resolvers.items()
}
_Loader.add_implicit_resolver(
    "tag:yaml.org,2002:bool", re.compile(r"^(?:true|True|TRUE|false|False|FALSE)$"), list("tTfF")
)
_Loader.add_implicit_resolver(
    "tag:yaml.org,2002:float",
    re.compile(r"^[-+]?(?:[0-9][0-9_]*)(?:\.[0-9_]*)?[eE][-+]?[0-9]+$"),
    list("-+0123456789"),
)


def load_yaml(path: str | Path) -> Any:
    """The content of a YAML file (see ``_Loader``); ``ScenarioError`` if unreadable."""
    path = Path(path)
    try:
        return yaml.load(path.read_text(), Loader=_Loader)  # noqa: S506 (a SafeLoader)
    except (yaml.YAMLError, UnicodeDecodeError, OSError) as exc:
        raise ScenarioError(f"{path}: not valid YAML: {exc}") from exc


#: A default is a value, or a function (context, siblings) -> value where it depends
#: on keys validated before it (the problem, the laws), documented by ``default_doc``.
Default = Any | Callable[[dict[str, Any], dict[str, Any]], Any]


@dataclass(frozen=True)
class Field:
    """One key: ``kind`` is "number", "integer", "boolean", "string", "choice",
    "vector" (``size`` numbers; ``size=None``: one or more) or "records" (a list of
    mappings, each validated against ``item``; the entries' paths are ``key.0``,
    ``key.1``, ...)."""

    kind: str
    default: Default = None
    doc: str = ""
    unit: str = ""
    choices: tuple[str, ...] = ()
    size: int | None = None
    minimum: float | None = None  # inclusive
    above: float | None = None  # exclusive lower bound
    below: float | None = None  # exclusive upper bound
    allow_inf: bool = False
    required: bool = False
    default_doc: str = ""  # for defaults that depend on other keys
    item: Section | None = None  # kind "records": the keys of each entry

    def type_doc(self) -> str:
        """The type as the documentation shows it."""
        if self.kind == "records":
            return "list of mappings with keys " + ", ".join(f"`{k}`" for k in self.item.keys)
        if self.kind == "vector":
            return f"list of {self.size} numbers" if self.size else "list of numbers"
        if self.kind == "choice":
            return "one of " + ", ".join(f"`{c}`" for c in self.choices)
        return self.kind

    def range_doc(self) -> str:
        parts = []
        if self.minimum is not None:
            parts.append(f">= {self.minimum:g}")
        if self.above is not None:
            parts.append(f"> {self.above:g}")
        if self.below is not None:
            parts.append(f"< {self.below:g}")
        if self.allow_inf:
            parts.append("``.inf`` allowed")
        return ", ".join(parts)


@dataclass(frozen=True)
class Section:
    """A mapping of keys (each a ``Field``, a nested ``Section``, a ``Switch`` or a
    ``Variant``)."""

    keys: dict[str, Field | Section | Switch | Variant | Optional]
    doc: str = ""


@dataclass(frozen=True)
class Switch:
    """A part that is off or on: ``false``, ``true`` (on, every key at its default) or
    a mapping of its keys (on unless ``enabled: false``); resolves to the mapping
    with ``enabled``."""

    keys: dict[str, Field]
    doc: str = ""

    def section(self) -> Section:
        return Section({"enabled": Field("boolean", False, "whether the part is on"), **self.keys})


@dataclass(frozen=True)
class Optional:
    """A section that is absent unless given: absent (or ``null``) it stays out of the
    resolved mapping altogether, so that a file without it resolves exactly as before
    the section existed; given (a mapping), it resolves like ``section``."""

    section: Section
    doc: str = ""


@dataclass(frozen=True)
class Variant:
    """A section whose ``type`` key selects one of several key sets."""

    variants: dict[str, Section]
    default: str
    doc: str = ""


def plain_data(value: Any) -> Any:
    """``value`` with numpy's scalars and arrays as Python's numbers, booleans and lists
    (mappings given from Python often hold them), tuples as lists; anything else as it
    is, for the checks to judge."""
    import numpy as np

    if isinstance(value, Mapping):
        return {k: plain_data(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [plain_data(v) for v in value]
    if isinstance(value, np.ndarray):
        return plain_data(value.tolist())
    if isinstance(value, np.generic):
        return value.item()
    return value


def _type_name(value: Any) -> str:
    if value is None:
        return "nothing (null)"
    return {bool: "a boolean", str: "a string", list: "a list", dict: "a mapping"}.get(
        type(value), type(value).__name__
    )


def check_number(path: str, value: Any, spec: Field) -> float | int:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ScenarioError(f"{path}: expected a number, got {_type_name(value)} {value!r}")
    if spec.kind == "integer":
        if isinstance(value, float) and not value.is_integer():
            raise ScenarioError(f"{path}: expected a whole number, got {value!r}")
        value = int(value)
    if isinstance(value, float) and math.isnan(value):
        raise ScenarioError(f"{path}: must be a number, got NaN")
    if isinstance(value, float) and math.isinf(value) and not spec.allow_inf:
        raise ScenarioError(f"{path}: must be finite, got {value!r}")
    if spec.minimum is not None and not value >= spec.minimum:
        raise ScenarioError(f"{path}: must be >= {spec.minimum:g}, got {value!r}")
    if spec.above is not None and not value > spec.above:
        raise ScenarioError(f"{path}: must be > {spec.above:g}, got {value!r}")
    if spec.below is not None and not value < spec.below:
        raise ScenarioError(f"{path}: must be < {spec.below:g}, got {value!r}")
    return value


def check_field(path: str, value: Any, spec: Field) -> Any:
    """The validated value of one key (vectors become lists of floats)."""
    if spec.kind in ("number", "integer"):
        return check_number(path, value, spec)
    if spec.kind == "boolean":
        if not isinstance(value, bool):
            raise ScenarioError(
                f"{path}: expected true or false, got {_type_name(value)} {value!r}"
            )
        return value
    if spec.kind == "string":
        if not isinstance(value, str):
            raise ScenarioError(f"{path}: expected a string, got {_type_name(value)} {value!r}")
        return value
    if spec.kind == "choice":
        if not isinstance(value, str) or value not in spec.choices:
            raise ScenarioError(
                f"{path}: must be one of {list(spec.choices)}, got {_type_name(value)} {value!r}"
            )
        return value
    if spec.kind == "vector":
        if not isinstance(value, (list, tuple)):
            raise ScenarioError(
                f"{path}: expected a {spec.type_doc()}, got {_type_name(value)} {value!r}"
            )
        if spec.size is None and not value:
            raise ScenarioError(f"{path}: expected a list of numbers, got an empty list")
        if spec.size is not None and len(value) != spec.size:
            raise ScenarioError(
                f"{path}: expected {spec.size} numbers, got {len(value)} ({value!r})"
            )
        item = Field("number", allow_inf=False)
        return [float(check_number(f"{path}[{i}]", v, item)) for i, v in enumerate(value)]
    if spec.kind == "records":
        if not isinstance(value, (list, tuple)):
            raise ScenarioError(f"{path}: expected a list of mappings, got {_type_name(value)}")
        return [resolve_section(f"{path}.{i}", v, spec.item, {}) for i, v in enumerate(value)]
    raise AssertionError(f"unknown field kind {spec.kind!r}")


def check_mapping(path: str, value: Any) -> dict:
    if value is None:
        return {}
    if not isinstance(value, Mapping):
        raise ScenarioError(f"{path}: expected a mapping, got {_type_name(value)} {value!r}")
    bad = [k for k in value if not isinstance(k, str)]
    if bad:
        raise ScenarioError(f"{path}: keys must be names, got {bad[0]!r}")
    return dict(value)


def resolve_section(
    path: str, value: Any, spec: Section, context: dict[str, Any]
) -> dict[str, Any]:
    """Validate ``value`` against ``spec`` and fill in every default. ``context``
    is what defaults may depend on (e.g. ``problem``)."""
    data = check_mapping(path, value)
    unknown = sorted(set(data) - set(spec.keys))
    if unknown:
        raise ScenarioError(
            f"{path}: unknown key(s) {unknown}; allowed: {sorted(spec.keys)}"
            if path
            else f"unknown key(s) {unknown}; allowed: {sorted(spec.keys)}"
        )
    out: dict[str, Any] = {}
    for key, sub in spec.keys.items():
        where = f"{path}.{key}" if path else key
        if isinstance(sub, Section):
            out[key] = resolve_section(where, data.get(key), sub, {**context, **out})
        elif isinstance(sub, Switch):
            value = data.get(key)
            if isinstance(value, bool) or value is None:
                value = {"enabled": bool(value)}
            elif isinstance(value, Mapping):
                value = {"enabled": True, **value}
            out[key] = resolve_section(where, value, sub.section(), {**context, **out})
        elif isinstance(sub, Variant):
            out[key] = resolve_variant(where, data.get(key), sub, {**context, **out})
        elif isinstance(sub, Optional):
            if data.get(key) is not None:
                out[key] = resolve_section(where, data[key], sub.section, {**context, **out})
        elif key in data and data[key] is not None:
            out[key] = check_field(where, data[key], sub)
        elif sub.required:
            raise ScenarioError(f"{where}: missing (required)")
        else:
            default = sub.default(context, out) if callable(sub.default) else sub.default
            out[key] = default
    return out


def resolve_variant(path: str, value: Any, spec: Variant, context: dict[str, Any]) -> dict:
    data = check_mapping(path, value)
    kind = data.get("type", spec.default)
    if not isinstance(kind, str) or kind not in spec.variants:
        raise ScenarioError(
            f"{path}.type: must be one of {sorted(spec.variants)}, got {_type_name(kind)} {kind!r}"
        )
    rest = {k: v for k, v in data.items() if k != "type"}
    section = spec.variants[kind]
    unknown = sorted(set(rest) - set(section.keys))
    if unknown:
        raise ScenarioError(
            f"{path} (type {kind}): unknown key(s) {unknown}; allowed: "
            f"{sorted(['type', *section.keys])}"
        )
    return {"type": kind, **resolve_section(path, rest, section, context)}


def walk(spec: Section, prefix: str = "") -> list[tuple[str, Field, str]]:
    """Every key of ``spec`` as (dotted path, field, note), variants expanded with a
    note naming the ``type`` they belong to."""
    rows: list[tuple[str, Field, str]] = []
    for key, sub in spec.keys.items():
        path = f"{prefix}.{key}" if prefix else key
        if isinstance(sub, Section):
            rows += walk(sub, path)
        elif isinstance(sub, Switch):
            rows += [(p, f, "") for p, f, _ in walk(sub.section(), path)]
        elif isinstance(sub, Optional):
            rows += [(p, f, note or "optional") for p, f, note in walk(sub.section, path)]
        elif isinstance(sub, Variant):
            rows.append(
                (
                    f"{path}.type",
                    Field("choice", sub.default, sub.doc, choices=tuple(sub.variants)),
                    "",
                )
            )
            for kind, section in sub.variants.items():
                rows += [(p, f, f"type {kind}") for p, f, _ in walk(section, path)]
        else:
            rows.append((path, sub, ""))
    return rows


@dataclass
class Dotted:
    """Get and set values in nested mappings by dotted path (``"gains.position.kp"``)."""

    data: dict[str, Any] = field(default_factory=dict)

    def get(self, path: str) -> Any:
        node: Any = self.data
        for part in path.split("."):
            if not isinstance(node, Mapping) or part not in node:
                raise KeyError(path)
            node = node[part]
        return node

    def set(self, path: str, value: Any) -> None:
        parts = path.split(".")
        node = self.data
        for part in parts[:-1]:
            nxt = node.get(part)
            if nxt is None or nxt is True:  # a switch given as true: on, with defaults
                nxt = node[part] = {}
            elif nxt is False:
                raise ScenarioError(f"{path}: {part} is off (false); turn it on to set its keys")
            elif not isinstance(nxt, dict):
                raise ScenarioError(f"{path}: {part} is not a section")
            node = nxt
        node[parts[-1]] = value


def reference_rows(spec: Section) -> list[dict[str, str]]:
    """One row per key of ``spec`` for the reference documentation: the dotted key,
    the variant it belongs to, its type, default, allowed range, unit and meaning."""
    rows = []
    for path, f, note in walk(spec):
        if f.required:
            default = "required"
        elif callable(f.default):
            default = f.default_doc  # prose: it depends on other keys
        elif f.default is None:
            default = "none"
        elif f.default == "":
            default = '`""`'
        else:
            default = f"`{f.default if isinstance(f.default, str) else repr(f.default)}`"
        rows.append(
            {
                "key": path,
                "variant": note,
                "type": f.type_doc(),
                "default": default,
                "range": f.range_doc(),
                "unit": f.unit,
                "meaning": f.doc,
            }
        )
    return rows
