"""The ``rodlift`` command.

Subcommands: ``simulate``, ``check`` and ``diagram`` (here), ``stability``
(``rodlift_drake.analysis``), ``verify`` (``rodlift_drake.verify``), and those that
other installed packages register under the entry-point group
``rodlift.commands`` (``rodlift_fmu``: ``export-fmu``, ``export-ssp``). A
registered ``add_parsers(subparsers, parents)`` adds its parsers (with
``parents`` for the common options) and sets ``run`` on each, a function of the
parsed arguments that returns an exit code or raises a ``RodliftError``.

Exit codes: see ``rodlift_drake.errors`` (0 success, 1 internal error, 2 invalid
input, 3 stopped by a guard, 4 a needed tool failed, 130 interrupted).
"""

from __future__ import annotations

import argparse
import json
import sys
import traceback
from pathlib import Path

from rodlift_drake.analysis import cli as analysis_cli
from rodlift_drake.campaign import cli as campaign_cli
from rodlift_drake.cli_common import ArgumentParser, Formatter, positive_int, written_files
from rodlift_drake.errors import EXIT_INTERNAL, EXIT_INTERRUPTED, RodliftError, SimulationAborted
from rodlift_drake.planning import cli as planning_cli
from rodlift_drake.verify import cli as verify_cli

#: The embedded default, paper_manipulator_nominal: problem 1 with the paper's Sec. 7
#: constants, reference and x(0) and the authors' laws and gains, *without* the
#: mismatch of Fig. 8 (that run is diagrams/paper_manipulator.yaml); every omitted
#: section takes its default.
DEFAULT_SCENARIO = {"name": "paper_manipulator_nominal", "problem": "manipulator", "duration": 20.0}

ENTRY_POINT_GROUP = "rodlift.commands"


# --- simulate ------------------------------------------------------------------

SIMULATE_EXAMPLES = """\
examples:
  rodlift simulate --out out                      # paper_manipulator_nominal (no mismatch)
  rodlift simulate diagrams/paper_manipulator.yaml --out out/fig8   # the mismatch of Fig. 8
  rodlift simulate diagrams/paper_slung.yaml --out out/slung --engine fused
"""


def _simulate(args: argparse.Namespace) -> int:
    from rodlift_drake.outputs import check_output_directory
    from rodlift_drake.simulation import simulate

    check_output_directory(args.out)
    scenario = args.scenario if args.scenario is not None else DEFAULT_SCENARIO
    try:
        result = simulate(scenario, out_dir=args.out, progress=not args.quiet, engine=args.engine)
    except SimulationAborted as exc:
        print(f"rodlift simulate: {exc}", file=sys.stderr)
        if exc.result is not None and getattr(exc.result, "files", None):
            print(f"  the logs up to the stop: {written_files(args.out, exc.result.files)}")
        return exc.exit_code
    if not args.quiet:
        print(json.dumps(result.summary, indent=2))
    print(written_files(args.out, result.files))
    return 0


# --- check ---------------------------------------------------------------------

CHECK_EXAMPLES = """\
examples:
  rodlift check diagrams/paper_slung.yaml
  rodlift check my_scenario.yaml --resolved > every_key.yaml
"""


def _check(args: argparse.Namespace) -> int:
    import yaml

    from rodlift_drake.scenario import load_scenario

    scenario = load_scenario(args.scenario)
    scenario.check_feasibility()
    if args.resolved:
        print(yaml.safe_dump(scenario.resolved, sort_keys=False), end="")
    else:
        print(
            f"{args.scenario}: a valid {scenario.problem} scenario of {scenario.duration:g} s; "
            "its reference is smooth and feasible"
        )
        fit = scenario.reference.describe()
        if "fit_residual_m" in fit:
            angle = f", {fit['fit_residual_deg']:.3g} deg" if "fit_residual_deg" in fit else ""
            print(
                f"  fitted to {fit['samples']} samples of {fit['file']}: worst residual "
                f"{fit['fit_residual_m']:.3g} m{angle} (degree {fit['degree']}, knots "
                f"{fit['knot_spacing_s']:.3g} s apart)"
            )
    return 0


# --- diagram -------------------------------------------------------------------

DIAGRAM_SUFFIXES = (".svg", ".png", ".pdf", ".dot")
DIAGRAM_EXAMPLES = """\
examples:
  rodlift diagram diagrams/paper_manipulator.yaml --out loop.svg
  rodlift diagram diagrams/paper_slung.yaml --out loop.dot --depth 2
"""


def _diagram(args: argparse.Namespace) -> int:
    from rodlift_drake.outputs import check_output_file
    from rodlift_drake.scenario import load_scenario
    from rodlift_drake.systems.diagram import build_closed_loop, render_block_diagram

    out = check_output_file(args.out, DIAGRAM_SUFFIXES)
    scenario = load_scenario(args.scenario)
    loop = build_closed_loop(scenario.closed_loop_config(), with_loggers=False)
    render_block_diagram(loop.diagram, out, max_depth=args.depth)
    print(f"wrote {out}")
    return 0


