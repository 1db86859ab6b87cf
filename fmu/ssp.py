"""An SSP 1.0 file (``.ssp``) with the plant FMU and the controller FMU of a scenario,
connected in a closed loop: plant x.* -> controller x.*, controller u.* -> plant
u.*; for a scenario with a vehicle section, controller rotor_command_1..4 (and
problem 1 joint_torque_x..z) -> plant and, with the lag compensation, plant
rotor_thrust_1..4 -> controller.

Layout: ``SystemStructure.ssd`` and ``resources/plant.fmu``,
``resources/controller.fmu`` (components ``plant`` and ``controller``; FMI 2.0 or
3.0, both of one version). The default experiment is the scenario's duration; an OSP
annotation gives libcosim the fixed step (1 ms by default). The FMUs carry the
scenario's values as start values, so the SSP needs no parameter bindings.
"""

from __future__ import annotations

import tempfile
import xml.etree.ElementTree as ET
from pathlib import Path
from typing import Any

from rodlift_drake.errors import InvalidInput
from rodlift_drake.outputs import check_output_file, output_file
from rodlift_drake.scenario import Scenario, load_scenario
from rodlift_fmu.build import (
    DEFAULT_PLANT_MAX_STEP,
    DEFAULT_STEP,
    VERSION,
    build_fmu,
    check_fmi_version,
    controller_spec,
    controller_step,
    plant_spec,
    write_zip,
)
from rodlift_fmu.variables import input_names, loop_connections, port_scalars, state_names
from rodlift_fmu.vehicle import vehicle_layout

SSD = "http://ssp-standard.org/SSP1/SystemStructureDescription"
SSC = "http://ssp-standard.org/SSP1/SystemStructureCommon"
OSP = "http://opensimulationplatform.com/SSP/OSPAnnotations"


def connector_names(
    problem: str, fmi_version: int = 2, arrays: bool = True
) -> tuple[list[str], list[str]]:
    """The connected variables (x, u): FMI 2.0 scalars, or the FMI 3.0 arrays ``x``, ``u``
    (SSP 1.0 has no array connectors: one connector per FMI 3.0 variable, by name)."""
    if fmi_version == 3 and arrays:
        return ["x"], ["u"]
    return state_names(), input_names(problem)


def connections(
    sc: Scenario, fmi_version: int = 2, arrays: bool = True
) -> list[tuple[str, str, str]]:
    """(from, to, connector) of the loop (``variables.loop_connections``): FMI 2.0
    scalars, or the FMI 3.0 variables by name."""
    vehicle = vehicle_layout(sc)
    loop = loop_connections(
        vehicle is not None,
        vehicle is not None and vehicle.joint,
        vehicle is not None and vehicle.compensated,
    )
    if fmi_version == 3 and arrays:
        return loop
    return [(a, b, n) for a, b, port in loop for n in port_scalars(sc.problem, port)]


