"""The report's figures, inspected as matplotlib figures (not pixels): symlog h_S with a
4 cm exit visible beside a -300 m excursion, a colour bar for v_f(0), a legend for the
lead speed, v_d and collision markers, gap and slack panels, SUMO's ACC input drawn, and
the overlay of every controller at v_f(0) = 18 m/s. Then the chattering at v_d explained
and measured in a real demo report (the one-step drop from F_r(v_d) ~ 231 N)."""

from __future__ import annotations

import re
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
import pytest

from acc_sumo.acc.model import AccParams
from acc_sumo.batch import report_figures
from acc_sumo.batch.report_data import ReportData
from acc_sumo.cli import main

P = AccParams()


def _case() -> ReportData:
    """paper (an exit of 4 cm at v_f(0) = 18), no-slack (h_S down to -300 m, a collision
    at v_f(0) = 17) and sumo-acc (no slacks; u = M a + F_r(v) as the loop records it)."""
    t = np.arange(0, 5.0, 0.1)
    frames, runs = [], []
    for ctrl in ("paper", "no-slack", "sumo-acc"):
        for vf0 in (17.0, 18.0):
            rid = f"{ctrl}@{vf0:g}"
            runs.append((rid, ctrl, vf0))
            v = vf0 + 0.5 * t
            a = np.full_like(t, 0.5)
            D = 150.0 - 2 * t
            hS = -10.0 + t
            if ctrl == "paper" and vf0 == 18.0:
                hS = np.where(t > 3.0, 0.04, -0.5)
            if ctrl == "no-slack":
                hS = -300.0 + 10 * t
                if vf0 == 17.0:
                    D = np.where(t > 4.0, -0.5, D)
            sumo = ctrl == "sumo-acc"
            frames.append(pd.DataFrame({
                "run_id": rid, "vehicle": "ego", "time": t, "v_f": v, "v_l": 10.0, "D": D,
                "h_S": hS, "a": a, "u": P.M * a + P.drag(v),
                "delta1": np.nan if sumo else 0.1 * t,
                "delta2": np.nan if sumo or ctrl == "no-slack" else 0.2,
            }))  # fmt: skip
    r = pd.DataFrame(runs, columns=["run_id", "controller", "vf0"])
    tr = pd.concat(frames, ignore_index=True)
    m = r.assign(collided=r["run_id"] == "no-slack@17", energy_a2=1.0, vehicle="ego")
    return ReportData(kind="demo", title="t", description="", runs=r, metrics=m, summary=None,
                      traces=tr, params={x: P for x in r["run_id"]})  # fmt: skip


@pytest.fixture
def figures(monkeypatch) -> Iterator[dict[str, Any]]:
    """name -> the matplotlib Figure of every figure of :func:`_case` (no PNG written)."""
    seen: list[Any] = []
    monkeypatch.setattr(report_figures, "_png", lambda fig: seen.append(fig) or b"")
    data = _case()
    names = [n for n, _, _ in report_figures.time_figures(data, data.runs, "t")]
    ov = report_figures.overlay_figure(data, data.runs, report_figures.overlay_start(data), "t")
    assert ov is not None
    yield dict(zip([*names, "overlay"], seen, strict=True))
    import matplotlib.pyplot as plt

    for fig in seen:
        plt.close(fig)


def _panel(fig: Any, title: str) -> Any:
    return next(ax for ax in fig.axes if ax.get_title() == title)


def _height(ax: Any, y0: float, y1: float) -> float:
    """Distance between y0 and y1 as a fraction of the panel's height."""
    ax.get_ylim()  # settle the (lazy, shared) autoscaled limits first
    to_axes = ax.transAxes.inverted()
    a, b = (to_axes.transform(ax.transData.transform((0.0, y)))[1] for y in (y0, y1))
    return abs(b - a)


def test_gap_and_slack_panels_exist(figures: dict[str, Any]) -> None:
    assert list(figures) == ["v_f", "D", "h_S", "u", "delta1", "delta2", "overlay"]


