"""The report: claims only about controllers present, from like-for-like runs; v_d and
parameters from each run's scenario; compact table with units; every output folder kind."""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from acc_sumo.acc.model import AccParams
from acc_sumo.batch import report_figures
from acc_sumo.batch.report import CLAIMS_TITLE, write_report
from acc_sumo.batch.report_claims import chattering, claims
from acc_sumo.batch.report_data import ReportData, load_folder
from acc_sumo.batch.report_tables import cell, compact_table
from acc_sumo.cli import main
from acc_sumo.errors import ConfigError
from acc_sumo.studies.reports import folder_kind

EXPERIMENT = """
name = "rep"
controlled = "ego"
seeds = [0]
[scenario]
network = "straight"
step_length = 0.05
horizon = {horizon}
{params}
[scenario.drivers.lead]
kind = "constant"
[scenario.drivers.ego]
kind = "fxt_cbf"
[[scenario.platoons]]
id = "p"
members = ["lead", "ego"]
front = 165.0
gaps = [150.0]
speeds = [10.0, 14.0]
{controllers}
[[axes]]
name = "vf0"
path = "platoons.0.speeds.1"
values = [14.0, 16.0]
"""
AMES_ONLY = """
[controllers.ames]
kind = "ames"
options = { barrier = "optimal" }
[controllers.sumo-acc]
kind = "sumo_acc"
"""


def _experiment(tmp_path: Path, controllers: str, params: str = "", horizon: float = 1.0) -> Path:
    from acc_sumo.batch.experiment import load_experiment
    from acc_sumo.batch.runner import run_experiment

    p = tmp_path / "rep.toml"
    p.write_text(EXPERIMENT.format(controllers=controllers, params=params, horizon=horizon))
    out = tmp_path / "out"
    run_experiment(load_experiment(p), out, workers=1, progress=False)
    return out


@pytest.mark.sumo
def test_no_paper_controller_no_claims(tmp_path: Path) -> None:
    """Before: 'does not reproduce ... best Ames barrier 0.00 s' from no paper run."""
    out = _experiment(tmp_path, AMES_ONLY)
    html, md = write_report(out)
    for text in (html.read_text(), md.read_text()):
        assert CLAIMS_TITLE not in text
        assert "does not reproduce" not in text and "best Ames" not in text
        assert "no claims section" in text


@pytest.mark.sumo
def test_v_d_and_parameters_from_each_runs_scenario(tmp_path: Path, monkeypatch) -> None:
    """Before: v_d = 22 drawn whatever the scenario said. Here [params] v_d = 15 and an
    axis sets ames' own v_d to 12 (a driver's params override [params])."""
    ctrl = AMES_ONLY.replace(
        'options = { barrier = "optimal" }', 'options = { barrier = "optimal" }\nparams = '
        "{ v_d = 12.0, tau_d = 2.5 }"
    )
    out = _experiment(tmp_path, ctrl, params="[scenario.params]\nv_d = 15.0")
    data = load_folder(out)
    by_ctrl = data.runs.set_index("run_id")["controller"]
    got = {by_ctrl[r]: (p.v_d, p.tau_d) for r, p in data.params.items()}
    assert got == {"ames": (12.0, 2.5), "sumo-acc": (15.0, 1.8)}
    drawn: list[list[float]] = []
    real = report_figures._legend
    monkeypatch.setattr(report_figures, "_legend",
                        lambda fig, v_ds, lead: (drawn.append(list(v_ds)), real(fig, v_ds, lead)))
    html, _ = write_report(out)
    assert [12.0, 15.0] in drawn and not any(22.0 in d for d in drawn)
    assert "v_d = 12, 15 m/s" in html.read_text() and "tau_d = 1.8, 2.5 s" in html.read_text()
    # the metrics used the same v_d: ames ends near 12 m/s (|error| would be >= 6 for 22)
    m = pd.read_csv(out / "metrics.csv")
    assert (m.loc[m["controller"] == "ames", "final_speed_error"] < 2.5).all()


@pytest.mark.sumo
def test_experiment_run_writes_the_report_of_acc_sumo_report(tmp_path: Path, capsys) -> None:
    """Before: `acc-sumo run EXPERIMENT` (make demo) wrote report.html and report.md but
    never report.png; now the same report as `acc-sumo report DIR`, screenshot included."""
    from acc_sumo.batch.report_browser import find_chromium

    p = tmp_path / "rep.toml"
    p.write_text(EXPERIMENT.format(controllers=AMES_ONLY, params="", horizon=0.5))
    out = tmp_path / "out"
    assert main(["run", str(p), "--out", str(out), "--workers", "1"]) == 0
    ran = capsys.readouterr()
    md = (out / "report.md").read_text()
    assert main(["report", str(out)]) == 0
    assert (out / "report.md").read_text() == md  # the same report
    if find_chromium() is None:
        assert "no Chromium on PATH" in ran.err and not (out / "report.png").exists()
        pytest.skip("no Chromium on PATH (apt-get install chromium): report.png not checked")
    import matplotlib.image as mpimg

    assert f"{out / 'report.png'}" in ran.out
    img = mpimg.imread(str(out / "report.png"))
    assert img.shape[1] == 1400 and img.std() > 0.02  # a page, not a blank window


