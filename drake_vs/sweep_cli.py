"""The sweep command: drake-vs-sweep SWEEP.yaml --out DIR [--trials N] [--workers N] [--scheduler ADDRESS]."""

import signal
import sys
import threading
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

from drake_vs.scenario.checks import ScenarioError
from drake_vs.simulate_cli import OneLineParser, one_line, positive

PROG = "drake-vs-sweep"
MAX_WORKERS = 256  # local processes


def parse_args(argv):
    parser = OneLineParser(prog=PROG, description="Run a Monte Carlo sweep of the servo laws over random starts.")
    parser.add_argument("sweep", help="sweep YAML, or the name of a shipped one (e.g. sweep_global)")
    parser.add_argument("--out", required=True, help="output folder: results.csv, report.md, figures/")
    parser.add_argument("--trials", type=positive(int), help="run only the first N starts (a quick look)")
    parser.add_argument(
        "--workers", type=positive(int, at_most=MAX_WORKERS), default=2, help="local worker processes (default 2)"
    )
    parser.add_argument("--scheduler", metavar="ADDRESS", help="run on a Dask cluster (e.g. tcp://host:8786)")
    parser.add_argument(
        "--scheduler-timeout",
        type=positive(at_most=3600.0),
        default=5.0,
        help="seconds to reach the scheduler (default 5)",
    )
    return parser.parse_args(argv)


def _executor(args):
    """(executor, close) for the arguments: a local process pool, or a Dask client that
    must connect within --scheduler-timeout."""
    if args.scheduler:
        return _dask_executor(args.scheduler, args.scheduler_timeout)
    executor = ProcessPoolExecutor(max_workers=args.workers)
    return executor, lambda: executor.shutdown(cancel_futures=True)


def _dask_executor(address: str, timeout: float):
    try:
        from distributed import Client
    except ImportError:
        raise ScenarioError("--scheduler needs Dask's distributed: pip install 'drake_vs[cluster]'") from None
    # Client's own timeout covers the TCP connection, not a service that accepts it and
    # never answers as a scheduler would: connect in a daemon thread, and give up on it.
    connected = []

    def connect():
        try:
            connected.append(Client(address, timeout=f"{timeout}s"))
        except Exception as e:  # any failure to connect is reported the same way
            connected.append(e)

    thread = threading.Thread(target=connect, daemon=True)
    thread.start()
    thread.join(timeout + 1.0)
    if not connected or isinstance(connected[0], Exception):
        why = f": {connected[0]}" if connected else f" within {timeout:g} s"
        raise ScenarioError(f"cannot reach a Dask scheduler at {address}{why}".splitlines()[0])
    client = connected[0]
    return client.get_executor(), client.close


class Terminated(Exception):
    """SIGTERM: the sweep stops; the finished trials stay in the table."""


def _terminate(_signum, _frame):
    raise Terminated


def main(argv=None) -> int:
    from tqdm import tqdm

    from drake_vs.scenario.shipped import resolve
    from drake_vs.sweep import check_sweep, run_sweep

    args = parse_args(argv)
    args.sweep = str(resolve(args.sweep))
    previous = signal.signal(signal.SIGTERM, _terminate)
    executor, bars = None, []
    try:
        check_sweep(args.sweep, args.out)  # bad input fails here, before any worker starts
        executor, close = _executor(args)

        def progress(done, total):
            if not bars:  # made at the first row; erased when closed, so that an error stays one line
                bars.append(tqdm(unit="trial", desc="trials", file=sys.stderr, leave=False))
            bars[0].total = total
            bars[0].n = done
            bars[0].refresh()

        command = " ".join(["drake-vs-sweep", *(argv if argv is not None else sys.argv[1:])])
        table = run_sweep(args.sweep, args.out, executor, limit=args.trials, progress=progress, command=command)
    except (ScenarioError, OSError, KeyboardInterrupt, Terminated) as e:
        for bar in bars:
            bar.close()
        if isinstance(e, ScenarioError):
            print(one_line(f"{PROG}: error: {e}"), file=sys.stderr)
            return 2
        if isinstance(e, OSError):
            print(one_line(f"{PROG}: error: {args.out}: {e.strerror or e}"), file=sys.stderr)
            return 2
        what, status = ("terminated", 143) if isinstance(e, Terminated) else ("interrupted", 130)
        print(one_line(f"{PROG}: {what}; finished trials are in {Path(args.out) / 'results.csv'}"), file=sys.stderr)
        return status
    finally:
        signal.signal(signal.SIGTERM, previous)
        for bar in bars:
            bar.close()
        if executor is not None:
            close()
    report = Path(args.out) / "report.md"
    print(f"{table}\n{report}")
    print(report.read_text().split("\n\n")[2])
    return 0


if __name__ == "__main__":
    sys.exit(main())