# --- the parser ------------------------------------------------------------------


def _version() -> str:
    from importlib.metadata import PackageNotFoundError, version

    def of(dist: str) -> str:
        try:
            return version(dist)
        except PackageNotFoundError:
            return "not installed"

    return (
        f"rodlift {of('rodlift-drake')} (drake {of('drake')}, casadi {of('casadi')}, "
        f"fmpy {of('fmpy')})"
    )


def _register_plugins(sub, parents) -> None:
    from importlib.metadata import entry_points

    for ep in entry_points(group=ENTRY_POINT_GROUP):
        try:
            add_parsers = ep.load()
        except Exception as exc:  # a broken plugin must not break the other commands
            print(
                f"rodlift: commands of {ep.value} unavailable ({type(exc).__name__}: {exc})",
                file=sys.stderr,
            )
            continue
        add_parsers(sub, parents)


def build_parser() -> argparse.ArgumentParser:
    """The ``rodlift`` argument parser with every subcommand."""
    debug_help = "show the traceback of an internal error"
    common = ArgumentParser(add_help=False)  # SUPPRESS: a subcommand must not reset it
    common.add_argument("--debug", action="store_true", default=argparse.SUPPRESS, help=debug_help)
    parents = [common]
    parser = ArgumentParser(
        prog="rodlift",
        description="Aerial transport of a rod-like object (Pereira & Dimarogonas): "
        "simulate, analyse and export the paper's closed loops.",
    )
    parser.add_argument("--debug", action="store_true", help=debug_help)
    parser.add_argument("--version", action="version", version=_version())
    sub = parser.add_subparsers(dest="command", required=True, parser_class=ArgumentParser)

    p = sub.add_parser(
        "simulate",
        parents=parents,
        help="run a scenario's closed loop and write log.csv, summary.json, figure.png",
        description="Run a scenario (if none is given, the embedded default "
        "paper_manipulator_nominal: problem 1 without the mismatch of the paper's Fig. 8) "
        "and write its output set into --out, whole or not at all.",
        epilog=SIMULATE_EXAMPLES,
        formatter_class=Formatter,
    )
    p.add_argument("scenario", nargs="?", default=None, help="scenario YAML")
    p.add_argument("--out", required=True, type=Path, help="output folder")
    p.add_argument(
        "--engine",
        choices=("diagram", "fused"),
        default=None,
        help="override the scenario's engine (diagram: the modular Drake Diagram; fused: "
        "one compiled closed-loop function)",
    )
    p.add_argument(
        "--quiet", action="store_true", help="no progress and no summary; errors still print"
    )
    p.set_defaults(run=_simulate)

    p = sub.add_parser(
        "check",
        parents=parents,
        help="validate a scenario and its reference without running it",
        description="Load a scenario, check every key and the reference's smoothness and "
        "feasibility, and say so (exit code 0) or name the problem (exit code 2).",
        epilog=CHECK_EXAMPLES,
        formatter_class=Formatter,
    )
    p.add_argument("scenario", help="scenario YAML")
    p.add_argument(
        "--resolved", action="store_true", help="print the scenario with every default filled in"
    )
    p.set_defaults(run=_check)

    p = sub.add_parser(
        "diagram",
        parents=parents,
        help="render a scenario's closed-loop block diagram",
        description="Render the closed-loop Drake Diagram of a scenario (Graphviz).",
        epilog=DIAGRAM_EXAMPLES,
        formatter_class=Formatter,
    )
    p.add_argument("scenario", help="scenario YAML")
    p.add_argument(
        "--out", required=True, type=Path, help=f"output file ({', '.join(DIAGRAM_SUFFIXES)})"
    )
    p.add_argument("--depth", type=positive_int, default=1, help="subsystem depth to draw")
    p.set_defaults(run=_diagram)

    analysis_cli.add_parsers(sub, parents)
    campaign_cli.add_parsers(sub, parents)
    verify_cli.add_parsers(sub, parents)
    planning_cli.add_parsers(sub, parents)
    _register_plugins(sub, parents)
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
    except SystemExit as exc:  # --help, --version, or a usage error already printed
        return int(exc.code or 0)
    name = f"rodlift {args.command}"
    try:
        return int(args.run(args))
    except RodliftError as exc:
        print(f"{name}: {exc}", file=sys.stderr)
        return exc.exit_code
    except KeyboardInterrupt:
        print(f"{name}: interrupted", file=sys.stderr)
        return EXIT_INTERRUPTED
    except Exception as exc:  # a bug in rodlift, not in the input
        if args.debug:
            traceback.print_exc()
        first = str(exc).strip().splitlines()[0] if str(exc).strip() else ""
        print(
            f"{name}: internal error ({type(exc).__name__}: {first}); please report it"
            + ("" if args.debug else " (run with --debug for the traceback)"),
            file=sys.stderr,
        )
        return EXIT_INTERNAL


if __name__ == "__main__":
    sys.exit(main())
