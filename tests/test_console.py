"""The console of a batch: the progress bar (shown from the start, an ETA that is right
from the first finished run, one line per update off a terminal) and the small tables
that replace Python reprs."""

from __future__ import annotations

import heapq
import io
import math
import re
import time

import pytest

from acc_sumo.batch.console import Progress, aligned, describe, format_duration, format_value


class _Tty(io.StringIO):
    def isatty(self) -> bool:
        return True


class _Clock:
    def __init__(self) -> None:
        self.now = 0.0

    def __call__(self) -> float:
        return self.now


def _finish_times(n: int, workers: int, duration: float) -> list[float]:
    """When each of ``n`` runs of ``duration`` finishes on ``workers`` (list scheduling)."""
    free = [0.0] * workers
    out = []
    for _ in range(n):
        t = heapq.heappop(free) + duration
        heapq.heappush(free, t)
        out.append(t)
    return sorted(out)


def test_the_bar_is_there_before_any_run_finished() -> None:
    log, clock = io.StringIO(), _Clock()
    bar = Progress(12, workers=3, stream=log, clock=clock)
    first = log.getvalue()
    assert first == "runs 0/12 (0 %), elapsed 0 s, ETA after the first run\n"
    clock.now = 5.0
    assert bar.eta() is None  # no run finished: no estimate is made up
    bar.close()


def test_skipped_runs_are_shown_done_and_cost_nothing_in_the_eta() -> None:
    log, clock = io.StringIO(), _Clock()
    bar = Progress(10, done=6, workers=1, stream=log, clock=clock)
    assert log.getvalue().startswith("runs 6/10 (60 %), 6 skipped")
    clock.now = 2.0
    bar.tick("ok")  # one new run took 2 s; 3 are left
    assert bar.eta() == pytest.approx(6.0)
    clock.now = 3.0
    bar.tick("error")  # 8/10: a new tenth, so a line
    assert log.getvalue().splitlines()[-1].startswith("runs 8/10 (80 %), 1 failed, 6 skipped")


@pytest.mark.parametrize("workers", [2, 3, 4])
@pytest.mark.parametrize("n", [7, 12, 30])
def test_eta_at_the_first_finish_is_within_one_run_of_the_truth(n: int, workers: int) -> None:
    """Runs of 3 s on ``workers`` processes: the first ETA is off by at most one run's
    duration; the plain rate estimate (left runs x elapsed / finished) is off by more."""
    d, clock = 3.0, _Clock()
    finish = _finish_times(n, workers, d)
    bar = Progress(n, workers=workers, stream=io.StringIO(), clock=clock)
    clock.now = finish[0]
    bar.tick("ok")
    truth = finish[-1] - finish[0]
    eta = bar.eta()
    assert eta is not None and abs(eta - truth) <= d
    naive = finish[0] / 1 * (n - 1)
    assert abs(naive - truth) > d


@pytest.mark.parametrize("workers", [1, 2, 4])
def test_eta_is_exact_when_a_wave_of_equal_runs_ends(workers: int) -> None:
    n, d, clock = 12, 2.0, _Clock()
    finish = _finish_times(n, workers, d)
    bar = Progress(n, workers=workers, stream=io.StringIO(), clock=clock)
    for k, t in enumerate(finish, 1):
        clock.now = t
        bar.tick("ok")
        if k % workers == 0:
            assert bar.eta() == pytest.approx(finish[-1] - t)
    assert bar.eta() == 0.0


def test_off_a_terminal_one_line_per_update_rate_limited() -> None:
    """1000 runs finishing every 0.05 s into a log: whole lines only, at most one per
    10 s plus one per tenth of the batch, the first and the last."""
    log, clock = io.StringIO(), _Clock()
    bar = Progress(1000, workers=2, stream=log, clock=clock, interval=10.0)
    for _ in range(1000):
        clock.now += 0.05
        bar.tick("ok")
    bar.close()
    text = log.getvalue()
    assert "\r" not in text and text.endswith("\n")
    lines = text.splitlines()
    assert 10 <= len(lines) <= 1 + 50 / 10 + 10 + 1
    assert lines[0].startswith("runs 0/1000") and lines[-1].startswith("runs 1000/1000 (100 %)")
    assert lines[-1].endswith("ETA 0 s")
    done = [int(re.match(r"runs (\d+)/", ln).group(1)) for ln in lines]  # type: ignore[union-attr]
    assert done == sorted(done)


