"""What a report is built from: one :class:`ReportData` read from an output folder.

Three kinds of ACC output folder are read into the same record (nothing is rerun):

- ``experiment`` (``acc-sumo run EXPERIMENT.toml``): ``runs.csv``, ``metrics.csv``,
  ``summary.csv``, ``spec.toml`` and ``runs/<run_id>/{run.json,trace.parquet}``;
- ``demo`` (``acc-sumo demo``): ``metrics.csv``, ``summary.csv`` and one
  ``traces.parquet`` with ``controller`` and ``vf0`` columns (the numpy loop);
- ``scenario`` (``acc-sumo run SCENARIO.toml``): ``scenario.toml``, ``trace.parquet``,
  ``events.csv`` and, when the run wrote it, ``metrics.csv`` (per traced vehicle); without
  it the metrics are measured from the trace by :func:`acc_sumo.acc.metrics.run_metrics`.

In all three a *run* is one row of :attr:`ReportData.runs` (``run_id``, ``controller``,
the axis columns) and the traces carry ``run_id``. The vehicle parameters of every run
(``v_d`` [m/s], ``tau_d`` [s], ``M`` [kg], ...) are resolved from the run's own scenario
(``[params]`` overridden by the driver's ``params``, exactly as the scenario parser
does), never assumed: :attr:`ReportData.params` maps run id to its
:class:`~acc_sumo.acc.model.AccParams`. A SUMO-driven vehicle's ``u`` is its equivalent
force ``u = M a + F_r(v_f)`` [N], recorded by the SUMO loop; for old traces, which left
it NaN, it is computed here as the metrics do, so its input panel and its energy agree.
"""

from __future__ import annotations

import json
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from acc_sumo.acc.model import AccParams
from acc_sumo.controllers.registry import CONTROLLER_KINDS
from acc_sumo.errors import ConfigError
from acc_sumo.io import load_toml

__all__ = ["NOT_AXES", "TRACE_COLS", "ReportData", "load_folder", "params_of"]

#: columns of runs.csv that are not axes of the experiment
NOT_AXES = ("run_id", "scenario", "network", "controller", "seed")
#: trace columns a report reads (those present; position columns are not needed)
TRACE_COLS = ("time", "vehicle", "driver", "v_f", "v_l", "D", "h_S", "u", "a", "delta1",
              "delta2", "status")  # fmt: skip


@dataclass
class ReportData:
    """Everything a report shows, read from one output folder.

    ``kind``: ``experiment``, ``demo`` or ``scenario``; ``runs``: one row per run with
    ``run_id``, ``controller`` and the axis columns; ``metrics``: one row per run and
    measured vehicle (``run_id`` and the runs' columns included); ``summary``:
    summary.csv as written (None when the folder has none); ``traces``: the trace rows of
    the measured vehicles with ``run_id``; ``params``: run id -> AccParams of its measured
    driver; ``spec``: the resolved experiment or scenario table; ``notes``: sentences on
    how the data were read (shown in the report).
    """

    kind: str
    title: str
    description: str
    runs: pd.DataFrame
    metrics: pd.DataFrame
    summary: pd.DataFrame | None
    traces: pd.DataFrame
    params: dict[str, AccParams]
    spec: dict[str, Any] = field(default_factory=dict)
    network: pd.DataFrame | None = None
    notes: list[str] = field(default_factory=list)

    @property
    def axes(self) -> list[str]:
        """The axis columns of :attr:`runs` (everything but id, scenario, controller...)."""
        return [c for c in self.runs.columns if c not in NOT_AXES]

    @property
    def numeric_axes(self) -> list[str]:
        return [c for c in self.axes if pd.api.types.is_numeric_dtype(self.runs[c])]

    @property
    def categorical_axes(self) -> list[str]:
        return [c for c in self.axes if c not in self.numeric_axes]


def params_of(scenario: Mapping[str, Any], driver: str) -> AccParams:
    """The AccParams of ``driver`` in the scenario table ``scenario``: the scenario's
    ``[params]`` overridden by ``[drivers.<driver>] params`` (as the parser resolves
    them); a bad value is the parser's ConfigError."""
    base = dict(scenario.get("params", {}) or {})
    drv = (scenario.get("drivers", {}) or {}).get(driver, {}) or {}
    base.update(drv.get("params", {}) or {})
    try:
        return AccParams(**base)
    except TypeError as err:
        raise ConfigError(f"[drivers.{driver}] params: {err}") from err


