"""``modelDescription.xml`` (FMI 2.0) of a rodlift FMU, and the generated C
configuration (``rodlift_config.h``) with the same variable table."""

from __future__ import annotations

import xml.etree.ElementTree as ET

from rodlift_fmu.variables import (
    CHECK,
    ROLE,
    UNIT_DEFINITIONS,
    VARIABILITY,
    Layout,
    Variable,
)

LOG_CATEGORIES = {
    "logStatusWarning": "warnings (fmi2Warning, fmi2Discard)",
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
        "providesDirectionalDerivative": "false",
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
    used = sorted({v.unit for v in layout.variables if v.unit})
    units = ET.SubElement(root, "UnitDefinitions")
    for name in used:
        unit = ET.SubElement(units, "Unit", {"name": name})
        ET.SubElement(unit, "BaseUnit", {k: str(e) for k, e in UNIT_DEFINITIONS[name].items()})
    cats = ET.SubElement(root, "LogCategories")
    for name, desc in LOG_CATEGORIES.items():
        ET.SubElement(cats, "Category", {"name": name, "description": desc})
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
    ET.indent(root, space="  ")
    return '<?xml version="1.0" encoding="UTF-8"?>\n' + ET.tostring(root, encoding="unicode") + "\n"


def _c_real(v: Variable) -> str:
    start = 0.0 if v.start is None else float(v.start)
    return (
        f'    {{"{v.name}", {ROLE[v.role]}, {VARIABILITY[v.variability]}, '
        f"{CHECK[v.check] if v.role != 'output' and v.role != 'derivative' else CHECK[None]}, "
        f"{_num(start)}}},"
    )


def c_config(layout: Layout, *, guid: str, model_name: str, tag: str, header: str) -> str:
    """``rodlift_config.h``: component, sizes, offsets, variable tables, function names."""
    component = layout.component.upper()
    lines = [
        "/* Generated by rodlift_fmu: the configuration of this FMU (do not edit). */",
        "#ifndef RODLIFT_CONFIG_H",
        "#define RODLIFT_CONFIG_H",
        "",
        f'#include "{header}"',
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
        names = {"RL_FN_REF": "reference", "RL_FN_FB": "feedback"}
    else:
        names = {"RL_FN_ZDOT": "zdot", "RL_FN_XOFZ": "x_of_z", "RL_FN_TENSION": "tension"}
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
    lines += ["", "#endif", ""]
    return "\n".join(lines)
