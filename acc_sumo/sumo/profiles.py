"""Scripted lead behaviour: accelerations as a function of time, commanded exactly in SUMO.

A scripted vehicle runs on speed mode 32 and gets ``setAcceleration(a(t_k), dt)`` every
step, so its speed follows ``v[k+1] = max(0, v[k] + dt a(t_k))`` exactly, with
``t_k = k dt`` the scenario time (0 when the vehicles are inserted). The same function
``a(t)`` can be handed to :func:`acc_sumo.simulate_acc` as ``lead_accel`` (see
:meth:`LeadProfile.as_function`), which is what makes the SUMO/numpy agreement exact.

Kinds (accelerations in m/s^2, times in s):

- ``constant``: ``a = 0`` (the vehicle keeps its departure speed);
- ``sinusoid``: ``a(t) = amplitude sin(2 pi (t - start) / period + phase)`` for
  ``t >= start``, 0 before; the paper's bounded lead, ``|amplitude| <= a_l a_g``;
- ``piecewise``: ``a(t) = accels[i]`` for ``times[i] <= t < times[i+1]`` (0 before
  ``times[0]``; the last value holds on), each ``|accels[i]| <= a_l a_g``;
- ``csv``: a drive cycle of speeds ``v(t)`` [m/s] (linear interpolation, held constant
  after the last sample); ``a(t_k) = (v(t_k + dt) - v(t_k)) / dt``, so starting from
  ``v(0)`` the vehicle reproduces the cycle at the sample times up to round-off. Not
  bounded: a drive cycle may brake harder than the paper's lead.

Cost: a piecewise or csv lookup reads O(1) samples whatever the table's length (a
3-million-row cycle costs the same per step as a 30-row one). On a (nearly) uniform grid,
as drive cycles are, the sample index is computed from ``t``; otherwise a cursor
remembers the last interval and moves from it (one or two reads when time advances by
less than a sample per step, a galloping search of O(log k) reads when it skips k
samples). :attr:`LeadProfile.table_reads` counts the sample reads (a diagnostic).
Interpolation uses ``np.interp``'s formula, so values are identical to it.
"""

from __future__ import annotations

import csv
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from acc_sumo.errors import ConfigError, check_choice, check_positive, check_range

__all__ = [
    "PROFILE_KINDS",
    "START_SPEED_TOL",
    "LeadProfile",
    "default_horizon",
    "departure_speed",
    "read_drive_cycle",
]

PROFILE_KINDS = ("constant", "sinusoid", "piecewise", "csv")
#: [m/s] a csv lead's platoon speed may differ from its cycle's v(0) by this much
START_SPEED_TOL = 1e-6


