"""The simulate command: runs a scenario and writes its trajectory, summary and figures."""

import argparse
import contextlib
import gc
import signal
import sys
import threading
from pathlib import Path

DEFAULT_SCENARIO = "example2"  # shipped with the package
PROG = "drake-vs-simulate"
COMPILE_NOTICE_AFTER = 2.0  # s: a first tick slower than this is numba compiling the kernels


class OneLineParser(argparse.ArgumentParser):
    """An argument parser whose errors are one line on stderr and exit status 2."""

    def error(self, message):
        self.exit(2, one_line(f"{self.prog}: error: {message}") + "\n")


def one_line(message: str) -> str:
    """A message as one line (a path may hold a newline)."""
    return message.replace("\n", "\\n")


def fail(prog: str, message: str) -> int:
    """Prints `prog: error: message` as one line on stderr; the exit status of bad input, 2."""
    print(one_line(f"{prog}: error: {message}"), file=sys.stderr)
    return 2


def positive(kind=float, at_most=float("inf")):
    """An argparse type: a finite, positive number of `kind`, at most `at_most`."""

    def parse(text: str):
        value = kind(text)
        if not 0 < value < float("inf"):
            raise argparse.ArgumentTypeError(f"must be a positive number, got {text}")
        if value > at_most:
            raise argparse.ArgumentTypeError(f"must be at most {at_most:g}, got {text}")
        return value

    parse.__name__ = kind.__name__  # argparse names the type in its messages
    return parse


def parse_args(argv, laws):
    parser = OneLineParser(prog=PROG, description="Simulate the switching visual servo on a scenario file.")
    parser.add_argument(
        "scenario",
        nargs="?",
        default=DEFAULT_SCENARIO,
        help="scenario YAML, or the name of a shipped one (default: example2, the paper's Example 2)",
    )
    parser.add_argument("--out", default="results", help="output folder (default: results)")
    parser.add_argument("--law", choices=laws, help="override controller.law")
    parser.add_argument("--duration", type=positive(), help="override simulation.duration [s]")
    parser.add_argument("--meshcat", action="store_true", help="serve a live Meshcat view while simulating")
    parser.add_argument(
        "--rate", type=positive(), default=1.0, help="with --meshcat: pace, in multiples of real time (default 1)"
    )
    parser.add_argument("--record", metavar="FILE.html", help="save the run as a self-contained Meshcat replay")
    parser.add_argument(
        "--allow-long", action="store_true", help="allow a run beyond the tick and trajectory-size limits (README)"
    )
    args = parser.parse_args(argv)
    if args.record:
        record, out = Path(args.record).absolute(), Path(args.out).absolute()
        if not record.parent.is_dir():
            parser.error(f"--record: folder {Path(args.record).parent} does not exist")
        if record.is_dir():
            parser.error(f"--record: {args.record} is a folder")
        if record == out or out in record.parents:
            parser.error("--record: the replay must be written outside the --out folder")
    return args


def _start_meshcat(args):
    """A Meshcat for --meshcat (its URL printed) or --record (recording), else None."""
    if not (args.meshcat or args.record):
        return None
    import logging

    from pydrake.geometry import Meshcat

    if not args.meshcat:  # only recording: its server's address is of no use, and is not printed
        logging.getLogger("drake").setLevel(logging.WARNING)
    meshcat = Meshcat()
    if args.meshcat:
        print(f"Meshcat: {meshcat.web_url()}", flush=True)
    if args.record:
        meshcat.StartRecording()
    return meshcat


def _stage_recording(meshcat, path: Path) -> Path:
    """Writes the recorded run as one self-contained HTML file into a staging file beside
    path; commit_file puts it in place."""
    from drake_vs.results.writing import stage_file
    from drake_vs.scenario.checks import ScenarioError

    meshcat.StopRecording()
    meshcat.PublishRecording()
    html = meshcat.StaticHtml()
    try:
        return stage_file(path, lambda f: f.write(html))
    except OSError as e:
        raise ScenarioError(f"cannot write the replay {path}: {e.strerror or e}") from None


class Interrupted(Exception):
    """Ctrl-C or SIGTERM: the run stops within a tenth of a second, and nothing is written."""


STOP_SIGNALS = {signal.SIGINT: ("interrupted", 130), signal.SIGTERM: ("terminated", 143)}


