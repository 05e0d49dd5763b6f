"""python -m towstudy run STUDY.toml [--workers N | --scheduler tcp://HOST:PORT]"""

from __future__ import annotations

import argparse
import sys

from .study import StudyError


def main(argv=None):
    ap = argparse.ArgumentParser(prog="python -m towstudy", description=__doc__)
    sub = ap.add_subparsers(dest="command", required=True)
    run = sub.add_parser("run", help="run (or finish) a study; writes results.csv, aggregate.csv, plots, summary.md")
    run.add_argument("study", help="the study file (TOML)")
    where = run.add_mutually_exclusive_group()
    where.add_argument("--workers", type=int, default=None,
                       help="local Dask cluster of N worker processes, one thread each (default: one per core)")
    where.add_argument("--scheduler", default=None, help="address of a running Dask scheduler, tcp://HOST:PORT")
    run.add_argument("--connect-timeout", type=float, default=5.0, help="seconds to wait for --scheduler (5)")
    run.add_argument("--no-progress", action="store_true", help="no progress bar")
    args = ap.parse_args(argv)
    if args.workers is not None and args.workers < 1:
        ap.error("--workers must be at least 1")
    from .runner import run_study

    try:
        res = run_study(args.study, workers=args.workers, scheduler=args.scheduler, progress=not args.no_progress,
                        connect_timeout=args.connect_timeout)
    except StudyError as e:
        print(f"towstudy: {e}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("towstudy: interrupted; the runs written to results.csv are kept (rerun to finish)", file=sys.stderr)
        return 130
    print(f"{res['ran']} runs done now, {res['skipped']} already in results.csv; "
          f"{sum(r['status'] == 'ok' for r in res['rows'])} ok of {len(res['rows'])}; output in {res['out']}")
    if res["missing"]:
        print(f"towstudy: {res['missing']} runs raised errors (see results.csv); rerun to retry them",
              file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
