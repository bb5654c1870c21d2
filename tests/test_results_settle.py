"""Settle time against reach time on hand-made speed traces with closed-form answers.

Issue 12: "SUMO's ACC looks fastest because it passes 22 m/s braking from above". The
reach time is the first step within ``reach_tol`` of v_d; the settle time the first step
from which the speed stays within it to the end. The traces are piecewise linear, so the
crossing times are closed-form: a speed ``v0 + r t`` enters ``|v - v_d| < tol`` after
``t* = (v_d - tol - v0) / r``, and the metric is the first grid time ``k dt > t*``. The
tolerance 0.1025 m/s puts every ``t*`` half a step between grid points, so no answer
depends on round-off at a boundary.
"""

from __future__ import annotations

import math

import numpy as np
import pandas as pd
import pytest

from acc_sumo.acc.metrics import METRICS_VERSION, summarise, trace_metrics
from acc_sumo.acc.model import AccParams
from acc_sumo.acc.schema import METRIC_COLUMNS, SUMMARY_COLUMNS, summary_unit
from acc_sumo.batch.report_data import ReportData
from acc_sumo.batch.report_tables import beyond_input_bound, reach_table

DT, TOL, VD = 0.01, 0.1025, 22.0
P = AccParams()  # v_d = 22 m/s


def grid_after(t_star: float) -> float:
    """The first grid time strictly after ``t_star`` (never on it here, see above)."""
    return math.floor(t_star / DT + 1e-9) * DT + DT


def trace(v: np.ndarray) -> pd.DataFrame:
    n = len(v)
    return pd.DataFrame({
        "time": np.arange(n) * DT, "v_f": v, "v_l": np.full(n, 10.0), "D": np.full(n, 100.0),
        "u": np.zeros(n), "h_S": np.full(n, -1.0), "status": "optimal", "fallback": False,
    })  # fmt: skip


def piecewise(knots: list[tuple[float, float]], horizon: float) -> np.ndarray:
    """Speed through the (time, speed) knots, linear between them, constant after."""
    t = np.arange(round(horizon / DT) + 1) * DT
    ts, vs = zip(*knots, strict=True)
    return np.interp(t, ts, vs)


def metrics(v: np.ndarray) -> dict:
    return trace_metrics(trace(v), P, reach_tol=TOL)


def test_from_below_with_overshoot() -> None:
    """17 + t to 23 m/s at t = 6 s (crossing v_d at 5 s), then -0.5 m/s^2 back to 22 at
    t = 8 s: reaches at (v_d - tol - 17) / 1 = 4.8975 s, settles when the descent enters
    the band, 6 + (1 - tol) / 0.5 = 7.795 s."""
    m = metrics(piecewise([(0, 17.0), (6, 23.0), (8, 22.0)], 12.0))
    assert m["reach_time_s"] == pytest.approx(grid_after(4.8975)) == pytest.approx(4.90)
    assert m["settle_time_s"] == pytest.approx(grid_after(6 + (1 - TOL) / 0.5))
    assert m["settle_time_s"] == pytest.approx(7.80) and m["settled"]


def test_braking_from_above_passes_v_d_long_before_settling() -> None:
    """SUMO's ACC pattern: 27 - 2 t to 20 m/s at 3.5 s (through v_d at 2.5 s), then
    +0.5 m/s^2 back up to 22 at 7.5 s. Reach: 27 - 2 t < v_d + tol at 2.44875 s; settle:
    20 + 0.5 (t - 3.5) > v_d - tol at 3.5 + (2 - tol) / 0.5 = 7.295 s."""
    m = metrics(piecewise([(0, 27.0), (3.5, 20.0), (7.5, 22.0)], 12.0))
    assert m["reach_time_s"] == pytest.approx(grid_after((27 - VD - TOL) / 2)) == 2.45
    assert m["settle_time_s"] == pytest.approx(grid_after(3.5 + (2 - TOL) / 0.5))
    assert m["settle_time_s"] == pytest.approx(7.30)
    # the band was left in between: time near v_d is the two visits, not reach to end
    near = 2 * TOL / 2.0 + (12.0 - 7.295)  # the band (2 tol wide) crossed at 2 m/s, then held
    assert m["time_near_v_d_s"] == pytest.approx(near, abs=2 * DT)


def test_never_settles_when_the_run_ends_outside() -> None:
    """22 + 0.5 cos(pi t) to t = 10 s: inside the band for a while every second, outside
    at the end (22.5 m/s): reach at arccos(tol / 0.5) / pi, never settled."""
    t = np.arange(1001) * DT
    m = metrics(VD + 0.5 * np.cos(np.pi * t))
    assert m["reach_time_s"] == pytest.approx(grid_after(math.acos(TOL / 0.5) / math.pi))
    assert math.isnan(m["settle_time_s"]) and not m["settled"]


def test_inside_from_the_start_and_a_late_last_exit() -> None:
    m = metrics(np.full(500, VD + 0.05))
    assert m["reach_time_s"] == m["settle_time_s"] == 0.0
    v = np.full(500, VD)
    v[300] = VD + 0.2  # one step out at t = 3 s: settled from the next step
    m = metrics(v)
    assert m["reach_time_s"] == 0.0 and m["settle_time_s"] == pytest.approx(3.01)
    v[-1] = VD - 0.2  # out at the last step: not settled
    assert math.isnan(metrics(v)["settle_time_s"])


