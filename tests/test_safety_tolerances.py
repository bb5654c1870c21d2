"""Safety accounting: contact and safe-set tolerances (the same whatever the QP backend's
round-off), "touching at standstill" (never a collision, never the end of a run), and
runs shortened because a vehicle left the network (flagged, never silent)."""

from __future__ import annotations

import math
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from types import SimpleNamespace
from typing import Any

import numpy as np
import pandas as pd
import pytest

from acc_sumo import AccParams, simulate_acc
from acc_sumo.acc.metrics import METRICS_VERSION, run_metrics, summarise, trace_metrics
from acc_sumo.acc.schema import (
    CONTACT_TOL_M,
    METRIC_COLUMNS,
    SAFE_SET_TOL_M,
    STANDSTILL_SPEED,
    summary_unit,
)
from acc_sumo.controllers import ControlResult


@dataclass
class ConstantForce:
    u: float
    params: AccParams = field(default_factory=AccParams)
    name: str = "constant"

    def solve(self, x: np.ndarray, a_L: float = 0.0) -> ControlResult:
        return ControlResult(
            np.array([self.u]), np.zeros(0), np.zeros(0), "optimal", False, (), 0.0
        )


def test_tolerances_are_documented_constants() -> None:
    assert CONTACT_TOL_M == 1e-6 and SAFE_SET_TOL_M == 1e-6 and STANDSTILL_SPEED == 0.01
    assert METRICS_VERSION == 6
    for col in ("touching", "touching_time_s", "left_network_s", "complete"):
        assert col in METRIC_COLUMNS
    assert METRIC_COLUMNS["touching_time_s"].unit == "s"
    assert METRIC_COLUMNS["left_network_s"].unit == "s"
    assert METRIC_COLUMNS["touching"].unit == METRIC_COLUMNS["complete"].unit == "bool"


# ------------------------------------------------------------------ numpy closed loop
def creep(D0: float, vf0: float, horizon: float = 20.0) -> pd.DataFrame:
    """Follower creeping into a stopped lead (u = 0: drag stops it); the lead drives
    off at t = 10 s."""
    return simulate_acc(
        ConstantForce(0.0),
        vf0,
        vl0=0.0,
        D0=D0,
        lead_accel=lambda t: 0.5 if t >= 10.0 else 0.0,
        horizon=horizon,
    )


def test_touching_at_standstill_never_ends_the_run() -> None:
    df = creep(5e-12, 1e-9)  # D: 5e-12 -> -5e-12 m (round-off contact), both at rest
    # the trace keeps D to 1e-9 m (acc_sumo.acc.schema.TRACE_DECIMALS): -5e-12 m reads -0
    assert df.D.min() <= 0 and df.D.min() > -CONTACT_TOL_M
    assert len(df) == 2001 and not df.attrs["collided"] and not df.collided.any()
    assert df.D.iloc[-1] > 10.0  # the rest of the cycle was simulated: the lead drove off
    m = trace_metrics(df, AccParams())
    assert not m["collided"] and math.isnan(m["collision_time_s"])
    assert m["touching"] and m["touching_time_s"] == pytest.approx(10.0, abs=0.02)


def test_contact_beyond_the_tolerance_is_a_collision() -> None:
    df = creep(5e-12, 1e-3)  # D(1) = -1e-5 m < -CONTACT_TOL_M
    assert df.attrs["collided"] and len(df) == 2 and df.collided.iloc[-1]
    m = trace_metrics(df, AccParams())
    assert m["collided"] and m["collision_time_s"] == pytest.approx(0.01)


def synthetic(D_rest: float, h_noise: float) -> pd.DataFrame:
    """A trace that rides the safe-set boundary (h_S = +-h_noise) and then stands still
    behind a stopped lead at D = D_rest: what two QP backends give on one trajectory."""
    n = 3000
    t = np.arange(n) * 0.01
    vf = np.where(t < 20.0, 10.0, 0.0)
    D = np.where(t < 20.0, 18.0, D_rest)
    hS = np.where(t < 20.0, h_noise * np.where(np.arange(n) % 2 == 0, 1.0, -1.0), -D_rest)
    return pd.DataFrame({
        "time": t, "v_f": vf, "v_l": vf.copy(), "D": D, "u": np.zeros(n), "h_S": hS,
        "status": "optimal", "fallback": False,
    })  # fmt: skip


