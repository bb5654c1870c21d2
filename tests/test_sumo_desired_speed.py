"""SUMO-driven vehicles can depart faster than their desired speed (desired_speed)."""

from __future__ import annotations

from pathlib import Path

import pytest

from acc_sumo.errors import ConfigError
from acc_sumo.sumo.loop import run_scenario
from acc_sumo.sumo.scenario import parse_scenario


def scenario(desired: float | None, kind: str = "sumo_acc") -> dict:
    ego: dict = {"kind": kind}
    if desired is not None:
        ego["desired_speed"] = desired
    return {
        "name": "desired", "network": "straight", "step_length": 0.05, "horizon": 4.0,
        "drivers": {"lead": {"kind": "constant"}, "ego": ego},
        "platoons": [{"id": "p", "members": ["lead", "ego"], "front": 400.0,
                      "gaps": [380.0], "speeds": [10.0, 27.0]}],
    }


@pytest.mark.sumo
def test_depart_above_desired_speed_then_slow_down(tmp_path: Path) -> None:
    res = run_scenario(parse_scenario(scenario(22.0)), tmp_path)
    assert res.ok, res.error
    tr = res.trace()
    ego = tr[tr.driver == "ego"]
    assert ego.v_f.iloc[0] == pytest.approx(27.0)
    assert ego.v_f.iloc[-1] <= 22.0 + 1e-6


def test_desired_speed_only_for_sumo_kinds() -> None:
    with pytest.raises(ConfigError, match="desired_speed is for SUMO kinds"):
        parse_scenario(scenario(22.0, kind="fxt_cbf"))
    with pytest.raises(ConfigError, match="desired_speed"):
        parse_scenario(scenario(-1.0))
