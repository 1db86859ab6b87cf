"""``rodlift export-fmu``, ``rodlift export-ssp`` and ``rodlift cosim``, registered with
the ``rodlift`` command through the entry-point group ``rodlift.commands``.

::

    rodlift export-fmu SCENARIO.yaml --out OUT.fmu [--component controller|plant]
                       [--fmi-version 2|3] [--fmi3-scalars]
    rodlift export-ssp SCENARIO.yaml --out OUT.ssp [--step 0.001] [--fmi-version 2|3]
    rodlift cosim LOOP.ssp --master fmpy|fmpy-me|libcosim|ecos --out DIR [--duration T]

Every command checks its ``--out`` before any work (a one-line error and exit code 2
for an existing folder where a file is asked, an unwritable place, a wrong suffix, a
folder holding files rodlift did not write) and writes its output whole or not at
all; the export commands run ``Scenario.check_feasibility`` first, as ``simulate``
does.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from rodlift_drake.cli_common import Formatter, written_files
from rodlift_drake.cli_common import positive_float as _positive
from rodlift_drake.cli_common import positive_int as _positive_int
from rodlift_fmu.build import DEFAULT_PLANT_MAX_STEP, DEFAULT_STEP, FMU_SUFFIXES

EXPORT_EXAMPLES = """\
examples:
  rodlift export-fmu diagrams/paper_manipulator_nominal.yaml --out controller.fmu
  rodlift export-fmu diagrams/paper_manipulator_nominal.yaml --out plant.fmu --component plant
  rodlift export-fmu diagrams/paper_slung_nominal.yaml --out c3.fmu --fmi-version 3
"""
SSP_EXAMPLES = """\
examples:
  rodlift export-ssp diagrams/paper_manipulator_nominal.yaml --out loop.ssp
  rodlift export-ssp diagrams/paper_manipulator_nominal.yaml --out loop3.ssp --fmi-version 3
"""
COSIM_EXAMPLES = """\
examples:
  rodlift cosim loop.ssp --master fmpy --out out/fmpy
  rodlift cosim loop.ssp --master libcosim --out out/libcosim --duration 10
  rodlift cosim loop.ssp --master fmpy-me --out out/me
  rodlift cosim loop3.ssp --master ecos --out out/ecos3   # needs --fmi3-scalars at export
