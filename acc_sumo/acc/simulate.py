"""A pure-numpy closed loop: one ACC follower behind a lead (the reference for SUMO).

Dynamics (paper section "Adaptive Cruise Control Problem"), integrated with step ``dt``::

    v_f' = (u - F_r(v_f)) / M,    v_l' = a_L(t),    D' = v_l - v_f.

Speeds are updated by explicit Euler and clipped at 0 (as SUMO does; a vehicle never
reverses)::

    v_f[k+1] = max(0, v_f[k] + dt (u[k] - F_r(v_f[k])) / M)
    v_l[k+1] = max(0, v_l[k] + dt a_L(t_k))

The gap is updated with either

- ``scheme="euler"`` (default, the paper's Euler discretisation):
  ``D[k+1] = D[k] + dt (v_l[k] - v_f[k])``;
- ``scheme="semi_implicit"``: ``D[k+1] = D[k] + dt (v_l[k+1] - v_f[k+1])``, which is
  SUMO's default position update (``x += v_new dt``), for exact agreement with SUMO.

The controller is called once per step with ``x = [v_f, v_l, D]`` and the lead's
acceleration ``a_L``; its result (including a fallback, if any) is recorded as is. The run
stops at the first collision, a state with ``D < -CONTACT_TOL_M``
(:data:`acc_sumo.acc.schema.CONTACT_TOL_M`, 1e-6 m); that row has ``collided=True``. A gap
within the contact tolerance, ``|D| <= CONTACT_TOL_M`` (e.g. a follower that has crept
to D = -5e-14 m behind a stopped lead) is not a collision and never ends the run; the
metrics count it as "touching at standstill" when both speeds are below
:data:`~acc_sumo.acc.schema.STANDSTILL_SPEED`.

The rows are rounded as a SUMO trace is (:func:`acc_sumo.acc.schema.round_trace`: time
to 1 us, speeds, gaps, accelerations and h_S to 1e-9 of their unit, u to 1 uN), after
the run: the loop integrates the unrounded state, so rounding changes no step, and a
trace of either loop reads ``time`` 40.65, not 40.650000000000006.

Bounded work: the run has ``round(horizon / dt)`` steps, at most :data:`MAX_STEPS`
(:func:`check_steps`; ConfigError beyond).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

import numpy as np
import pandas as pd

from acc_sumo.acc.model import AccParams
from acc_sumo.acc.schema import CONTACT_TOL_M, NUMPY_TRACE_COLUMNS, round_trace
from acc_sumo.errors import ConfigError, SimulationError, check_choice, check_positive, check_range

__all__ = ["MAX_STEPS", "NUMPY_TRACE_COLUMNS", "check_steps", "simulate_acc"]

#: the largest number of steps (horizon / step) of one run, numpy or SUMO: 1e7 steps are
#: ~20 min of QP solves for one follower (about 100 us each) and 28 h at dt = 0.01 s;
#: beyond it a run is refused (ConfigError) instead of spinning for days
MAX_STEPS = 10_000_000


def check_steps(horizon: float, dt: float, what: str = "horizon / dt") -> int:
    """Number of steps ``round(horizon / dt)``; ConfigError if it exceeds :data:`MAX_STEPS`.

    ``horizon`` and ``dt`` [s] must already be finite and > 0.
    """
    ratio = horizon / dt  # may be inf for a subnormal dt
    if not ratio <= MAX_STEPS + 0.5:
        raise ConfigError(
            f"{what} = {horizon!r} s / {dt!r} s = {ratio:.4g} steps is more than "
            f"MAX_STEPS = {MAX_STEPS:,} (acc_sumo.acc.simulate.MAX_STEPS); shorten the "
            "horizon or lengthen the step"
        )
    return round(ratio)


def _first(a: np.ndarray) -> float:
    return float(a[0]) if a.size else math.nan


def simulate_acc(
    controller: Any,
    vf0: float,
    *,
    vl0: float = 10.0,
    D0: float = 150.0,
    lead_accel: Callable[[float], float] | float | None = None,
    dt: float = 0.01,
    horizon: float = 20.0,
    scheme: str = "euler",
    params: AccParams | None = None,
) -> pd.DataFrame:
    """Simulate one follower under ``controller`` behind a lead; one row per step.

    Args:
        controller: any ACC controller (``solve(x, a_L=...) -> ControlResult``).
        vf0, vl0: initial follower and lead speeds [m/s], >= 0.
        D0: initial bumper-to-bumper gap [m], > 0.
        lead_accel: lead acceleration [m/s^2]: None (constant speed), a number, or a
            function of time ``t`` [s].
        dt: step [s], > 0; horizon: simulated time [s], >= dt.
        scheme: gap update, "euler" or "semi_implicit" (see module docstring).
        params: vehicle parameters for the dynamics (default ``controller.params``).

    Returns:
        DataFrame with :data:`NUMPY_TRACE_COLUMNS` (units and meaning in
        :data:`acc_sumo.acc.schema.TRACE_COLUMNS`, the same names as a SUMO trace):
        ``time`` [s], ``v_f, v_l`` [m/s], ``D`` [m], ``a_L, a`` [m/s^2], ``u`` [N],
        ``h_S = tau_d v_f + d0 - D`` (the paper's headway set, d0 = 0 unless the parameters
        say otherwise, whatever barrier the controller uses) [m],
        ``h_G = (v_f - v_d)^2`` [m^2/s^2], ``h_barrier`` (the controller's own safety
        function, paper sign), ``delta1``, ``delta2`` (NaN where the controller has none
        or the QP was not solved), ``status``, ``fallback``, ``solve_time_s``,
        ``collided`` (``D < -CONTACT_TOL_M``: the run stops there). ``df.attrs`` holds
        ``controller``, ``collided`` and ``collision_time``.

    Raises:
        ConfigError: bad input, or more than :data:`MAX_STEPS` steps.
    """
    p = params if params is not None else getattr(controller, "params", None)
    if not isinstance(p, AccParams):
        raise ConfigError("params must be an AccParams (or the controller must have .params)")
    vf = check_range("vf0", vf0, 0.0)
    vl = check_range("vl0", vl0, 0.0)
    D = check_positive("D0", D0)
    dt = check_positive("dt", dt)
    horizon = check_positive("horizon", horizon)
    if horizon < dt:
        raise ConfigError(f"horizon must be >= dt = {dt}, got {horizon}")
    n_steps = check_steps(horizon, dt, "horizon / dt")
    check_choice("scheme", scheme, ("euler", "semi_implicit"))
    if lead_accel is None:
        accel_fn: Callable[[float], float] = lambda t: 0.0  # noqa: E731
    elif callable(lead_accel):
        accel_fn = lead_accel
    else:
        const = check_range("lead_accel", lead_accel)
        accel_fn = lambda t: const  # noqa: E731
    rows: list[tuple[Any, ...]] = []
    collision_time = math.nan
    for k in range(n_steps + 1):
        t = k * dt
        aL = float(accel_fn(t))
        if not math.isfinite(aL):
            raise SimulationError(f"lead_accel returned {aL!r} at t = {t:.4f} s")
        res = controller.solve(np.array([vf, vl, D]), a_L=aL)
        u = float(res.u[0])
        a = float(p.accel(u, vf))
        collided = D < -CONTACT_TOL_M  # |D| <= tol is contact, not a collision
        rows.append(
            (
                t,
                vf,
                vl,
                D,
                aL,
                u,
                a,
                p.tau_d * vf + p.d0 - D,
                (vf - p.v_d) ** 2,
                _first(res.h_safe),
                _first(res.delta1),
                _first(res.delta2),
                res.status,
                bool(res.fallback),
                res.solve_time_s,
                collided,
            )
        )
        if collided:
            collision_time = t
            break
        if k == n_steps:
            break
        vf_new = max(0.0, vf + dt * a)
        vl_new = max(0.0, vl + dt * aL)
        if scheme == "euler":
            D = D + dt * (vl - vf)
        else:
            D = D + dt * (vl_new - vf_new)
        vf, vl = vf_new, vl_new
    df = pd.DataFrame.from_records(rows, columns=list(NUMPY_TRACE_COLUMNS))
    round_trace(df)  # the trace files' resolution (the state above is integrated unrounded)
    df.attrs["controller"] = getattr(controller, "name", type(controller).__name__)
    df.attrs["collided"] = bool(math.isfinite(collision_time))
    df.attrs["collision_time"] = collision_time
    return df
