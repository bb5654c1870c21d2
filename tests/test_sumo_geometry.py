"""Junction geometry used for conflicts inside junctions, against closed forms."""

from __future__ import annotations

import math

import pytest

from acc_sumo.sumo.geometry import closest_approach, first_crossing, polyline_length
from acc_sumo.sumo.junctions import (
    CAR_WIDTH_M,
    CROSSING_CLEARANCE_M,
    MAX_CROSSING_CLEARANCE_M,
    clear_time,
    crossing_clearance,
)


def test_first_crossing_of_two_segments_and_its_angle() -> None:
    a = [(0.0, 0.0), (10.0, 0.0)]
    b = [(3.0, -4.0), (3.0 + 4.0 / math.tan(math.radians(30)), 0.0), (20.0, 20.0)]
    s_a, s_b, sin = first_crossing(a, b)  # type: ignore[misc]
    assert s_a == pytest.approx(3.0 + 4.0 / math.tan(math.radians(30)))
    assert s_b == pytest.approx(4.0 / math.sin(math.radians(30)))
    assert sin == pytest.approx(0.5)
    assert first_crossing(a, [(0.0, 1.0), (10.0, 1.0)]) is None  # parallel
    assert polyline_length(b[:2]) == pytest.approx(8.0)


def test_closest_approach_of_paths_that_do_not_cross() -> None:
    a = [(0.0, 0.0), (5.0, 0.0)]
    b = [(10.0, 3.0), (6.0, 1.5), (0.0, 1.5)]
    s_a, s_b, d = closest_approach(a, b)
    assert d == pytest.approx(1.5)  # b's straight part runs 1.5 m beside a
    assert 0.0 <= s_a <= 5.0 and s_b > math.hypot(4.0, 1.5) - 1e-9


def test_clearance_grows_as_paths_cross_at_a_shallower_angle() -> None:
    assert crossing_clearance(1.0) == CROSSING_CLEARANCE_M  # square: at least 2.5 m
    assert crossing_clearance(0.5) == pytest.approx(CAR_WIDTH_M / 0.5)
    assert crossing_clearance(0.01) == MAX_CROSSING_CLEARANCE_M
    assert crossing_clearance(0.0) == MAX_CROSSING_CLEARANCE_M


def test_clear_time_is_the_root_of_the_distance_equation() -> None:
    for v, d in ((0.0, 10.0), (5.0, 12.0), (13.0, 0.0)):
        t = clear_time(d, v, 1.0)
        assert v * t + 0.5 * t * t == pytest.approx(d, abs=1e-12)
