"""Every controller gives the same answer with every QP backend (single and batched)."""

from __future__ import annotations

import numpy as np
import pytest

from acc_sumo import simulate_acc
from acc_sumo.controllers import AmesCbfQp, FxtCbfQp, NoSlackFxtQp
from acc_sumo.errors import ConfigError

MAKERS = {
    "paper": lambda b: FxtCbfQp(backend=b),
    "optimal+recovery": lambda b: FxtCbfQp(barrier="optimal", recovery=True, backend=b),
    "rss+recovery": lambda b: FxtCbfQp(barrier="rss", recovery=True, backend=b),
    "ames": lambda b: AmesCbfQp(barrier="optimal", backend=b),
    "ames-headway": lambda b: AmesCbfQp(barrier="headway", backend=b),
    "no-slack": lambda b: NoSlackFxtQp(backend=b),
}


def states(n: int, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    X = np.column_stack([rng.uniform(0, 35, n), rng.uniform(0, 35, n), rng.uniform(1, 150, n)])
    return X, rng.uniform(-2.9, 2.9, n)


@pytest.mark.parametrize("name", list(MAKERS))
@pytest.mark.parametrize("backend", ["exact", "clarabel-batch"])
def test_backends_agree_with_reference(name: str, backend: str) -> None:
    ref, other = MAKERS[name]("cvxpy"), MAKERS[name](backend)
    X, aL = states(150)
    b = other.solve_batch(X, a_L=aL)
    n_ok = 0
    for i in range(len(X)):
        r = ref.solve(X[i], a_L=aL[i])
        s = other.solve(X[i], a_L=aL[i])
        assert s.status == b.status[i]
        if r.ok and s.ok:
            n_ok += 1
            tol = 1e-6 if backend == "exact" else 1e-5
            assert b.u[i, 0] == pytest.approx(r.u[0], rel=tol, abs=tol * 1e3)
            assert s.u[0] == pytest.approx(b.u[i, 0], rel=tol / 10, abs=tol * 1e3)
        if r.status == "infeasible" and backend == "exact":
            assert s.status == "infeasible" and s.fallback
        assert np.all(np.isfinite(b.u))
    assert n_ok >= (10 if name == "no-slack" else 50)  # no-slack: mostly infeasible


def test_exact_backend_closed_loop_matches_reference() -> None:
    """The paper's scenario with the exact backend: same trajectory, same crash step."""
    a = simulate_acc(FxtCbfQp(backend="cvxpy"), 18.0)
    b = simulate_acc(FxtCbfQp(backend="exact"), 18.0)
    assert len(a) == len(b) and a.attrs["collision_time"] == b.attrs["collision_time"]
    np.testing.assert_allclose(a.v_f, b.v_f, atol=1e-6)
    np.testing.assert_allclose(a.D, b.D, atol=1e-5)


def test_exact_backend_solves_where_clarabel_fails() -> None:
    """Near the goal with the safety row braking, delta1 ~ 1/h_G: Clarabel gives up."""
    x = np.array([22.0 - 1.96e-8, 19.0, 0.0])
    ctrl = FxtCbfQp(barrier="optimal", recovery=True, backend="exact")
    hb = float(ctrl.safeties[0].value_grad(x)[0])  # value at D = 0; h is linear in D
    x[2] = hb - 0.1  # h_S = 0.1 > 0: outside, recovery on
    r = ctrl.solve(x)
    assert r.ok and r.delta1[0] > 1e6 and r.delta2[0] == pytest.approx(0.5, abs=1e-9)


def test_unknown_backend() -> None:
    with pytest.raises(ConfigError, match="did you mean 'exact'"):
        FxtCbfQp(backend="exakt")


@pytest.mark.parametrize("name", ["paper", "ames", "no-slack"])
def test_small_batches_take_the_scalar_path(name: str) -> None:
    """N <= SMALL_BATCH: one solve per vehicle, the same answers as the vectorised path."""
    ctrl = MAKERS[name]("exact")
    X, aL = states(12, seed=3)
    big = ctrl.solve_batch(X, a_L=aL)
    for i in range(0, 12, 3):
        small = ctrl.solve_batch(X[i : i + 3], a_L=aL[i : i + 3])
        assert list(small.status) == list(big.status[i : i + 3])
        np.testing.assert_allclose(small.u, big.u[i : i + 3], rtol=1e-7, atol=1e-6)
