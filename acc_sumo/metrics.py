"""Metrics of one ACC trace, each defined once, with its unit.

A trace is the DataFrame of :func:`acc_sumo.simulate_acc` (or one vehicle's rows of a
SUMO trace) with at least ``t, v_f, v_l, D, u, h_S, status, fallback``. The paper's safe
set is ``h_S = tau_d v_f - D <= 0`` whatever barrier the controller used.

=========================  =======  ====================================================
metric                     unit     definition
=========================  =======  ====================================================
left_safe_set              bool     ``max h_S > 0``
max_h_S                    m        ``max_t h_S``
time_outside_s             s        ``sum dt`` over steps with ``h_S > 0``
min_gap_m                  m        ``min_t D``
min_time_headway_s         s        ``min D / v_f`` over steps with ``v_f > 0.1``
collided                   bool     some step had ``D <= 0``
collision_time_s           s        time of the first such step (NaN if none)
reach_time_s               s        first ``t`` with ``|v_f - v_d| < reach_tol`` (NaN)
reached_within_T_ud        bool     ``reach_time_s <= T_ud``
final_speed_error          m/s      ``|v_f - v_d|`` at the last step
energy_u2                  N^2 s    ``sum u^2 dt``
energy_a2                  m^2/s^3  ``sum (u/M)^2 dt``
saturation_fraction        -        share of steps with ``|u| >= u_max (1 - 1e-6)``
rms_jerk                   m/s^3    RMS of the first difference of ``a_f`` over ``dt``
infeasible_steps           count    steps whose status is ``"infeasible"``
fallback_steps             count    steps whose input is the fallback
sup_delta1                 1/s      ``max delta1`` over steps with ``h_G > 0`` (NaN if none)
theorem_case               -        "T1" / "T2" of Theorem "delta a1 a2 Th 2" for sup_delta1
theorem_time_bound_s       s        that theorem's time bound (squares corrected)
solve_time_p50_us          us       median solve time
solve_time_p95_us          us       95th percentile solve time
=========================  =======  ====================================================
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pandas as pd

from .errors import ConfigError
from .fxts import fixed_time_gains, theorem_bound
from .models import AccParams

__all__ = ["METRIC_UNITS", "trace_metrics"]

METRIC_UNITS: dict[str, str] = {
    "left_safe_set": "bool",
    "max_h_S": "m",
    "time_outside_s": "s",
    "min_gap_m": "m",
    "min_time_headway_s": "s",
    "collided": "bool",
    "collision_time_s": "s",
    "reach_time_s": "s",
    "reached_within_T_ud": "bool",
    "final_speed_error": "m/s",
    "energy_u2": "N^2 s",
    "energy_a2": "m^2/s^3",
    "saturation_fraction": "-",
    "rms_jerk": "m/s^3",
    "infeasible_steps": "count",
    "fallback_steps": "count",
    "sup_delta1": "1/s",
    "theorem_case": "-",
    "theorem_time_bound_s": "s",
    "solve_time_p50_us": "us",
    "solve_time_p95_us": "us",
}


def trace_metrics(
    df: pd.DataFrame,
    params: AccParams,
    *,
    T_ud: float = 10.0,
    mu: float = 5.0,
    reach_tol: float = 0.1,
) -> dict[str, Any]:
    """All metrics of :data:`METRIC_UNITS` for one trace (see the module table)."""
    need = {"t", "v_f", "v_l", "D", "u", "h_S", "status", "fallback"}
    missing = need - set(df.columns)
    if missing:
        raise ConfigError(f"trace is missing columns {sorted(missing)}")
    if len(df) < 2:
        raise ConfigError(f"trace needs at least 2 steps, got {len(df)}")
    t = df["t"].to_numpy(float)
    dt = float(np.median(np.diff(t)))
    vf = df["v_f"].to_numpy(float)
    D = df["D"].to_numpy(float)
    u = df["u"].to_numpy(float)
    hS = df["h_S"].to_numpy(float)
    err = np.abs(vf - params.v_d)
    reached = np.flatnonzero(err < reach_tol)
    reach_time = float(t[reached[0]]) if reached.size else math.nan
    coll = np.flatnonzero(D <= 0.0)
    moving = vf > 0.1
    a_f = params.accel(u, vf)
    jerk = np.diff(a_f) / dt
    out: dict[str, Any] = {
        "left_safe_set": bool(np.max(hS) > 0.0),
        "max_h_S": float(np.max(hS)),
        "time_outside_s": float(np.sum(hS > 0.0) * dt),
        "min_gap_m": float(np.min(D)),
        "min_time_headway_s": float(np.min(D[moving] / vf[moving])) if moving.any() else math.nan,
        "collided": bool(coll.size > 0),
        "collision_time_s": float(t[coll[0]]) if coll.size else math.nan,
        "reach_time_s": reach_time,
        "reached_within_T_ud": bool(reached.size > 0 and reach_time <= T_ud),
        "final_speed_error": float(err[-1]),
        "energy_u2": float(np.sum(u * u) * dt),
        "energy_a2": float(np.sum((u / params.M) ** 2) * dt),
        "saturation_fraction": float(np.mean(np.abs(u) >= params.u_max * (1 - 1e-6))),
        "rms_jerk": float(np.sqrt(np.mean(jerk * jerk))) if jerk.size else math.nan,
        "infeasible_steps": int((df["status"] == "infeasible").sum()),
        "fallback_steps": int(df["fallback"].astype(bool).sum()),
    }
    sup_d1 = math.nan
    if "delta1" in df.columns and "h_G" in df.columns:
        d1 = df["delta1"].to_numpy(float)
        mask = (df["h_G"].to_numpy(float) > 0) & np.isfinite(d1)
        if mask.any():
            sup_d1 = float(np.max(d1[mask]))
    out["sup_delta1"] = sup_d1
    if math.isfinite(sup_d1):
        a1, a2, _, _ = fixed_time_gains(T_ud, mu)
        tb = theorem_bound(sup_d1, a1, a2, mu)
        out["theorem_case"], out["theorem_time_bound_s"] = tb.case, tb.time_bound
    else:
        out["theorem_case"], out["theorem_time_bound_s"] = "", math.nan
    if "solve_time_s" in df.columns:
        st = df["solve_time_s"].to_numpy(float) * 1e6
        out["solve_time_p50_us"] = float(np.percentile(st, 50))
        out["solve_time_p95_us"] = float(np.percentile(st, 95))
    else:
        out["solve_time_p50_us"] = out["solve_time_p95_us"] = math.nan
    return out