def _data(metrics: pd.DataFrame, runs: pd.DataFrame, traces: pd.DataFrame | None = None):
    return ReportData(kind="demo", title="t", description="", runs=runs, metrics=metrics,
                      summary=None, traces=traces if traces is not None else pd.DataFrame(
                          columns=["run_id"]),
                      params={r: AccParams() for r in runs["run_id"]})


def test_sumo_force_is_read_as_recorded_and_computed_only_for_old_traces() -> None:
    """The trace carries u = M a + F_r(v) for SUMO-driven cars: the report uses it as
    written. Only a vehicle whose u is NaN throughout (an old trace) gets M a + F_r(v)
    computed; a NaN step of a vehicle with a force elsewhere stays NaN (before: filled)."""
    from acc_sumo.batch.report_data import _force_equivalent

    p = AccParams(M=1500.0, f1=4.0)
    v, a = np.array([20.0, 20.5, 21.0]), np.array([0.5, 0.0, -0.5])
    recorded = [1234.567891, 98.765432, -400.000001]
    tr = pd.DataFrame({
        "run_id": "r", "vehicle": np.repeat(["new", "old", "gap"], 3),
        "v_f": np.tile(v, 3), "a": np.tile(a, 3),
        "u": [*recorded, np.nan, np.nan, np.nan, 10.0, np.nan, 30.0],
    })  # fmt: skip
    out = _force_equivalent(tr.copy(), {"r": p})
    by = {k: g["u"].to_numpy() for k, g in out.groupby("vehicle")}
    assert list(by["new"]) == recorded  # as written, not recomputed
    np.testing.assert_allclose(by["old"], 1500.0 * a + p.f0 + 4.0 * v + p.f2 * v**2)
    assert by["gap"][0] == 10.0 and np.isnan(by["gap"][1]) and by["gap"][2] == 30.0


def _claims_case() -> ReportData:
    rows = [  # controller, vf0, collided, energy, time near v_d
        ("paper", 17.0, True, 1.0, 9.0), ("paper", 24.0, False, 30.0, 5.0),
        ("ames-optimal", 17.0, False, 50.0, 4.0), ("ames-optimal", 24.0, False, 20.0, 6.0),
        ("ames-optimal", 27.0, False, 70.0, 6.0),
    ]
    m = pd.DataFrame(rows, columns=["controller", "vf0", "collided", "energy_a2",
                                    "time_near_v_d_s"])
    m.insert(0, "run_id", m["controller"] + "@" + m["vf0"].astype(str))
    m["max_h_S"], m["left_safe_set"] = -1.0, m["collided"]
    m["reached_within_T_ud"], m["reach_time_s"] = True, 3.0
    return _data(m, m[["run_id", "controller", "vf0"]].copy())


def test_claims_compare_like_for_like_runs_only() -> None:
    """Only the start both finished (24 m/s) is compared; 17 (paper collided) and 27
    (no paper run) are left out: paper 30 vs ames 20 -> more effort in 1 of 1."""
    found = {c: (m, v) for c, m, v in claims(_claims_case())}
    effort = next(k for k in found if k.startswith("The paper's QP uses more control"))
    text, verdict = found[effort]
    assert "paper 30 vs ames-optimal 20" in text and "larger in 1 of 1" in text
    assert "(left out): paper 1, ames-optimal 0" in text and verdict == "reproduces"
    track = next(k for k in found if k.startswith("The paper's QP tracks v_d"))
    assert "paper 5 vs ames-optimal 6" in found[track][0]
    assert found[track][1] == "does not reproduce"


