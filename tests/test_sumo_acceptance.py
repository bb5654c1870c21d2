"""Acceptance runs with the real QP controllers (shortened; the full ones are experiments).

- ring: Krauss (sigma = 0.5) vehicles form waves; with four safe followers
  (FxtCbfQp, RSS barrier, recovery) there is no collision; the speed variances of both
  runs are printed (measured over 600 s: 1.47 (m/s)^2 Krauss only, 0.80 with the safe
  followers, 0.34 for the safe followers themselves);
- highway: ramp vehicles cut in ahead of the controlled followers, which leave their
  safe set (events) and, with recovery, return (the event records the time outside).
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import pytest

from acc_sumo.sumo.loop import run_scenario
from acc_sumo.sumo.scenario import load_scenario

pytestmark = [pytest.mark.sumo, pytest.mark.slow]
ROOT = Path(__file__).resolve().parents[1]


def test_ring_safe_followers_no_collision(tmp_path: Path) -> None:
    s = load_scenario(ROOT / "experiments" / "ring_waves.toml")
    assert s.horizon == 600.0  # the acceptance horizon, run in full (exact QP backend)
    only = dataclasses.replace(s.platoons[0], members=("krauss",) * len(s.platoons[0].members))
    base = run_scenario(dataclasses.replace(s, platoons=(only,)), tmp_path / "krauss")
    safe = run_scenario(s, tmp_path / "safe")
    assert base.ok and safe.ok, (base.error, safe.error)
    assert safe.n_collisions == 0
    var_base = base.trace().query("time >= 50").v_f.var()
    df = safe.trace().query("time >= 50")
    var_safe = df.v_f.var()
    print(f"ring speed variance [(m/s)^2]: krauss only {var_base:.3f}, with safe followers "
          f"{var_safe:.3f} (safe ones {df[df.driver == 'safe'].v_f.var():.3f})")
    assert var_base > 0.5  # waves exist
    assert df.D.min() > 0
    assert var_safe < var_base  # measured: 0.80 vs 1.47 (m/s)^2


def test_highway_cut_ins_leave_and_return(tmp_path: Path) -> None:
    s = load_scenario(ROOT / "experiments" / "highway_cutins.toml")
    r = run_scenario(dataclasses.replace(s, horizon=65.0), tmp_path)
    assert r.ok, r.error
    ev = r.events()
    followers = {f"p.{k}" for k in range(1, 5)}
    cut = ev[(ev.kind == "cut_in") & ev.vehicle.isin(followers)]
    exits = ev[(ev.kind == "safe_exit") & ev.vehicle.isin(followers)]
    back = ev[(ev.kind == "safe_return") & ev.vehicle.isin(followers)]
    assert len(cut) >= 2 and len(exits) >= 2
    for _, e in exits.iterrows():  # every exit is followed by a return, time recorded
        ret = back[(back.vehicle == e.vehicle) & (back.time > e.time)]
        assert len(ret), f"{e.vehicle} left its safe set at {e.time} s and never returned"
        assert ret.value.iloc[0] == pytest.approx(ret.time.iloc[0] - e.time, abs=1e-6)
    col = ev[ev.kind == "collision"]
    assert all("braking_fully=True" in d for d in col.detail
               if any(f in d for f in followers))
