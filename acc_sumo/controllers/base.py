"""What every controller returns, and the interface the simulators rely on.

A controller takes plain data (a state array and exogenous signals such as the lead's
acceleration) and returns a :class:`ControlResult`; it never reaches into a simulator.
``solve_batch`` solves many vehicles in one call (stacked states (N, n)) and returns a
:class:`BatchResult` of arrays; backends that vectorise can override it.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Protocol

import numpy as np

__all__ = ["STATUS_OPTIMAL", "BatchResult", "ControlResult", "Controller"]

#: status of a QP that was solved to the solver's tolerance
STATUS_OPTIMAL = "optimal"


@dataclass(frozen=True)
class ControlResult:
    """Outcome of one controller call.

    Attributes:
        u: input applied, in the model's units (ACC: force [N]), shape (m,). Never NaN:
            when the QP is not solved this is the model's documented fallback input.
        delta1: goal-row slacks (shape (n_goal,); empty when the controller has none).
        delta2: safety-row slacks (shape (n_safe,); empty when the controller has none).
        status: ``"optimal"`` when the QP was solved, otherwise what happened
            (``"infeasible"``, ``"solver_error"``, ``"inaccurate"``, ...).
        fallback: True when ``u`` is the fallback input rather than the QP's solution.
        active: names of the constraint rows active at the solution.
        solve_time_s: wall time of the solve [s].
        h_goal: goal-function values at the state (paper sign, ``<= 0`` reached).
        h_safe: safety-function values at the state (paper sign, ``<= 0`` safe).
    """

    u: np.ndarray
    delta1: np.ndarray
    delta2: np.ndarray
    status: str
    fallback: bool
    active: tuple[str, ...]
    solve_time_s: float
    h_goal: np.ndarray = field(default_factory=lambda: np.zeros(0))
    h_safe: np.ndarray = field(default_factory=lambda: np.zeros(0))

    @property
    def ok(self) -> bool:
        """True when the QP was solved (``status == "optimal"``)."""
        return self.status == STATUS_OPTIMAL


@dataclass(frozen=True)
class BatchResult:
    """Results of ``solve_batch`` for N vehicles, as arrays (row i = vehicle i)."""

    u: np.ndarray  # (N, m)
    delta1: np.ndarray  # (N, n_goal), NaN where a controller has no goal slack
    delta2: np.ndarray  # (N, n_safe), NaN where a controller has no safety slack
    status: np.ndarray  # (N,) object array of str
    fallback: np.ndarray  # (N,) bool
    solve_time_s: np.ndarray  # (N,)

    @classmethod
    def from_results(cls, results: list[ControlResult], n_goal: int, n_safe: int) -> BatchResult:
        n = len(results)
        m = results[0].u.shape[0] if results else 1

        def pad(a: np.ndarray, k: int) -> np.ndarray:
            out = np.full(k, np.nan)
            out[: a.shape[0]] = a
            return out

        return cls(
            u=np.array([r.u for r in results]).reshape(n, m),
            delta1=np.array([pad(r.delta1, n_goal) for r in results]).reshape(n, n_goal),
            delta2=np.array([pad(r.delta2, n_safe) for r in results]).reshape(n, n_safe),
            status=np.array([r.status for r in results], dtype=object),
            fallback=np.array([r.fallback for r in results], dtype=bool),
            solve_time_s=np.array([r.solve_time_s for r in results], dtype=float),
        )


class Controller(Protocol):
    """The interface of every controller (ACC ones take ``x = [v_f, v_l, D]``, ``a_L``)."""

    name: str
    n_goal: int
    n_safe: int

    def solve(self, x: np.ndarray, **w: Any) -> ControlResult: ...

    def solve_batch(self, X: np.ndarray, **w: Any) -> BatchResult: ...
