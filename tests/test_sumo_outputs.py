"""SUMO's own outputs: tripinfo and emissions, read as SUMO wrote them, next to the safety
metrics; the penetration experiment (share 0 = SUMO's drivers only) through the runner.

The scenario is built here: a 3x3 grid with traffic lights from the eclipse-sumo wheel's
netgenerate and random trips from its randomTrips.py (typed "car" / "truck"
alternately), into a module-scoped temporary folder.
"""

from __future__ import annotations

import math
import tomllib
import xml.etree.ElementTree as ET
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
import pytest

from acc_sumo.acc.model import AccParams
from acc_sumo.acc.schema import (
    METRIC_COLUMNS,
    NETWORK_COLUMNS,
    SUMMARY_COLUMNS,
    network_summary_unit,
)
from acc_sumo.batch.experiment import parse_experiment
from acc_sumo.batch.report import write_report
from acc_sumo.batch.runner import run_experiment
from acc_sumo.controllers.base import BatchResult
from acc_sumo.errors import ConfigError, SimulationError
from acc_sumo.sumo.loop import RunResult, run_scenario
from acc_sumo.sumo.outputs import TRIP_COLUMNS, read_tripinfo
from acc_sumo.sumo.scenario import parse_scenario

pytestmark = pytest.mark.sumo

DT = 0.5


class PController:
    """u = drag + k M (v_ref - v_f), full braking below gap_min (fast, no QP)."""

    def __init__(self, v_ref: float = 10.0) -> None:
        self.params = AccParams()
        self.v_ref = v_ref

    def solve_batch(self, X: np.ndarray, a_L: Any = 0.0) -> BatchResult:
        X = np.asarray(X, dtype=float)
        p, n = self.params, len(X)
        u = p.drag(X[:, 0]) + 0.5 * p.M * (self.v_ref - X[:, 0])
        u = np.clip(np.where(X[:, 2] < 8.0, -p.u_max, u), -p.u_max, p.u_max)
        return BatchResult(u=u[:, None], delta1=np.zeros((n, 1)), delta2=np.zeros((n, 1)),
                           status=np.array(["optimal"] * n, dtype=object),
                           fallback=np.zeros(n, dtype=bool), solve_time_s=np.zeros(n))


SOURCE = f"""
net = "grid.net.xml"
routes = ["trips.rou.xml"]
additional = ["types.add.xml"]
step_length = {DT}
horizon = {{horizon}}
seed = 1

[drivers.safe]
kind = "fxt_cbf"

[[control]]
driver = "safe"
share = 0.5
"""

ELECTRIC_TRUCKS = '[outputs]\nemission_classes = { truck = "Energy/unknown" }\n'


def scenario(grid: Path, extra: str = "", horizon: float = 100.0) -> Any:
    return parse_scenario(tomllib.loads(SOURCE.format(horizon=horizon) + extra), grid)


@pytest.fixture(scope="module")
def mixed(grid: Path, tmp_path_factory: pytest.TempPathFactory) -> RunResult:
    """Half of the trips controlled, trucks electric, SUMO's per-step emissions too."""
    out = tmp_path_factory.mktemp("mixed")
    r = run_scenario(
        scenario(grid, ELECTRIC_TRUCKS),
        out,
        controllers={"safe": PController()},
        sumo_args=["--emission-output", str(out / "emissions.xml"),
                   "--emission-output.precision", "6"],
    )  # fmt: skip
    assert r.ok, r.error
    return r


def test_tripinfo_is_read_as_sumo_wrote_it(mixed: RunResult) -> None:
    assert mixed.tripinfo_path == mixed.out_dir / "tripinfo.xml"
    trips = mixed.trips().set_index("vehicle")
    assert list(mixed.trips().columns) == list(TRIP_COLUMNS)
    for col in TRIP_COLUMNS:  # every column has its unit and dtype in the one table
        assert col in METRIC_COLUMNS and METRIC_COLUMNS[col].unit, col
    # an independent read of the whole file (ElementTree, not streaming)
    records = ET.parse(mixed.tripinfo_path).getroot().findall("tripinfo")
    assert len(records) == len(trips) > 20
    attrs = {"depart_s": "depart", "depart_delay_s": "departDelay",
             "travel_time_s": "duration", "route_length_m": "routeLength",
             "time_loss_s": "timeLoss", "waiting_time_s": "waitingTime",
             "stop_time_s": "stopTime"}  # fmt: skip
    ems = {"co2_mg": "CO2_abs", "co_mg": "CO_abs", "hc_mg": "HC_abs", "nox_mg": "NOx_abs",
           "pmx_mg": "PMx_abs", "fuel_mg": "fuel_abs", "electricity_wh": "electricity_abs"}
    for rec in records:
        row = trips.loc[rec.get("id")]
        assert row["vtype"] == rec.get("vType")
        for col, key in attrs.items():
            assert row[col] == float(rec.get(key, "nan")), (rec.get("id"), col)
        assert row["waiting_count"] == int(rec.get("waitingCount", "-1"))
        arrival = float(rec.get("arrival", "nan"))
        assert row["arrived"] == (arrival >= 0)
        assert row["arrival_s"] == arrival if arrival >= 0 else math.isnan(row["arrival_s"])
        em = rec.find("emissions")
        assert em is not None
        for col, key in ems.items():
            assert row[col] == float(em.get(key, "nan")), (rec.get("id"), col)
    assert trips["arrived"].any() and not trips["arrived"].all()  # unfinished ones too


