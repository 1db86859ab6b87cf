"""The ``rodlift`` command: ``simulate``, ``stability``, ``export-fmu``, ``export-ssp``."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from rodlift_drake.scenario import ScenarioError

#: The embedded default: the paper's UAV-manipulator scenario (Sec. 7, Fig. 8)
#: without parameter mismatch; every omitted section takes the paper's values.
DEFAULT_SCENARIO = {"name": "paper_manipulator_nominal", "problem": "manipulator", "duration": 20.0}


def _simulate(args: argparse.Namespace) -> int:
    from rodlift_drake.simulation import SimulationAborted, simulate

    try:
        scenario = args.scenario if args.scenario is not None else DEFAULT_SCENARIO
        result = simulate(scenario, out_dir=args.out, progress=not args.quiet)
    except SimulationAborted as exc:
        print(f"rodlift simulate: {exc}\n  logs up to the stop are in {args.out}", file=sys.stderr)
        return 3
    print(json.dumps(result.summary, indent=2))
    print(f"wrote {args.out}/log.csv, summary.json, figure.png", file=sys.stderr)
    return 0


def _diagram(args: argparse.Namespace) -> int:
    from rodlift_drake.scenario import load_scenario
    from rodlift_drake.systems.diagram import build_closed_loop, render_block_diagram

    scenario = load_scenario(args.scenario)
    loop = build_closed_loop(scenario.closed_loop_config(), with_loggers=False)
    print(render_block_diagram(loop.diagram, str(args.out)))
    return 0


def _command_modules() -> list:
    """Subcommands living with their layer: ``stability`` (analysis), ``export-fmu``
    and ``export-ssp`` (the FMU package); each module has ``add_parsers(subparsers)``,
    whose parsers set ``run``."""
    import importlib

    modules = []
    for name in ("rodlift_drake.analysis.cli", "rodlift_fmu.cli"):
        try:
            modules.append(importlib.import_module(name))
        except ModuleNotFoundError as exc:
            if exc.name != name:
                raise
    return modules


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="rodlift", description=__doc__)
    sub = parser.add_subparsers(dest="command", required=True)
    p = sub.add_parser("simulate", help="run a scenario's closed-loop Diagram")
    p.add_argument(
        "scenario",
        nargs="?",
        default=None,
        help="scenario YAML (default: the paper's nominal UAV-manipulator run)",
    )
    p.add_argument("--out", required=True, type=Path, help="output folder")
    p.add_argument("--quiet", action="store_true", help="no progress on the terminal")
    p.set_defaults(run=_simulate)
    p = sub.add_parser("diagram", help="render a scenario's closed-loop block diagram")
    p.add_argument("scenario", help="scenario YAML")
    p.add_argument("--out", required=True, type=Path, help="output .svg, .png or .dot")
    p.set_defaults(run=_diagram)
    for module in _command_modules():
        module.add_parsers(sub)
    args = parser.parse_args(argv)
    try:
        return args.run(args)
    except ScenarioError as exc:
        print(f"rodlift {args.command}: invalid scenario: {exc}", file=sys.stderr)
        return 2
    except ValueError as exc:
        print(f"rodlift {args.command}: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