KEYS = ("collided", "touching", "touching_time_s", "left_safe_set", "time_outside_s")


def test_backends_round_off_gives_the_same_safety_metrics() -> None:
    p = AccParams()
    a = trace_metrics(synthetic(+1e-11, 2e-13), p)  # e.g. cvxpy
    b = trace_metrics(synthetic(-5e-14, -2e-13), p)  # e.g. the exact backend
    assert {k: a[k] for k in KEYS} == {k: b[k] for k in KEYS}
    assert not a["collided"] and a["touching"] and a["touching_time_s"] == pytest.approx(10.0)
    assert not a["left_safe_set"] and a["time_outside_s"] == 0.0
    assert a["max_h_S"] == pytest.approx(2e-13)  # the raw maximum is still reported
    out = trace_metrics(synthetic(1.0, 2e-6), p)  # 2 um outside: outside
    assert out["left_safe_set"] and out["time_outside_s"] == pytest.approx(10.0)
    assert not out["touching"]


def test_a_sumo_collision_event_is_a_collision_whatever_the_gap() -> None:
    tr = synthetic(1e-11, 0.0).assign(
        vehicle="p.1", driver="f", leader="p.0", a=0.0, u=np.nan
    )
    ev = pd.DataFrame(
        [{"time": 25.0, "vehicle": "p.1", "kind": "collision", "other": "p.0",
          "value": 0.0, "detail": ""}]
    )  # fmt: skip
    s = SimpleNamespace(
        drivers={"f": SimpleNamespace(params=AccParams(), options={})},
        horizon=29.99,
        step_length=0.01,
    )
    (row,) = run_metrics(tr, ev, s, "f")
    assert row["collided"] and row["collisions"] == 1 and row["collision_time_s"] == 25.0
    assert row["complete"] and math.isnan(row["left_network_s"])


# --------------------------------------------------------------------- SUMO events
def test_safe_set_events_use_the_metrics_tolerance(tmp_path: Path) -> None:
    from acc_sumo.sumo.events import EventTracker
    from acc_sumo.sumo.trace import EventLog, read_events

    with EventLog(tmp_path / "events.csv") as log:
        tr = EventTracker(log, {})
        for k, h in enumerate([-1.0, 2e-13, -3e-14, 5e-7, 2e-6, 3e-6, 1e-7, -1.0]):
            obs = SimpleNamespace(
                t=k * 0.1, ids=["v"], leaders=["l"], D=np.array([10.0]), h_S=np.array([h]),
                lanes=[""],
                roster=SimpleNamespace(is_ctrl=np.array([False]), u_full=np.array([-np.inf]),
                                       controlled=np.zeros(0, dtype=int)),
            )  # fmt: skip
            out = SimpleNamespace(
                u=np.array([np.nan]), fallback=np.array([False]), status=["sumo"]
            )
            tr.step(obs, out)  # type: ignore[arg-type]
    ev = read_events(tmp_path / "events.csv")
    kinds = ev[ev.kind.isin(["safe_exit", "safe_return"])]
    assert list(kinds.kind) == ["safe_exit", "safe_return"]  # 2e-6 m out, back at 1e-7 m
    assert kinds.time.tolist() == pytest.approx([0.4, 0.6])


# ------------------------------------------------------------------------ SUMO runs
SCEN = """
name = "touch"
network = "straight"
step_length = 0.1
horizon = 3.0
record = "followers"

[vtypes.car]
minGap = 0.0            # SUMO inserts a car no closer than its minGap

[drivers.lead]
kind = "constant"
[drivers.f]
kind = "fxt_cbf"

[[platoons]]
id = "p"
members = ["lead", "f"]
front = 165.0
gaps = [0.0]
speeds = [0.0, 0.0]
"""


def sumo_run(tmp_path: Path, text: str, v_ref: float) -> tuple[Any, Any]:
    from test_sumo_loop import PController

    from acc_sumo.sumo.loop import run_scenario
    from acc_sumo.sumo.scenario import parse_scenario

    spec = parse_scenario(tomllib.loads(text))
    return spec, run_scenario(spec, tmp_path, controllers={"f": PController(v_ref, gap_min=-1)})