def test_emissions_units_fuel_and_electricity(mixed: RunResult) -> None:
    trips = mixed.trips()
    moved = trips[trips["route_length_m"] > 50]
    cars, trucks = moved[moved["vtype"] == "car"], moved[moved["vtype"] == "truck"]
    assert len(cars) and len(trucks)
    # petrol cars (SUMO's default HBEFA class): fuel and CO2 as masses in mg, no electricity
    assert (cars["fuel_mg"] > 0).all() and (cars["co2_mg"] > 0).all()
    assert (cars["electricity_wh"] == 0).all()
    g_per_km = cars["fuel_mg"].sum() / cars["route_length_m"].sum()  # mg/m = g/km
    assert 20 < g_per_km < 300
    assert 2.5 < cars["co2_mg"].sum() / cars["fuel_mg"].sum() < 3.5  # CO2 per fuel mass
    # the electric trucks (Energy model): electricity in Wh, no fuel, no exhaust
    assert (trucks["fuel_mg"] == 0).all() and (trucks["co2_mg"] == 0).all()
    wh_per_km = trucks["electricity_wh"].sum() / trucks["route_length_m"].sum() * 1000
    assert 5 < wh_per_km < 1000  # net of recuperation; kWh would read ~0.1, mWh ~1e5
    # SUMO's per-step output (mg/s, Wh/s) summed over a trip comes within a few per cent
    # of the tripinfo's total (mg, Wh): the same units (SUMO accounts the steps a little
    # differently, measured up to 2 %)
    per_step: dict[tuple[str, str], float] = {}
    for _, el in ET.iterparse(mixed.out_dir / "emissions.xml"):
        if el.tag == "vehicle":
            vid, e = el.get("id", ""), float(el.get("electricity", "0"))
            for key, x in (("fuel", float(el.get("fuel", "0"))), ("wh", e), ("gross", abs(e))):
                per_step[vid, key] = per_step.get((vid, key), 0.0) + x * DT
    arrived = trips[trips["arrived"]]
    a_cars, a_trucks = arrived[arrived["vtype"] == "car"], arrived[arrived["vtype"] == "truck"]
    assert len(a_cars) > 3 and len(a_trucks) > 3
    for vid, fuel in zip(a_cars["vehicle"], a_cars["fuel_mg"], strict=True):
        assert per_step[vid, "fuel"] == pytest.approx(fuel, rel=0.05), vid
    # electricity: braking recuperates, so the net energy is a difference of larger
    # numbers; it agrees to 10 % of the energy drawn and recuperated
    wh = sum(per_step[v, "wh"] for v in a_trucks["vehicle"])
    gross = sum(per_step[v, "gross"] for v in a_trucks["vehicle"])
    assert abs(wh - a_trucks["electricity_wh"].sum()) < 0.1 * gross


def test_bad_emission_class_names_vtype_class_and_sumos_message(
    grid: Path, tmp_path: Path
) -> None:
    bad = '[outputs]\nemission_classes = { truck = "HBEFA4/no_such_class" }\n'
    with pytest.raises(SimulationError, match=r"'HBEFA4/no_such_class' for vType 'truck'.*"
                       r"not found"):
        run_scenario(scenario(grid, bad, horizon=5.0), tmp_path,
                     controllers={"safe": PController()})


@pytest.mark.parametrize(
    ("table", "match"),
    [
        ("tripinf = true", r"unknown key 'tripinf' \(did you mean 'tripinfo'\?\)"),
        ('tripinfo = "yes"', r"\[outputs\] tripinfo must be true or false, got 'yes'"),
        ("tripinfo = false\nemissions = true", r"emissions = true needs tripinfo = true"),
        (
            'emission_classes = { lorry = "Energy/unknown" }',
            r"the run\) must be one of \[.*'truck'\], got 'lorry'",
        ),
        ("emission_classes = { car = 3 }", r"emission_classes.car must be a SUMO emission"),
        ('emission_classes = "HBEFA4"', r"\[outputs\] emission_classes must be a table"),
    ],
)
def test_bad_outputs_tables_are_config_errors(grid: Path, table: str, match: str) -> None:
    with pytest.raises(ConfigError, match=match):
        scenario(grid, f"[outputs]\n{table}\n")


STRAIGHT = """
network = "straight"
step_length = 0.1
horizon = 2.0
[vtypes.car]
emissionClass = "Energy/unknown"
[drivers.lead]
kind = "constant"
[drivers.f]
kind = "krauss"
[[platoons]]
id = "p"
members = ["lead", "f"]
front = 165.0
gaps = [150.0]
speeds = [10.0, 18.0]
"""


