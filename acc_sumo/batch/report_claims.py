"""The paper's claims next to the measurement, from like-for-like runs only.

A claim is stated only when the experiment holds the controllers it is about (the
paper's QP, Ames et al.'s CBF-QPs, the no-slack baseline: the configurations of
:data:`acc_sumo.controllers.registry.PAPER_CONTROLLERS`, recognised by label or by their
resolved kind and options). A comparison between two controllers uses *pairs* of runs
that differ only in the controller (same axis values, same seed: the same start speed
and lead), and only pairs in which neither run ended at a collision; the runs that did
are counted and named as such, never averaged with finished ones. Where no such pair
exists the verdict is "not measurable here", not a number computed from nothing.

:func:`chattering` measures the one-step input drops near ``v_d`` and what the speed
error did at those steps (see its docstring for the mechanism it tests).
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np
import pandas as pd

from acc_sumo.batch.report_data import ReportData
from acc_sumo.controllers.registry import PAPER_CONTROLLERS

__all__ = ["Claim", "chattering", "claims", "paper_roles"]

Claim = tuple[str, str, str]  # (claim, measurement, verdict)
_IGNORED_OPTIONS = ("backend",)  # options that do not change the controller's law
NOT_MEASURABLE = "not measurable here"


def paper_roles(data: ReportData) -> dict[str, str]:
    """Paper configuration label -> the label it has in this folder (when present)."""
    tables: Mapping[str, Any] = {}
    if data.kind == "experiment":
        tables = data.spec.get("controllers", {}) or {}
    elif data.kind == "scenario":
        tables = data.spec.get("drivers", {}) or {}
    present = list(dict.fromkeys(data.runs["controller"].astype(str)))
    out: dict[str, str] = {}
    for preset, (kind, options) in PAPER_CONTROLLERS.items():
        for label in present:
            t = tables.get(label, {}) or {}
            opts = {k: v for k, v in (t.get("options", {}) or {}).items()
                    if k not in _IGNORED_OPTIONS}  # fmt: skip
            same = t.get("kind") == kind and opts == options
            if (label == preset and (not t or t.get("kind") == kind)) or same:
                out.setdefault(preset, label)
    return out


def _per_run(data: ReportData) -> tuple[pd.DataFrame, list[str]]:
    """One row per run: collided (any vehicle), the means of the compared metrics."""
    m = data.metrics
    if "run_status" in m.columns:
        m = m[m["run_status"] != "error"]
    if "role" in m.columns:
        m = m[m["role"] == "controlled"]
    cols = [c for c in ("time_near_v_d_s", "energy_a2", "reach_time_s") if c in m.columns]
    agg: dict[str, Any] = {c: "mean" for c in cols}
    agg["collided"] = lambda s: bool(s.astype(str).str.lower().eq("true").any())
    per = m.groupby("run_id").agg(agg).reset_index()
    keys = [c for c in data.runs.columns if c not in ("run_id", "controller", "scenario")]
    return per.merge(data.runs[["run_id", "controller", *keys]], on="run_id"), keys


def _pairs(per: pd.DataFrame, keys: list[str], a: str, b: str) -> tuple[pd.DataFrame, int, int]:
    """Runs of controllers ``a`` and ``b`` at the same start (``keys``): the pairs in which
    neither collided, and how many of ``a``'s and of ``b``'s paired runs collided."""
    x = per[per["controller"] == a]
    y = per[per["controller"] == b]
    if keys:
        both = x.merge(y, on=keys, suffixes=("_a", "_b"))
    else:
        both = x.add_suffix("_a").merge(y.add_suffix("_b"), how="cross")
    ok = both[~both["collided_a"] & ~both["collided_b"]]
    return ok, int(both["collided_a"].sum()), int(both["collided_b"].sum())


def _compare_all(
    per: pd.DataFrame, keys: list[str], a: str, others: list[str], col: str, unit: str
) -> tuple[list[str], int, int]:
    """:func:`_compare` of ``a`` with each of ``others``: the sentences, and the pairs
    where ``a`` > the other and the number of pairs, summed."""
    texts, wins, n = [], 0, 0
    for b in others:
        t, w, k = _compare(per, keys, a, b, col, unit)
        texts.append(t)
        wins, n = wins + w, n + k
    return texts, wins, n


def _compare(
    per: pd.DataFrame, keys: list[str], a: str, b: str, col: str, unit: str
) -> tuple[str, int, int]:
    """Sentence, pairs where ``a`` > ``b`` in ``col``, number of pairs."""
    ok, ca, cb = _pairs(per, keys, a, b)
    n = len(ok)
    crashed = f"; paired runs that ended at a collision (left out): {a} {ca}, {b} {cb}"
    if n == 0:
        return f"{a} vs {b}: no pair of runs at the same start finished without a collision" \
               + crashed, 0, 0
    wins = int((ok[f"{col}_a"] > ok[f"{col}_b"]).sum())
    text = (
        f"{a} {ok[f'{col}_a'].mean():.3g} vs {b} {ok[f'{col}_b'].mean():.3g} {unit} "
        f"(mean over the {n} starts both finished; {a} larger in {wins} of {n})" + crashed
    )
    return text, wins, n


def _verdict(wins: int, n: int) -> str:
    if n == 0:
        return NOT_MEASURABLE
    return "reproduces" if wins == n else "partly" if wins else "does not reproduce"


def _count(m: pd.DataFrame, col: str) -> int:
    return int(m[col].astype(str).str.lower().eq("true").sum()) if col in m.columns else 0


def claims(data: ReportData) -> list[Claim]:
    """(claim, measurement, verdict) rows for the paper's controllers present in ``data``."""
    roles = paper_roles(data)
    if not roles or data.metrics.empty or "max_h_S" not in data.metrics.columns:
        return []
    per, keys = _per_run(data)
    m = data.metrics
    if "role" in m.columns:
        m = m[m["role"] == "controlled"]
    out: list[Claim] = []
    p = roles.get("paper")
    if p is not None:
        mp = m[m["controller"] == p]
        n, left, hit = len(mp), _count(mp, "left_safe_set"), _count(mp, "collided")
        out.append((
            f"The paper's QP ({p}: QP gen, headway barrier, free slacks) keeps the follower "
            "in the safe set h_S <= 0.",
            f"{left} of {n} vehicles left the safe set, {hit} collided (max h_S "
            f"{mp['max_h_S'].max():.3g} m).",
            NOT_MEASURABLE if n == 0 else "reproduces" if left == 0 else "does not reproduce",
        ))
        reached = _count(mp, "reached_within_T_ud")
        stayed = (f"; {_count(mp, 'settled')} of {n} stayed within tol to the end of the run"
                  if "settled" in mp.columns else "")  # fmt: skip
        out.append((
            "The paper's QP reaches v_d within the user-defined time T_ud.",
            f"{reached} of {n} vehicles reached |v_f - v_d| < tol within T_ud{stayed}; {hit} "
            f"of the {n} collided at some time in the run.",
            NOT_MEASURABLE if n == 0 else "reproduces" if reached == n else
            "partly" if reached else "does not reproduce",
        ))
    ames = [roles[k] for k in ("ames-optimal", "ames-conservative") if k in roles]
    if p is not None and ames and "time_near_v_d_s" in per.columns:
        texts, wins, n = _compare_all(per, keys, p, ames, "time_near_v_d_s", "s")
        out.append((
            "The paper's QP tracks v_d for longer than Ames et al.'s optimal and conservative "
            "CBFs before departing from it for safety (time with |v_f - v_d| < tol).",
            "; ".join(texts), _verdict(wins, n),
        ))
    all_ames = [roles[k] for k in roles if k.startswith("ames")]
    if p is not None and all_ames and "energy_a2" in per.columns:
        texts, wins, n = _compare_all(per, keys, p, all_ames, "energy_a2", "m^2/s^3")
        out.append((
            "The paper's QP uses more control effort (integral of (u/M)^2) than Ames et al.'s "
            "CBF-QPs.", "; ".join(texts), _verdict(wins, n),
        ))
    safe, opt = roles.get("paper+optimal+recovery"), roles.get("ames-optimal")
    if safe is not None and opt is not None and "energy_a2" in per.columns:
        t, w, k = _compare(per, keys, safe, opt, "energy_a2", "m^2/s^3")
        out.append((
            "The paper's QP uses more control effort than Ames et al.'s, compared fairly "
            "(this project): its safe variant with the optimal barrier and recovery against "
            "Ames et al.'s QP with the same barrier, on the same runs.",
            t, _verdict(w, k) if k else NOT_MEASURABLE,
        ))
    for variant in ("paper+optimal+recovery", "paper+rss+recovery"):
        lb = roles.get(variant)
        if lb is None:
            continue
        mv = m[m["controller"] == lb]
        hit = _count(mv, "collided")
        out.append((
            f"Safe variant {lb} (this project, not in the paper) avoids collisions.",
            f"{hit} of {len(mv)} vehicles collided, {_count(mv, 'left_safe_set')} left "
            f"h_S <= 0, {_count(mv, 'reached_within_T_ud')} reached v_d within T_ud.",
            NOT_MEASURABLE if len(mv) == 0 else "holds" if hit == 0 else "fails",
        ))
    ns = roles.get("no-slack")
    if ns is not None and "infeasible_steps" in m.columns:
        mn = m[m["controller"] == ns]
        inf = int(mn["infeasible_steps"].sum())
        out.append((
            "Without slack the fixed-time QP can be infeasible under input bounds.",
            f"{inf} infeasible steps in {mn['run_id'].nunique()} runs of {ns}.",
            "reproduces" if inf > 0 else "does not reproduce",
        ))
    return out


