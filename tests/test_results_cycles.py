"""A CSV drive-cycle lead starts at its cycle's v(0); the horizon defaults to the cycle.

The cycle here starts at 5 m/s (the committed cycles all start at standstill, where the
old default of 0 m/s hid the defect): without ``speeds`` the lead departs at 5 m/s and
then drives the cycle itself (checked in SUMO against the cycle's samples); a platoon
speed that disagrees with v(0) is refused, naming the member and both speeds.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import pytest

from acc_sumo.errors import ConfigError
from acc_sumo.sumo.profiles import LeadProfile, default_horizon, departure_speed
from acc_sumo.sumo.scenario import parse_scenario

TIMES = np.arange(0.0, 31.0)  # s, 1 Hz, 30 s long
SPEEDS = np.where(TIMES < 10, 5.0 + 0.3 * TIMES, np.maximum(0.0, 8.0 - 0.4 * (TIMES - 10)))


def _cycle(tmp: Path) -> Path:
    path = tmp / "cycles" / "ramp.csv"
    path.parent.mkdir(parents=True, exist_ok=True)
    lines = ["t_s,v_mps"] + [f"{t:g},{v:.6g}" for t, v in zip(TIMES, SPEEDS, strict=True)]
    path.write_text("\n".join(lines) + "\n")
    return path


def _scenario(**platoon: Any) -> dict[str, Any]:
    return {
        "name": "cycle_start",
        "network": "straight",
        "step_length": 0.1,
        "drivers": {
            "lead": {"kind": "csv", "file": "cycles/ramp.csv", "time_column": "t_s",
                     "speed_column": "v_mps"},
            "ego": {"kind": "fxt_cbf", "options": {"barrier": "rss", "recovery": True}},
        },
        "platoons": [{"id": "p", "members": ["lead", "ego"], "front": 100.0, "gaps": [40.0],
                      **platoon}],
    }  # fmt: skip


def test_csv_lead_departs_at_the_cycles_v0_and_the_horizon_is_the_cycle(tmp_path: Path) -> None:
    _cycle(tmp_path)
    spec = parse_scenario(_scenario(), tmp_path)  # no speeds, no horizon
    assert spec.platoons[0].speeds == (5.0, 0.0)
    assert spec.horizon == 30.0 == TIMES[-1]
    assert spec.drivers["lead"].profile.speed0() == 5.0


def test_platoon_speed_that_disagrees_with_the_cycle_is_refused(tmp_path: Path) -> None:
    _cycle(tmp_path)
    with pytest.raises(ConfigError, match=r"member 0 \(lead\).*0\.0 m/s.*v\(0\) = 5\.0"):
        parse_scenario(_scenario(speeds=[0.0, 3.0]), tmp_path)
    with pytest.raises(ConfigError, match="v\\(0\\)"):
        parse_scenario(_scenario(speeds=2.0), tmp_path)  # one number for every member
    spec = parse_scenario({**_scenario(speeds=[5.0, 3.0]), "horizon": 12.0}, tmp_path)
    assert spec.platoons[0].speeds == (5.0, 3.0) and spec.horizon == 12.0


def test_helpers_for_other_kinds() -> None:
    assert departure_speed("x", None, 7.0, True) == 7.0
    assert departure_speed("x", LeadProfile("constant"), 7.0, False) == 7.0
    assert default_horizon([None, LeadProfile("constant")]) is None
    a = LeadProfile("csv", times=(0.0, 10.0), values=(1.0, 2.0))
    b = LeadProfile("csv", times=(0.0, 5.0, 25.0), values=(0.0, 2.0, 0.0))
    assert default_horizon([a, None, b]) == 25.0


def test_scenario_without_horizon_and_without_cycle_is_refused() -> None:
    data = _scenario()
    data["drivers"]["lead"] = {"kind": "constant"}
    with pytest.raises(ConfigError, match="horizon"):
        parse_scenario(data, ".")


@pytest.mark.sumo
def test_csv_lead_drives_the_cycle_in_sumo(tmp_path: Path) -> None:
    from acc_sumo.sumo.loop import run_scenario

    _cycle(tmp_path)
    spec = parse_scenario({**_scenario(), "horizon": 30.0}, tmp_path)  # the speed alone
    r = run_scenario(spec, tmp_path / "out")
    assert r.ok, r.error
    lead = r.trace().query("vehicle == 'p.0'")
    t = lead.time.to_numpy()
    # the cycle's speed at every step: v(t_k) = interp (a(t_k) = (v(t_k + dt) - v(t_k)) / dt)
    np.testing.assert_allclose(lead.v_f, np.interp(t, TIMES, SPEEDS), atol=1e-6)
    assert lead.v_f.iloc[0] == 5.0 and t[-1] == pytest.approx(30.0)


def test_the_example_scenario_starts_at_v0_and_runs_the_whole_cycle() -> None:
    from acc_sumo.sumo.scenario import load_scenario

    root = Path(__file__).resolve().parents[1]
    spec = load_scenario(root / "experiments" / "cycle_lead.toml")
    udds = np.loadtxt(root / "experiments" / "cycles" / "udds.csv", delimiter=",", skiprows=1)
    assert spec.horizon == udds[-1, 0] == 1369.0
    assert spec.platoons[0].speeds[0] == udds[0, 1]