def test_builtin_networks_write_no_tripinfo_unless_asked(tmp_path: Path) -> None:
    assert parse_scenario(tomllib.loads(STRAIGHT)).outputs.tripinfo is False
    spec = parse_scenario(tomllib.loads(STRAIGHT + "[outputs]\ntripinfo = true\n"))
    assert spec.outputs.tripinfo and spec.outputs.emissions
    r = run_scenario(spec, tmp_path / "out")
    assert r.ok, r.error
    trips = r.trips()  # both still driving at the end; [vtypes] emissionClass applies
    assert set(trips["vehicle"]) == {"p.0", "p.1"} and not trips["arrived"].any()
    assert (trips["electricity_wh"] > 0).all() and (trips["fuel_mg"] == 0).all()


def test_tripinfo_reaches_an_output_folder_with_a_comma(grid: Path, tmp_path: Path) -> None:
    out = tmp_path / "a, b"
    r = run_scenario(scenario(grid, horizon=10.0), out, controllers={"safe": PController()})
    assert r.ok, r.error
    assert r.tripinfo_path == out / "tripinfo.xml" and len(r.trips()) > 0
    assert not (tmp_path / "a").exists()


EXPERIMENT = """
name = "penetration"
controlled = "safe"
seeds = [1]

[controllers.rss]
preset = "paper+rss+recovery"
options = { backend = "exact" }

[controllers.ames]
preset = "ames-optimal"
options = { backend = "exact" }

[[axes]]
name = "share"
path = "control.0.share"
values = [0.0, 1.0]
"""


def test_penetration_axis_share_zero_is_the_baseline(grid: Path, tmp_path: Path) -> None:
    data = tomllib.loads(EXPERIMENT)
    data["scenario"] = tomllib.loads(SOURCE.format(horizon=40.0))
    out = tmp_path / "exp"
    metrics = run_experiment(parse_experiment(data, grid), out, workers=1, progress=False)
    assert (metrics["run_status"] == "ok").all(), metrics["error"].unique()
    roles = metrics.groupby("share")["role"].agg(set).to_dict()
    assert roles[0.0] == {"sumo"}  # share 0: SUMO's drivers only, no error
    assert "controlled" in roles[1.0]
    base = metrics[metrics["share"] == 0.0]
    assert base["collided"].isna().all() and base["travel_time_s"].notna().all()
    # one source: the trip columns of metrics.csv are the numbers of each run's tripinfo
    runs = pd.read_csv(out / "runs.csv")
    for run_id, share in zip(runs["run_id"], runs["share"], strict=True):
        trips = read_tripinfo(out / "runs" / run_id / "tripinfo.xml").set_index("vehicle")
        rows = metrics[metrics["run_id"] == run_id].set_index("vehicle")
        assert rows.index.map(type).unique().tolist() == [str]  # ids stay text ("0", "1")
        assert set(rows.index) == set(trips.index)
        for col in ("travel_time_s", "time_loss_s", "fuel_mg", "route_length_m"):
            assert np.array_equal(rows.loc[trips.index, col].to_numpy(float),
                                  trips[col].to_numpy(float)), (share, col)
    # share 0 gives the same SUMO outputs whatever the controller (same seed)
    zero = runs[runs["share"] == 0.0]
    assert sorted(zero["controller"]) == ["ames", "rss"]
    a, b = (read_tripinfo(out / "runs" / i / "tripinfo.xml") for i in zero["run_id"])
    pd.testing.assert_frame_equal(a, b)
    # the summary groups by role; the network summary per share, controller and role
    summary = pd.read_csv(out / "summary.csv")
    assert set(zip(summary["controller"], summary["role"], strict=True)) == {
        ("rss", "sumo"), ("rss", "controlled"), ("ames", "sumo"), ("ames", "controlled")
    }
    assert {"travel_time_s_mean", "fuel_mg_mean", "arrived"} <= set(summary.columns)
    # every axis is a key, the share too: no mean pools shares
    assert list(summary.columns[:4]) == ["scenario", "controller", "share", "role"]
    assert set(summary.columns[4:]) <= set(SUMMARY_COLUMNS)
    net = pd.read_csv(out / "network.csv")
    assert set(net.columns) - set(runs.columns) == set(NETWORK_COLUMNS)
    ns = pd.read_csv(out / "network_summary.csv")
    keys = ["scenario", "controller", "share", "role"]
    assert list(ns.columns[:4]) == keys and not ns.duplicated(keys).any()
    assert all(network_summary_unit(c) for c in ns.columns[4:])
    b0 = ns[(ns["share"] == 0.0) & (ns["role"] == "all")].set_index("controller")
    assert b0.loc["rss", "throughput_veh_per_h_mean"] == b0.loc["ames", "throughput_veh_per_h_mean"]
    assert (ns["fuel_mg_per_km_mean"] > 0).all()
    html, _ = write_report(out)
    assert "network_summary.csv" in html.read_text()
