"""Event metrics of a city run, against counts done by hand on a constructed event log."""

from __future__ import annotations

import math

import numpy as np
import pandas as pd

from acc_sumo.acc.metrics import _min_ttc, no_events, vehicle_event_metrics
from acc_sumo.sumo.outputs import run_totals

EVENTS = pd.DataFrame(
    [
        (1.0, "a", "override", "", -0.26, "applied - commanded"),
        (1.1, "a", "override", "", -3.5, "applied - commanded"),
        (1.2, "a", "red_light", "J1", 12.0, "speed"),
        (1.3, "a", "lane_change", "b", 1.0, "lane"),
        (2.0, "b", "collision", "a", 1.5, "where=junction; collider_controlled=True"),
        (2.5, "c", "collision", "b", 0.5, "where=lane; collider_controlled=False"),
        (3.0, "c", "teleport", "", math.nan, "controlled=False"),
        (3.1, "a", "yellow_pass", "J2", 9.0, "speed"),
        (4.0, "b", "reroute", "E2", 20.0, "time it stood [s]"),
    ],
    columns=["time", "vehicle", "kind", "other", "value", "detail"],
)


def test_vehicle_event_metrics_count_by_hand() -> None:
    m = vehicle_event_metrics(EVENTS)
    assert m["a"]["overrides"] == 2 and m["a"]["override_max_mps2"] == 3.5
    assert m["a"]["red_lights"] == 1 and m["a"]["yellow_passes"] == 1
    assert m["a"]["lane_changes"] == 1
    assert m["a"]["collisions"] == 1 and m["a"]["junction_collisions"] == 1
    assert m["b"]["collisions"] == 2 and m["b"]["junction_collisions"] == 1
    assert m["c"]["collisions"] == 1 and m["c"]["teleports"] == 1
    assert m["c"]["junction_collisions"] == 0
    assert m["b"]["reroutes"] == 1 and m["a"]["reroutes"] == 0
    assert vehicle_event_metrics(EVENTS.iloc[0:0]) == {}
    assert no_events()["overrides"] == 0


def test_run_totals_count_each_contact_once_per_role() -> None:
    rows = pd.DataFrame({
        "vehicle": ["a", "b", "c"], "role": ["controlled", "controlled", "sumo"],
        "arrived": [True, True, False], "travel_time_s": [100.0, 120.0, 50.0],
        "time_loss_s": [10.0, 20.0, 5.0], "waiting_time_s": [1.0, 2.0, 0.0],
        "route_length_m": [1000.0, 1000.0, 300.0], "fuel_mg": [1e5, 2e5, 3e4],
    })  # fmt: skip
    tot = {r["role"]: r for r in run_totals(rows, 3600.0, EVENTS)}
    assert tot["all"]["collisions"] == 2 and tot["all"]["junction_collisions"] == 1
    assert tot["controlled"]["collisions"] == 2  # both contacts involve a or b
    assert tot["sumo"]["collisions"] == 1 and tot["sumo"]["teleports"] == 1
    assert tot["controlled"]["red_lights"] == 1 and tot["controlled"]["overrides"] == 2
    assert tot["controlled"]["throughput_veh_per_h"] == 2.0
    assert tot["controlled"]["reroutes"] == 1 and tot["sumo"]["reroutes"] == 0
    assert math.isnan(run_totals(rows, 3600.0)[0]["collisions"])  # no events: unknown


def test_min_ttc_is_the_closed_form() -> None:
    D = np.array([50.0, 40.0, 30.0, np.inf, 10.0])
    vf = np.array([20.0, 20.0, 10.0, 30.0, 5.0])
    vl = np.array([10.0, 20.0, 5.0, 0.0, 6.0])  # closing at steps 0 and 2 only
    assert _min_ttc(D, vf, vl) == min(50.0 / 10.0, 30.0 / 5.0)
    assert math.isnan(_min_ttc(D[[1, 4]], vf[[1, 4]], vl[[1, 4]]))