def test_fair_effort_claim_safe_variant_against_ames_optimal_on_the_same_runs() -> None:
    """Before: only in the README. The safe variant with the optimal barrier against
    Ames' optimal CBF, paired by start: 17 (25 vs 50) and 24 (22 vs 20) -> 1 of 2."""
    d = _claims_case()
    safe = pd.DataFrame({"run_id": ["s@17.0", "s@24.0"], "controller": "paper+optimal+recovery",
                         "vf0": [17.0, 24.0], "collided": False, "energy_a2": [25.0, 22.0],
                         "time_near_v_d_s": 5.0, "max_h_S": -1.0, "left_safe_set": False,
                         "reached_within_T_ud": True, "reach_time_s": 3.0})  # fmt: skip
    d.metrics = pd.concat([d.metrics, safe], ignore_index=True)
    d.runs = d.metrics[["run_id", "controller", "vf0"]].copy()
    found = {c: (m, v) for c, m, v in claims(d)}
    fair = next(k for k in found if "compared fairly" in k)
    text, verdict = found[fair]
    assert "paper+optimal+recovery 23.5 vs ames-optimal 35" in text  # means over 17 and 24
    assert "larger in 1 of 2" in text and verdict == "partly"
    assert any(k.startswith("Safe variant paper+optimal+recovery") for k in found)


def test_no_finished_pair_is_not_measurable() -> None:
    d = _claims_case()
    d.metrics.loc[d.metrics["controller"] == "paper", "collided"] = True
    verdicts = {c: v for c, _, v in claims(d)}
    assert verdicts[next(k for k in verdicts if "more control" in k)] == "not measurable here"


def test_compact_table_units_and_rounding() -> None:
    """Before: 21 unrounded columns without units."""
    d = _claims_case()
    d.metrics["max_h_S"] = [0.0412345678, -1.23456789, -0.5, -7.0, 39.6543]
    d.metrics["vehicle"] = "ego"
    t = compact_table(d)
    assert "max h_S [m]" in t.columns and "collided [count]" in t.columns
    assert len(t.columns) <= 10
    row = t.set_index("controller").loc["paper"]
    assert row["max h_S [m]"] == pytest.approx(0.0412345678)  # the max of the paper's runs
    assert row["collided [count]"] == 1 and row["runs [count]"] == 2
    assert cell(0.0412345678) == "0.0412" and cell(39.6543) == "39.7" and cell(3.0) == "3"
    assert cell(float("nan")) == "-" and cell(1234.56) == "1235"


def test_chattering_counts_drops_where_the_error_turns_positive() -> None:
    """A synthetic trace with 4 drops, 3 at a sign change of v_f - v_d, 0.5 s apart."""
    n, dt = 300, 0.01
    t = np.arange(n) * dt
    e = np.full(n, -1e-6)
    u = np.full(n, 231.0)
    for i, k in enumerate((50, 100, 150, 200)):
        u[k] = -40.0
        if i < 3:
            e[k] = 1e-7
    tr = pd.DataFrame({"time": t, "v_f": 22.0 + e, "u": u, "vehicle": "ego", "run_id": "r"})
    runs = pd.DataFrame({"run_id": ["r", "s"], "controller": ["paper", "other"]})
    (line,) = chattering(_data(pd.DataFrame(), runs, tr))
    assert line.startswith("paper: 4 one-step drops") and "at 3 of them" in line
    assert "one every 0.50 s" in line and "from ~231 N to ~-40 N" in line


def test_unknown_folder_is_a_clear_error(tmp_path: Path) -> None:
    (tmp_path / "notes.txt").write_text("x")
    with pytest.raises(ConfigError, match=r"not an acc-sumo output folder.*runs.csv.*doa.csv"):
        folder_kind(tmp_path)
    with pytest.raises(ConfigError, match="does not exist"):
        folder_kind(tmp_path / "missing")
    assert main(["report", str(tmp_path)]) == 2


@pytest.fixture(scope="module")
def demo_dir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("demo")
    assert main(["demo", "--out", str(out), "--vf0", "17", "18", "--controllers", "paper",
                 "ames-optimal", "--horizon", "1.5", "--workers", "1"]) == 0
    return out


def test_report_of_a_demo_folder(demo_dir: Path, monkeypatch) -> None:
    """Before: `acc-sumo report` refused the demo's folder."""
    monkeypatch.setattr("acc_sumo.batch.report_browser.find_chromium", lambda: None)
    assert main(["report", str(demo_dir)]) == 0
    text = (demo_dir / "report.html").read_text()
    assert 'class="compact"' in text and 'class="reach"' in text
    assert "All controllers at vf0 [m/s] = 18" in (demo_dir / "report.md").read_text()
    assert (demo_dir / "figures" / "overlay.png").is_file()


def test_report_of_a_doa_folder(tmp_path: Path, monkeypatch) -> None:
    from acc_sumo.studies.doa import run_doa_file

    monkeypatch.setattr("acc_sumo.batch.report_browser.find_chromium", lambda: None)
    p = tmp_path / "doa.toml"
    p.write_text('kind = "acc_doa"\nname = "d"\nu_max_g = [0.1, 0.25]\nT_ud = [5.0, 10.0]\n')
    out = tmp_path / "o"
    run_doa_file(p, out)
    assert main(["report", str(out)]) == 0
    text = (out / "report.html").read_text()
    assert "c_D grows with T_ud at every u_max: yes" in text and "data:image/png" in text


