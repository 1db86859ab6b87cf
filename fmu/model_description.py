"""``modelDescription.xml`` of a rodlift FMU (FMI 2.0: ``model_description``; FMI 3.0:
``model_description3`` and ``build_description3``), and the generated C configuration
(``rodlift_config.h``) with the same variable table."""

from __future__ import annotations

import xml.etree.ElementTree as ET

from rodlift_fmu.variables import (
    CHECK,
    ROLE,
    UNIT_DEFINITIONS,
    VARIABILITY,
    Layout,
    Variable,
    Variable3,
    fmi3_variables,
)

LOG_CATEGORIES = {
    "logStatusWarning": "warnings (Warning, Discard)",
    "logStatusError": "errors: refused calls and values, failed evaluations (on by default)",
    "logCalls": "trace of the main API calls (debug logging)",
}


def _num(value: float) -> str:
    return repr(float(value))


def _deps(indices: set[int] | list[int]) -> str:
    return " ".join(str(i) for i in sorted(set(indices)))


def model_description(
    layout: Layout,
    *,
    model_identifier: str,
    guid: str,
    description: str,
    version: str,
    generation_tool: str,
    source_files: list[str],
    stop_time: float,
    step_size: float,
    output_dependencies: dict[str, set[int]],
    derivative_dependencies: dict[str, set[int]],
    initial_dependencies: dict[str, set[int]],
) -> str:
    """The XML text. Dependencies are given per variable name as sets of
    1-based ScalarVariable indices."""
    root = ET.Element(
        "fmiModelDescription",
        {
            "fmiVersion": "2.0",
            "modelName": model_identifier,
            "guid": guid,
            "description": description,
            "author": "rodlift",
            "version": version,
            "generationTool": generation_tool,
            "variableNamingConvention": "structured",
            "numberOfEventIndicators": "0",
        },
    )
    common = {
        "modelIdentifier": model_identifier,
        "needsExecutionTool": "false",
        "canBeInstantiatedOnlyOncePerProcess": "false",
        "canNotUseMemoryManagementFunctions": "false",
        "canGetAndSetFMUstate": "true",
        "canSerializeFMUstate": "true",
        "providesDirectionalDerivative": "true",
    }
    me = ET.SubElement(
        root, "ModelExchange", {**common, "completedIntegratorStepNotNeeded": "true"}
    )
    cs = ET.SubElement(
        root,
        "CoSimulation",
        {
            **common,
            "canHandleVariableCommunicationStepSize": "true",
            "canInterpolateInputs": "false",
            "maxOutputDerivativeOrder": "0",
            "canRunAsynchronuously": "false",
        },
    )
    for element in (me, cs):
        files = ET.SubElement(element, "SourceFiles")
        for name in source_files:
            ET.SubElement(files, "File", {"name": name})
    _units_and_logs(root, {v.unit for v in layout.variables if v.unit})
    ET.SubElement(
        root,
        "DefaultExperiment",
        {"startTime": "0.0", "stopTime": _num(stop_time), "stepSize": _num(step_size)},
    )
    mv = ET.SubElement(root, "ModelVariables")
    by_name = layout.by_name()
    for v in layout.variables:
        attrs = {
            "name": v.name,
            "valueReference": str(v.vr),
            "description": v.description,
            "causality": v.causality,
            "variability": v.variability,
        }
        if v.initial is not None:
            attrs["initial"] = v.initial
        sv = ET.SubElement(mv, "ScalarVariable", attrs)
        tattrs: dict[str, str] = {}
        if v.type == "Real":
            if v.start is not None:
                tattrs["start"] = _num(v.start)
            if v.unit:
                tattrs["unit"] = v.unit
            if v.derivative_of is not None:
                tattrs["derivative"] = str(by_name[v.derivative_of].index)
        elif v.start is not None:
            tattrs["start"] = "true" if v.start else "false"
        ET.SubElement(sv, v.type, tattrs)
    ms = ET.SubElement(root, "ModelStructure")
    outs = ET.SubElement(ms, "Outputs")
    for v in layout.variables:
        if v.role == "output":
            ET.SubElement(
                outs,
                "Unknown",
                {"index": str(v.index), "dependencies": _deps(output_dependencies[v.name])},
            )
    ders = [v for v in layout.variables if v.role == "derivative"]
    if ders:
        el = ET.SubElement(ms, "Derivatives")
        for v in ders:
            ET.SubElement(
                el,
                "Unknown",
                {"index": str(v.index), "dependencies": _deps(derivative_dependencies[v.name])},
            )
    init = ET.SubElement(ms, "InitialUnknowns")
    for v in sorted(
        (v for v in layout.variables if v.role in ("output", "derivative")), key=lambda v: v.index
    ):
        ET.SubElement(
            init,
            "Unknown",
            {"index": str(v.index), "dependencies": _deps(initial_dependencies[v.name])},
        )
    return _xml(root)


