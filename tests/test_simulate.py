"""The numpy closed loop against closed forms, and the paper's scenario measured honestly."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
import pytest

from acc_sumo import AccParams, simulate_acc
from acc_sumo.acc.metrics import trace_metrics
from acc_sumo.cli import main
from acc_sumo.controllers import ControlResult
from acc_sumo.errors import ConfigError, SimulationError
from acc_sumo.studies.paper_acc import run_paper_study


@dataclass
class ConstantForce:
    """A stub controller: always the same force (to test the integrator alone)."""

    u: float
    params: AccParams = field(default_factory=AccParams)
    name: str = "constant"

    def solve(self, x: np.ndarray, a_L: float = 0.0) -> ControlResult:
        return ControlResult(
            np.array([self.u]), np.zeros(0), np.zeros(0), "optimal", False, (), 0.0
        )


def test_euler_closed_form_without_drag() -> None:
    """F_r = 0, constant u: v_f = v0 + a t and the Euler gap in closed form.

    D_k = D0 + k dt (v_l - v0) - a dt^2 k (k - 1) / 2.
    """
    p = AccParams(f0=0.0, f1=0.0, f2=0.0)
    a = 0.7
    df = simulate_acc(ConstantForce(a * p.M, p), 12.0, vl0=15.0, D0=40.0, dt=0.01, horizon=5.0)
    k = np.arange(len(df))
    np.testing.assert_allclose(df.v_f, 12.0 + a * 0.01 * k, rtol=0, atol=1e-10)
    D = 40.0 + k * 0.01 * (15.0 - 12.0) - a * 0.01**2 * k * (k - 1) / 2
    np.testing.assert_allclose(df.D, D, rtol=0, atol=1e-9)
    np.testing.assert_allclose(df.h_S, p.tau_d * df.v_f - df.D, atol=1e-12)
    assert len(df) == 501 and df.time.iloc[-1] == pytest.approx(5.0)


def test_semi_implicit_uses_new_speeds_and_drag() -> None:
    p = AccParams()
    ctrl = ConstantForce(500.0, p)
    lead = lambda t: 0.5 * math.sin(t)  # noqa: E731
    df = simulate_acc(
        ctrl, 20.0, vl0=18.0, D0=60.0, lead_accel=lead, horizon=3.0, scheme="semi_implicit"
    )
    vf, vl, D = 20.0, 18.0, 60.0
    for k in range(len(df) - 1):
        vf_n = max(0.0, vf + 0.01 * (500.0 - p.drag(vf)) / p.M)
        vl_n = max(0.0, vl + 0.01 * lead(k * 0.01))
        D = D + 0.01 * (vl_n - vf_n)
        vf, vl = vf_n, vl_n
    # the trace is rounded to 1e-9 of each unit (acc_sumo.acc.schema.TRACE_DECIMALS)
    assert df.v_f.iloc[-1] == pytest.approx(vf, abs=6e-10)
    assert df.v_l.iloc[-1] == pytest.approx(vl, abs=6e-10)
    assert df.D.iloc[-1] == pytest.approx(D, abs=1e-9)


def test_speed_clipped_and_collision_stops_run() -> None:
    p = AccParams()
    df = simulate_acc(ConstantForce(-p.u_max, p), 1.0, vl0=0.0, D0=5.0, horizon=3.0)
    assert df.v_f.min() == 0.0 and not df.attrs["collided"]
    crash = simulate_acc(ConstantForce(p.u_max, p), 20.0, vl0=0.0, D0=5.0, horizon=5.0)
    assert crash.attrs["collided"] and bool(crash.collided.iloc[-1])
    assert crash.D.iloc[-1] <= 0 and (crash.D.iloc[:-1] > 0).all()
    assert crash.attrs["collision_time"] == pytest.approx(crash.time.iloc[-1])


@pytest.mark.parametrize(
    "kwargs,match",
    [
        ({"dt": 0.0}, "dt"),
        ({"horizon": -1.0}, "horizon"),
        ({"D0": float("nan")}, "D0"),
        ({"vl0": -1.0}, "vl0"),
        ({"scheme": "rk4"}, "scheme"),
        ({"lead_accel": "x"}, "lead_accel"),
    ],
)
def test_bad_simulation_input(kwargs: dict, match: str) -> None:
    with pytest.raises(ConfigError, match=match):
        simulate_acc(ConstantForce(0.0), 18.0, **kwargs)


def test_non_finite_lead_accel_is_simulation_error() -> None:
    with pytest.raises(SimulationError, match="lead_accel"):
        simulate_acc(ConstantForce(0.0), 18.0, lead_accel=lambda t: float("nan"))


def test_metrics_on_known_trace() -> None:
    p = AccParams(f0=0.0, f1=0.0, f2=0.0)
    df = simulate_acc(ConstantForce(0.5 * p.M, p), 20.0, vl0=20.0, D0=100.0, horizon=10.0)
    m = trace_metrics(df, p)
    # v_f = 20 + 0.5 t reaches 22 - 0.1 at t = 3.8 (first step strictly inside: 3.81)
    assert m["reach_time_s"] == pytest.approx(3.81, abs=1e-9)
    assert m["reached_within_T_ud"]
    assert m["energy_a2"] == pytest.approx(0.25 * 0.01 * len(df))
    assert m["saturation_fraction"] == 0.0 and m["rms_jerk"] == 0.0
    assert not m["collided"] and math.isnan(m["sup_delta1"])


# ----------------------------------------------------------------- honest reproduction
@pytest.fixture(scope="module")
def paper_runs():
    metrics, traces = run_paper_study(vf0s=[18.0], workers=2, progress=False)
    return metrics.set_index("controller"), traces


@pytest.mark.slow
def test_paper_scenario_measured(paper_runs) -> None:
    """v_f(0) = 18, v_l = 10 constant, D(0) = 150, dt = 0.01, 20 s; default weights.

    Asserts what was measured (README table); nothing is tuned per controller.
    """
    m, _ = paper_runs
    steps = 2001
    faithful = m.loc["paper"]
    # the paper's QP exactly as printed drives into the lead (docs/theory.md, section 3)
    assert faithful.left_safe_set and faithful.collided
    assert 12.0 < faithful.collision_time_s < 15.0
    assert faithful.reached_within_T_ud and faithful.infeasible_steps == 0
    opt = m.loc["paper+optimal+recovery"]
    assert not opt.collided and opt.reached_within_T_ud
    assert 0.0 < opt.max_h_S < 0.1  # leaves the headway set by centimetres (Euler, dt)
    rss = m.loc["paper+rss+recovery"]
    assert not rss.left_safe_set and not rss.collided
    assert not rss.reached_within_T_ud and math.isnan(rss.reach_time_s)  # too conservative
    ah = m.loc["ames-headway"]
    assert ah.infeasible_steps > 100 and ah.left_safe_set and not ah.collided
    for lb in ("ames-optimal", "ames-conservative"):
        r = m.loc[lb]
        assert r.max_h_S < 1e-3 and not r.collided and r.reached_within_T_ud
        assert r.infeasible_steps == 0
    ns = m.loc["no-slack"]
    assert ns.infeasible_steps == steps and not ns.reached_within_T_ud


def test_demo_cli_writes_outputs(tmp_path) -> None:
    rc = main(
        [
            "demo",
            "--vf0",
            "18",
            "--controllers",
            "paper",
            "--horizon",
            "1",
            "--workers",
            "1",
            "--out",
            str(tmp_path),
        ]
    )
    assert rc == 0
    for name in ("metrics.csv", "summary.csv", "traces.parquet"):
        assert (tmp_path / name).exists()


def test_cli_bad_controller_names_closest(capsys) -> None:
    rc = main(["demo", "--controllers", "papr", "--out", "/tmp/never"])
    assert rc == 2
    assert "did you mean 'paper'" in capsys.readouterr().err