@pytest.mark.sumo
def test_report_of_a_single_scenario_run(tmp_path: Path, monkeypatch, capsys) -> None:
    """Before: refused. With the run's metrics.csv and, for older runs, without it."""
    monkeypatch.setattr("acc_sumo.batch.report_browser.find_chromium", lambda: None)
    src = Path(__file__).resolve().parents[1] / "experiments" / "straight_agreement.toml"
    p = tmp_path / "sc.toml"
    p.write_text(re.sub(r"horizon = [0-9.]+", "horizon = 1.0", src.read_text()))
    out = tmp_path / "sc"
    main(["run", str(p), "--out", str(out)])
    said = capsys.readouterr().out  # before: "events {}; error: None" (Python reprs)
    assert re.search(r"steps, 1 s simulated in [0-9.]+ s; events: ", said)
    assert "{" not in said and "None" not in said and "metrics.csv" in said
    assert folder_kind(out) == "scenario"
    assert main(["report", str(out)]) == 0
    md = (out / "report.md").read_text()
    assert "| fxt |" in md  # the controlled driver's row
    (out / "metrics.csv").unlink(missing_ok=True)
    assert main(["report", str(out)]) == 0
    assert "measured from its trace" in (out / "report.md").read_text()


def test_report_of_a_two_robot_folder(tmp_path: Path, monkeypatch) -> None:
    """Before: refused. The unicycle study's own report, rebuilt from its files."""
    monkeypatch.setattr("acc_sumo.batch.report_browser.find_chromium", lambda: None)
    src = Path(__file__).resolve().parents[1] / "experiments" / "two_robot.toml"
    text = re.sub(r"horizon = [0-9.]+", "horizon = 0.3", src.read_text())
    p = tmp_path / "two.toml"
    p.write_text(re.sub(r"runs = \d+", "runs = 0", text))
    out = tmp_path / "two"
    assert main(["run", str(p), "--out", str(out)]) == 0
    (out / "report.html").unlink()
    assert folder_kind(out) == "two_robot"
    assert main(["report", str(out)]) == 0
    assert "Two unicycles" in (out / "report.html").read_text()


def test_the_trips_that_did_not_arrive_are_counted_with_their_times() -> None:
    from types import SimpleNamespace

    from acc_sumo.batch.report_tables import unfinished_table

    m = pd.DataFrame({
        "run_id": ["r0"] * 4 + ["r1"] * 4, "controller": ["q"] * 8, "share": [1.0] * 8,
        "role": ["controlled", "controlled", "sumo", "sumo"] * 2,
        "arrived": [True, False, True, True, False, False, True, True],
        "teleports": [0, 0, 0, 0, 1, 0, 0, 0],
        "travel_time_s": [100.0, 900.0, 120.0, 130.0, 500.0, 700.0, 110.0, 90.0],
        "waiting_time_s": [5.0, 600.0, 2.0, 3.0, 100.0, 300.0, 1.0, 0.0],
    })  # fmt: skip
    t = unfinished_table(SimpleNamespace(metrics=m, axes=["share"]))  # type: ignore[arg-type]
    assert t is not None and len(t) == 1  # the SUMO vehicles all arrived: no row for them
    row = t.iloc[0]
    assert row["role"] == "controlled" and row["runs"] == 2 and row["trips"] == 4
    assert row["not arrived"] == 3 and row["teleported"] == 1
    assert row["in the network, median [s]"] == 700.0
    assert row["of it standing, median [s]"] == 300.0
    everyone = m.assign(arrived=True)
    assert unfinished_table(SimpleNamespace(metrics=everyone, axes=["share"])) is None  # type: ignore[arg-type]


def test_a_report_reads_at_most_the_first_vehicles_of_a_big_trace(tmp_path: Path) -> None:
    from acc_sumo.batch.report_data import _read_trace

    n = 5
    df = pd.DataFrame({
        "time": np.tile(np.arange(n) * 0.1, 4),
        "vehicle": np.repeat(["c", "a", "s", "b"], n),
        "driver": np.repeat(["ego", "ego", "sumo", "ego"], n),
        "v_f": np.arange(4 * n, dtype=float),
    })  # fmt: skip
    df.to_parquet(tmp_path / "trace.parquet")
    tr, total = _read_trace(tmp_path / "trace.parquet", "ego", limit=2)
    assert total == 3 and list(dict.fromkeys(tr["vehicle"])) == ["c", "a"]  # first to appear
    assert len(tr) == 2 * n and set(tr["driver"]) == {"ego"}
    tr, total = _read_trace(tmp_path / "trace.parquet", limit=None)
    assert total == 4 and len(tr) == 4 * n
