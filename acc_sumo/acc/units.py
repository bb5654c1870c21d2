"""Units beside every CSV: a sidecar ``<name>.units.csv`` (column, unit, description).

Every results table is written with a sidecar that gives each of its columns a unit and
a meaning, taken from the one table of :mod:`acc_sumo.acc.schema`; nothing is described
twice. ``metrics.csv`` gets ``metrics.units.csv``, ``summary.csv`` gets
``summary.units.csv``, and so on. The tables (``kind``) and where their columns come
from:

- ``metrics``: :data:`~acc_sumo.acc.schema.RUN_COLUMNS` (run_id, scenario, ..., the
  run's status), the experiment's axes, :data:`~acc_sumo.acc.schema.METRIC_COLUMNS`;
- ``summary``: the group keys (scenario, controller, every axis, role) and
  :data:`~acc_sumo.acc.schema.SUMMARY_COLUMNS` (unit by
  :func:`~acc_sumo.acc.schema.summary_unit`: a sum of flags is a count, a mean, min or
  max keeps the metric's unit);
- ``network`` (network.csv): run columns, axes and
  :data:`~acc_sumo.acc.schema.NETWORK_COLUMNS`; ``network_summary``: the group keys,
  ``runs`` and ``<column>_mean`` / ``<column>_std``;
- ``timings``: run_id, controller, vehicle and the wall-clock columns; ``runs``: run
  columns and axes; ``events``: :data:`~acc_sumo.acc.schema.EVENT_COLUMNS`.

An axis column (an experiment's ``[[axes]]`` name) is described by :func:`axis_column`
from its dotted path into the scenario: its unit is that of the scenario key the path
ends in (:data:`SCENARIO_KEY_UNITS`, e.g. ``platoons.0.speeds.1`` -> m/s), ``-`` for
an axis of labels (tables such as a lead's profile), and empty when the key is not in
the table (the description says so). A column that no table knows is an error naming
the column and the table, so that a new column cannot be written without its unit.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping, Sequence
from pathlib import Path
from typing import Any

import pandas as pd

from acc_sumo.acc.schema import (
    EVENT_COLUMNS,
    METRIC_COLUMNS,
    NETWORK_COLUMNS,
    NETWORK_SUMMARY_SOURCES,
    RUN_COLUMNS,
    SUMMARY_COLUMNS,
    network_summary_unit,
    summary_unit,
)
from acc_sumo.errors import ConfigError, check_choice
from acc_sumo.io import atomic_write_csv

__all__ = [
    "SCENARIO_KEY_UNITS",
    "TABLE_KINDS",
    "axis_column",
    "describe",
    "units_frame",
    "units_path",
    "write_units",
]

#: the results tables that get a sidecar
TABLE_KINDS = ("metrics", "summary", "network", "network_summary", "timings", "runs", "events")
#: columns of the sidecar itself
UNITS_COLUMNS = ("column", "unit", "description")

#: unit of a scenario key, for the axis that sets it (the key the axis path ends in)
SCENARIO_KEY_UNITS: Mapping[str, str] = {
    # platoons, flows, control tables
    "speeds": "m/s", "gaps": "m", "front": "m", "lane": "-", "period": "s", "begin": "s",
    "end": "s", "share": "-", "max_vehicles": "count",
    # the scenario's top level
    "horizon": "s", "step_length": "s", "leader_range": "m", "seed": "-",
    "time_to_teleport": "s", "gridlock_after": "s",
    # AccParams ([params], a driver's params)
    "M": "kg", "f0": "N", "f1": "N s/m", "f2": "N s^2/m^2", "a_g": "m/s^2", "u_max_g": "-",
    "v_d": "m/s", "tau_d": "s", "a_l": "-", "d0": "m",
    # scripted leads and drivers
    "amplitude": "m/s^2", "phase": "rad", "start": "s", "desired_speed": "m/s",
    # SUMO vType attributes
    "length": "m", "minGap": "m", "maxSpeed": "m/s", "accel": "m/s^2", "decel": "m/s^2",
    "emergencyDecel": "m/s^2", "tau": "s", "sigma": "-", "speedFactor": "-",
    # controller options
    "T_ud": "s", "mu": "-", "recovery_rate": "1/s",
}  # fmt: skip


def axis_column(path: Sequence[Any], values: Sequence[Any]) -> tuple[str, str]:
    """(unit, description) of the axis column that sets ``path`` to one of ``values``."""
    dotted = ".".join(str(p) for p in path)
    numeric = all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in values)
    if not numeric:
        return "-", f"experiment axis: a label for the value set at {dotted!r} in the scenario"
    key = next((str(p) for p in reversed(path) if not str(p).isdigit()), "")
    if key in SCENARIO_KEY_UNITS:
        return SCENARIO_KEY_UNITS[key], f"experiment axis: the value of {dotted!r} in the scenario"
    return "", (
        f"experiment axis: the value of {dotted!r} in the scenario (the unit of scenario key "
        f"{key!r}, not in acc_sumo.acc.units.SCENARIO_KEY_UNITS)"
    )


_SUMMARY_AGG = {
    "sum": "sum over the group's vehicles of",
    "mean": "mean over the group's vehicles of",
    "max": "largest over the group's vehicles of",
    "min": "smallest over the group's vehicles of",
}


def _summary(name: str) -> tuple[str, str]:
    src, agg = SUMMARY_COLUMNS[name]
    unit = summary_unit(name)
    if name == "runs":
        return unit, "number of runs in the group"
    if name == "vehicles":
        return unit, "number of metrics rows (measured vehicles) in the group"
    if name == "failed_runs":
        return unit, "rows of the group whose run ended in an error (run_status = 'error')"
    if name == "incomplete":
        return unit, "vehicles whose metrics cover a shortened run (complete = False)"
    what = METRIC_COLUMNS[src].description
    if unit == "count" and METRIC_COLUMNS[src].dtype == "bool":
        return unit, f"vehicles of the group with {src}: {what}"
    return unit, f"{_SUMMARY_AGG[agg]} {src}: {what}"


def _network_summary(name: str) -> tuple[str, str]:
    unit = network_summary_unit(name)
    if name == "runs":
        return unit, "number of runs (seeds) in the group"
    src, _, stat = name.rpartition("_")
    word = "mean" if stat == "mean" else "sample standard deviation (NaN for one run)"
    return unit, f"{word} over the group's runs of network.csv's {src}: " + (
        NETWORK_COLUMNS[src].description
    )


#: the group keys of a summary table other than the axes
_KEYS = ("scenario", "controller", "role")


def describe(
    name: str, kind: str, axes: Mapping[str, tuple[str, str]] | None = None
) -> tuple[str, str]:
    """(unit, description) of column ``name`` of a table of ``kind`` (one of
    :data:`TABLE_KINDS`); ``axes``: axis name -> (unit, description), see
    :func:`axis_column`. ConfigError for a column the tables do not know."""
    check_choice("table kind", kind, TABLE_KINDS)
    ax = dict(axes or {})
    if name in ax:
        return ax[name]
    if kind == "events":
        tables: tuple[Mapping[str, Any], ...] = (EVENT_COLUMNS,)
    elif kind == "summary":
        if name in SUMMARY_COLUMNS:
            return _summary(name)
        tables = (RUN_COLUMNS, METRIC_COLUMNS) if name in _KEYS else ()
    elif kind == "network_summary":
        if name == "runs" or name.rpartition("_")[0] in NETWORK_SUMMARY_SOURCES:
            return _network_summary(name)
        tables = (
            (RUN_COLUMNS, NETWORK_COLUMNS) if name in ("scenario", "controller", "role") else ()
        )
    elif kind == "network":
        tables = (RUN_COLUMNS, NETWORK_COLUMNS)
    else:  # metrics, timings, runs
        tables = (RUN_COLUMNS, METRIC_COLUMNS)
    for t in tables:
        if name in t:
            c = t[name]
            return c.unit, c.description
    raise ConfigError(
        f"column {name!r} of a {kind} table has no unit: add it to the tables of "
        "acc_sumo.acc.schema (or, for an experiment axis, pass its description)"
    )


def units_frame(
    columns: Iterable[str], kind: str, axes: Mapping[str, tuple[str, str]] | None = None
) -> pd.DataFrame:
    """The sidecar of a table with ``columns``: one row per column, in order."""
    rows = [(str(c), *describe(str(c), kind, axes)) for c in columns]
    return pd.DataFrame(rows, columns=list(UNITS_COLUMNS))


def units_path(csv_path: Path | str) -> Path:
    """Where the sidecar of ``csv_path`` goes: ``metrics.csv`` -> ``metrics.units.csv``."""
    p = Path(csv_path)
    if p.suffix != ".csv":
        raise ConfigError(f"a units sidecar is for a .csv file, got {str(p)!r}")
    return p.with_name(f"{p.stem}.units.csv")


def write_units(
    csv_path: Path | str,
    columns: Iterable[str],
    kind: str,
    axes: Mapping[str, tuple[str, str]] | None = None,
) -> Path:
    """Write the sidecar of the table ``csv_path`` (atomically); returns its path."""
    out = units_path(csv_path)
    atomic_write_csv(units_frame(columns, kind, axes), out)
    return out
