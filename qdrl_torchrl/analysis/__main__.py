"""Command line: ``python -m qdrl_torchrl.analysis report <sweep_root>... --out <dir>``, ``... summary
<sweep_root>...`` (several roots are read as one sweep) and ``... plot <run_dir>`` (redraws the run's ``curve.png``); ``--help`` on each.

Exit status: 0 on success, 1 when the sweep root holds no usable run or does not exist (a
one-line message on stderr, no traceback), 2 on bad arguments.
"""
from __future__ import annotations

import sys

import matplotlib

matplotlib.use("Agg")  # headless: the CLI only writes files

from qdrl_torchrl.cli import Parser  # noqa: E402


def main(argv: list[str] | None = None) -> int:
    parser = Parser(prog="python -m qdrl_torchrl.analysis",
                    description="Tables and figures of a qdrl_torchrl sweep, from its logs.")
    sub = parser.add_subparsers(dest="command", required=True)
    rp = sub.add_parser("report", help="write every table (md + tex) and figure (png + pdf)")
    rp.add_argument("sweep_root", nargs="+",
                    help="directory holding run directories at any depth (several: read as one sweep)")
    rp.add_argument("--out", required=True, help="output directory (created)")
    rp.add_argument("--include-incomplete", action="store_true",
                    help="keep runs without summary.json (curves only; no step statistics)")
    rp.add_argument("--reps", type=int, default=2000,
                    help="bootstrap resamples of the intervals, profiles and probabilities of improvement "
                         "(default 2000; at least 10)")
    rp.add_argument("--seed", type=int, default=0, help="seed of the bootstrap (default 0)")
    sp = sub.add_parser("summary", help="print how many runs load and why others were skipped")
    sp.add_argument("sweep_root", nargs="+")
    pp = sub.add_parser("plot", help="draw a run's learning curve (default: <run_dir>/curve.png)")
    pp.add_argument("run_dir", help="the run directory")
    pp.add_argument("--out", default=None, help="the image to write (default <run_dir>/curve.png)")
    args = parser.parse_args(argv)

    # each command imports what it draws with (matplotlib) once it is known to run
    if args.command == "plot":
        from .run_curve import save_run_curve

        try:
            print(f"wrote {save_run_curve(args.run_dir, args.out)}")
        except (ValueError, OSError) as e:
            print(f"error: {args.run_dir}: {e}", file=sys.stderr)
            return 1
        return 0

    from .loading import load_sweep
    from .report import EmptySweepError, build_report

    try:
        if args.command == "summary":
            data = load_sweep(args.sweep_root)
            print(data.describe(details=True))
            return 0 if len(data.runs) else 1
        if args.command == "report" and args.reps < 10:
            rp.error(f"--reps: expected at least 10 bootstrap resamples; got {args.reps}")
        rep = build_report(args.sweep_root, args.out, include_incomplete=args.include_incomplete,
                           reps=args.reps, seed=args.seed)
    except (EmptySweepError, ValueError) as e:
        print(f"error: {e}", file=sys.stderr)
        return 1
    except OSError as e:
        if e.errno is None:  # load_sweep's "sweep root ... is not a directory"
            print(f"error: {e}", file=sys.stderr)
            return 1
        # a read-only or full --out: one line, no traceback
        where = f"{e.filename}: " if e.filename else ""
        print(f"error: --out {args.out} cannot be written ({where}{e.strerror or e}); expected a directory you "
              "can write to", file=sys.stderr)
        return 1
    print(rep.describe())
    print(rep.budget)
    for w in rep.warnings:
        print(w)
    for r in rep.data.skipped.itertuples():
        print(f"  skipped {r.run_id}: {r.status}: {r.reason}")
    print(f"see {rep.out / 'report.md'}")
    return 0


def run() -> int:
    """:func:`main`, quiet when the reader of stdout goes away (``report ... | head``): not an error."""
    try:
        return main()
    except BrokenPipeError:
        import os

        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 0


if __name__ == "__main__":
    sys.exit(run())
