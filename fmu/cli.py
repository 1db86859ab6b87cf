"""``rodlift export-fmu`` and ``rodlift export-ssp``, registered with the ``rodlift``
command through the entry-point group ``rodlift.commands``.

::

    rodlift export-fmu SCENARIO.yaml --out OUT.fmu [--component controller|plant]
    rodlift export-ssp SCENARIO.yaml --out OUT.ssp [--step 0.001]
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from rodlift_drake.cli import Formatter
from rodlift_drake.cli import positive_float as _positive
from rodlift_fmu.build import DEFAULT_PLANT_MAX_STEP, DEFAULT_STEP


def _common(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "scenario", type=Path, help="scenario YAML (e.g. diagrams/paper_manipulator_nominal.yaml)"
    )
    p.add_argument(
        "--plant-max-step",
        type=_positive,
        default=DEFAULT_PLANT_MAX_STEP,
        help="plant FMU, Co-Simulation: largest RK4 substep in s",
    )
    p.add_argument(
        "--opt-level",
        choices=("0", "1", "2", "3"),
        default="2",
        help="C compiler optimisation level of the binary",
    )


def _export_fmu(args: argparse.Namespace) -> int:
    from rodlift_fmu.build import export_fmu

    out = export_fmu(
        args.scenario,
        args.out,
        args.component,
        plant_max_step=args.plant_max_step,
        opt=f"-O{args.opt_level}",
    )
    print(
        f"wrote {out} ({args.component}, FMI 2.0 Model Exchange + Co-Simulation)", file=sys.stderr
    )
    return 0


def _export_ssp(args: argparse.Namespace) -> int:
    from rodlift_fmu.ssp import export_ssp

    out = export_ssp(
        args.scenario,
        args.out,
        step=args.step,
        plant_max_step=args.plant_max_step,
        opt=f"-O{args.opt_level}",
    )
    print(f"wrote {out} (SSP 1.0: plant.fmu + controller.fmu, closed loop)", file=sys.stderr)
    return 0


def add_parsers(subparsers, parents) -> None:
    p = subparsers.add_parser(
        "export-fmu",
        parents=parents,
        formatter_class=Formatter,
        help="export the controller (or the plant) of a scenario as an FMI 2.0 FMU",
        description="Export the controller (measured state x in, plant input u out) or the "
        "plant of a scenario as a native FMI 2.0 FMU (Model Exchange and "
        "Co-Simulation, linux64 binary and C sources). Start values come from the "
        "scenario.",
    )
    _common(p)
    p.add_argument("--out", required=True, type=Path, help="output .fmu")
    p.add_argument(
        "--component",
        choices=("controller", "plant"),
        default="controller",
        help="which FMU",
    )
    p.set_defaults(run=_export_fmu)
    p = subparsers.add_parser(
        "export-ssp",
        parents=parents,
        formatter_class=Formatter,
        help="export plant + controller FMUs of a scenario as an SSP closed loop",
        description="Write an SSP 1.0 file with the plant and controller FMUs of a scenario "
        "connected in a closed loop (plant x -> controller x, controller u -> plant u).",
    )
    _common(p)
    p.add_argument("--out", required=True, type=Path, help="output .ssp")
    p.add_argument(
        "--step",
        type=_positive,
        default=DEFAULT_STEP,
        help="communication step of the default experiment in s",
    )
    p.set_defaults(run=_export_ssp)
