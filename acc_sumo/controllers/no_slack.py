"""The no-slack fixed-time baseline (paper eq. ``QP 1d old FxTS``; the 2019 version).

Decision ``u`` only (the solver sees ``a = u/M``)::

    min  1/2 w_u u^2
    s.t. -u_max <= u <= u_max
         L_f h_G + L_g h_G u <= -a1 max(0,h_G)^g1 - a2 max(0,h_G)^g2    (delta1 = 0)
         L_f h_S + L_g h_S u <= -rho h_S                               (fixed rho > 0)

Without slacks the rows can contradict each other or the input bounds; the QP is then
infeasible. That is reported as status ``"infeasible"`` (never an exception) and the
fallback input, full braking, is applied. Showing this is the point of the baseline.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from ..barriers import SpeedGoal, acc_barrier, lie
from ..errors import ConfigError, check_positive
from ..fxts import fixed_time_gains
from ..models import AccModel, AccParams
from ..qp.cvxpy_clarabel import CvxpyClarabelQP
from ._common import check_state, make_result, solve_each
from .base import BatchResult, ControlResult

__all__ = ["NoSlackFxtQp"]


class NoSlackFxtQp:
    """The slack-free FxT-CLF / CBF QP for the ACC. ``solve(x, a_L=0.0)``.

    Args:
        params: ACC parameters (paper defaults).
        T_ud: user-defined convergence time [s], > 0; mu: > 1.
        rho: fixed CBF rate [1/s], > 0.
        w_u: input weight [1/N^2], > 0 (default ``2/M^2``; the minimiser does not depend
            on it, there being one variable).
        barrier: safety function name (default the paper's "headway").
    """

    def __init__(
        self,
        params: AccParams | None = None,
        T_ud: float = 10.0,
        mu: float = 5.0,
        rho: float = 1.0,
        w_u: float | None = None,
        barrier: str = "headway",
        solver_options: dict[str, Any] | None = None,
    ) -> None:
        self.params = params if params is not None else AccParams()
        if not isinstance(self.params, AccParams):
            raise ConfigError(f"params must be an AccParams, got {type(self.params).__name__}")
        self.a1, self.a2, self.g1, self.g2 = fixed_time_gains(T_ud, mu)
        self.rho = check_positive("rho", rho)
        M, um = self.params.M, self.params.u_max
        self.w_u = check_positive("w_u", 2.0 / M**2 if w_u is None else w_u)
        self.barrier = barrier
        self.model = AccModel(self.params)
        self.goal = SpeedGoal(self.params.v_d)
        self.safety = acc_barrier(barrier, self.params)
        self.name = f"no_slack[{barrier}]"
        self.n_goal, self.n_safe, self.n_inputs = 0, 0, 1
        self.qp = CvxpyClarabelQP(
            np.array([self.w_u * M * M]),
            2,
            np.array([[M], [-M]]),
            np.array([um, um]),
            solver_options,
        )
        self.fixed_names = ("u_max", "u_min")
        self.row_names = ("goal:speed", f"safe:{barrier}")

    def is_dpp(self) -> bool:
        return self.qp.is_dpp()

    def solve(self, x: Any, a_L: float = 0.0) -> ControlResult:
        x = check_state(x, 3)
        M = self.params.M
        V, LfV, LgV = lie(self.goal, self.model, x, a_L=a_L)
        hS, Lfh, Lgh = lie(self.safety, self.model, x, a_L=a_L)
        pos = max(0.0, float(V))
        G = np.array([[float(LgV[0]) * M], [float(Lgh[0]) * M]])
        h = np.array(
            [
                -LfV - self.a1 * pos**self.g1 - self.a2 * pos**self.g2,
                -Lfh - self.rho * hS,
            ]
        )
        sol = self.qp.solve(G, h, np.zeros(1))
        return make_result(sol, self.model, x, 1, 0, 0, self.row_names, self.fixed_names, V, hS)

    def solve_batch(self, X: Any, a_L: Any = 0.0) -> BatchResult:
        return solve_each(self, X, 3, a_L=a_L)
