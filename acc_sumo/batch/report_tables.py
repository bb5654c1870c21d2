"""The report's tables: compact, with units in the headers, rounded for reading.

- :func:`compact_table`: per controller (and categorical axis value) the counts and
  extremes that may be pooled over start speeds (vehicles that collided, left the safe
  set, reached v_d within T_ud; max h_S, min gap, infeasible steps, max deceleration),
  each aggregated as :data:`acc_sumo.acc.schema.SUMMARY_COLUMNS` defines it and headed
  with its unit from :func:`acc_sumo.acc.schema.summary_unit`. Means are not pooled
  over start speeds here: they are per start in :func:`reach_table`.
- :func:`reach_table`: first reach and settle time of v_d [s] (from then on within tol to
  the end) per controller and start (first numeric axis), a collision written as such,
  the fastest collision-free run in bold (by settle time; by first reach where none
  settled); :func:`beyond_input_bound` names the controllers that braked harder than
  the paper's input bound allows (whose fast reach from above comes from that).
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

__all__ = ["COMPACT", "beyond_input_bound", "cell", "compact_table", "fmt", "reach_table",
           "table_html", "table_md", "unfinished_table"]  # fmt: skip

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
    """First reach and settle time of v_d [s] per controller (rows) and start (columns);
    the (row, column) cells of the fastest collision-free run per column (for bold).

    A cell reads ``"first / settle"``, e.g. ``"2.45 / 7.3"``: ``reach_time_s``, the first
    time with ``|v_f - v_d| < tol`` (a speed merely passing v_d has one), and
    ``settle_time_s``, the time from which ``|v_f - v_d| < tol`` holds to the end of the
    run; ``never`` for either that did not happen; a collision is written as such.
    Several vehicles in a cell (seeds, platoons): the slowest. The fastest of a column
    is the collision-free run that settled first; where none settled (behind a slower
    lead every safe follower must leave v_d before the end), the one that first reached
    v_d first. Metrics written before ``settle_time_s`` existed: the reach time alone.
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
    # rank 0: settle times, rank 1: first reach, of collision-free cells (NaN: none)
    ranks = np.full((2, len(groups), len(cols)), np.nan)

    def slowest(t: pd.Series) -> float:
        return math.nan if t.isna().any() else float(t.max())

    def word(x: float) -> str:
        return "never" if math.isnan(x) else cell(x)

    for i, (key, g) in enumerate(groups):
        kt = key if isinstance(key, tuple) else (key,)
        row = dict(zip(keys, kt, strict=True))
        for j, v in enumerate(cols):
            h = g if v is None else g[g[col] == v]
            name = f"{v:g}" if v is not None else "time"
            if h.empty:
                row[name] = ""
                continue
            first = slowest(h["reach_time_s"].astype(float))
            last = slowest(h["settle_time_s"].astype(float)) if settle else math.nan
            text = f"{word(first)} / {word(last)}" if settle else word(first)
            if h["_hit"].any():
                tc = h.get("collision_time_s", pd.Series([math.nan])).astype(float).min()
                text += f" (collided at {cell(tc)} s)" if not math.isnan(tc) else " (collided)"
            else:
                ranks[:, i, j] = last, first
            row[name] = text
        rows.append(row)
    for j in range(len(cols)):
        for r in ranks[:, :, j]:  # settle times first; first reach where none settled
            if not np.isnan(r).all():
                best |= {(i, j) for i in range(len(groups)) if r[i] == np.nanmin(r)}
                break
    table = pd.DataFrame(rows)
    if col:
        table.columns = [*keys, *[f"{axis_label(data, col)} = {v:g}" for v in cols]]
    return table, {(i, j + len(keys)) for i, j in best}


def unfinished_table(data: ReportData) -> pd.DataFrame | None:
    """The trips that did not arrive before their run ended, per controller, axis values
    and role, summed over the runs (seeds): how many of how many, how many teleported,
    and, from SUMO's tripinfo of unfinished trips (``duration``, ``waitingTime`` at the
    end of the run), the median time they had been in the network and the median time
    they had stood in it [s]. None where every trip arrived or no tripinfo was read."""
    m = data.metrics
    if "arrived" not in m.columns or "role" not in m.columns:
        return None
    trips = m[m["arrived"].notna() & m["role"].isin(["controlled", "sumo"])].copy()
    trips["not_arrived"] = ~_flag(trips["arrived"])
    if not trips["not_arrived"].any():
        return None
    keys = ["controller", *[c for c in data.axes if c in trips.columns], "role"]
    rows = []
    for key, g in trips.groupby(keys, sort=False):
        left = g[g["not_arrived"]]
        if left.empty:
            continue
        kt = key if isinstance(key, tuple) else (key,)
        tele = left["teleports"].fillna(0).astype(float) > 0 if "teleports" in left else None
        rows.append({
            **dict(zip(keys, kt, strict=True)),
            "runs": g["run_id"].nunique(),
            "trips": len(g),
            "not arrived": len(left),
            "teleported": int(tele.sum()) if tele is not None else 0,
            "in the network, median [s]": float(left["travel_time_s"].median()),
            "of it standing, median [s]": float(left["waiting_time_s"].median()),
        })  # fmt: skip
    return pd.DataFrame(rows) if rows else None


def beyond_input_bound(data: ReportData) -> list[str]:
    """Sentences naming each controller whose largest deceleration exceeds what the
    paper's input bound allows, ``(u_max + F_r(v)) / M`` [m/s^2] (F_r at the fastest
    speed of its runs, where it is largest; 0.5 % margin): a reach time won by braking
    harder than a QP controller may (SUMO's ACC, whose braking SUMO decides) is said to
    be so."""
    m = measured(data)
    if m.empty or "max_decel" not in m.columns:
        return []
    out = []
    for ctrl, g in m.groupby("controller", sort=False):
        ps = [data.params[str(r)] for r in g["run_id"].unique() if str(r) in data.params]
        if not ps:
            continue
        tr = data.traces
        v = (tr.loc[tr["run_id"].isin(g["run_id"]), "v_f"].to_numpy(float)
             if "v_f" in tr.columns else np.zeros(0))  # fmt: skip
        if not np.isfinite(v).any():  # no trace: F_r unknown, nothing said
            continue
        vmax = float(np.nanmax(v))
        brake = max((p.u_max + p.drag(vmax)) / p.M for p in ps)
        got = float(g["max_decel"].astype(float).max())
        if got > 1.005 * brake:
            out.append(f"{ctrl} braked at up to {got:.3g} m/s^2 (max_decel), beyond the "
                       f"{brake:.3g} m/s^2 that the input bound u_max and F_r(v) allow a "
                       "QP controller: a reach from above is faster for that reason.")
    return out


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
