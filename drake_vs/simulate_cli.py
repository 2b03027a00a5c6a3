"""The simulate command: runs a scenario and writes its trajectory, summary and figures."""

import os
import stat
import sys
from pathlib import Path

from drake_vs.command_line import (
    OneLineParser,
    StopRequest,
    compile_notice,
    fail,
    lasting_imports,
    output_path,
    positive,
    print_listing,
    run_interruptible,
)

DEFAULT_SCENARIO = "example2"  # shipped with the package
PROG = "drake-vs-simulate"


def parse_args(argv, laws):
    parser = OneLineParser(
        prog=PROG,
        description=(
            "Simulate a visual servo law on a scenario file (the camera, the target points, the controller and "
            "the robot) and write trajectory.npz, summary.json and the figures to the output folder. The default "
            "law, switching, keeps every point in the image (Chesi et al., T-RO 2004)."
        ),
    )
    parser.add_argument(
        "scenario",
        nargs="?",
        default=DEFAULT_SCENARIO,
        help="scenario YAML, or the name of a shipped one (default: example2, the paper's Example 2; see --list)",
    )
    parser.add_argument("--list", action="store_true", help="list the shipped scenarios and exit")
    parser.add_argument("--out", default="results", help="output folder (default: results)")
    parser.add_argument(
        "--set",
        metavar="YAML",
        help=(
            "scenario keys over the file's, as YAML, e.g. --set '{controller: {gains: {rotation: 0.2}}, "
            "simulation: {duration: 30}}' (the file, then these, then --law and --duration)"
        ),
    )
    parser.add_argument(
        "--law",
        metavar="NAME",
        help=(
            f"override controller.law: {', '.join(laws)}, cbf_NAME (the law NAME through the CBF filter), or the "
            "law of the scenario's controller.law_file"
        ),
    )
    parser.add_argument("--duration", type=positive(), help="override simulation.duration [s]")
    parser.add_argument("--meshcat", action="store_true", help="serve a live Meshcat view while simulating")
    parser.add_argument(
        "--rate", type=positive(), default=1.0, help="with --meshcat: pace, in multiples of real time (default 1)"
    )
    parser.add_argument("--record", metavar="FILE.html", help="save the run as a self-contained Meshcat replay")
    parser.add_argument(
        "--allow-long",
        action="store_true",
        help=(
            "allow a run beyond the limits on its control ticks, its trajectory's size and an arm's plant steps, "
            "which keep a mistyped duration from filling the disk (a run beyond them is refused, naming them)"
        ),
    )
    args = parser.parse_args(argv)
    args.out_path = output_path(args.out)
    if args.record:
        args.record_path = record = output_path(args.record)
        if record.suffix.lower() != ".html":
            parser.error(f"--record: the replay is an HTML file (FILE.html), got {args.record}")
        if not record.parent.is_dir():
            parser.error(f"--record: folder {Path(args.record).parent} does not exist")
        if record.is_symlink():
            parser.error(f"--record: {args.record} is a symbolic link; give the file itself")
        if record.exists() and not _is_replay(record):
            parser.error(f"--record: {args.record} exists and is not a Meshcat replay; it is left as it is")
        if record == args.out_path or args.out_path in record.parents:
            parser.error("--record: the replay must be written outside the --out folder")
    return args


REPLAY_MARK = b"<title>Drake MeshCat</title>"  # in the head of what Meshcat.StaticHtml writes


def _is_replay(path: Path) -> bool:
    """Whether path is a regular file that an earlier --record wrote (a Meshcat replay)."""
    try:
        fd = os.open(path, os.O_RDONLY | os.O_NONBLOCK)
    except OSError:
        return False
    with os.fdopen(fd, "rb") as f:
        return stat.S_ISREG(os.fstat(fd).st_mode) and REPLAY_MARK in f.read(1024)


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


def main(argv=None) -> int:
    return run_interruptible(PROG, lambda stops: _run(argv, stops))


def _run(argv, stops: StopRequest) -> int:
    with stops.deferred(), lasting_imports():  # a signal during an import would break it
        from drake_vs.core.estimation import EstimateStatus
        from drake_vs.core.laws import NAMES
        from drake_vs.diagram import simulate
        from drake_vs.results.summary import format_summary, summarize
        from drake_vs.results.writing import check_out_dir, commit_file, write_results
        from drake_vs.scenario import ScenarioError, compile_servo, load_scenario
        from drake_vs.scenario.checks import check_run_length, with_overrides
        from drake_vs.scenario.shipped import listing, resolve
        from drake_vs.scenario.spec import latency_ticks, servo_spec

    args = parse_args(argv, NAMES)
    if args.list:
        print_listing(listing("scenario"))
        return 0
    compile_notice(PROG)  # compile_servo steps the servo core once, which compiles it on a first run
    try:
        scenario_path = resolve(args.scenario)
        scenario = with_overrides(load_scenario(scenario_path, args.set), law=args.law, duration=args.duration)
        if not args.allow_long:
            check_run_length(scenario)
        check_out_dir(args.out_path)
        compile_servo(scenario)
        meshcat = _start_meshcat(args)
        rate = args.rate if args.meshcat else 0.0
        with stops.deferred():
            trajectory = simulate(scenario, should_stop=stops.is_set, meshcat=meshcat, realtime_rate=rate)
        summary = summarize(trajectory, scenario)
        # The replay is staged first, so that its failure leaves the earlier results too.
        record = _stage_recording(meshcat, args.record_path) if args.record else None
        try:
            write_results(args.out_path, trajectory, summary, scenario, before_commit=stops.check)
            if record is not None:
                commit_file(record, args.record_path)
        finally:
            if record is not None:
                record.unlink(missing_ok=True)
    except ScenarioError as e:
        return fail(PROG, str(e))
    except OSError as e:
        return fail(PROG, f"cannot write results to {args.out}: {e.strerror or e}")
    print(f"{scenario_path.name} -> {args.out}/")
    print(format_summary(summary))
    if not summary["assumption_1_held"]:
        name, bound = servo_spec(scenario).tick_bound
        ticks = latency_ticks(scenario) + 1
        over = "one tick" if ticks == 1 else f"{ticks} ticks (the latency and one)"
        print(
            f"{PROG}: warning: assumption 1 did not hold: a point moved {summary['max_latency_shift_px']:.2f} px in "
            f"{over}, more than {name} ({bound:g} px)",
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