class _Table:
    """Strictly increasing sample times with O(1) interval lookups (see module docstring)."""

    __slots__ = ("h", "i", "n", "reads", "t", "t0", "v")

    def __init__(self, times: tuple[float, ...], values: tuple[float, ...]) -> None:
        self.t, self.v, self.n = times, values, len(times)
        self.t0 = times[0]
        self.i = 0  # cursor: the interval of the last lookup
        self.reads = 0  # sample-time reads made by lookups
        self.h: float | None = None  # grid step when the grid is (nearly) uniform
        if self.n >= 2:
            t = np.asarray(times, dtype=float)
            h = (t[-1] - t[0]) / (self.n - 1)
            dev = np.max(np.abs(t - (t[0] + h * np.arange(self.n))))
            if h > 0 and dev <= 0.25 * h:  # the computed index is off by at most one
                self.h = float(h)

    def locate(self, x: float) -> int:
        """``j`` with ``t[j] <= x < t[j+1]``; -1 before ``t[0]``, n-1 from ``t[n-1]`` on."""
        t, n = self.t, self.n
        self.reads += 2
        if x < t[0]:
            return -1
        if x >= t[n - 1]:
            return n - 1
        # here t[0] <= x < t[n-1], so 0 <= j <= n-2
        if self.h is not None:
            j = min(max(int((x - self.t0) / self.h), 0), n - 2)
            while t[j] > x:  # round-off: at most a step or two
                self.reads += 1
                j -= 1
            while t[j + 1] <= x:
                self.reads += 1
                j += 1
            self.reads += 2
            self.i = j
            return j
        j = min(self.i, n - 2)
        self.reads += 1
        if t[j] <= x:  # forward: gallop to hi with t[hi] > x
            lo, step = j, 1
            hi = min(lo + step, n - 1)
            self.reads += 1
            while t[hi] <= x:
                lo, step = hi, step * 2
                hi = min(lo + step, n - 1)
                self.reads += 1
        else:  # backward: gallop to lo with t[lo] <= x
            hi, step = j, 1
            lo = max(hi - step, 0)
            self.reads += 1
            while t[lo] > x:
                hi, step = lo, step * 2
                lo = max(hi - step, 0)
                self.reads += 1
        while hi - lo > 1:  # t[lo] <= x < t[hi]
            mid = (lo + hi) // 2
            self.reads += 1
            if t[mid] <= x:
                lo = mid
            else:
                hi = mid
        self.i = lo
        return lo

    def step_value(self, x: float) -> float:
        """``values[j]`` for the last ``times[j] <= x`` (0 before ``times[0]``)."""
        j = self.locate(x)
        return 0.0 if j < 0 else float(self.v[j])

    def interp(self, x: float) -> float:
        """``np.interp(x, times, values)`` in O(1) reads."""
        j = self.locate(x)
        t, v = self.t, self.v
        if j < 0:
            return float(v[0])
        if j >= self.n - 1:
            return float(v[-1])
        slope = (v[j + 1] - v[j]) / (t[j + 1] - t[j])
        y = slope * (x - t[j]) + v[j]
        if math.isnan(y):  # as np.interp: try from the other end
            y = slope * (x - t[j + 1]) + v[j + 1]
            if math.isnan(y) and v[j] == v[j + 1]:
                y = v[j]
        return float(y)


