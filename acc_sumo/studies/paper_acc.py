"""The paper's ACC comparison with the numpy integrator (what ``make demo`` runs for now).

Scenario (paper section "Adaptive Cruise Control Problem"): lead at ``v_l(0) = 10 m/s``
(constant speed unless a lead profile is given), ``D(0) = 150 m``, ``v_f(0)`` in
``[17, 27] m/s``, ``dt = 0.01 s``, 20 s. Controllers (:data:`PAPER_CONTROLLERS`), all with
their default weights, nothing tuned per controller:

- ``paper``: the paper's QP, faithful (headway barrier, free slack, no recovery);
- ``paper+optimal+recovery`` and ``paper+rss+recovery``: the paper's QP with a safe
  barrier and the recovery bound ``delta2 >= 0.5`` while outside;
- ``ames-headway``, ``ames-optimal``, ``ames-conservative``: Ames et al.'s CLF-CBF QP;
- ``no-slack``: the 2019-style baseline without slack.

Each run is built from ``(label, vf0)`` inside the worker process, so runs parallelise
over processes without pickling solvers.
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from concurrent.futures import ProcessPoolExecutor
from typing import Any

import pandas as pd

from acc_sumo.acc.metrics import trace_metrics
from acc_sumo.acc.model import AccParams
from acc_sumo.acc.simulate import simulate_acc
from acc_sumo.batch.console import Progress
from acc_sumo.controllers.registry import PAPER_CONTROLLERS, named_controller
from acc_sumo.errors import check_choice, check_range

__all__ = [
    "PAPER_CONTROLLERS",
    "SUMMARY_COLUMNS",
    "run_paper_study",
    "study_summary",
]

#: columns of the table printed by the demo and written to the README
SUMMARY_COLUMNS = [
    "controller",
    "vf0",
    "left_safe_set",
    "max_h_S",
    "min_gap_m",
    "collided",
    "collision_time_s",
    "reach_time_s",
    "settle_time_s",
    "reached_within_T_ud",
    "infeasible_steps",
    "fallback_steps",
    "energy_a2",
]


def _one_run(args: tuple[str, float, float, float, float]) -> tuple[dict[str, Any], pd.DataFrame]:
    label, vf0, vl0, D0, horizon = args
    params = AccParams()
    ctrl = named_controller(label, params)
    df = simulate_acc(ctrl, vf0, vl0=vl0, D0=D0, horizon=horizon)
    row = {"controller": label, "vf0": vf0, **trace_metrics(df, params)}
    df.insert(0, "vf0", vf0)
    df.insert(0, "controller", label)
    return row, df


def run_paper_study(
    controllers: Sequence[str] | None = None,
    vf0s: Sequence[float] = tuple(map(float, range(17, 28))),
    *,
    vl0: float = 10.0,
    D0: float = 150.0,
    horizon: float = 20.0,
    workers: int | None = None,
    progress: bool = True,
) -> tuple[pd.DataFrame, pd.DataFrame]:
    """Run every (controller, v_f(0)) pair; return (metrics per run, concatenated traces)."""
    labels = list(controllers) if controllers is not None else list(PAPER_CONTROLLERS)
    for lb in labels:
        check_choice("controller", lb, PAPER_CONTROLLERS)
    for v in vf0s:
        check_range("vf0", v, 0.0, 60.0)
    jobs = [(lb, float(v), vl0, D0, horizon) for lb in labels for v in vf0s]
    n_workers = workers if workers is not None else min(len(jobs), os.cpu_count() or 1)
    rows: list[dict[str, Any]] = []
    traces: list[pd.DataFrame] = []
    bar = Progress(len(jobs), workers=n_workers, enabled=progress)

    def tick(i: int) -> None:
        bar.tick("ok")

    if n_workers <= 1:
        for i, job in enumerate(jobs, 1):
            r, d = _one_run(job)
            rows.append(r)
            traces.append(d)
            tick(i)
    else:
        with ProcessPoolExecutor(max_workers=n_workers) as pool:
            for i, (r, d) in enumerate(pool.map(_one_run, jobs), 1):
                rows.append(r)
                traces.append(d)
                tick(i)
    bar.close()
    return pd.DataFrame(rows), pd.concat(traces, ignore_index=True)


def study_summary(metrics: pd.DataFrame) -> pd.DataFrame:
    """One row per controller: counts of runs that left S_S, collided and reached v_d
    within T_ud, the worst h_S [m] and gap [m], infeasible steps, mean energy [m^2/s^3]."""
    return (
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