def _force_equivalent(tr: pd.DataFrame, params: Mapping[str, AccParams]) -> pd.DataFrame:
    """Old traces only: fill ``u`` of a SUMO-driven vehicle with ``M a + F_r(v_f)``.

    Traces written since issue 12 carry that force already (the SUMO loop records
    ``u = M a + F_r(v_f)`` for every SUMO-driven vehicle), and the report uses it as
    written. Older traces left ``u`` NaN for such a vehicle; only a vehicle whose ``u`` is
    NaN at every step (and which has ``a``) is filled in, as
    :func:`acc_sumo.acc.metrics.run_metrics` does for its energy, so that its input panel
    and its energy agree. A NaN at some steps of a vehicle that has a force elsewhere (a
    controller's step without a solution) stays NaN: no force is invented for it.
    """
    if tr.empty or "a" not in tr.columns:
        return tr
    veh = "vehicle" if "vehicle" in tr.columns else "run_id"
    keys = ["run_id", veh]
    no_u = tr["u"].isna().groupby([tr[k] for k in keys]).transform("all")
    fill = no_u & tr["a"].notna()
    for run_id in tr.loc[fill, "run_id"].unique():
        p = params[str(run_id)]
        rows = fill & (tr["run_id"] == run_id)
        v = tr.loc[rows, "v_f"].to_numpy(float)
        tr.loc[rows, "u"] = p.M * tr.loc[rows, "a"].to_numpy(float) + p.drag(v)
    return tr


#: a report draws at most this many vehicles of one run (the first to appear in its
#: trace): a city run traces thousands, whose rows would not fit in memory (a 60-run
#: penetration study: 20 GB) nor say more in a figure; the metrics cover every vehicle
MAX_DRAWN_VEHICLES = 12


def _read_trace(
    path: Path, driver: str | None = None, limit: int | None = MAX_DRAWN_VEHICLES
) -> tuple[pd.DataFrame, int]:
    """The report's columns of a trace (of ``driver``'s vehicles only, when given), at
    most ``limit`` vehicles (None: all); also how many vehicles the trace had."""
    import pyarrow.compute as pc
    import pyarrow.parquet as pq

    names = pq.read_schema(str(path)).names
    cols = [c for c in TRACE_COLS if c in names]
    who = pq.read_table(str(path), columns=["vehicle", "driver"])
    if driver is not None:
        who = who.filter(pc.equal(who["driver"], driver))
    order = list(dict.fromkeys(who["vehicle"].to_pylist()))
    keep = order if limit is None else order[:limit]
    if not keep:
        return pd.DataFrame(columns=cols), 0
    if len(keep) == len(order):
        tab = pq.read_table(str(path), columns=cols)
    else:
        tab = pq.read_table(str(path), columns=cols, filters=[("vehicle", "in", keep)])
    if driver is not None:
        tab = tab.filter(pc.equal(tab["driver"], driver))
    return tab.to_pandas(), len(order)


def _experiment(out: Path) -> ReportData:
    for name in ("metrics.csv", "summary.csv", "runs.csv"):
        if not (out / name).is_file():
            raise ConfigError(f"{out} has no {name}: run the experiment first")
    metrics = pd.read_csv(out / "metrics.csv", dtype={"vehicle": str})
    runs = pd.read_csv(out / "runs.csv", dtype={"run_id": str})
    metrics["run_id"] = metrics["run_id"].astype(str)
    spec = load_toml(out / "spec.toml", "resolved spec") if (out / "spec.toml").is_file() else {}
    driver = str(spec.get("controlled", "ego"))
    params: dict[str, AccParams] = {}
    frames = []
    cut = 0
    for run_id in runs["run_id"]:
        rd = out / "runs" / run_id
        sc = spec.get("scenario", {})
        if (rd / "run.json").is_file():  # the run's scenario, its axis values applied
            sc = json.loads((rd / "run.json").read_text()).get("scenario", sc)
        params[run_id] = params_of(sc, driver)
        if (rd / "trace.parquet").is_file():
            df, n_veh = _read_trace(rd / "trace.parquet", driver)
            cut += n_veh > MAX_DRAWN_VEHICLES
            df["run_id"] = run_id
            frames.append(df)
    traces = pd.concat(frames, ignore_index=True) if frames else pd.DataFrame(columns=["run_id"])
    net = out / "network_summary.csv"
    notes = [] if not cut else [
        f"{cut} runs traced more than {MAX_DRAWN_VEHICLES} vehicles of driver {driver!r}: the "
        f"figures draw the first {MAX_DRAWN_VEHICLES} of each (the tables cover all)."
    ]
    return ReportData(
        kind="experiment",
        title=str(spec.get("name", out.name)),
        description=str(spec.get("description", "")),
        runs=runs,
        metrics=metrics,
        summary=pd.read_csv(out / "summary.csv"),
        traces=_force_equivalent(traces, params),
        params=params,
        spec=spec,
        network=pd.read_csv(net) if net.is_file() else None,
        notes=notes,
    )


