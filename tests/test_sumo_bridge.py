"""SumoBridge: opens and closes on every path; measured libsumo facts (docs/theory.md,
section 7)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from acc_sumo.errors import ConfigError, SimulationError
from acc_sumo.sumo.bridge import SumoBridge
from acc_sumo.sumo.networks import net_path

pytestmark = pytest.mark.sumo

ROUTES = """<routes>
  <vType id="car" length="5" minGap="2.5" maxSpeed="45" accel="2.6" decel="4.5"
         speedFactor="1" speedDev="0" sigma="0"/>
  <route id="r" edges="E0"/>
  <vehicle id="lead" type="car" route="r" depart="0" departPos="165" departSpeed="10"
           insertionChecks="collision"/>
  <vehicle id="f" type="car" route="r" depart="0" departPos="10" departSpeed="18"
           insertionChecks="collision"/>
</routes>
"""


@pytest.fixture()
def routes(tmp_path: Path) -> Path:
    p = tmp_path / "r.rou.xml"
    p.write_text(ROUTES)
    return p


def bridge(routes: Path, dt: float = 0.01) -> SumoBridge:
    return SumoBridge(net_path("straight"), [routes], step_length=dt,
                      log_file=routes.parent / "sumo.log")


def test_opens_and_closes(routes: Path) -> None:
    b = bridge(routes)
    with b:
        assert b.is_open
        b.step()
        assert set(b.vehicle_ids()) == {"lead", "f"}
        assert b.time == pytest.approx(0.01)
    assert not b.is_open
    with pytest.raises(SimulationError, match="not open"):
        b.step()
    with bridge(routes) as b2:  # a new simulation can start after the close
        b2.step()


def test_closes_on_exception_in_block(routes: Path) -> None:
    b = bridge(routes)
    with pytest.raises(KeyError), b:
        b.step()
        raise KeyError("boom")
    assert not b.is_open
    with bridge(routes) as b2:
        b2.step()
        assert len(b2.vehicle_ids()) == 2


def test_nesting_is_refused(routes: Path) -> None:
    with bridge(routes), pytest.raises(SimulationError, match="already open"):
        bridge(routes).start()
    with bridge(routes) as b:  # the refused one did not break the open one's closing
        b.step()


def test_error_inside_sumo_unknown_edge(tmp_path: Path) -> None:
    bad = tmp_path / "bad.rou.xml"
    bad.write_text('<routes><route id="r" edges="NOPE"/>'
                   '<vehicle id="v" route="r" depart="0"/></routes>')
    with pytest.raises(SimulationError, match="NOPE"):
        SumoBridge(net_path("straight"), [bad], step_length=0.1).start()
    ok = tmp_path / "ok.rou.xml"
    ok.write_text(ROUTES)
    with bridge(ok) as b:  # nothing left behind
        b.step()
        with pytest.raises(SimulationError, match="ghost"):
            b.speeds(["ghost"])
        with pytest.raises(SimulationError, match="NOPE"):
            b.add_route("r2", ["NOPE"])


def test_bad_arguments() -> None:
    with pytest.raises(ConfigError, match="step_length"):
        SumoBridge(net_path("straight"), step_length=0.0)
    with pytest.raises(ConfigError, match="does not exist"):
        SumoBridge("/nonexistent.net.xml", step_length=0.1)


def test_acceleration_command_is_exact(routes: Path) -> None:
    dt = 0.01
    with bridge(routes, dt) as b:
        b.step()
        ids = ["f", "lead"]
        b.set_speed_mode(ids)
        rng = np.random.default_rng(0)
        for _ in range(200):
            v0, x0 = b.speeds(ids), b.lane_positions(ids)
            a = rng.uniform(-4.0, 4.0, size=2)  # beyond the vType's accel: not clamped
            b.set_accelerations(ids, a)
            b.step()
            v1, x1 = b.speeds(ids), b.lane_positions(ids)
            np.testing.assert_allclose(v1, np.maximum(0.0, v0 + a * dt), rtol=0, atol=1e-12)
            np.testing.assert_allclose(x1, x0 + v1 * dt, rtol=0, atol=1e-9)  # Euler, v_new


def test_speed_never_negative(routes: Path) -> None:
    with bridge(routes, 0.1) as b:
        b.step()
        b.set_speed_mode(["lead"])
        for _ in range(50):
            b.set_accelerations(["lead"], np.array([-5.0]))
            b.step()
        assert b.speeds(["lead"])[0] == 0.0


def test_gap_is_getleader_plus_mingap(routes: Path) -> None:
    with bridge(routes) as b:
        b.step()
        leaders, gaps = b.leaders(["f", "lead"], 500.0)
        assert leaders == ["lead", None]
        x = b.lane_positions(["lead", "f"])
        assert gaps[0] == pytest.approx(x[0] - 5.0 - x[1], abs=1e-9)
        assert gaps[0] == pytest.approx(150.0, abs=1e-9)
        assert gaps[1] == np.inf
        leaders, gaps = b.leaders(["f"], 100.0)  # beyond max_range: no leader
        assert leaders == [None]


def test_collision_is_reported(routes: Path) -> None:
    with bridge(routes, 0.1) as b:
        b.step()
        b.set_speed_mode(["f", "lead"])
        seen = []
        for _ in range(300):
            b.set_accelerations(["f", "lead"], np.array([0.0, 0.0]))
            seen += b.step()
            if seen:
                break
        assert seen and seen[0].collider == "f" and seen[0].victim == "lead"
        # (18 - 10) m/s closing over 150 m: contact after 18.75 s
        assert b.time == pytest.approx(0.1 + 18.8, abs=0.11)


def test_paths_merge_where_their_last_pieces_end() -> None:
    """A left turn waits at an internal junction (its path :C0_3_0 then :C0_16_0 onto
    C0D0_1); the straight path :C0_13_1 ends on the same lane. They merge at the end of
    :C0_16_0, not at the waiting point (the end of :C0_3_0, 7 m from the straight path:
    the wrong merge point made both wait for each other in the city grid)."""
    net = Path(__file__).resolve().parents[1] / "experiments" / "city_grid" / "grid.net.xml"
    with SumoBridge(net, step_length=0.1) as sim:
        assert sim.internal_path(":C0_3_0") == (":C0_3_0", ":C0_16_0")
        first = {f: (s, t) for f, s, t, _ in sim.crossing_foes(":C0_3_0")}
        last = {f: (s, t) for f, s, t, _ in sim.crossing_foes(":C0_16_0")}
        assert ":C0_13_1" not in first
        s, t = last[":C0_13_1"]
        assert s == pytest.approx(sim.lane_length(":C0_16_0"), abs=0.05)
        assert t == pytest.approx(sim.lane_length(":C0_13_1"), abs=0.05)
