"""The sweep command: drake-vs-sweep SWEEP.yaml --out DIR [--trials N] [--workers N]
[--scheduler ADDRESS [--scheduler-timeout S] [--worker-timeout S]]."""

import logging
import signal
import sys
import threading
import time
import warnings
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

from drake_vs.command_line import (
    STOP_SIGNALS,
    Interrupted,
    OneLineParser,
    StopRequest,
    one_line,
    output_path,
    positive,
    print_listing,
    restore_signals,
)
from drake_vs.scenario.checks import ScenarioError

PROG = "drake-vs-sweep"
MAX_WORKERS = 256  # local processes
WORKER_GRACE = 5.0  # s for a stopped worker process to exit


def parse_args(argv):
    parser = OneLineParser(
        prog=PROG,
        description=(
            "Run a Monte Carlo sweep: every law of the sweep file on its random (or fixed) starts and perturbations, "
            "each trial a simulated run measured on the true camera. Writes results.csv (a row per trial, appended "
            "as it finishes), report.md and figures/; stopped, it resumes with the same command."
        ),
    )
    parser.add_argument("sweep", nargs="?", help="sweep YAML, or the name of a shipped one (e.g. sweep_global; --list)")
    parser.add_argument("--list", action="store_true", help="list the shipped sweeps and exit")
    parser.add_argument("--out", help="output folder: results.csv, report.md, figures/ (required)")
    parser.add_argument("--trials", type=positive(int), help="run only the first N starts (a quick look)")
    add_worker_arguments(parser)
    args = parser.parse_args(argv)
    if not args.list and not (args.sweep and args.out):
        parser.error("a sweep and --out are required (or --list)")
    args.out_path = output_path(args.out) if args.out else None
    return args


def add_worker_arguments(parser) -> None:
    """--workers, or --scheduler and its timeouts: where the runs go."""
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
    parser.add_argument(
        "--worker-timeout",
        type=positive(at_most=86400.0),
        default=60.0,
        help="seconds the command waits while the scheduler has no worker, at the start or later (default 60)",
    )


def _ignore_stop_signals():
    """A local worker's start: Ctrl-C and SIGTERM, which a terminal sends to the whole
    group, are the sweep's to act on; it stops its workers itself (LocalPool.stop)."""
    for signum in STOP_SIGNALS:
        signal.signal(signum, signal.SIG_IGN)


class LocalPool(ProcessPoolExecutor):
    """Local worker processes that leave Ctrl-C and SIGTERM to the sweep, and that stop()
    kills, at once or after a grace period: a trial under way is lost (its row is not
    written), the finished rows are in the table."""

    def __init__(self, workers: int):
        super().__init__(max_workers=workers, initializer=_ignore_stop_signals)

    def stop(self, grace: float = 0.0) -> None:
        """Ends the workers: each has `grace` seconds to exit on its own (a thread that a
        policy left running keeps it), then is killed."""
        processes = list((self._processes or {}).values())
        self.shutdown(wait=False, cancel_futures=True)
        deadline = time.monotonic() + grace
        for process in processes:
            process.join(max(0.0, deadline - time.monotonic()))
        for process in processes:
            process.kill()
        for process in processes:
            process.join(WORKER_GRACE)


class DaskHealth:
    """The Dask cluster's health, for run_sweep: ScenarioError naming the cause when the
    scheduler is lost, or when it has had no worker for `worker_timeout` seconds (all
    killed, or none that can import drake_vs: such a worker closes at its first trial)."""

    def __init__(self, client, address: str, worker_timeout: float):
        self._client, self._address, self._timeout = client, address, worker_timeout
        self._last_worker = time.monotonic()

    def __call__(self) -> None:
        try:
            if self._client.status != "running":
                raise OSError(self._client.status)
            workers = self._client.scheduler_info()["workers"]
        except Exception:  # the connection's errors are many; each means it is gone
            raise ScenarioError(f"lost the Dask scheduler at {self._address}") from None
        now = time.monotonic()
        if workers:
            self._last_worker = now
        elif now - self._last_worker > self._timeout:
            raise ScenarioError(
                f"the Dask scheduler at {self._address} has had no worker for {self._timeout:g} s (--worker-timeout): "
                "its workers were stopped, or cannot import drake_vs"
            )


