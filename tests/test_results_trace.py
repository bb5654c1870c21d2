"""Traces a reader can use: positions, rounded values with units, SUMO's ACC with its force.

One short SUMO run on the straight road (a constant lead, the paper's QP with RSS and
recovery, SUMO's ACC behind it), 6 s at dt = 0.1 s; and the numpy loop's trace.
"""

from __future__ import annotations

import numpy as np
import pandas as pd
import pyarrow.parquet as pq
import pytest

from acc_sumo import simulate_acc
from acc_sumo.acc.metrics import run_metrics
from acc_sumo.acc.model import AccParams
from acc_sumo.acc.schema import SUMO_TRACE_COLUMNS, TRACE_COLUMNS, TRACE_DECIMALS
from acc_sumo.controllers import FxtCbfQp
from acc_sumo.sumo.scenario import parse_scenario

SCENARIO = {
    "name": "trace_check",
    "network": "straight",
    "step_length": 0.1,
    "horizon": 6.0,
    "vtypes": {
        "car": {"length": 5.0, "minGap": 2.5, "maxSpeed": 45.0},
        "acc": {"length": 5.0, "minGap": 2.5, "maxSpeed": 45.0, "accel": 2.45, "decel": 2.45,
                "tau": 1.8},
    },
    "drivers": {
        "lead": {"kind": "constant"},
        "safe": {"kind": "fxt_cbf", "options": {"barrier": "rss", "recovery": True}},
        "acc": {"kind": "sumo_acc", "vtype": "acc", "params": {"M": 1500.0, "f1": 4.0}},
    },
    "platoons": [
        {"id": "p", "members": ["lead", "safe", "acc"], "front": 200.0, "gaps": [40.0, 30.0],
         "speeds": [10.0, 14.0, 13.0]}
    ],
}  # fmt: skip


@pytest.fixture(scope="module")
def run(tmp_path_factory: pytest.TempPathFactory) -> tuple[pd.DataFrame, pd.DataFrame, object]:
    from acc_sumo.sumo.loop import run_scenario

    out = tmp_path_factory.mktemp("trace")
    spec = parse_scenario(SCENARIO, ".")
    r = run_scenario(spec, out)
    assert r.ok, r.error
    return r.trace(), r.events(), (spec, r)


@pytest.mark.sumo
def test_trace_has_positions_that_agree_with_the_gap(run: tuple) -> None:
    tr, _, _ = run
    for col in ("edge", "lane", "lane_pos", "x", "y"):
        assert col in tr.columns
    assert list(tr.columns) == list(SUMO_TRACE_COLUMNS)
    assert (tr.lane != "").all() and (tr.edge != "").all()
    assert (tr.edge == tr.lane.str.rpartition("_")[0]).all()
    assert np.isfinite(tr[["lane_pos", "x", "y"]].to_numpy()).all()
    # independent check: on one lane, gap = leader's front - its length - own front, and
    # the plane distance between the fronts is gap + length on a straight road
    by = {v: g.set_index("time") for v, g in tr.groupby("vehicle")}
    for follower, leader in (("p.1", "p.0"), ("p.2", "p.1")):
        f, lv = by[follower], by[leader]
        same = f.index[(f.lane == lv.loc[f.index, "lane"]).to_numpy()]
        assert len(same) > 50
        gap = lv.loc[same, "lane_pos"] - 5.0 - f.loc[same, "lane_pos"]
        np.testing.assert_allclose(gap, f.loc[same, "D"], atol=1e-5)
        dist = np.hypot(lv.loc[same, "x"] - f.loc[same, "x"], lv.loc[same, "y"] - f.loc[same, "y"])
        np.testing.assert_allclose(dist, f.loc[same, "D"] + 5.0, atol=1e-5)
    # the fronts move forward by v dt per step (SUMO's x += v_new dt)
    lead = by["p.0"]
    np.testing.assert_allclose(np.diff(lead.lane_pos), 10.0 * 0.1, atol=1e-6)


@pytest.mark.sumo
def test_trace_values_are_rounded_and_units_are_in_the_file(run: tuple) -> None:
    tr, _, (spec, r) = run
    for col, dec in TRACE_DECIMALS.items():
        if col in tr.columns:
            x = tr[col].to_numpy(float)
            fin = np.isfinite(x)
            np.testing.assert_array_equal(x[fin], np.round(x[fin], dec), err_msg=col)
    k = np.arange(int(spec.horizon / spec.step_length) + 1)
    times = np.sort(tr.time.unique())
    np.testing.assert_array_equal(times, np.round(k * spec.step_length, 6))
    assert 0.3 in set(times) and 0.30000000000000004 not in set(times)
    schema = pq.read_schema(str(r.trace_path))
    for f in schema:
        meta = {k.decode(): v.decode() for k, v in (f.metadata or {}).items()}
        assert meta["unit"] == TRACE_COLUMNS[f.name].unit, f.name
        assert meta["description"] == TRACE_COLUMNS[f.name].description
    from acc_sumo.sumo.trace import trace_units

    assert trace_units(r.trace_path)["D"] == "m" and trace_units(r.trace_path)["u"] == "N"


@pytest.mark.sumo
def test_sumo_acc_has_its_equivalent_force_and_the_energy_of_the_metrics(run: tuple) -> None:
    tr, ev, (spec, _) = run
    acc = tr[tr.driver == "acc"].reset_index(drop=True)
    assert (acc.status == "sumo").all() and len(acc) > 50
    p = spec.drivers["acc"].params
    assert p.M == 1500.0 and p.f1 == 4.0  # the driver's own model, not the defaults
    u = acc.u.to_numpy(float)
    assert np.isfinite(u).all()
    np.testing.assert_allclose(
        u, p.M * acc.a + p.f0 + p.f1 * acc.v_f + p.f2 * acc.v_f**2, atol=1e-5
    )
    assert np.abs(acc.a).max() > 0.05  # it does accelerate or brake: u is not just F_r
    dt = spec.step_length
    (row,) = run_metrics(tr, ev, spec, "acc")
    assert row["energy_u2"] == pytest.approx(float(np.sum(u * u) * dt), rel=1e-9)
    assert row["energy_a2"] == pytest.approx(float(np.sum((u / p.M) ** 2) * dt), rel=1e-9)
    lead = tr[tr.driver == "lead"]
    assert lead.u.isna().all()  # a scripted lead has no force of its own


def test_numpy_trace_is_rounded_like_a_sumo_trace() -> None:
    df = simulate_acc(FxtCbfQp(AccParams()), 18.0, vl0=10.0, D0=150.0, horizon=1.0)
    assert df.time.iloc[35] == 0.35 and repr(float(df.time.iloc[57])) == "0.57"
    for col, dec in TRACE_DECIMALS.items():
        if col in df.columns:
            x = df[col].to_numpy(float)
            fin = np.isfinite(x)
            np.testing.assert_array_equal(x[fin], np.round(x[fin], dec), err_msg=col)
    # rounding changes no step: the state is integrated unrounded
    raw_vf = 18.0
    p = AccParams()
    ctrl = FxtCbfQp(p)
    vf, vl, D = 18.0, 10.0, 150.0
    for _ in range(len(df) - 1):
        u = float(ctrl.solve(np.array([vf, vl, D]), a_L=0.0).u[0])
        vf_n = max(0.0, vf + 0.01 * p.accel(u, vf))
        D = D + 0.01 * (vl - vf)
        vf = vf_n
    assert raw_vf != vf and df.v_f.iloc[-1] == pytest.approx(vf, abs=6e-10)
    assert df.D.iloc[-1] == pytest.approx(D, abs=6e-10)
