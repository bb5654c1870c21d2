"""``acc-sumo run SCENARIO.toml --out D`` writes metrics.csv per traced vehicle, with units."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from acc_sumo.cli import main
from acc_sumo.sumo.trace import read_trace

pytestmark = pytest.mark.sumo

TOML = """
name = "one_run"
network = "straight"
step_length = 0.1
horizon = 8.0

[vtypes.acc]
length = 5.0
minGap = 2.5
maxSpeed = 45.0
accel = 2.45
decel = 2.45
tau = 1.8

[drivers.lead]
kind = "piecewise"
times = [3.0, 5.0]
accels = [-2.0, 0.0]

[drivers.safe]
kind = "fxt_cbf"
options = { barrier = "rss", recovery = true }

[drivers.acc]
kind = "sumo_acc"
vtype = "acc"

[[platoons]]
id = "p"
members = ["lead", "safe", "acc"]
front = 200.0
gaps = [40.0, 30.0]
speeds = [12.0, 15.0, 14.0]
"""


def test_single_run_writes_metrics_per_traced_vehicle(tmp_path: Path) -> None:
    scen = tmp_path / "one.toml"
    scen.write_text(TOML)
    out = tmp_path / "out"
    assert main(["run", str(scen), "--out", str(out)]) == 0
    m = pd.read_csv(out / "metrics.csv", dtype={"vehicle": str})
    assert list(m.vehicle) == ["p.0", "p.1", "p.2"]
    assert list(m.driver) == ["lead", "safe", "acc"]
    assert list(m.kind) == ["piecewise", "fxt_cbf", "sumo_acc"]
    assert (m.run_status == "ok").all() and list(m.columns[:6]) == [
        "scenario", "network", "seed", "driver", "kind", "vehicle"
    ]  # fmt: skip
    tr = read_trace(out / "trace.parquet")
    for vid, g in tr.groupby("vehicle"):
        row = m[m.vehicle == vid].iloc[0]
        D = g.D.replace(np.inf, np.nan)
        if D.notna().any():  # independent: min gap and max h_S straight from the trace
            assert row.min_gap_m == pytest.approx(D.min())
            assert row.max_h_S == pytest.approx(g.h_S.replace(-np.inf, np.nan).max())
        else:
            assert np.isnan(row.min_gap_m)
        if vid != "p.0":  # the QP's force, and SUMO's ACC's equivalent force
            assert g.u.notna().all()
            assert row.energy_u2 == pytest.approx(float(np.sum(g.u**2) * 0.1), rel=1e-9)
    side = pd.read_csv(out / "metrics.units.csv", keep_default_na=False)
    assert list(side.column) == list(m.columns)
    assert (side.unit != "").all()
    assert side.set_index("column").loc["min_gap_m", "unit"] == "m"
    ev = pd.read_csv(out / "events.units.csv", keep_default_na=False)
    assert list(ev.column) == list(pd.read_csv(out / "events.csv", nrows=0).columns)