def test_a_held_back_update_is_written_at_close() -> None:
    log, clock = io.StringIO(), _Clock()
    bar = Progress(100, stream=log, clock=clock, interval=10.0)
    clock.now = 1.0
    bar.tick("ok")  # 1 %: not due
    assert len(log.getvalue().splitlines()) == 1
    bar.close()  # e.g. the batch was interrupted: the log still shows where it stopped
    assert log.getvalue().splitlines()[-1].startswith("runs 1/100")


def test_on_a_terminal_one_line_redrawn_and_ended_at_close() -> None:
    tty, clock = _Tty(), _Clock()
    bar = Progress(4, workers=2, stream=tty, clock=clock, refresh=0)
    for t in (1.0, 1.0, 2.0, 2.0):
        clock.now = t
        bar.tick("ok")
    assert "\n" not in tty.getvalue() and tty.getvalue().count("\r") == 5
    assert "[" + "#" * 10 in tty.getvalue().split("\r")[-1]
    bar.close()
    last = tty.getvalue().split("\r")[-1]
    assert last.endswith("\n") and "runs 4/4 (100 %)" in last


def test_on_a_terminal_the_clock_moves_before_the_first_finish() -> None:
    tty = _Tty()
    bar = Progress(3, stream=tty, refresh=0.02)
    time.sleep(0.3)
    bar.close()
    assert tty.getvalue().count("\r") >= 3  # redrawn by the refresh thread, no tick yet
    assert bar._thread is not None and not bar._thread.is_alive()


def test_disabled_bar_counts_and_prints_nothing() -> None:
    log = io.StringIO()
    bar = Progress(3, enabled=False, stream=log)
    bar.tick("error")
    bar.close()
    assert log.getvalue() == "" and bar.done == 1 and bar.failed == 1


@pytest.mark.parametrize(
    "s,text",
    [(0.4, "0 s"), (42, "42 s"), (59.6, "1 min 00 s"), (185, "3 min 05 s"), (7620, "2 h 07 min")],
)
def test_durations_for_a_person(s: float, text: str) -> None:
    assert format_duration(s) == text


def test_values_and_records_for_a_person() -> None:
    assert format_value(True) == "yes" and format_value(None) == "-"
    assert format_value(0.1 + 0.2) == "0.3" and format_value(math.nan) == "nan"
    assert format_value(list(range(10))) == "0, 1, 2, 3, 4, 5, 6, 7, ... (2 more)"
    rec = {
        "rows": 25,
        "grows_with_T_ud": True,
        "min_distance_m": 0.190843984717461,
        "t_reach_goal_s": None,
        "agents": [
            {"name": "agent1", "miss_s": 1.0700000000000003, "route": ["S1", "S2"]},
            {"name": "agent2", "miss_s": None, "route": ["S2", "S1"]},
        ],
        "max_h": {"h1": -0.3, "h2": -0.2},
        "table": [{"a": i} for i in range(20)],
    }
    text = describe("study t", rec)
    for repr_mark in ("{", "}", "[S", "'", "True", "None", "0.1908439"):
        assert repr_mark not in text, repr_mark
    lines = text.splitlines()
    assert lines[0] == "study t"
    assert "  min_distance_m   0.1908" in lines
    assert "  agents agent2:" in lines and "    miss_s  -" in lines
    assert "  max_h:" in lines and "    h1  -0.3" in lines
    assert any(ln.split() == ["table", "20", "rows"] for ln in lines)
    cols = {ln.rindex(v) for ln, v in zip(lines[1:5], ["25", "yes", "0.1908", "-"], strict=True)}
    assert cols == {len("  grows_with_T_ud  ")}  # one value column


def test_aligned_puts_values_in_one_column() -> None:
    text = aligned([("a", "1"), ("longer name", "2"), ("", "3")])
    cols = {ln.rindex(v) for ln, v in zip(text.splitlines(), "123", strict=True)}
    assert cols == {len("  longer name  ")}
