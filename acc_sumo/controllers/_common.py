"""Helpers shared by the controllers: input checks, weights, results from QP solutions."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from ..errors import ConfigError, check_finite_array
from ..models import ControlAffineModel
from ..qp.cvxpy_clarabel import QPSolution
from .base import STATUS_OPTIMAL, BatchResult, ControlResult

__all__ = ["check_state", "make_result", "solve_each", "weight_vector"]


def weight_vector(name: str, value: Any, n: int, *, allow_zero: bool = False) -> np.ndarray:
    """A scalar or length-``n`` weight as an array, finite and > 0 (``>= 0`` if allowed)."""
    try:
        arr = np.broadcast_to(np.asarray(value, dtype=float), (n,)).copy()
    except (TypeError, ValueError) as err:
        raise ConfigError(
            f"{name} must be a positive number or {n} of them, got {value!r}"
        ) from err
    bad = ~np.isfinite(arr) | ((arr < 0) if allow_zero else (arr <= 0))
    if np.any(bad):
        allowed = ">= 0" if allow_zero else "> 0"
        raise ConfigError(f"{name} must be finite and {allowed}, got {value!r}")
    return arr


def check_state(x: Any, n: int, what: str = "x") -> np.ndarray:
    """A finite state vector of length ``n`` (ConfigError otherwise)."""
    return check_finite_array(what, x, (n,))


def make_result(
    sol: QPSolution,
    model: ControlAffineModel,
    x: np.ndarray,
    n_inputs: int,
    n_goal: int,
    n_safe: int,
    row_names: Sequence[str],
    fixed_names: Sequence[str],
    h_goal: np.ndarray,
    h_safe: np.ndarray,
) -> ControlResult:
    """Turn a backend solution ``z = [v (scaled inputs), delta1, delta2]`` into a result.

    When the QP was not solved the input is ``model.fallback_input(x)`` and the slacks
    are NaN (there is no solution to report), with ``fallback=True``.
    """
    scale = model.input_scale
    if sol.status == STATUS_OPTIMAL:
        z = sol.z
        u = z[:n_inputs] * scale
        d1 = z[n_inputs : n_inputs + n_goal].copy()
        d2 = z[n_inputs + n_goal : n_inputs + n_goal + n_safe].copy()
        active = tuple(
            [nm for nm, a in zip(fixed_names, sol.active_fixed, strict=True) if a]
            + [nm for nm, a in zip(row_names, sol.active_rows, strict=True) if a]
        )
        fallback = False
    else:
        u = np.asarray(model.fallback_input(x), dtype=float)
        d1 = np.full(n_goal, np.nan)
        d2 = np.full(n_safe, np.nan)
        active = ()
        fallback = True
    return ControlResult(
        u=u,
        delta1=d1,
        delta2=d2,
        status=sol.status,
        fallback=fallback,
        active=active,
        solve_time_s=sol.solve_time_s,
        h_goal=np.atleast_1d(np.asarray(h_goal, dtype=float)),
        h_safe=np.atleast_1d(np.asarray(h_safe, dtype=float)),
    )


def solve_each(ctrl: Any, X: np.ndarray, n_states: int, **w: Any) -> BatchResult:
    """``solve_batch`` by one ``solve`` per row of ``X``; array-valued ``w`` split by row."""
    X = check_finite_array("X", X, (-1, n_states))
    n = X.shape[0]
    per_row = {}
    for k, v in w.items():
        arr = np.asarray(v, dtype=float)
        per_row[k] = np.broadcast_to(arr, (n,)) if arr.ndim <= 1 else arr
    results = [ctrl.solve(X[i], **{k: v[i] for k, v in per_row.items()}) for i in range(n)]
    return BatchResult.from_results(results, ctrl.n_goal, ctrl.n_safe)