"""


def _common(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "scenario", type=Path, help="scenario YAML (e.g. diagrams/paper_manipulator_nominal.yaml)"
    )
    p.add_argument(
        "--fmi-version",
        type=int,
        choices=(2, 3),
        default=2,
        help="FMI version of the FMU(s): 2.0 (scalars) or 3.0 (x, u, z as arrays)",
    )
    p.add_argument(
        "--fmi3-scalars",
        action="store_true",
        help="FMI 3.0 without array variables (the FMI 2.0 scalars), for importers "
        "without array support such as ecos 0.7",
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


def _check_version(args: argparse.Namespace) -> None:
    from rodlift_drake.errors import InvalidInput

    if args.fmi3_scalars and args.fmi_version != 3:
        raise InvalidInput("--fmi3-scalars needs --fmi-version 3")


def _interfaces(args: argparse.Namespace) -> str:
    arrays = ", scalar variables" if args.fmi_version == 3 and args.fmi3_scalars else ""
    return f"FMI {args.fmi_version}.0 Model Exchange + Co-Simulation{arrays}"


def _export_fmu(args: argparse.Namespace) -> int:
    from rodlift_fmu.build import export_fmu

    _check_version(args)
    out = export_fmu(
        args.scenario,
        args.out,
        args.component,
        fmi_version=args.fmi_version,
        fmi3_arrays=not args.fmi3_scalars,
        plant_max_step=args.plant_max_step,
        opt=f"-O{args.opt_level}",
    )
    print(f"wrote {out} ({args.component}, {_interfaces(args)})", file=sys.stderr)
    return 0


def _export_ssp(args: argparse.Namespace) -> int:
    from rodlift_fmu.ssp import export_ssp

    _check_version(args)
    out = export_ssp(
        args.scenario,
        args.out,
        fmi_version=args.fmi_version,
        fmi3_arrays=not args.fmi3_scalars,
        step=args.step,
        plant_max_step=args.plant_max_step,
        opt=f"-O{args.opt_level}",
    )
    print(
        f"wrote {out} (SSP 1.0: plant.fmu + controller.fmu, closed loop; {_interfaces(args)})",
        file=sys.stderr,
    )
    return 0


def _cosim(args: argparse.Namespace) -> int:
    from rodlift_drake.outputs import check_output_directory
    from rodlift_fmu import cosim

    check_output_directory(args.out)
    result = cosim.cosimulate_ssp(
        args.ssp, args.master, duration=args.duration, step=args.step, log_every=args.log_every
    )
    files = cosim.write_outputs(result, args.out)
    if not args.quiet:
        with open(Path(args.out) / "summary.json") as f:
            print(json.dumps(json.load(f), indent=2))
    print(written_files(args.out, files))
    return 0


def add_parsers(subparsers, parents) -> None:
    """Register the FMU commands with the ``rodlift`` parser."""
    p = subparsers.add_parser(
        "export-fmu",
        parents=parents,
        formatter_class=Formatter,
        help="export the controller (or the plant) of a scenario as an FMU (FMI 2.0 or 3.0)",
        description="Export the controller (measured state x in, plant input u out) or the "
        "plant of a scenario as a native FMU (FMI 2.0 or 3.0; Model Exchange and "
        "Co-Simulation, a binary for this platform and C sources; exact directional and, FMI "
        "3.0, adjoint derivatives). Start values come from the scenario.",
        epilog=EXPORT_EXAMPLES,
    )
    _common(p)
    p.add_argument("--out", required=True, type=Path, help=f"output {FMU_SUFFIXES[0]}")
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
        epilog=SSP_EXAMPLES,
    )
    _common(p)
    p.add_argument("--out", required=True, type=Path, help="output .ssp")
    p.add_argument(
        "--step",
        type=_positive,
        default=None,
        help="communication step of the default experiment in s (default: the controller "
        f"period 1/control.rate_hz with a control section, else {DEFAULT_STEP:g})",
    )
    p.set_defaults(run=_export_ssp)
    p = subparsers.add_parser(
        "cosim",
        parents=parents,
        formatter_class=Formatter,
        help="co-simulate an SSP closed loop in fmpy, libcosim or ecos; write log.csv and "
        "summary.json",
        description="Run the plant + controller SSP of `rodlift export-ssp` in an external "
        "co-simulation master and write log.csv (t, x, u, the error series) and summary.json "
        "(the run's metrics, as `rodlift simulate` computes them, from the plant FMU's "
        "constants and the controller FMU's reference) into --out, whole or not at all. "
        "fmpy: our own Gauss-Seidel loop (FMI 2.0 and 3.0); fmpy-me: both FMUs in Model "
        "Exchange, fmpy's CVode (no sampling); libcosim (FMI 2.0 only) and ecos (FMI 3.0 "
        "without arrays only): their fixed-step Jacobi algorithms (one step of delay).",
        epilog=COSIM_EXAMPLES,
    )
    p.add_argument("ssp", type=Path, help="SSP file of rodlift export-ssp")
    p.add_argument(
        "--master",
        choices=("fmpy", "fmpy-me", "libcosim", "ecos"),
        default="fmpy",
        help="fmpy: Gauss-Seidel co-simulation; fmpy-me: the continuous loop in Model Exchange "
        "with fmpy's CVode; libcosim, ecos: their Jacobi co-simulation",
    )
    p.add_argument("--out", required=True, type=Path, help="output folder")
    p.add_argument(
        "--duration",
        type=_positive,
        default=None,
        help="simulated time in s; None: the stop time of the SSP's default experiment",
    )
    p.add_argument(
        "--step",
        type=_positive,
        default=None,
        help="communication step in s; None: the SSP's fixed step (else 0.001)",
    )
    p.add_argument(
        "--log-every", type=_positive_int, default=10, help="log every n-th communication step"
    )
    p.add_argument("--quiet", action="store_true", help="do not print the summary")
    p.set_defaults(run=_cosim)