def _xml(root: ET.Element) -> str:
    ET.indent(root, space="  ")
    return '<?xml version="1.0" encoding="UTF-8"?>\n' + ET.tostring(root, encoding="unicode") + "\n"


def _units_and_logs(root: ET.Element, units_used: set[str]) -> None:
    units = ET.SubElement(root, "UnitDefinitions")
    for name in sorted(units_used):
        unit = ET.SubElement(units, "Unit", {"name": name})
        ET.SubElement(unit, "BaseUnit", {k: str(e) for k, e in UNIT_DEFINITIONS[name].items()})
    cats = ET.SubElement(root, "LogCategories")
    for name, desc in LOG_CATEGORIES.items():
        ET.SubElement(cats, "Category", {"name": name, "description": desc})


def model_description3(
    layout: Layout,
    *,
    model_identifier: str,
    token: str,
    description: str,
    version: str,
    generation_tool: str,
    stop_time: float,
    step_size: float,
    output_dependencies: dict[str, set[int]],
    derivative_dependencies: dict[str, set[int]],
    initial_dependencies: dict[str, set[int]],
    arrays: bool = True,
) -> str:
    """The FMI 3.0 XML text: the layout grouped into arrays (``fmi3_variables``).
    Dependencies are given as for FMI 2.0 (per FMI 2.0 name, 1-based ScalarVariable
    indices) and mapped to the FMI 3.0 variables (value references) holding them."""
    groups = fmi3_variables(layout, arrays)
    group_of = {v.name: g for g in groups for v in g.elements}
    by_index = {v.index: v for v in layout.variables}
    root = ET.Element(
        "fmiModelDescription",
        {
            "fmiVersion": "3.0",
            "modelName": model_identifier,
            "instantiationToken": token,
            "description": description,
            "author": "rodlift",
            "version": version,
            "generationTool": generation_tool,
            "variableNamingConvention": "structured",
        },
    )
    common = {
        "modelIdentifier": model_identifier,
        "needsExecutionTool": "false",
        "canBeInstantiatedOnlyOncePerProcess": "false",
        "canGetAndSetFMUState": "true",
        "canSerializeFMUState": "true",
        "providesDirectionalDerivatives": "true",
        "providesAdjointDerivatives": "true",
        "providesPerElementDependencies": "false",
    }
    ET.SubElement(
        root,
        "ModelExchange",
        {
            **common,
            "needsCompletedIntegratorStep": "false",
            "providesEvaluateDiscreteStates": "true",
        },
    )
    ET.SubElement(
        root,
        "CoSimulation",
        {
            **common,
            "canHandleVariableCommunicationStepSize": "true",
            "maxOutputDerivativeOrder": "0",
            "providesIntermediateUpdate": "false",
            "mightReturnEarlyFromDoStep": "false",
            "canReturnEarlyAfterIntermediateUpdate": "false",
            "hasEventMode": "true",
            "providesEvaluateDiscreteStates": "true",
        },
    )
    _units_and_logs(root, {g.unit for g in groups if g.unit} | {"s"})
    ET.SubElement(
        root,
        "DefaultExperiment",
        {"startTime": "0.0", "stopTime": _num(stop_time), "stepSize": _num(step_size)},
    )
    mv = ET.SubElement(root, "ModelVariables")
    ET.SubElement(
        mv,
        "Float64",
        {
            "name": "time",
            "valueReference": "0",
            "description": "simulation time",
            "causality": "independent",
            "variability": "continuous",
            "unit": "s",
        },
    )
    for g in groups:
        v = g.first
        attrs = {
            "name": g.name,
            "valueReference": str(g.vr),
            "description": g.description,
            "causality": v.causality,
            "variability": v.variability,
        }
        if v.initial is not None:
            attrs["initial"] = v.initial
        if v.start is not None:
            if g.type == "Float64":
                attrs["start"] = " ".join(_num(e.start) for e in g.elements)
            else:
                attrs["start"] = " ".join("true" if e.start else "false" for e in g.elements)
        if g.type == "Float64" and g.unit:
            attrs["unit"] = g.unit
        if v.derivative_of is not None:
            attrs["derivative"] = str(group_of[v.derivative_of].vr)
        el = ET.SubElement(mv, g.type, attrs)
        if g.is_array:
            ET.SubElement(el, "Dimension", {"start": str(g.count)})

    def deps(g: Variable3, table: dict[str, set[int]]) -> str:
        vrs = {group_of[by_index[i].name].vr for v in g.elements for i in table[v.name]}
        return " ".join(str(i) for i in sorted(vrs))

    ms = ET.SubElement(root, "ModelStructure")
    for g in groups:
        if g.first.role == "output":
            ET.SubElement(
                ms,
                "Output",
                {"valueReference": str(g.vr), "dependencies": deps(g, output_dependencies)},
            )
    for g in groups:
        if g.first.role == "derivative":
            ET.SubElement(
                ms,
                "ContinuousStateDerivative",
                {"valueReference": str(g.vr), "dependencies": deps(g, derivative_dependencies)},
            )
    for g in groups:
        if g.first.role in ("output", "derivative"):
            ET.SubElement(
                ms,
                "InitialUnknown",
                {"valueReference": str(g.vr), "dependencies": deps(g, initial_dependencies)},
            )
    return _xml(root)


