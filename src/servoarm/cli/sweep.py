"""The command ``sweep``: many runs of one job on Dask (servoarm.studies.sweep)."""

from __future__ import annotations

import sys

from ..io.errors import ServoarmError


def add_parsers(sub) -> None:
    """The `servoarm sweep` subcommand, on the command line's subparsers."""
    p = sub.add_parser("sweep", help="run a parameter sweep of a job on Dask: Parquet dataset, summary, plots")
    p.add_argument("sweep", help="sweep file (YAML), see docs/sweep-files.md")
    p.add_argument(
        "--out",
        required=True,
        help="folder for runs/*.parquet, summary.csv, sweep.json, PNG plots; "
        "running again resumes, skipping the runs recorded there",
    )
    p.add_argument(
        "--scheduler",
        metavar="ADDRESS",
        help="run on this Dask cluster (e.g. tcp://host:8786) instead of a local one on every core",
    )
    p.add_argument("--workers", type=int, metavar="N", help="processes of the local cluster (default: every core)")
    p.add_argument("--quiet", action="store_true", help="print nothing but errors (no progress bar)")
    p.set_defaults(func=cmd_sweep)


def cmd_sweep(args) -> int:
    from ..io.files import json_text, output_folder, write_text_atomically
    from ..io.progress import ProgressBar
    from ..studies.sweep import RunStore, read_sweep, run_sweep, summary_text, write_summary
    from ..studies.sweep_runner import MAX_WORKERS_PER_CORE, available_cores

    most = MAX_WORKERS_PER_CORE * available_cores()
    if args.workers is not None and not 1 <= args.workers <= most:
        raise ServoarmError(
            f"--workers {args.workers}: must be 1 to {most} ({MAX_WORKERS_PER_CORE} per core here; "
            "more processes than cores only take memory)"
        )
    bar = None

    def progress(checked, total):
        nonlocal bar
        bar = bar or ProgressBar(total, "checking the runs", "runs", enabled=not args.quiet)
        bar.update(checked)

    try:
        sweep = read_sweep(args.sweep, progress)
    finally:
        if bar is not None:
            bar.close()
    out = output_folder(args.out)
    try:
        outcome = run_sweep(sweep, out, args.scheduler, args.workers, show_progress=not args.quiet)
    except KeyboardInterrupt:
        print(
            f"servoarm sweep: interrupted; {len(RunStore(out, sweep).done())} runs are recorded in {out}/runs, "
            "the same command goes on from there",
            file=sys.stderr,
        )
        return 130
    table, written = write_summary(sweep, out)
    failed = table.column("status").to_pylist().count("failed")
    write_text_atomically(
        out / "sweep.json",
        json_text(
            {
                "name": sweep.name,
                "sweep": str(args.sweep),
                "job": sweep.source,
                "fields": sweep.fields,
                "runs": outcome.total,
                "recorded": table.num_rows,
                "recorded_before": outcome.skipped,
                "recorded_now": outcome.done + outcome.failed,
                "failed": failed,
                "lost": [{"run_id": i, "error": e} for i, e in outcome.lost],
            }
        ),
    )
    if not args.quiet:
        print(
            f"sweep {sweep.name}: {outcome.total} runs, {outcome.skipped} recorded before, {outcome.done} done "
            f"and {outcome.failed} failed now" + (f", {len(outcome.lost)} lost" if outcome.lost else "")
        )
        print(summary_text(sweep, table))
        print(f"wrote {out}/: runs/ ({table.num_rows} Parquet files), sweep.json, {', '.join(written)}")
    if outcome.lost:
        print(
            f"servoarm sweep: {len(outcome.lost)} runs were lost with their workers (first: {outcome.lost[0][1]}); "
            "the same command runs them again",
            file=sys.stderr,
        )
        return 1
    return 0
