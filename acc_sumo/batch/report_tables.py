"""The report's tables: compact, with units in the headers, rounded for reading.

- :func:`compact_table`: per controller (and categorical axis value) the counts and
  extremes that may be pooled over start speeds (vehicles that collided, left the safe
  set, reached v_d within T_ud; max h_S, min gap, infeasible steps, max deceleration),
  each aggregated as :data:`acc_sumo.acc.schema.SUMMARY_COLUMNS` defines it and headed
  with its unit from :func:`acc_sumo.acc.schema.summary_unit`. Means are not pooled
  over start speeds here: they are per start in :func:`reach_table`.
- :func:`reach_table`: settle time of v_d [s] (from then on within tol to the end) per
  controller and start (first numeric axis), the first reach beside it where it differs,
  a collision written as such, the fastest settling run without a collision in bold.
- :func:`table_html` / :func:`table_md`: any table, cells by :func:`cell`; every HTML
  table sits in a horizontal scroll container, so a wide one never widens the page.
"""

from __future__ import annotations

import html
import math
from typing import Any

import numpy as np
import pandas as pd

from acc_sumo.acc.schema import SUMMARY_COLUMNS, summary_unit
from acc_sumo.batch.report_data import ReportData
from acc_sumo.batch.report_figures import axis_label

__all__ = ["COMPACT", "cell", "compact_table", "fmt", "reach_table", "table_html", "table_md"]

#: the compact table's columns (summary columns) and their short headers
COMPACT: dict[str, str] = {
    "runs": "runs",
    "vehicles": "vehicles",
    "collided": "collided",
    "left_safe_set": "left S_S",
    "reached_within_T_ud": "reached v_d in T_ud",
    "max_h_S": "max h_S",
    "min_gap_m": "min gap",
    "infeasible_steps": "infeasible steps",
    "max_decel": "max decel",
}


def fmt(x: Any) -> str:
    """A cell of the full summary table: numbers with 6 significant digits (the CSV's
    numbers, for checking), the rest as text."""
    if isinstance(x, (bool, np.bool_)):
        return str(bool(x))
    if isinstance(x, (int, np.integer)):
        return str(int(x))
    if isinstance(x, (float, np.floating)):
        return "nan" if math.isnan(x) else f"{float(x):.6g}"
    return str(x)


def cell(x: Any) -> str:
    """A table cell: integers as such, floats to 3 significant digits (no exponent
    between 1e-3 and 1e5), NaN as '-', text as is."""
    if isinstance(x, (bool, np.bool_)):
        return "yes" if x else "no"
    if isinstance(x, (int, np.integer)):
        return str(int(x))
    if isinstance(x, (float, np.floating)):
        x = float(x)
        if math.isnan(x):
            return "-"
        if x.is_integer() and abs(x) < 1e6:
            return str(int(x))
        if 1e-3 <= abs(x) < 1e5:
            return f"{x:.3g}" if abs(x) < 1000 else f"{x:.0f}"
        return f"{x:.2e}"
    return str(x)


def _header(name: str, label: str) -> str:
    unit = summary_unit(name)
    return f"{label} [{unit}]" if unit not in ("-", "") else label


def _flag(s: pd.Series) -> pd.Series:
    return s.astype(str).str.lower().eq("true")


def measured(data: ReportData) -> pd.DataFrame:
    """Metrics rows of the controlled vehicles of runs that did not fail."""
    m = data.metrics
    if "run_status" in m.columns:
        m = m[m["run_status"] != "error"]
    if "role" in m.columns:
        m = m[m["role"] == "controlled"]
    return m.copy()


def compact_table(data: ReportData) -> pd.DataFrame:
    """One row per controller and categorical axis value; headers carry units."""
    m = measured(data)
    keys = ["controller", *[c for c in data.categorical_axes if c in m.columns]]
    if m.empty:
        return pd.DataFrame(columns=keys)
    for c in m.columns:
        if c in ("collided", "left_safe_set", "reached_within_T_ud"):
            m[c] = _flag(m[c])
    if "vehicle" not in m.columns:
        m["vehicle"] = m["run_id"]
    cols = {n: SUMMARY_COLUMNS[n] for n in COMPACT if SUMMARY_COLUMNS[n][0] in m.columns}
    t = m.groupby(keys, sort=False).agg(**cols).reset_index()
    return t.rename(columns={n: _header(n, COMPACT[n]) for n in cols})


