"""The simulate command: runs a scenario and writes its trajectory, summary and figures."""

import argparse
import dataclasses
import sys
from pathlib import Path

from drake_vs.diagram import simulate
from drake_vs.results import format_summary, summarize, write_results
from drake_vs.scenario import ScenarioError, assumption_1_warning, check_scenario, load_scenario
from drake_vs.switching import LAWS

DIAGRAMS = Path(__file__).resolve().parent.parent / "diagrams"
DEFAULT_SCENARIO = DIAGRAMS / "example2.yaml"
PROG = "drake-vs-simulate"


class _Parser(argparse.ArgumentParser):
    def error(self, message):
        self.exit(2, f"{self.prog}: error: {message}\n")


def _positive(text: str) -> float:
    value = float(text)
    if not value > 0 or value == float("inf"):
        raise argparse.ArgumentTypeError(f"must be a positive number, got {text}")
    return value


def parse_args(argv):
    parser = _Parser(prog=PROG, description="Simulate the switching visual servo on a scenario file.")
    parser.add_argument("scenario", nargs="?", default=str(DEFAULT_SCENARIO), help="scenario YAML (default: Example 2)")
    parser.add_argument("--out", default="results", help="output folder (default: results)")
    parser.add_argument("--law", choices=LAWS, help="override controller.law")
    parser.add_argument("--duration", type=_positive, help="override simulation.duration [s]")
    return parser.parse_args(argv)


def main(argv=None) -> int:
    args = parse_args(argv)
    try:
        scenario = load_scenario(args.scenario)
        if args.law:
            scenario.controller = dataclasses.replace(scenario.controller, law=args.law)
        if args.duration:
            scenario.simulation = dataclasses.replace(scenario.simulation, duration=args.duration)
        check_scenario(scenario)
        warning = assumption_1_warning(scenario)
        if warning:
            print(f"{PROG}: warning: {warning}", file=sys.stderr)
        trajectory = simulate(scenario)
        summary = summarize(trajectory, scenario)
        write_results(args.out, trajectory, summary, scenario)
    except ScenarioError as e:
        print(f"{PROG}: error: {e}", file=sys.stderr)
        return 2
    except OSError as e:
        print(f"{PROG}: error: cannot write results to {args.out}: {e.strerror or e}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"{PROG}: interrupted; no results written", file=sys.stderr)
        return 130
    print(f"{Path(args.scenario).name} -> {args.out}/")
    print(format_summary(summary))
    if not summary["assumption_1_held"]:
        print(
            f"{PROG}: warning: assumption 1 did not hold: a point moved {summary['max_tick_shift_px']:.2f} px in one "
            f"tick, more than the outer band ({scenario.controller.outer_band:g} px)",
            file=sys.stderr,
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())