@pytest.mark.sumo
def test_sumo_touching_at_standstill_is_not_a_collision(tmp_path: Path) -> None:
    spec, r = sumo_run(tmp_path, SCEN, 0.0)  # bumper to bumper, both standing: D = 0.000
    assert r.ok and not r.truncated and r.n_collisions == 0
    f = r.trace().query("vehicle == 'p.1'")
    assert (f.D.abs() <= CONTACT_TOL_M).all() and (f.v_f == 0).all()
    (row,) = run_metrics(r.trace(), r.events(), spec, "f")
    assert not row["collided"] and row["collisions"] == 0
    assert row["touching"] and row["touching_time_s"] == pytest.approx(3.1)
    assert row["complete"] and not row["left_safe_set"]


LEAVES = (
    SCEN.replace("front = 165.0", "front = 19990.0")
    .replace("gaps = [0.0]", "gaps = [500.0]")
    .replace("speeds = [0.0, 0.0]", "speeds = [20.0, 20.0]")
)  # the lead's front is 10 m before the end of the 20 km road


@pytest.mark.sumo
def test_a_lead_leaving_the_road_flags_the_run(tmp_path: Path) -> None:
    spec, r = sumo_run(tmp_path, LEAVES, 20.0)
    assert r.ok and r.error is None  # not an error ...
    assert r.truncated and r.left_network == {"p.0": pytest.approx(0.5)}  # ... but flagged
    assert r.end_reason == "horizon"
    ev = r.events()
    assert ((ev.kind == "arrived") & (ev.vehicle == "p.0")).sum() == 1  # untraced lead too
    (row,) = run_metrics(r.trace(), ev, spec, "f")
    assert row["left_network_s"] == pytest.approx(0.5) and not row["complete"]


@pytest.mark.sumo
def test_every_traced_vehicle_leaving_ends_the_run(tmp_path: Path) -> None:
    text = LEAVES.replace("gaps = [500.0]", "gaps = [20.0]")  # the follower follows it out
    spec, r = sumo_run(tmp_path, text, 20.0)
    assert r.end_reason == "all_left" and r.truncated and set(r.left_network) == {"p.0", "p.1"}
    assert r.n_steps < 30
    (row,) = run_metrics(r.trace(), r.events(), spec, "f")
    assert row["left_network_s"] == pytest.approx(r.left_network["p.0"])
    assert not row["complete"]


@pytest.mark.sumo
def test_a_whole_run_is_complete(tmp_path: Path) -> None:
    text = LEAVES.replace("front = 19990.0", "front = 1000.0")
    spec, r = sumo_run(tmp_path, text, 20.0)
    assert not r.truncated and r.left_network == {} and r.end_reason == "horizon"
    (row,) = run_metrics(r.trace(), r.events(), spec, "f")
    assert row["complete"] and math.isnan(row["left_network_s"]) and not row["touching"]


def test_summary_counts_touching_and_incomplete_vehicles() -> None:
    base = {"scenario": "s", "controller": "c", "vehicle": "p.1", "collided": False,
            "left_safe_set": False, "reached_within_T_ud": True, "run_status": "ok"}  # fmt: skip
    rows = [
        {**base, "run_id": "a", "touching": True, "complete": True},
        {**base, "run_id": "b", "touching": False, "complete": False},
        {**base, "run_id": "c", "touching": True, "complete": False},
        {"scenario": "s", "controller": "c", "run_id": "d", "vehicle": "", "run_status": "error"},
    ]
    s = summarise(pd.DataFrame(rows))
    assert s.touching.iloc[0] == 2 and s.incomplete.iloc[0] == 2 and s.failed_runs.iloc[0] == 1
    assert summary_unit("touching") == summary_unit("incomplete") == "count"


@pytest.mark.sumo
def test_cli_exit_status_of_a_shortened_run(tmp_path: Path, capsys) -> None:
    from acc_sumo.cli import main

    p = tmp_path / "leaves.toml"
    p.write_text(LEAVES)  # the lead leaves the 20 km road after 0.5 s
    assert main(["run", str(p), "--out", str(tmp_path / "o")]) == 3
    err = capsys.readouterr().err
    assert "ended before its horizon" in err and "p.0 at 0.5 s" in err