def reach_table(data: ReportData) -> tuple[pd.DataFrame, set[tuple[int, int]]]:
    """Settle time of v_d [s] per controller (rows) and start (columns), the first reach
    beside it; the (row, column) cells of the fastest settling run without a collision
    per column (for bold).

    A cell reads ``"7.3 (first 2.45)"``: ``settle_time_s`` (from then on
    ``|v_f - v_d| < tol`` to the end of the run) and ``reach_time_s`` (the first time
    within tol) when they differ; ``"never (first 2.45)"`` for a speed that passed v_d
    but did not stay; a collision is written as such. Several vehicles in a cell (seeds,
    platoons): the slowest. The fastest is judged on the settle time, so that a
    controller that only passes v_d (SUMO's ACC braking from above) is not the fastest.
    Metrics written before ``settle_time_s`` existed: the reach time alone.
    """
    m = measured(data)
    num = [c for c in data.numeric_axes if c in m.columns]
    if m.empty or "reach_time_s" not in m.columns:
        return pd.DataFrame(), set()
    settle = "settle_time_s" in m.columns
    keys = ["controller", *[c for c in data.categorical_axes if c in m.columns]]
    col = num[0] if num else None
    m["_hit"] = _flag(m["collided"]) if "collided" in m.columns else False
    rows, best = [], set()
    cols = sorted(m[col].unique()) if col else [None]
    groups = list(m.groupby(keys, sort=False))
    values = np.full((len(groups), len(cols)), np.nan)
    for i, (key, g) in enumerate(groups):
        kt = key if isinstance(key, tuple) else (key,)
        row = dict(zip(keys, kt, strict=True))
        for j, v in enumerate(cols):
            h = g if v is None else g[g[col] == v]
            name = f"{v:g}" if v is not None else "time"
            if h.empty:
                row[name] = ""
                continue
            first = h["reach_time_s"].astype(float)
            t = h["settle_time_s"].astype(float) if settle else first
            text = "never" if t.isna().any() else cell(float(t.max()))
            if settle and not first.isna().all():
                f = float(first.max())  # the slowest vehicle's first reach (NaN skipped)
                if t.isna().any() or not math.isclose(f, float(t.max())):
                    text += f" (first {cell(f)})"
            if h["_hit"].any():
                tc = h.get("collision_time_s", pd.Series([math.nan])).astype(float).min()
                text += f" (collided at {cell(tc)} s)" if not math.isnan(tc) else " (collided)"
            elif not t.isna().any():
                values[i, j] = float(t.max())
            row[name] = text
        rows.append(row)
    for j in range(len(cols)):
        if not np.isnan(values[:, j]).all():
            fastest = np.nanmin(values[:, j])
            best |= {(i, j) for i in range(len(groups)) if values[i, j] == fastest}
    table = pd.DataFrame(rows)
    if col:
        table.columns = [*keys, *[f"{axis_label(data, col)} = {v:g}" for v in cols]]
    return table, {(i, j + len(keys)) for i, j in best}


def table_html(df: pd.DataFrame, cls: str, *, bold: set[tuple[int, int]] | None = None,
               raw: bool = False) -> str:  # fmt: skip
    """``df`` as an HTML table of class ``cls`` in a scroll container; ``raw``: cells
    printed with ``fmt`` (6 significant digits, the CSV's numbers) instead of :func:`cell`."""
    show = fmt if raw else cell
    head = "".join(f"<th>{html.escape(str(c))}</th>" for c in df.columns)
    body = []
    for i, row in enumerate(df.itertuples(index=False)):
        tds = []
        for j, v in enumerate(row):
            text = html.escape(show(v))
            tds.append(f"<td><b>{text}</b></td>" if bold and (i, j) in bold else f"<td>{text}</td>")
        body.append("<tr>" + "".join(tds) + "</tr>")
    return (f'<div class="scroll"><table class="{cls}"><thead><tr>{head}</tr></thead>'
            f"<tbody>{''.join(body)}</tbody></table></div>")  # fmt: skip


def table_md(df: pd.DataFrame, *, raw: bool = False) -> str:
    show = fmt if raw else cell
    esc = [str(c).replace("|", "\\|") for c in df.columns]
    lines = ["| " + " | ".join(esc) + " |", "|" + "---|" * len(df.columns)]
    lines += ["| " + " | ".join(show(v).replace("|", "\\|") for v in row) + " |"
              for row in df.itertuples(index=False)]  # fmt: skip
    return "\n".join(lines)