def system_structure(
    sc: Scenario, step: float = DEFAULT_STEP, fmi_version: int = 2, arrays: bool = True
) -> str:
    """The text of ``SystemStructure.ssd``."""
    ET.register_namespace("ssd", SSD)
    ET.register_namespace("ssc", SSC)
    ET.register_namespace("osp", OSP)
    wires = connections(sc, fmi_version, arrays)
    root = ET.Element(
        f"{{{SSD}}}SystemStructureDescription",
        {
            "version": "1.0",
            "name": f"rodlift_{sc.name}",
            "generationTool": f"rodlift_fmu {VERSION}",
        },
    )
    system = ET.SubElement(
        root,
        f"{{{SSD}}}System",
        {
            "name": "closed_loop",
            "description": f"rodlift closed loop, problem '{sc.problem}': plant x -> controller, "
            + (
                "controller u -> plant"
                if sc.vehicle is None
                else "controller rotor commands -> plant (the vehicle section)"
            )
            + f" (FMI {fmi_version}.0 FMUs; scenario {sc.name})",
        },
    )
    elements = ET.SubElement(system, f"{{{SSD}}}Elements")
    for name in ("plant", "controller"):
        outs = [n for a, _, n in wires if a == name]
        ins = [n for _, b, n in wires if b == name]
        comp = ET.SubElement(
            elements,
            f"{{{SSD}}}Component",
            {
                "name": name,
                "type": "application/x-fmu-sharedlibrary",
                "source": f"resources/{name}.fmu",
            },
        )
        conns = ET.SubElement(comp, f"{{{SSD}}}Connectors")
        for kind, names in (("input", ins), ("output", outs)):
            for n in names:
                c = ET.SubElement(conns, f"{{{SSD}}}Connector", {"name": n, "kind": kind})
                ET.SubElement(c, f"{{{SSC}}}Real")
    links = ET.SubElement(system, f"{{{SSD}}}Connections")
    for src, dst, n in wires:
        ET.SubElement(
            links,
            f"{{{SSD}}}Connection",
            {"startElement": src, "startConnector": n, "endElement": dst, "endConnector": n},
        )
    exp = ET.SubElement(
        root,
        f"{{{SSD}}}DefaultExperiment",
        {"startTime": "0.0", "stopTime": repr(float(sc.duration))},
    )
    ann = ET.SubElement(
        ET.SubElement(exp, f"{{{SSD}}}Annotations"),
        f"{{{SSC}}}Annotation",
        {"type": "com.opensimulationplatform"},
    )
    alg = ET.SubElement(ann, f"{{{OSP}}}Algorithm")
    ET.SubElement(alg, f"{{{OSP}}}FixedStepAlgorithm", {"baseStepSize": repr(float(step))})
    ET.indent(root, space="  ")
    return '<?xml version="1.0" encoding="UTF-8"?>\n' + ET.tostring(root, encoding="unicode") + "\n"


SSP_SUFFIXES = (".ssp",)


def export_ssp(
    scenario: str | Path | dict[str, Any] | Scenario,
    out: str | Path,
    *,
    fmi_version: int = 2,
    fmi3_arrays: bool = True,
    step: float | None = None,
    plant_max_step: float = DEFAULT_PLANT_MAX_STEP,
    cc: str | None = None,
    opt: str = "-O2",
) -> Path:
    """Build both FMUs of ``scenario`` (FMI ``fmi_version``) and write the ``.ssp`` to
    ``out``, whole or not at all. ``out`` is checked and the reference must pass
    ``Scenario.check_feasibility`` before any work. ``step``: the communication step
    of the default experiment; by default the controller period with a ``control``
    section (``rodlift_fmu.build.controller_step``), else ``DEFAULT_STEP``."""
    fmi_version = check_fmi_version(fmi_version)
    if step is not None and not (step > 0):
        raise InvalidInput(f"step must be > 0, got {step!r}")
    out = check_output_file(out, SSP_SUFFIXES)
    sc = load_scenario(scenario)
    sc.check_feasibility()
    if step is None:
        step = controller_step(sc)
    with tempfile.TemporaryDirectory(prefix="rodlift_ssp_") as tmp:
        res = Path(tmp)
        specs = {"controller": controller_spec(sc), "plant": plant_spec(sc, plant_max_step)}
        for name, spec in specs.items():
            build_fmu(
                spec,
                res / f"{name}.fmu",
                fmi_version=fmi_version,
                fmi3_arrays=fmi3_arrays,
                cc=cc,
                opt=opt,
                step_size=step,
            )
        ssd = system_structure(sc, step, fmi_version, fmi3_arrays)
        entries = [("SystemStructure.ssd", ssd.encode(), True)]
        # FMUs are zips already: stored, not compressed again
        entries += [(f"resources/{n}.fmu", (res / f"{n}.fmu").read_bytes(), False) for n in specs]
        with output_file(out, SSP_SUFFIXES) as part:
            write_zip(part, entries)
    return out