def run_interruptible(prog: str, run) -> int:
    """run(interrupted) -> exit status, with Ctrl-C and SIGTERM setting the event
    `interrupted` instead of raising inside compiled or C++ code; the run checks it
    between phases (raising Interrupted), `simulate` between its stretches of ticks. One line
    and exit status 130 or 143 when it stops so. The handlers are in place before the
    heavy imports, which `run` therefore makes."""
    interrupted = threading.Event()
    received = []

    def stop(signum, _frame):
        received.append(signum)
        interrupted.set()

    previous = {signum: signal.signal(signum, stop) for signum in STOP_SIGNALS}
    try:
        return run(interrupted)
    except Interrupted:
        what, status = STOP_SIGNALS[received[0]]
        print(f"{prog}: {what}; no results written", file=sys.stderr)
        return status
    finally:
        for signum, handler in previous.items():
            signal.signal(signum, handler)


@contextlib.contextmanager
def lasting_imports():
    """Around a command's heavy imports, whose objects live as long as the process: the
    garbage collector is off while they are made, and its full passes skip them after
    (gc.freeze)."""
    gc.disable()
    try:
        yield
    finally:
        gc.freeze()
        gc.enable()


def main(argv=None) -> int:
    return run_interruptible(PROG, lambda interrupted: _run(argv, interrupted))


def _run(argv, interrupted: threading.Event) -> int:
    with lasting_imports():
        from drake_vs.core.estimation import EstimateStatus
        from drake_vs.core.switching import LAWS
        from drake_vs.diagram import simulate
        from drake_vs.results.summary import format_summary, summarize
        from drake_vs.results.writing import check_out_dir, commit_file, write_results
        from drake_vs.scenario import ScenarioError, assumption_1_warning, load_scenario
        from drake_vs.scenario.checks import check_run_length, with_overrides
        from drake_vs.scenario.shipped import resolve
        from drake_vs.scenario.spec import servo_spec, tick_motion_bound

    def check_interrupt():
        if interrupted.is_set():
            raise Interrupted

    args = parse_args(argv, LAWS)
    # The checks fit the start's pose and step the servo core once, which compiles its
    # kernels on a first run: say so if that takes long.
    notice = threading.Timer(
        COMPILE_NOTICE_AFTER,
        lambda: print(f"{PROG}: compiling the servo's kernels (numba, first run only)...", file=sys.stderr),
    )
    notice.start()
    try:
        scenario_path = resolve(args.scenario)
        scenario = with_overrides(load_scenario(scenario_path), law=args.law, duration=args.duration)
        if not args.allow_long:
            check_run_length(scenario)
        check_out_dir(Path(args.out))
        warning = assumption_1_warning(scenario)
        notice.cancel()
        if warning:
            print(f"{PROG}: warning: {warning}", file=sys.stderr)
        check_interrupt()
        meshcat = _start_meshcat(args)
        rate = args.rate if args.meshcat else 0.0
        trajectory = simulate(scenario, should_stop=interrupted.is_set, meshcat=meshcat, realtime_rate=rate)
        check_interrupt()
        summary = summarize(trajectory, scenario)
        # The replay is staged first, so that its failure leaves the earlier results too.
        record = _stage_recording(meshcat, Path(args.record)) if args.record else None
        try:
            write_results(args.out, trajectory, summary, scenario, before_commit=check_interrupt)
            if record is not None:
                commit_file(record, Path(args.record))
        finally:
            if record is not None:
                record.unlink(missing_ok=True)
    except ScenarioError as e:
        return fail(PROG, str(e))
    except OSError as e:
        return fail(PROG, f"cannot write results to {args.out}: {e.strerror or e}")
    finally:
        notice.cancel()
    print(f"{scenario_path.name} -> {args.out}/")
    print(format_summary(summary))
    if not summary["assumption_1_held"]:
        name, bound = tick_motion_bound(servo_spec(scenario))
        print(
            f"{PROG}: warning: assumption 1 did not hold: a point moved {summary['max_tick_shift_px']:.2f} px in one "
            f"tick, more than {name} ({bound:g} px)",
            file=sys.stderr,
        )
    if scenario.camera.measurement == "rendered" and trajectory.estimate_status[0] == EstimateStatus.TOO_FEW_POINTS:
        print(
            f"{PROG}: warning: the rendered camera found fewer than 8 markers at the start "
            "(see figures/camera_frames.png; camera.marker_radius and camera.render.background matter)",
            file=sys.stderr,
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())