@dataclass(frozen=True)
class LeadProfile:
    """A scripted acceleration profile (see the module docstring for the kinds).

    Attributes:
        kind: one of :data:`PROFILE_KINDS`.
        amplitude, period, phase, start: sinusoid [m/s^2, s, rad, s].
        times, values: piecewise (switch times [s], accelerations [m/s^2]) or csv
            (sample times [s], speeds [m/s]).
        bound: the bound checked on sinusoid / piecewise accelerations [m/s^2]
            (``a_l a_g`` of the scenario's parameters).
    """

    kind: str
    amplitude: float = 0.0
    period: float = 10.0
    phase: float = 0.0
    start: float = 0.0
    times: tuple[float, ...] = ()
    values: tuple[float, ...] = ()
    bound: float = math.inf
    _table: Any = field(default=None, init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        check_choice("profile kind", self.kind, PROFILE_KINDS)
        if self.kind == "sinusoid":
            check_range(
                "sinusoid amplitude [m/s^2] (|a_L| <= a_l a_g)",
                abs(self.amplitude),
                0.0,
                self.bound,
            )
            check_positive("sinusoid period [s]", self.period)
            check_range("sinusoid phase [rad]", self.phase)
            check_range("sinusoid start [s]", self.start, 0.0)
        elif self.kind in ("piecewise", "csv"):
            what = "piecewise times [s]" if self.kind == "piecewise" else "drive cycle time [s]"
            if len(self.times) == 0 or len(self.times) != len(self.values):
                raise ConfigError(
                    f"{self.kind} profile needs equally long, non-empty times and "
                    f"{'accels' if self.kind == 'piecewise' else 'speeds'}, got "
                    f"{len(self.times)} and {len(self.values)}"
                )
            t = np.asarray(self.times, dtype=float)
            if not np.all(np.isfinite(t)) or np.any(np.diff(t) <= 0):
                raise ConfigError(
                    f"{what} must be finite and strictly increasing, got {list(self.times)[:10]}"
                )
            v = np.asarray(self.values, dtype=float)
            if not np.all(np.isfinite(v)):
                raise ConfigError(f"{self.kind} profile values must be finite")
            if self.kind == "piecewise" and np.any(np.abs(v) > self.bound):
                raise ConfigError(
                    f"piecewise accels [m/s^2] must satisfy |a_L| <= a_l a_g = "
                    f"{self.bound:.4g}, got {list(self.values)}"
                )
            if self.kind == "csv" and np.any(v < 0):
                raise ConfigError("drive cycle speeds [m/s] must be >= 0")
            times = tuple(float(x) for x in self.times)
            values = tuple(float(x) for x in self.values)
            object.__setattr__(self, "_table", _Table(times, values))

    @property
    def table_reads(self) -> int:
        """Sample-time reads made by this profile's lookups so far (0 without a table)."""
        return 0 if self._table is None else int(self._table.reads)

    def accel(self, t: float, dt: float) -> float:
        """Acceleration [m/s^2] to command over ``[t, t + dt)`` (``t`` scenario time [s])."""
        if self.kind == "constant":
            return 0.0
        if self.kind == "sinusoid":
            if t < self.start:
                return 0.0
            return self.amplitude * math.sin(
                2.0 * math.pi * (t - self.start) / self.period + self.phase
            )
        if self.kind == "piecewise":
            return float(self._table.step_value(t))
        v0 = self._table.interp(t)
        v1 = self._table.interp(t + dt)
        return float((v1 - v0) / dt)

    def speed0(self) -> float | None:
        """The cycle's speed at t = 0 [m/s] (csv only; None for the other kinds)."""
        if self.kind != "csv":
            return None
        return float(self._table.interp(0.0))

    @property
    def cycle_length(self) -> float | None:
        """The time of the cycle's last sample [s] (csv only; None for the other kinds):
        the default horizon of a scenario with a csv lead (:func:`default_horizon`)."""
        return float(self.times[-1]) if self.kind == "csv" else None

    def as_function(self, dt: float) -> Callable[[float], float]:
        """``t -> a(t)`` at step ``dt`` [s], e.g. ``simulate_acc(..., lead_accel=...)``."""
        dt = check_positive("dt [s]", dt)
        return lambda t: self.accel(t, dt)


def read_drive_cycle(
    path: Path | str, time_column: str = "time", speed_column: str = "speed"
) -> tuple[tuple[float, ...], tuple[float, ...]]:
    """Read a drive cycle CSV (header row; time [s] and speed [m/s] columns)."""
    p = Path(path)
    if not p.is_file():
        raise ConfigError(f"drive cycle file {str(p)!r} does not exist")
    with p.open(newline="", encoding="utf-8") as fh:
        reader = csv.DictReader(fh)
        cols: Sequence[str] = reader.fieldnames or []
        for name, col in (("time_column", time_column), ("speed_column", speed_column)):
            check_choice(f"{name} of {p.name}", col, cols)
        times, speeds = [], []
        for n, row in enumerate(reader, start=2):
            try:
                times.append(float(row[time_column]))
                speeds.append(float(row[speed_column]))
            except (TypeError, ValueError) as err:
                raise ConfigError(f"{p.name} line {n}: not a number: {row}") from err
    return tuple(times), tuple(speeds)


def departure_speed(where: str, profile: LeadProfile | None, speed: float, given: bool) -> float:
    """The departure speed [m/s] of a platoon member driven by ``profile``.

    A csv lead starts at its cycle's ``v(0)`` (:meth:`LeadProfile.speed0`): that is its
    departure speed when the platoon gives no ``speeds`` (``given`` False); a speed the
    platoon gives must equal it (within :data:`START_SPEED_TOL`), else ConfigError: the
    lead would drive the cycle's changes of speed on top of the wrong start. For every
    other member ``speed`` is returned as it is."""
    v0 = profile.speed0() if profile is not None else None
    if v0 is None:
        return speed
    if not given:
        return v0
    if abs(speed - v0) > START_SPEED_TOL:
        raise ConfigError(
            f"{where}: a csv lead departs at {speed!r} m/s but its drive cycle starts at "
            f"v(0) = {v0!r} m/s; give speeds equal to the cycle's v(0) for it, or leave "
            "speeds out (a csv lead then departs at v(0), the other members at 0)"
        )
    return speed


def default_horizon(profiles: Sequence[LeadProfile | None]) -> float | None:
    """The horizon [s] of a scenario that gives none: the longest drive cycle among
    ``profiles`` (its last sample time, :attr:`LeadProfile.cycle_length`); None when
    there is no csv profile."""
    lengths = [p.cycle_length for p in profiles if p is not None and p.cycle_length is not None]
    return max(lengths) if lengths else None
