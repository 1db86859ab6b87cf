"""An SSP 1.0 file (``.ssp``) with the plant FMU and the controller FMU of a scenario,
connected in a closed loop: plant x.* -> controller x.*, controller u.* -> plant u.*.

Layout: ``SystemStructure.ssd`` and ``resources/plant.fmu``, ``resources/controller.fmu``
(components ``plant`` and ``controller``). The default experiment is the
scenario's duration; an OSP annotation gives libcosim the fixed step (1 ms by
default). The FMUs carry the scenario's values as start values, so the SSP
needs no parameter bindings.
"""

from __future__ import annotations

import os
import tempfile
import xml.etree.ElementTree as ET
import zipfile
from pathlib import Path
from typing import Any

from rodlift_drake.errors import InvalidInput
from rodlift_drake.scenario import Scenario, load_scenario
from rodlift_fmu.build import (
    DEFAULT_PLANT_MAX_STEP,
    DEFAULT_STEP,
    VERSION,
    build_fmu,
    controller_spec,
    plant_spec,
)
from rodlift_fmu.variables import input_names, state_names

SSD = "http://ssp-standard.org/SSP1/SystemStructureDescription"
SSC = "http://ssp-standard.org/SSP1/SystemStructureCommon"
OSP = "http://opensimulationplatform.com/SSP/OSPAnnotations"


def system_structure(sc: Scenario, step: float = DEFAULT_STEP) -> str:
    """The text of ``SystemStructure.ssd``."""
    ET.register_namespace("ssd", SSD)
    ET.register_namespace("ssc", SSC)
    ET.register_namespace("osp", OSP)
    xs, us = state_names(), input_names(sc.problem)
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
            "controller u -> plant (scenario " + sc.name + ")",
        },
    )
    elements = ET.SubElement(system, f"{{{SSD}}}Elements")
    for name, outs, ins in (("plant", xs, us), ("controller", us, xs)):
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
    connections = ET.SubElement(system, f"{{{SSD}}}Connections")
    for src, dst, names in (("plant", "controller", xs), ("controller", "plant", us)):
        for n in names:
            ET.SubElement(
                connections,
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


def export_ssp(
    scenario: str | Path | dict[str, Any] | Scenario,
    out: str | Path,
    *,
    step: float = DEFAULT_STEP,
    plant_max_step: float = DEFAULT_PLANT_MAX_STEP,
    cc: str | None = None,
    opt: str = "-O2",
) -> Path:
    """Build both FMUs of ``scenario`` and write the ``.ssp`` to ``out``."""
    if not (step > 0):
        raise InvalidInput(f"step must be > 0, got {step!r}")
    sc = load_scenario(scenario)
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(prefix="rodlift_ssp_") as tmp:
        res = Path(tmp) / "resources"
        res.mkdir()
        build_fmu(controller_spec(sc), res / "controller.fmu", cc=cc, opt=opt, step_size=step)
        build_fmu(plant_spec(sc, plant_max_step), res / "plant.fmu", cc=cc, opt=opt, step_size=step)
        part = out.with_name(f".{out.name}.tmp")
        with zipfile.ZipFile(part, "w", compression=zipfile.ZIP_DEFLATED) as zf:
            info = zipfile.ZipInfo("SystemStructure.ssd", (2020, 1, 1, 0, 0, 0))
            info.compress_type = zipfile.ZIP_DEFLATED
            zf.writestr(info, system_structure(sc, step))
            for name in ("controller.fmu", "plant.fmu"):
                info = zipfile.ZipInfo(f"resources/{name}", (2020, 1, 1, 0, 0, 0))
                info.compress_type = zipfile.ZIP_STORED
                zf.writestr(info, (res / name).read_bytes())
        os.replace(part, out)
    return out
