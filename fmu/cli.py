"""``rodlift export-fmu`` and ``rodlift export-ssp`` (hooked into ``rodlift_drake.cli``).

::

    rodlift export-fmu SCENARIO.yaml --out OUT.fmu [--component controller|plant]
    rodlift export-ssp SCENARIO.yaml --out OUT.ssp [--step 0.001]
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from rodlift_fmu.build import DEFAULT_PLANT_MAX_STEP, DEFAULT_STEP, BuildError


def _positive(text: str) -> float:
    try:
        value = float(text)
    except ValueError as exc:
        raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from exc
    if not value > 0 or value == float("inf"):
        raise argparse.ArgumentTypeError(f"must be finite and > 0, got {text!r}")
    return value


def _common(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "scenario", type=Path, help="scenario YAML (e.g. diagrams/paper_manipulator_nominal.yaml)"
    )
    p.add_argument(
        "--plant-max-step",
        type=_positive,
        default=DEFAULT_PLANT_MAX_STEP,
        help="plant FMU, Co-Simulation: largest RK4 substep in s (default %(default)g)",
    )
    p.add_argument(
        "--opt-level",
        choices=("0", "1", "2", "3"),
        default="2",
        help="C compiler optimisation level of the binary (default %(default)s)",
    )


def _export_fmu(args: argparse.Namespace) -> int:
    from rodlift_fmu.build import export_fmu

    try:
        out = export_fmu(
            args.scenario,
            args.out,
            args.component,
            plant_max_step=args.plant_max_step,
            opt=f"-O{args.opt_level}",
        )
    except BuildError as exc:
        print(f"rodlift export-fmu: {exc}", file=sys.stderr)
        return 3
    print(
        f"wrote {out} ({args.component}, FMI 2.0 Model Exchange + Co-Simulation)", file=sys.stderr
    )
    return 0


def _export_ssp(args: argparse.Namespace) -> int:
    from rodlift_fmu.ssp import export_ssp

    try:
        out = export_ssp(
            args.scenario,
            args.out,
            step=args.step,
            plant_max_step=args.plant_max_step,
            opt=f"-O{args.opt_level}",
        )
    except BuildError as exc:
        print(f"rodlift export-ssp: {exc}", file=sys.stderr)
        return 3
    print(f"wrote {out} (SSP 1.0: plant.fmu + controller.fmu, closed loop)", file=sys.stderr)
    return 0


def add_parsers(subparsers) -> None:
    p = subparsers.add_parser(
        "export-fmu",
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
        help="which FMU (default %(default)s)",
    )
    p.set_defaults(run=_export_fmu)
    p = subparsers.add_parser(
        "export-ssp",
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
        help="communication step of the default experiment in s (default %(default)g)",
    )
    p.set_defaults(run=_export_ssp)