def _dask_executor(address: str, timeout: float, worker_timeout: float):
    """(executor, close, health) of a Dask cluster: connected within `timeout`, with a
    worker within `worker_timeout`, every worker able to import drake_vs."""
    try:
        from distributed import Client
        from distributed.versions import VersionMismatchWarning
    except ImportError:
        raise ScenarioError("--scheduler needs Dask's distributed: pip install 'drake_vs[cluster]'") from None
    # Dask's client (and tornado, under it) logs a lost scheduler as tracebacks, and warns
    # of workers without numpy: the sweep says what went wrong itself, in one line.
    for name in ["distributed", "tornado", *logging.root.manager.loggerDict]:
        if name.split(".")[0] in ("distributed", "tornado"):
            logging.getLogger(name).setLevel(logging.CRITICAL + 1)
    warnings.filterwarnings("ignore", category=VersionMismatchWarning)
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
    try:
        client.wait_for_workers(1, timeout=worker_timeout)
    except TimeoutError:
        client.close()
        raise ScenarioError(
            f"no Dask worker joined the scheduler at {address} within {worker_timeout:g} s (--worker-timeout); "
            f"start one with: dask worker {address}"
        ) from None
    # exec is pickled by name, so a worker without drake_vs can run it and answer.
    answers = client.run(exec, "import drake_vs.sweep", on_error="return")
    for worker, answer in answers.items():
        if isinstance(answer, BaseException):
            client.close()
            raise ScenarioError(
                f"the Dask worker {worker} cannot import drake_vs ({type(answer).__name__}: {answer}); "
                "install drake_vs on every worker"
            )
    return client.get_executor(), lambda: _close_client(client), DaskHealth(client, address, worker_timeout)


def _close_client(client) -> None:
    try:
        client.close(timeout=WORKER_GRACE)
    except Exception:  # a scheduler already gone: there is nothing left to close
        pass


def run_on_workers(prog: str, args, check, job, kept: Path, noun: str = "trials"):
    """(exit status, result) of a command that runs on workers: check() makes the checks
    that can fail before any worker starts and returns what job takes; job(checked,
    executor, progress, health) runs, on local processes (--workers) or a Dask cluster
    (--scheduler), with a progress bar of runs. Bad input, a lost cluster or a failed
    run: one line, status 2; Ctrl-C or SIGTERM: one line, 130 or 143. Either way the
    finished runs (`noun`) are kept, in `kept` (which the line names once any has run)."""
    stops = StopRequest()
    previous = {signum: signal.signal(signum, stops.handle) for signum in STOP_SIGNALS}
    pool = client_close = None
    bars, finished = [], False
    try:
        from tqdm import tqdm

        checked = check()  # bad input fails here, before any worker starts
        if args.scheduler:
            executor, client_close, health = _dask_executor(args.scheduler, args.scheduler_timeout, args.worker_timeout)
        else:
            executor = pool = LocalPool(args.workers)
            health = None

        def progress(done, total):
            if not bars:  # made at the first row; erased when closed, so that an error stays one line
                bars.append(tqdm(unit=noun.removesuffix("s"), desc=noun, file=sys.stderr, leave=False))
            bars[0].total = total
            bars[0].n = done
            bars[0].refresh()

        result = job(checked, executor, progress, health)
        finished = True
    except (ScenarioError, OSError, Interrupted) as e:
        stops.silence()
        for bar in bars:
            bar.close()
        if isinstance(e, Interrupted):
            what, status = STOP_SIGNALS[stops.received[0]]
            print(one_line(f"{prog}: {what}; finished {noun} are in {kept}"), file=sys.stderr)
            return status, None
        if isinstance(e, ScenarioError):
            where = f"; finished {noun} are in {kept}" if bars else ""
            print(one_line(f"{prog}: error: {e}{where}"), file=sys.stderr)
        else:
            print(one_line(f"{prog}: error: {args.out}: {e.strerror or e}"), file=sys.stderr)
        return 2, None
    finally:
        stops.silence()
        for bar in bars:
            bar.close()
        if pool is not None:
            pool.stop(WORKER_GRACE if finished else 0.0)
        if client_close is not None:
            client_close()
        restore_signals(stops, previous)
    return 0, result


def main(argv=None) -> int:
    args = parse_args(argv)
    if args.list:
        from drake_vs.scenario.shipped import listing

        print_listing(listing("sweep"))
        return 0
    command = " ".join(["drake-vs-sweep", *(argv if argv is not None else sys.argv[1:])])

    def check():
        from drake_vs.scenario.shipped import resolve
        from drake_vs.sweep import check_sweep

        sweep = str(resolve(args.sweep, "sweep"))
        check_sweep(sweep, args.out_path)
        return sweep

    def job(sweep, executor, progress, health):
        from drake_vs.sweep import run_sweep

        return run_sweep(
            sweep, args.out_path, executor, limit=args.trials, progress=progress, command=command, health=health
        )

    status, table = run_on_workers(PROG, args, check, job, kept=Path(args.out) / "results.csv")
    if status:
        return status
    report = Path(args.out) / "report.md"
    print(f"{table}\n{report}")
    print(report.read_text().split("\n\n")[2])
    return 0


if __name__ == "__main__":
    sys.exit(main())
