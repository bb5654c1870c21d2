"""Control-affine models: the interface, the paper's ACC longitudinal model, a generic one.

A control-affine system (paper eq. ``cont aff sys``) is

    xdot = f(x) + g(x) u,        A_u u <= b_u,

with ``x`` in R^n and ``u`` in R^m. A model here provides ``f(x, **w)`` (``w`` are the
exogenous signals such as the lead's acceleration), ``g(x)``, the input polytope
``(A_u, b_u)``, an ``input_scale`` (the solver works in ``u / input_scale`` so that the
numbers it sees are O(1)) and a ``fallback_input(x)`` used when a QP is not solved.

The ACC model (paper section "Adaptive Cruise Control Problem", SPEC section 3) has
state ``x = [v_f, v_l, D]`` and

    f(x) = [-F_r(v_f)/M, a_L, v_l - v_f],   g = [1/M, 0, 0],
    F_r(v) = f0 + f1 v + f2 v^2,            |u| <= u_max = 0.25 M a_g.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any, Protocol, runtime_checkable

import numpy as np

from .errors import ConfigError, check_finite_array, check_positive, check_range

__all__ = ["G_ACC", "AccModel", "AccParams", "ControlAffineModel", "GenericModel"]

#: gravitational acceleration used by the paper, m/s^2
G_ACC = 9.81


@runtime_checkable
class ControlAffineModel(Protocol):
    """What a controller needs from a model (shapes: x (n,), f (n,), g (n, m))."""

    @property
    def n_states(self) -> int: ...

    @property
    def n_inputs(self) -> int: ...

    def f(self, x: np.ndarray, **w: Any) -> np.ndarray: ...

    def g(self, x: np.ndarray) -> np.ndarray: ...

    @property
    def A_u(self) -> np.ndarray: ...

    @property
    def b_u(self) -> np.ndarray: ...

    @property
    def input_scale(self) -> np.ndarray: ...

    def fallback_input(self, x: np.ndarray) -> np.ndarray: ...


@dataclass(frozen=True)
class AccParams:
    """Parameters of the ACC case study; defaults are the paper's values (SPEC section 3).

    Attributes (units in brackets):
        M: follower mass [kg]
        f0, f1, f2: rolling/aerodynamic drag F_r = f0 + f1 v + f2 v^2 [N, N s/m, N s^2/m^2]
        a_g: gravitational acceleration [m/s^2]
        u_max_g: input bound as a fraction of M a_g (u_max = u_max_g M a_g) [-]
        v_d: desired follower speed [m/s]
        tau_d: desired time headway [s] (not printed in the paper; Ames et al.'s value)
        a_l: lead acceleration bound as a fraction of a_g, |a_L| < a_l a_g [-]
    """

    M: float = 1650.0
    f0: float = 0.1
    f1: float = 5.0
    f2: float = 0.25
    a_g: float = G_ACC
    u_max_g: float = 0.25
    v_d: float = 22.0
    tau_d: float = 1.8
    a_l: float = 0.3

    def __post_init__(self) -> None:
        check_positive("M", self.M)
        for name in ("f0", "f1", "f2"):
            check_positive(name, getattr(self, name), strict=False)
        check_positive("a_g", self.a_g)
        check_positive("u_max_g (u_max = u_max_g * M * a_g)", self.u_max_g)
        check_positive("v_d", self.v_d, strict=False)
        check_positive("tau_d", self.tau_d)
        check_range("a_l", self.a_l, 0.0, 10.0)

    @property
    def u_max(self) -> float:
        """Input bound [N]: u in [-u_max, u_max]."""
        return self.u_max_g * self.M * self.a_g

    @property
    def brake_decel(self) -> float:
        """Drag-free full-braking deceleration c_d a_g = u_max / M [m/s^2]."""
        return self.u_max / self.M

    @property
    def lead_brake(self) -> float:
        """Worst lead deceleration b_l = a_l a_g [m/s^2]."""
        return self.a_l * self.a_g

    def drag(self, v: Any) -> Any:
        """F_r(v) = f0 + f1 v + f2 v^2 [N] (works on arrays)."""
        return self.f0 + self.f1 * v + self.f2 * v * v

    def accel(self, u: Any, v: Any) -> Any:
        """Follower acceleration (u - F_r(v)) / M [m/s^2], the paper's dynamics."""
        return (u - self.drag(v)) / self.M


@dataclass(frozen=True)
class AccModel:
    """The paper's ACC longitudinal model as a :class:`ControlAffineModel`.

    State ``x = [v_f, v_l, D]`` (follower speed [m/s], lead speed [m/s], bumper gap [m]);
    exogenous ``a_L`` (lead acceleration [m/s^2]); one input ``u`` (force [N]).
    The solver's input unit is ``u / M`` (m/s^2), so ``input_scale = [M]``.
    Functions accept a single state (3,) or a stack (N, 3).
    """

    params: AccParams = field(default_factory=AccParams)
    n_states: int = 3
    n_inputs: int = 1
    #: f and g accept stacked states (N, 3); controllers then build rows in bulk
    supports_batch: bool = True

    def f(self, x: np.ndarray, a_L: Any = 0.0, **_: Any) -> np.ndarray:
        x = np.asarray(x, dtype=float)
        vf, vl = x[..., 0], x[..., 1]
        out = np.empty_like(x)
        out[..., 0] = -self.params.drag(vf) / self.params.M
        out[..., 1] = a_L
        out[..., 2] = vl - vf
        return out

    def g(self, x: np.ndarray) -> np.ndarray:
        x = np.asarray(x, dtype=float)
        out = np.zeros((*x.shape, 1))
        out[..., 0, 0] = 1.0 / self.params.M
        return out

    @property
    def A_u(self) -> np.ndarray:
        return np.array([[1.0], [-1.0]])

    @property
    def b_u(self) -> np.ndarray:
        return np.array([self.params.u_max, self.params.u_max])

    @property
    def input_scale(self) -> np.ndarray:
        return np.array([self.params.M])

    def fallback_input(self, x: np.ndarray) -> np.ndarray:
        """Full braking, u = -u_max: the documented fallback of every ACC controller."""
        return np.array([-self.params.u_max])


@dataclass(frozen=True)
class GenericModel:
    """A control-affine model from callables, for systems other than the ACC.

    ``f_fn(x, **w) -> (n,)``, ``g_fn(x) -> (n, m)``; input polytope ``A_u u <= b_u``
    (must be bounded for the fallback to be meaningful); ``fallback`` is the input used
    when a QP is not solved (default: the zero input if admissible, else an error).
    """

    n_states: int
    n_inputs: int
    f_fn: Callable[..., np.ndarray]
    g_fn: Callable[[np.ndarray], np.ndarray]
    A_u_matrix: np.ndarray
    b_u_vector: np.ndarray
    scale: np.ndarray | None = None
    fallback: np.ndarray | None = None

    def __post_init__(self) -> None:
        if int(self.n_states) < 1 or int(self.n_inputs) < 1:
            raise ConfigError(
                f"n_states and n_inputs must be >= 1, got {self.n_states}, {self.n_inputs}"
            )
        A = check_finite_array("A_u", self.A_u_matrix, (-1, self.n_inputs))
        b = check_finite_array("b_u", self.b_u_vector, (A.shape[0],))
        object.__setattr__(self, "A_u_matrix", A)
        object.__setattr__(self, "b_u_vector", b)
        s = np.ones(self.n_inputs) if self.scale is None else self.scale
        s = check_finite_array("input_scale", s, (self.n_inputs,))
        if np.any(s <= 0):
            raise ConfigError(f"input_scale must be > 0 elementwise, got {s.tolist()}")
        object.__setattr__(self, "scale", s)
        fb = np.zeros(self.n_inputs) if self.fallback is None else self.fallback
        fb = check_finite_array("fallback", fb, (self.n_inputs,))
        if np.any(A @ fb > b + 1e-9):
            raise ConfigError(
                f"fallback input {fb.tolist()} violates A_u u <= b_u; give an admissible one"
            )
        object.__setattr__(self, "fallback", fb)

    def f(self, x: np.ndarray, **w: Any) -> np.ndarray:
        return np.asarray(self.f_fn(np.asarray(x, dtype=float), **w), dtype=float)

    def g(self, x: np.ndarray) -> np.ndarray:
        return np.asarray(self.g_fn(np.asarray(x, dtype=float)), dtype=float).reshape(
            self.n_states, self.n_inputs
        )

    @property
    def A_u(self) -> np.ndarray:
        return self.A_u_matrix

    @property
    def b_u(self) -> np.ndarray:
        return self.b_u_vector

    @property
    def input_scale(self) -> np.ndarray:
        return np.asarray(self.scale)  # validated and set in __post_init__

    def fallback_input(self, x: np.ndarray) -> np.ndarray:
        return np.array(self.fallback, dtype=float)