def chattering(data: ReportData, *, drop_n: float = 100.0) -> list[str]:
    """Sentences on the one-step input drops near ``v_d``, measured in the traces.

    A *drop* is a step where ``u`` falls by more than ``drop_n`` [N] while
    ``|v_f - v_d| < 0.1 m/s``. The mechanism tested: the goal row of the paper's QP for
    ``V = (v_f - v_d)^2`` has ``L_g V = 2 (v_f - v_d) / M``, so it bounds ``u`` from
    below (``u >= F_r(v) + ...``, holding the speed) while ``v_f < v_d`` and from above
    once ``v_f > v_d``; at the step where the error turns positive nothing holds ``u`` at
    ``F_r(v_d)`` and the minimum-input cost takes it down for one step, the error turns
    negative and the row pulls the speed back. The sentences say, per controller, how
    many drops there are, at how many of them ``v_f - v_d`` had just turned positive,
    and the mean time between drops.
    """
    tr = data.traces
    if tr.empty or not {"u", "v_f", "time"} <= set(tr.columns):
        return []
    runs = data.runs.set_index("run_id")["controller"]
    out = []
    for ctrl in dict.fromkeys(runs):
        n = flipped = 0
        gaps: list[float] = []
        before: list[float] = []
        after: list[float] = []
        for run_id in runs.index[runs == ctrl]:
            g = tr[tr["run_id"] == run_id]
            vd = data.params[str(run_id)].v_d
            for _, h in g.groupby("vehicle", sort=False):
                u = h["u"].to_numpy(float)
                e = h["v_f"].to_numpy(float) - vd
                t = h["time"].to_numpy(float)
                k = np.flatnonzero((np.diff(u) < -drop_n) & (np.abs(e[1:]) < 0.1)) + 1
                n += k.size
                flipped += int(np.sum((e[k] > 0) & (e[k - 1] <= 0)))
                gaps += list(np.diff(t[k]))
                before += list(u[k - 1])
                after += list(u[k])
        if n >= 3:
            every = (f"one every {np.median(gaps):.2f} s (median)" if gaps
                     else "at most one per run")  # fmt: skip
            out.append(
                f"{ctrl}: {n} one-step drops of u near v_d (from ~{np.median(before):.0f} N "
                f"to ~{np.median(after):.0f} N, median), {every}; at {flipped} of them "
                "v_f - v_d had just turned positive."
            )
    return out