def build_description3(model_identifier: str, source_files: list[str]) -> str:
    """``sources/buildDescription.xml`` (FMI 3.0): how importers rebuild the binary."""
    root = ET.Element("fmiBuildDescription", {"fmiVersion": "3.0"})
    bc = ET.SubElement(root, "BuildConfiguration", {"modelIdentifier": model_identifier})
    files = ET.SubElement(bc, "SourceFileSet", {"language": "C99"})
    for name in source_files:
        ET.SubElement(files, "SourceFile", {"name": name})
    ET.SubElement(bc, "Library", {"name": "m"})
    return _xml(root)


def _c_real(v: Variable) -> str:
    start = 0.0 if v.start is None else float(v.start)
    return (
        f'    {{"{v.name}", {ROLE[v.role]}, {VARIABILITY[v.variability]}, '
        f"{CHECK[v.check] if v.role != 'output' and v.role != 'derivative' else CHECK[None]}, "
        f"{_num(start)}}},"
    )


def c_config(
    layout: Layout,
    *,
    guid: str,
    model_name: str,
    tag: str,
    headers: list[str],
    fmi_version: int = 2,
    arrays: bool = True,
) -> str:
    """``rodlift_config.h``: component, sizes, offsets, variable tables, function names
    (FMI 3.0 also the table of (array) variables by value reference)."""
    component = layout.component.upper()
    lines = [
        "/* Generated by rodlift_fmu: the configuration of this FMU (do not edit). */",
        "#ifndef RODLIFT_CONFIG_H",
        "#define RODLIFT_CONFIG_H",
        "",
        *[f'#include "{h}"' for h in headers],
        "",
        f"#define RL_COMPONENT_{component} 1",
        f'#define RL_GUID "{guid}"',
        f'#define RL_MODEL_NAME "{model_name}"',
        f"#define RL_N_REAL {len(layout.reals)}",
        f"#define RL_N_BOOL {len(layout.booleans)}",
    ]
    for macro, value in sorted(layout.offsets.items()):
        lines.append(f"#define {macro} {value}")
    if layout.component == "controller":
        names = {
            "RL_FN_REF": "reference",
            "RL_FN_FB": "feedback",
            "RL_FN_REF_FWD": "reference_fwd",
            "RL_FN_REF_ADJ": "reference_adj",
            "RL_FN_FB_FWD": "feedback_fwd",
            "RL_FN_FB_ADJ": "feedback_adj",
        }
        if layout.offsets.get("RL_SAMPLED"):  # the flight computer's step of xi
            names["RL_FN_XI"] = "xi_update"
    else:
        names = {
            "RL_FN_ZDOT": "zdot",
            "RL_FN_XOFZ": "x_of_z",
            "RL_FN_TENSION": "tension",
            "RL_FN_FWD": "plant_fwd",
            "RL_FN_ADJ": "plant_adj",
        }
    for macro, short in names.items():
        lines.append(f"#define {macro} {tag}_{short}")
        lines.append(f"#define {macro}_WORK {tag}_{short}_work")
    lines += ["", "static const RLRealInfo RL_REALS[RL_N_REAL] = {"]
    lines += [_c_real(v) for v in layout.reals]
    lines.append("};")
    if layout.booleans:
        lines += ["", "static const RLBoolInfo RL_BOOLS[RL_N_BOOL] = {"]
        for v in layout.booleans:
            lines.append(
                f'    {{"{v.name}", {VARIABILITY[v.variability]}, {1 if v.start else 0}}},'
            )
        lines.append("};")
    if fmi_version == 3:
        groups = fmi3_variables(layout, arrays)
        lines += [
            "",
            f"#define RL_N_VARS {len(groups) + 1}",
            "",
            "static const RLVariable RL_VARS[RL_N_VARS] = {",
        ]
        lines.append('    {"time", RL_TYPE_TIME, 0, 1},')
        for g in groups:
            kind = "RL_TYPE_FLOAT64" if g.type == "Float64" else "RL_TYPE_BOOLEAN"
            lines.append(f'    {{"{g.name}", {kind}, {g.first.vr}, {g.count}}},')
        lines.append("};")
    lines += ["", "#endif", ""]
    return "\n".join(lines)
