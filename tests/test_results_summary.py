"""summary.csv grouped by every axis (numeric ones too) and a units sidecar beside every CSV.

No SUMO: the runs' metrics files are written by hand into a results folder and
:func:`acc_sumo.batch.runner.collect` builds the top-level tables from them.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from acc_sumo.acc.metrics import METRICS_VERSION, summarise
from acc_sumo.acc.schema import METRIC_COLUMNS, SUMMARY_COLUMNS
from acc_sumo.acc.units import axis_column, describe, units_frame, units_path
from acc_sumo.batch.experiment import ExperimentSpec, expand, parse_experiment
from acc_sumo.batch.runner import collect
from acc_sumo.errors import ConfigError

EXPERIMENT = {
    "name": "tiny",
    "controlled": "ego",
    "scenario": {
        "network": "straight",
        "step_length": 0.1,
        "horizon": 5.0,
        "drivers": {"lead": {"kind": "constant"}, "ego": {"kind": "fxt_cbf"}},
        "platoons": [
            {"id": "p", "members": ["lead", "ego"], "front": 165.0, "gaps": [150.0],
             "speeds": [10.0, 18.0]}
        ],
    },
    "controllers": {"a": {"kind": "fxt_cbf"}, "b": {"kind": "ames"}},
    "axes": [
        {"name": "vf0", "path": "platoons.0.speeds.1", "values": [17.0, 21.0]},
        {"name": "lead", "path": "drivers.lead",
         "values": [{"kind": "constant"}, {"kind": "sinusoid", "amplitude": 1.0}],
         "labels": ["constant", "sine"]},
    ],
}  # fmt: skip


def _metrics_rows(rng: np.random.Generator) -> pd.DataFrame:
    """Metrics of 2 controllers x vf0 {17, 21} x lead {constant, sine}, two vehicles each
    (random values): reach time and collisions depend on vf0."""
    rows = []
    for ctrl in ("a", "b"):
        for vf0 in (17.0, 21.0):
            for lead in ("constant", "sine"):
                for v in ("p.1", "p.2"):
                    rows.append({
                        "run_id": f"{ctrl}-{vf0}-{lead}", "scenario": "tiny",
                        "network": "straight", "controller": ctrl, "seed": 0, "vf0": vf0,
                        "lead": lead, "vehicle": v,
                        "collided": bool(rng.random() < 0.5),
                        "reach_time_s": float(rng.uniform(1, 10)) if vf0 == 17 else 0.5,
                        "max_h_S": float(rng.normal()), "complete": True,
                        "run_status": "ok",
                    })  # fmt: skip
    return pd.DataFrame(rows)


def test_summary_has_every_axis_and_no_mean_mixes_start_speeds() -> None:
    m = _metrics_rows(np.random.default_rng())
    s = summarise(m)
    assert list(s.columns[:4]) == ["scenario", "controller", "vf0", "lead"]
    assert len(s) == 2 * 2 * 2  # one row per controller, vf0 and lead: only seeds pooled
    for (ctrl, vf0, lead), g in m.groupby(["controller", "vf0", "lead"]):
        row = s[(s.controller == ctrl) & (s.vf0 == vf0) & (s.lead == lead)]
        assert len(row) == 1
        assert row.reach_time_s_mean.iloc[0] == pytest.approx(g.reach_time_s.mean())
        assert row.collided.iloc[0] == int(g.collided.sum())
        assert row.max_h_S.iloc[0] == pytest.approx(g.max_h_S.max())
        assert row.vehicles.iloc[0] == 2 and row.runs.iloc[0] == 1


def test_summary_of_a_controller_that_ran_only_from_some_start_speeds() -> None:
    # one controller measured only from vf0 = 21, where every run reaches v_d at 0.5 s:
    # pooled over vf0 it looked fastest; per vf0 it has no row at 17 at all
    m = _metrics_rows(np.random.default_rng())
    m = m[~((m.controller == "b") & (m.vf0 == 17.0))]
    s = summarise(m)
    b = s[s.controller == "b"]
    assert set(b.vf0) == {21.0}
    a17 = s[(s.controller == "a") & (s.vf0 == 17.0)]
    assert (a17.reach_time_s_mean > 0.5).all()


def _fake_runs(out: Path) -> tuple[ExperimentSpec, pd.DataFrame]:
    spec = parse_experiment(EXPERIMENT, ".")
    runs = expand(spec)
    rng = np.random.default_rng()
    frames = []
    for r in runs:
        d = out / "runs" / r.run_id
        d.mkdir(parents=True)
        row = {
            **r.columns(), "vehicle": "p.1", "collided": False,
            "reach_time_s": float(rng.uniform(1, 9)), "max_h_S": -1.0, "min_gap_m": 20.0,
            "energy_a2": 3.0, "complete": True, "run_status": "ok", "error": "",
            "wall_time_s": 1.5, "metrics_version": METRICS_VERSION,
        }  # fmt: skip
        df = pd.DataFrame([row])
        df.to_csv(d / "metrics.csv", index=False)
        net = {**r.columns(), "role": "all", "n_trips": 2, "n_arrived": 1,
               "travel_time_mean_s": float(rng.uniform(50, 60)), "fuel_mg_per_km": 70.0}
        pd.DataFrame([net]).to_csv(d / "network.csv", index=False)  # fmt: skip
        frames.append(df)
    pd.DataFrame([r.columns() for r in runs]).to_csv(out / "runs.csv", index=False)
    return spec, pd.concat(frames, ignore_index=True)


def test_collect_writes_a_units_sidecar_beside_every_csv(tmp_path: Path) -> None:
    spec, written = _fake_runs(tmp_path)
    metrics = collect(tmp_path, expand(spec), axes=spec.axes)
    assert len(metrics) == len(written) == 8
    for name in ("metrics", "summary", "timings", "runs", "network", "network_summary"):
        table = pd.read_csv(tmp_path / f"{name}.csv")
        side = pd.read_csv(tmp_path / f"{name}.units.csv", keep_default_na=False)
        assert list(side.columns) == ["column", "unit", "description"]
        assert list(side.column) == list(table.columns), name
        assert (side.unit != "").all() and (side.description != "").all(), name
    side = pd.read_csv(tmp_path / "summary.units.csv", keep_default_na=False).set_index("column")
    assert (
        side.loc["vf0", "unit"] == "m/s" and "platoons.0.speeds.1" in side.loc["vf0", "description"]
    )
    assert side.loc["lead", "unit"] == "-"
    assert side.loc["reach_time_s_mean", "unit"] == "s"
    assert side.loc["collided", "unit"] == "count"
    ns = pd.read_csv(tmp_path / "network_summary.units.csv").set_index("column")
    assert ns.loc["travel_time_mean_s_mean", "unit"] == "s" and ns.loc["vf0", "unit"] == "m/s"
    assert ns.loc["fuel_mg_per_km_std", "unit"] == "mg/km"
    summary = pd.read_csv(tmp_path / "summary.csv")
    assert {"vf0", "lead"} <= set(summary.columns) and len(summary) == 8
    mside = pd.read_csv(tmp_path / "metrics.units.csv", keep_default_na=False).set_index("column")
    assert mside.loc["min_gap_m", "unit"] == METRIC_COLUMNS["min_gap_m"].unit == "m"
    assert mside.loc["run_id", "unit"] == "-"


def test_units_of_summary_columns_follow_their_aggregation() -> None:
    for name, (src, agg) in SUMMARY_COLUMNS.items():
        unit, text = describe(name, "summary")
        assert text
        if agg in ("mean", "max", "min") and src in METRIC_COLUMNS:
            assert unit == METRIC_COLUMNS[src].unit, name
        if src in METRIC_COLUMNS and METRIC_COLUMNS[src].dtype == "bool" and agg == "sum":
            assert unit == "count", name


def test_unknown_column_is_an_error_naming_it() -> None:
    with pytest.raises(ConfigError, match="'speed_of_light'"):
        units_frame(["run_id", "speed_of_light"], "metrics")
    with pytest.raises(ConfigError, match="table kind"):
        describe("run_id", "metricz")
    with pytest.raises(ConfigError, match=r"\.csv"):
        units_path("trace.parquet")
    assert units_path("/x/network_summary.csv").name == "network_summary.units.csv"


def test_axis_units_from_the_scenario_key() -> None:
    assert axis_column(("platoons", 0, "gaps", 0), [10.0, 20.0])[0] == "m"
    assert axis_column(("params", "d0"), [0.0, 2.0])[0] == "m"
    assert axis_column(("control", 0, "share"), [0.0, 0.5])[0] == "-"
    assert axis_column(("drivers", "lead"), [{"kind": "constant"}])[0] == "-"
    unit, text = axis_column(("options", "weird_key"), [1.0])
    assert unit == "" and "weird_key" in text