def test_h_S_exit_of_4_cm_is_visible_beside_minus_300_m(figures: dict[str, Any]) -> None:
    """Before: a linear axis down to -300 m, where 4 cm is 1e-4 of the panel."""
    ax = _panel(figures["h_S"], "paper")
    assert ax.get_yscale() == "symlog" and ax.get_ylim()[0] <= -300.0
    assert _height(ax, 0.0, 0.04) > 0.02  # at least 2 % of the panel's height
    assert _height(ax, -300.0, -0.5) < 0.8  # and the excursion still fits


def test_colour_bar_and_legend_name_what_is_drawn(figures: dict[str, Any]) -> None:
    fig = figures["v_f"]
    assert any(ax.get_ylabel() == "vf0 [m/s]" for ax in fig.axes)  # the colour bar
    (legend,) = fig.legends
    labels = [t.get_text() for t in legend.get_texts()]
    assert labels == ["lead speed v_l", "collision (line ends)", "v_d = 22 m/s"]
    gap = _panel(figures["D"], "no-slack")
    marks = [ln for ln in gap.get_lines() if ln.get_marker() == "x" and ln.get_color() == "r"]
    assert len(marks) == 1 and marks[0].get_ydata()[0] < 0  # at the contact, line ends
    assert not any(ln.get_marker() == "x" for ln in _panel(figures["D"], "paper").get_lines())


def test_sumo_acc_input_panel_is_drawn(figures: dict[str, Any]) -> None:
    """Before: SUMO's ACC had an empty input panel (u NaN) beside a non-zero energy."""
    lines = _panel(figures["u"], "sumo-acc").get_lines()
    assert len(lines) == 2
    for ln in lines:
        y, v = np.asarray(ln.get_ydata(), float), 17.0 + 0.5 * np.asarray(ln.get_xdata())
        if abs(y[0] - (P.M * 0.5 + P.drag(17.0))) > 1e-6:
            v += 1.0  # the run from 18 m/s
        np.testing.assert_allclose(y, P.M * 0.5 + P.drag(v))
    assert not _panel(figures["delta2"], "sumo-acc").get_lines()  # no slack: nothing


def test_overlay_shows_every_controller_at_18(figures: dict[str, Any]) -> None:
    fig = figures["overlay"]
    assert "vf0 [m/s] = 18" in fig._suptitle.get_text()
    (legend,) = fig.legends
    assert [t.get_text() for t in legend.get_texts()] == ["paper", "no-slack", "sumo-acc"]
    speed = _panel(fig, "speed v_f")
    starts = sorted(float(ln.get_ydata()[0]) for ln in speed.get_lines() if ln.get_label()
                    in ("paper", "no-slack", "sumo-acc"))  # fmt: skip
    assert starts == [18.0, 18.0, 18.0]


def test_chattering_at_v_d_is_explained_and_measured(tmp_path: Path, monkeypatch) -> None:
    """Before: the drop of u from ~231 N to ~-6 N every ~0.42 s was not explained. The
    paper's QP from v_f(0) = v_d for 3 s: the report explains the goal row's switch and
    measures the drops, from F_r(v_d) (the force that holds v_d, computed here)."""
    monkeypatch.setattr("acc_sumo.batch.report_browser.find_chromium", lambda: None)
    out = tmp_path / "d"
    assert main(["demo", "--out", str(out), "--vf0", "22", "--controllers", "paper",
                 "--horizon", "3", "--workers", "1"]) == 0  # fmt: skip
    assert main(["report", str(out)]) == 0
    md = (out / "report.md").read_text()
    assert "## Input chattering near v_d" in md and "L_g V = 2 (v_f - v_d) / M" in md
    found = re.search(r"paper: (\d+) one-step drops of u near v_d \(from ~(-?\d+) N to "
                      r"~(-?\d+) N, median\), one every ([0-9.]+) s", md)  # fmt: skip
    assert found is not None
    n, before, after, every = (float(x) for x in found.groups())
    assert n >= 3 and abs(before - P.drag(P.v_d)) < 5.0 and after < 0.1 * before
    tr = pd.read_parquet(out / "traces.parquet")
    u = tr["u"].to_numpy(float)
    assert int(np.sum(np.diff(u) < -100.0)) == n  # every big drop is one near v_d
    assert 0.1 < every < 1.0
