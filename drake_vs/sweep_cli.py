"""The sweep command: python diagrams/sweep.py SWEEP.yaml --out DIR [--trials N] [--workers N] [--scheduler ADDRESS]."""

import sys
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

from drake_vs.cli import OneLineParser, positive

PROG = "drake-vs-sweep"


def parse_args(argv):
    parser = OneLineParser(prog=PROG, description="Run a Monte Carlo sweep of the servo laws over random starts.")
    parser.add_argument("sweep", help="sweep YAML")
    parser.add_argument("--out", required=True, help="output folder: results.csv, report.md, figures/")
    parser.add_argument("--trials", type=positive(int), help="run only the first N starts (a quick look)")
    parser.add_argument("--workers", type=positive(int), default=2, help="local worker processes (default 2)")
    parser.add_argument("--scheduler", metavar="ADDRESS", help="run on a Dask cluster (e.g. tcp://host:8786)")
    return parser.parse_args(argv)


def _executor(args):
    if args.scheduler:
        from distributed import Client

        client = Client(args.scheduler, timeout="10s")
        return client.get_executor(), client.close
    executor = ProcessPoolExecutor(max_workers=args.workers)
    return executor, lambda: executor.shutdown(cancel_futures=True)


def main(argv=None) -> int:
    from tqdm import tqdm

    from drake_vs.scenario import ScenarioError
    from drake_vs.sweep import check_table_columns, load_sweep, run_sweep
    from drake_vs.sweep_report import write_report

    args = parse_args(argv)
    try:
        load_sweep(args.sweep)  # bad input fails here, before any worker starts
        check_table_columns(Path(args.out) / "results.csv")
        executor, close = _executor(args)
    except ScenarioError as e:
        print(f"{PROG}: error: {e}", file=sys.stderr)
        return 2
    except OSError as e:
        print(f"{PROG}: error: cannot reach the scheduler {args.scheduler}: {e}", file=sys.stderr)
        return 2
    bar = tqdm(unit="trial", desc="trials", file=sys.stderr)

    def progress(done, total):
        bar.total = total
        bar.n = done
        bar.refresh()

    try:
        table = run_sweep(args.sweep, args.out, executor, limit=args.trials, progress=progress)
    except KeyboardInterrupt:
        bar.close()
        print(f"{PROG}: interrupted; finished trials are in {Path(args.out) / 'results.csv'}", file=sys.stderr)
        return 130
    finally:
        close()
    bar.close()
    command = " ".join(["python diagrams/sweep.py", *(argv if argv is not None else sys.argv[1:])])
    report = write_report(table, Path(args.out), command)
    print(f"{table}\n{report}")
    print(report.read_text().split("\n\n")[2])
    return 0


if __name__ == "__main__":
    sys.exit(main())
