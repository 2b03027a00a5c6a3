"""The compare command: every law from one scenario's start, side by side.

Runs the scenario under each law (its own controller settings otherwise) and writes one
figure of the true image trajectories, a panel per law, and prints each run's summary.
"""

import sys

from drake_vs.command_line import (
    NameList,
    OneLineParser,
    StopRequest,
    fail,
    lasting_imports,
    output_path,
    positive,
    print_listing,
    run_interruptible,
)
from drake_vs.results.png import is_our_png

PROG = "drake-vs-compare"


def parse_args(argv, laws):
    parser = OneLineParser(
        prog=PROG, description="Run every law from the same start and draw their image trajectories."
    )
    parser.add_argument(
        "scenario",
        nargs="?",
        default="example2_cbf",
        help="scenario YAML or shipped name (default: example2_cbf; see --list)",
    )
    parser.add_argument("--list", action="store_true", help="list the shipped scenarios and exit")
    parser.add_argument(
        "--out", default="law_comparison.png", help="the figure to write (PNG; default: law_comparison.png)"
    )
    parser.add_argument(
        "--laws",
        nargs="+",
        action=NameList,
        metavar="A,B",
        default=list(laws),
        help=f"the laws to run, e.g. switching,ibvs (default: all: {','.join(laws)}; or the scenario's own)",
    )
    parser.add_argument("--duration", type=positive(), help="override simulation.duration [s]")
    args = parser.parse_args(argv)
    if args.list:
        return args
    if len(set(args.laws)) != len(args.laws):
        parser.error(f"--laws lists a law twice: {','.join(args.laws)}")
    args.out_path = out = output_path(args.out)
    if out.suffix.lower() != ".png" or out.is_dir() or not out.parent.is_dir():
        parser.error(f"--out must be a PNG file in an existing folder, got {args.out}")
    if out.is_symlink():
        parser.error(f"--out: {args.out} is a symbolic link; give the file itself")
    if out.exists() and not is_our_png(out):
        parser.error(f"--out: {args.out} exists and is not a figure of this command; it is left as it is")
    return args


def main(argv=None) -> int:
    return run_interruptible(PROG, lambda stops: _run(argv, stops))


def _run(argv, stops: StopRequest) -> int:
    with stops.deferred(), lasting_imports():  # a signal during an import would break it
        from drake_vs.core.laws import NAMES
        from drake_vs.diagram import simulate
        from drake_vs.results.figures import law_comparison_figure
        from drake_vs.results.png import save_png
        from drake_vs.results.summary import format_summary, summarize
        from drake_vs.results.writing import write_file_atomically
        from drake_vs.scenario import ScenarioError, load_scenario
        from drake_vs.scenario.checks import check_run_length, with_overrides
        from drake_vs.scenario.shipped import listing, resolve

    args = parse_args(argv, NAMES)
    if args.list:
        print_listing(listing("scenario"))
        return 0
    try:
        base = load_scenario(resolve(args.scenario))
        if base.robot is not None:
            raise ScenarioError("the comparison runs the free-flying camera; the scenario has a robot")
        scenarios = [with_overrides(base, law=law, duration=args.duration) for law in args.laws]
        for scenario in scenarios:  # every law checked before any runs
            check_run_length(scenario)
        runs = []
        for scenario in scenarios:
            with stops.deferred():
                trajectory = simulate(scenario, should_stop=stops.is_set)
            runs.append((scenario, trajectory, summarize(trajectory, scenario)))
            print(format_summary(runs[-1][2]).splitlines()[0], flush=True)
        fig = law_comparison_figure(runs)
        write_file_atomically(args.out_path, lambda f: save_png(fig, f, dpi=110), binary=True)
    except ScenarioError as e:
        return fail(PROG, str(e))
    except OSError as e:
        return fail(PROG, f"cannot write {args.out}: {e.strerror or e}")
    print(f"-> {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
