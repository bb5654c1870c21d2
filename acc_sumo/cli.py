"""Command line: ``acc-sumo demo | run | networks``.

- ``acc-sumo demo [--out DIR] [--vf0 V ...] [--controllers L ...] [--workers N]``: the
  paper's ACC comparison with the numpy integrator; prints the table and writes
  ``DIR/metrics.csv`` and ``DIR/traces.parquet``.
- ``acc-sumo run SCENARIO.toml --out DIR``: one SUMO scenario (trace and events in DIR).
- ``acc-sumo networks build``: rebuild ``networks/*/*.net.xml`` with eclipse-sumo's netconvert.

Errors of acc_sumo (bad input, SUMO failures) print one line and exit with status 2.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence
from pathlib import Path

from .errors import AccSumoError

__all__ = ["main"]


def _demo(args: argparse.Namespace) -> int:
    import pandas as pd

    from .study import PAPER_CONTROLLERS, SUMMARY_COLUMNS, run_paper_study

    labels = args.controllers or list(PAPER_CONTROLLERS)
    vf0s = args.vf0 or [float(v) for v in range(17, 28)]
    print(
        f"paper ACC study (numpy integrator): {len(labels)} controllers x "
        f"{len(vf0s)} start speeds, dt = 0.01 s, {args.horizon:g} s",
        file=sys.stderr,
    )
    metrics, traces = run_paper_study(labels, vf0s, horizon=args.horizon, workers=args.workers)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    tmp = out / "metrics.csv.tmp"
    metrics.to_csv(tmp, index=False)
    tmp.replace(out / "metrics.csv")
    tmp = out / "traces.parquet.tmp"
    traces.to_parquet(tmp, index=False)
    tmp.replace(out / "traces.parquet")
    summary = (
        metrics.groupby("controller", sort=False)
        .agg(
            runs=("vf0", "size"),
            left_safe_set=("left_safe_set", "sum"),
            collided=("collided", "sum"),
            reached_within_T_ud=("reached_within_T_ud", "sum"),
            max_h_S=("max_h_S", "max"),
            min_gap_m=("min_gap_m", "min"),
            infeasible_steps=("infeasible_steps", "sum"),
            energy_a2_mean=("energy_a2", "mean"),
        )
        .reset_index()
    )
    tmp = out / "summary.csv.tmp"
    summary.to_csv(tmp, index=False)
    tmp.replace(out / "summary.csv")
    with pd.option_context(
        "display.width", 200, "display.max_columns", 30, "display.float_format", "{:.3f}".format
    ):
        print(summary.to_string(index=False))
        if len(vf0s) > 1:
            print()
            print(metrics[SUMMARY_COLUMNS].to_string(index=False))
    print(f"\nwrote {out / 'metrics.csv'}, {out / 'summary.csv'}, {out / 'traces.parquet'}")
    return 0


def _run(args: argparse.Namespace) -> int:
    from .sumo.loop import run_scenario_file

    result = run_scenario_file(Path(args.scenario), Path(args.out))
    print(result)
    return 0


def _networks(args: argparse.Namespace) -> int:
    from .sumo.networks import build_all

    for path in build_all(Path(args.root) if args.root else None):
        print(path)
    return 0


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="acc-sumo", description=__doc__.split("\n")[0])
    sub = p.add_subparsers(dest="command", required=True)
    d = sub.add_parser("demo", help="the paper's ACC comparison (numpy integrator)")
    d.add_argument("--out", default="results/demo", help="output folder (default results/demo)")
    d.add_argument("--vf0", type=float, nargs="+", help="initial follower speeds [m/s]")
    d.add_argument("--controllers", nargs="+", help="controller labels (default: all)")
    d.add_argument("--horizon", type=float, default=20.0, help="simulated time [s]")
    d.add_argument("--workers", type=int, default=None, help="processes (default: cores)")
    d.set_defaults(func=_demo)
    r = sub.add_parser("run", help="run one SUMO scenario TOML")
    r.add_argument("scenario")
    r.add_argument("--out", required=True)
    r.set_defaults(func=_run)
    n = sub.add_parser("networks", help="SUMO networks")
    n.add_argument("action", choices=["build"])
    n.add_argument("--root", default=None, help="networks folder (default: ./networks)")
    n.set_defaults(func=_networks)
    return p


def main(argv: Sequence[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        return int(args.func(args))
    except AccSumoError as err:
        print(f"acc-sumo: error: {err}", file=sys.stderr)
        return 2


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