def _demo(out: Path) -> ReportData:
    metrics = pd.read_csv(out / "metrics.csv")
    tr = pd.read_parquet(out / "traces.parquet")
    run_key = ["controller", "vf0"] if "vf0" in metrics.columns else ["controller"]

    def ids(df: pd.DataFrame) -> pd.Series:
        return df[run_key].astype(str).agg("@".join, axis=1)

    metrics.insert(0, "run_id", ids(metrics))
    tr["run_id"] = ids(tr)
    tr["vehicle"], tr["driver"] = "ego", "ego"
    runs = metrics[["run_id", *run_key]].drop_duplicates("run_id").reset_index(drop=True)
    params = {r: AccParams() for r in runs["run_id"]}  # the demo runs the paper's values
    summary = pd.read_csv(out / "summary.csv") if (out / "summary.csv").is_file() else None
    return ReportData(
        kind="demo",
        title=f"acc-sumo demo ({out.name})",
        description="The paper's ACC comparison with the numpy integrator (no SUMO).",
        runs=runs,
        metrics=metrics,
        summary=summary,
        traces=tr[[c for c in (*TRACE_COLS, "run_id") if c in tr.columns]],
        params=params,
        notes=["Parameters: the paper's values (AccParams defaults), as `acc-sumo demo` runs."],
    )


def _scenario(out: Path) -> ReportData:
    sc = load_toml(out / "scenario.toml", "scenario") if (out / "scenario.toml").is_file() else {}
    drivers = sc.get("drivers", {}) or {}
    tr, _ = _read_trace(out / "trace.parquet", limit=None)
    present = list(dict.fromkeys(tr["driver"].astype(str)))
    ctrl = [d for d in present if drivers.get(d, {}).get("kind") in CONTROLLER_KINDS]
    ctrl = ctrl or [d for d in present if drivers.get(d, {}).get("kind", "").startswith("sumo")]
    if not ctrl:
        raise ConfigError(
            f"{out / 'trace.parquet'} traces no controlled or SUMO-ACC vehicle (drivers "
            f"{present}): nothing to report"
        )
    params = {d: params_of(sc, d) for d in ctrl}
    tr = tr[tr["driver"].isin(ctrl)].copy()
    tr["run_id"] = tr["driver"].astype(str)
    notes: list[str] = []
    if (out / "metrics.csv").is_file():
        metrics = pd.read_csv(out / "metrics.csv", dtype={"vehicle": str})
        if "driver" not in metrics.columns:
            who = tr.drop_duplicates("vehicle").set_index("vehicle")["driver"]
            metrics["driver"] = metrics["vehicle"].map(who)
        metrics = metrics[metrics["driver"].isin(ctrl)].copy()
    else:
        metrics = _measure_scenario(out, sc, tr, ctrl)
        notes.append("This run wrote no metrics.csv: the metrics were measured from its trace.")
    metrics["run_id"] = metrics["driver"].astype(str)
    metrics["controller"] = metrics["driver"].astype(str)
    runs = pd.DataFrame({"run_id": ctrl, "controller": ctrl})
    return ReportData(
        kind="scenario",
        title=str(sc.get("name", out.name)),
        description=f"One SUMO scenario run ({out.name}); one row per traced vehicle.",
        runs=runs,
        metrics=metrics,
        summary=None,
        traces=_force_equivalent(tr, params),
        params=params,
        spec=sc,
        notes=notes,
    )


def _measure_scenario(
    out: Path, sc: Mapping[str, Any], tr: pd.DataFrame, ctrl: list[str]
) -> pd.DataFrame:
    from acc_sumo.acc.metrics import run_metrics
    from acc_sumo.sumo.scenario import parse_scenario
    from acc_sumo.sumo.trace import read_events, read_trace

    spec = parse_scenario(sc, out)
    full = read_trace(out / "trace.parquet")
    ev = read_events(out / "events.csv") if (out / "events.csv").is_file() else pd.DataFrame(
        columns=["time", "vehicle", "kind", "other", "value", "detail"]
    )
    rows = [{"driver": d, **r} for d in ctrl for r in run_metrics(full, ev, spec, d)]
    return pd.DataFrame(rows)


#: what identifies each kind of ACC output folder (every file must be there)
ACC_FOLDER_FILES: dict[str, tuple[str, ...]] = {
    "experiment": ("runs.csv", "metrics.csv", "summary.csv"),
    "demo": ("metrics.csv", "traces.parquet"),
    "scenario": ("trace.parquet", "events.csv"),
}


def acc_folder_kind(out: Path) -> str | None:
    """``experiment``, ``demo`` or ``scenario`` by the files in ``out``; None if neither."""
    for kind, names in ACC_FOLDER_FILES.items():
        if all((out / n).is_file() for n in names):
            return kind
    return None


def load_folder(out_dir: Path | str) -> ReportData:
    """The :class:`ReportData` of an ACC output folder (kind found from its files)."""
    out = Path(out_dir)
    kind = acc_folder_kind(out)
    if kind is None:
        want = "; ".join(f"{k}: {', '.join(v)}" for k, v in ACC_FOLDER_FILES.items())
        raise ConfigError(f"{out} is not an ACC output folder (expected the files of one of: "
                          f"{want})")
    data = {"experiment": _experiment, "demo": _demo, "scenario": _scenario}[kind](out)
    for col in ("v_f", "v_l", "D", "h_S", "u"):
        if col in data.traces.columns:
            data.traces[col] = data.traces[col].astype(float)
    if not data.traces.empty:
        data.traces = data.traces.replace([np.inf, -np.inf], np.nan)
    return data