def test_settle_time_has_its_unit_and_is_summarised_per_start() -> None:
    assert METRICS_VERSION >= 5  # bumped with the new columns: old runs are re-measured
    assert METRIC_COLUMNS["settle_time_s"].unit == "s"
    assert METRIC_COLUMNS["settled"].dtype == "bool"
    assert summary_unit("settle_time_s_mean") == "s" and summary_unit("settled") == "count"
    assert {"settled", "settle_time_s_mean"} <= set(SUMMARY_COLUMNS)
    rows = []
    for ctrl, vf0, v in (
        ("acc", 27.0, piecewise([(0, 27.0), (3.5, 20.0), (7.5, 22.0)], 12.0)),
        ("qp", 27.0, piecewise([(0, 27.0), (3.0, 22.0)], 12.0)),
        ("qp", 17.0, piecewise([(0, 17.0), (6, 23.0), (8, 22.0)], 12.0)),
    ):
        rows.append({"run_id": f"{ctrl}{vf0}", "scenario": "s", "controller": ctrl,
                     "vf0": vf0, "vehicle": "ego", **metrics(v)})  # fmt: skip
    s = summarise(pd.DataFrame(rows)).set_index(["controller", "vf0"])
    assert s.loc[("acc", 27.0), "reach_time_s_mean"] < s.loc[("qp", 27.0), "reach_time_s_mean"]
    assert s.loc[("acc", 27.0), "settle_time_s_mean"] == pytest.approx(7.30)
    qp27 = grid_after((27 - VD - TOL) / (5 / 3))  # -5/3 m/s^2 to v_d, then held: 2.94 s
    assert s.loc[("qp", 27.0), "settle_time_s_mean"] == pytest.approx(qp27)
    assert s.loc[("qp", 27.0), "reach_time_s_mean"] == pytest.approx(qp27)
    assert s.loc[("qp", 17.0), "settled"] == 1


def _report_data(knots: dict[str, list[tuple[float, float]]]) -> ReportData:
    rows, frames = [], []
    for ctrl, k in knots.items():
        v = piecewise(k, 12.0)
        rows.append({"run_id": ctrl, "controller": ctrl, "vf0": k[0][1], "vehicle": "ego",
                     **metrics(v)})  # fmt: skip
        frames.append(trace(v).assign(run_id=ctrl))
    mt = pd.DataFrame(rows)
    runs = mt[["run_id", "controller", "vf0"]].copy()
    return ReportData(kind="demo", title="t", description="", runs=runs, metrics=mt,
                      summary=None, traces=pd.concat(frames, ignore_index=True),
                      params={r: P for r in runs["run_id"]})  # fmt: skip


def test_report_names_the_fastest_by_settle_time_not_first_reach() -> None:
    """Before: the reach table put SUMO's ACC in bold at v_f(0) = 27 (first reach 2.45 s)
    although it settled at 7.3 s, long after the QP (first reach 2.94 s, settled then)."""
    data = _report_data({"sumo-acc": [(0, 27.0), (3.5, 20.0), (7.5, 22.0)],
                         "paper": [(0, 27.0), (3.0, 22.0)]})  # fmt: skip
    table, bold = reach_table(data)
    assert list(table.columns) == ["controller", "vf0 [m/s] = 27"]
    cells = table.set_index("controller").iloc[:, 0]
    assert cells["sumo-acc"] == "2.45 / 7.3" and cells["paper"] == "2.94 / 2.94"
    ((i, j),) = bold
    assert table.iloc[i]["controller"] == "paper" and j == 1
    data.metrics = data.metrics.drop(columns=["settle_time_s", "settled"])  # before v5
    table, bold = reach_table(data)
    ((i, _),) = bold
    assert table.iloc[i]["controller"] == "sumo-acc"  # what the reach time alone says
    assert table.set_index("controller").iloc[:, 0]["paper"] == "2.94"


def test_where_no_run_settles_the_first_reach_decides() -> None:
    """Behind a slower lead every safe follower leaves v_d before the end: no settle
    time; the bold goes to the first reach (2.45 s braking at 2 m/s^2 from 27 m/s)."""
    data = _report_data({"a": [(0, 27.0), (3.5, 20.0)], "b": [(0, 27.0), (3.0, 22.0),
                                                              (6.0, 12.0)]})  # fmt: skip
    table, bold = reach_table(data)
    cells = table.set_index("controller").iloc[:, 0]
    assert cells["a"] == "2.45 / never" and cells["b"] == "2.94 / never"
    ((i, _),) = bold
    assert table.iloc[i]["controller"] == "a"


def test_braking_beyond_the_input_bound_is_named() -> None:
    """-9 m/s^2 (SUMO's ACC at its emergency deceleration, as measured in the paper
    study's SUMO runs) against (u_max + F_r(27)) / M = 2.64 m/s^2 for the QPs."""
    data = _report_data({"sumo-acc": [(0, 27.0), (0.5, 22.5), (1.0, 22.0)],
                         "paper": [(0, 27.0), (3.0, 22.0)]})  # fmt: skip
    data.metrics["max_decel"] = [9.0, 2.6]
    bound = (P.u_max + P.drag(27.0)) / P.M
    assert bound == pytest.approx(2.644, abs=1e-3)
    (line,) = beyond_input_bound(data)
    assert line.startswith("sumo-acc braked at up to 9 m/s^2") and f"{bound:.3g}" in line
    data.metrics["max_decel"] = [bound * 1.004, 2.6]  # within the 0.5 % margin
    assert beyond_input_bound(data) == []
