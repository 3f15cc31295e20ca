"""`shadebench suite SUITE.toml --out DIR`: the command's arguments and what it prints (bench.suite runs it)."""
from __future__ import annotations

import argparse

from ..errors import BenchError, is_user_error
from ..suite import load_suite, run_suite
from ..suite.cluster import MAX_WORKERS, ClusterSpec, scheduler_address
from ..suite.report import Outcome, table_text
from ..values import shown
from .args import absolute


def register(sub) -> None:
    """Add `suite` to the CLI's subparsers; an interrupted suite says that --resume runs the rest."""
    from ..progress import add_quiet_option
    parser = sub.add_parser("suite", help="run a suite file of models, scenes, sizes and levels as tasks on Dask, "
                                          "and compare the models",
                            description="Run every model of a suite file (every size, sampling, level, view and "
                                        "mode) as tasks on Dask distributed: an embedded cluster by default, or an "
                                        "existing one (--scheduler). Writes DIR/<model>/ as `run` does, and "
                                        "DIR/report.html and DIR/summary.md comparing the models.")
    parser.add_argument("suite", type=absolute,
                        help="suite file (TOML; see examples/suite.toml and bench/suite/file.py)")
    parser.add_argument("--out", type=absolute, required=True, metavar="DIR",
                        help="suite folder: DIR/<model>/ per model as `run` writes it, DIR/report.html and "
                             "DIR/summary.md comparing them, DIR/suite.json (on the workers' shared disk with "
                             "--scheduler)")
    parser.add_argument("--scheduler", type=scheduler_address, metavar="ADDRESS",
                        help="run the cases on the existing Dask cluster at ADDRESS (tcp://HOST:PORT), whose GPU "
                             "workers were started with `dask worker ADDRESS --resources GPU=1 --nthreads 1` "
                             "(default: an embedded cluster on this machine)")
    parser.add_argument("--workers", type=_count, metavar="N",
                        help="worker processes of the embedded cluster, each timing one case at a time with its "
                             f"own GL context (default 1: one per GPU; more share this machine's GPU; at most "
                             f"{MAX_WORKERS}, one a CPU core)")
    parser.add_argument("--resume", action="store_true",
                        help="keep the finished cases in --out and run only the missing ones (refused when the "
                             "suite's models, scenes, sizes, samplings, levels or timing differ)")
    parser.add_argument("--force", action="store_true",
                        help="replace a suite already in --out; its files move to --out/replaced-TIME/")
    add_quiet_option(parser)
    parser.set_defaults(func=cmd_suite, interrupted="--resume runs the rest")


def _count(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        value = 0
    if not 1 <= value <= MAX_WORKERS:
        raise argparse.ArgumentTypeError(f"--workers takes a whole number from 1 to {MAX_WORKERS} (this machine's "
                                         f"CPU cores: each worker draws and times on its own), got {shown(text)}")
    return value


def cmd_suite(args) -> int:
    """Run a suite file; print the table per worker and the folders written. Exit 0, or a BenchError (exit 2)
    naming the failed tasks once the rest is saved; a bug in a task is raised as it is."""
    if args.scheduler and args.workers is not None:
        raise BenchError("--workers sizes the embedded cluster; with --scheduler start the workers yourself "
                         "(`dask worker ADDRESS --resources GPU=1 --nthreads 1`, one per GPU)")
    suite = load_suite(args.suite)
    outcome = run_suite(suite, args.out, where=ClusterSpec(args.scheduler, args.workers or 1), resume=args.resume,
                        force=args.force)
    print(table_text(outcome.workers, outcome.reruns, outcome.failures))
    for m in outcome.merged:
        print(f"{m.folder}: {m.rows // 2} of {m.planned // 2} case(s), machine {m.machine}")
    print(f"{outcome.out / 'report.html'}, {outcome.out / 'summary.md'}; wall time {outcome.wall_seconds:.0f} s")
    _raise_failures(outcome)
    return 0


def _user_error(error: BaseException) -> bool:
    """bench.errors' rule (bad input or the user's files or machine), and a worker that kept dying (the
    machine, not a bug)."""
    from distributed.scheduler import KilledWorker
    return is_user_error(error) or isinstance(error, KilledWorker)


def _raise_failures(outcome: Outcome) -> None:
    for error in outcome.errors:
        if not _user_error(error):
            raise error
    if outcome.failures:
        first = outcome.failures[0]
        raise BenchError(f"{len(outcome.failures)} task(s) of the suite failed (first, {first['task']}: "
                         f"{first['error']}); the finished cases are saved in {outcome.out} (a failed slice's "
                         "traceback is in its log.txt under DIR/<model>/tasks/); fix the cause and run it again "
                         "with --resume")
