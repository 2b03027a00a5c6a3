"""The benchmark command: drake-vs-benchmark [BENCHMARK.yaml] --out DIR [--quick]
[--laws A,B] [--policy module:callable] [--workers N | --scheduler ADDRESS]."""

import sys
from pathlib import Path

from drake_vs.command_line import NameList, OneLineParser, output_path, print_listing
from drake_vs.sweep_cli import add_worker_arguments, run_on_workers

PROG = "drake-vs-benchmark"


def parse_args(argv):
    parser = OneLineParser(
        prog=PROG,
        description=(
            "Run the field-of-view servoing benchmark: every law on canonical tasks (rotations about and across "
            "the optical axis, translations, the paper's examples), on random starts and on perturbed variants. "
            "Writes BENCHMARK.md (a table per family of tasks, laws as columns, the best in bold), benchmark.csv "
            "(every run) and heatmap.png; a run that is stopped resumes where it was with the same command."
        ),
    )
    parser.add_argument(
        "benchmark",
        nargs="?",
        default="benchmark",
        help="benchmark YAML, or a shipped one's name (default: benchmark; --list)",
    )
    parser.add_argument("--list", action="store_true", help="list the shipped benchmarks and exit")
    parser.add_argument("--out", help="output folder: BENCHMARK.md, benchmark.csv, heatmap.png, sweeps/ (required)")
    parser.add_argument("--quick", action="store_true", help="the file's quick selection: a few tasks, in minutes")
    parser.add_argument(
        "--tune",
        action="store_true",
        help=(
            "choose each law's speed instead (its gains times one of tuning.gain_scales, or speed fastest) by one "
            "rule on the file's tuning starts, which the benchmark does not use: writes tuned.yaml (what the "
            "benchmark file's `tuned` names) and TUNING.md"
        ),
    )
    parser.add_argument(
        "--laws", nargs="+", action=NameList, metavar="A,B", help="laws in place of the file's (e.g. switching,ibvs)"
    )
    parser.add_argument(
        "--policy",
        metavar="MODULE:CALLABLE",
        default="",
        help=(
            "also score a policy, as the law named 'policy': a callable that maps an observation (a dict of the "
            "points' pixels and visibility, the desired view and K_hat; see drake_vs.policy) to a camera twist "
            "[omega; v] (rad/s, m/s), as the Gymnasium environment drake_vs.gym steps it; MODULE is importable, "
            "or a file.py"
        ),
    )
    add_worker_arguments(parser)
    args = parser.parse_args(argv)
    if not args.list and not args.out:
        parser.error("--out is required (or --list)")
    if args.tune and (args.quick or args.policy):
        parser.error("--tune chooses the laws' speeds: it takes neither --quick nor --policy")
    if args.laws and "policy" in args.laws:
        parser.error("argument --laws: the law 'policy' is the one --policy scores: give --policy module:callable")
    args.out_path = output_path(args.out) if args.out else None
    return args


def main(argv=None) -> int:
    args = parse_args(argv)
    if args.list:
        from drake_vs.scenario.shipped import listing

        print_listing(listing("benchmark"))
        return 0
    command = " ".join([PROG, *(argv if argv is not None else sys.argv[1:])])

    def check():
        from drake_vs.benchmark import check_benchmark
        from drake_vs.policy import policy_reference
        from drake_vs.scenario.shipped import resolve

        path = resolve(args.benchmark, "benchmark")
        policy = policy_reference(args.policy, Path.cwd()) if args.policy else ""
        check_benchmark(path, args.out_path, args.quick, args.laws, policy, tune=args.tune)
        return path, policy

    def job(checked, executor, progress, health):
        from drake_vs.benchmark import run_benchmark
        from drake_vs.tuning import run_tuning

        path, policy = checked
        if args.tune:
            return run_tuning(path, args.out_path, executor, args.laws, progress, health, command)
        return run_benchmark(path, args.out_path, executor, args.quick, args.laws, policy, progress, health, command)

    status, chosen = run_on_workers(PROG, args, check, job, kept=Path(args.out) / "sweeps", noun="runs")
    if status:
        return status
    out = Path(args.out)
    if args.tune:
        print("\n".join(f"{law}: {label}" for law, label in chosen.items()))
        print(f"{out / 'tuned.yaml'}\n{out / 'TUNING.md'}")
        return 0
    print(f"{out / 'BENCHMARK.md'}\n{out / 'benchmark.csv'}\n{out / 'heatmap.png'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
