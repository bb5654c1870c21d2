"""Conflicts inside junctions: where a controlled car's path crosses another's.

A controlled vehicle's path through a junction (its internal lanes, from where it is or
from the end of its lane onto the via lane toward its route's next edge) is checked
against the vehicles on the internal lanes that conflict with it (``lane.getInternalFoes``,
the crossing point from the lane shapes: :meth:`~acc_sumo.sumo.bridge.SumoBridge.crossing_foes`).
The result is a **yield target**, a standing obstacle ``crossing_clearance`` before the
crossing, handed to the controller like a red light (:mod:`.stops`, which owns the stop
targets and calls :meth:`Crossings.targets`). Who goes first is decided in this order:

1. a foe whose body is over the crossing (front within ``c`` before it, rear not ``c``
   past it) is waited for, unless it stands short of the path with its front corners
   clear of this car's side (:func:`body_clearance`) and this car entered the junction
   first;
2. between two controlled vehicles inside one junction, the one that entered first goes
   (a total order: two of them never wait for each other), unless the later one can no
   longer stop before the crossing;
3. otherwise by gap acceptance: this car goes first only if its rear is ``c`` past the
   crossing (accelerating at CLEAR_ACCEL) YIELD_GAP_S before the foe's front is ``c``
   before it;
4. a foe standing short of the crossing (below MOVING_SPEED) is not waited for.

Where the car can no longer stop before the target it goes on, as SUMO's drivers do.
The kinematic helpers (:func:`can_stop`, :func:`clear_time`) are shared with the right of
way and signal checks of :mod:`.stops`.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from acc_sumo.sumo.bridge import SumoBridge

__all__ = [
    "BODY_MARGIN_M",
    "CAR_WIDTH_M",
    "CLEAR_ACCEL",
    "CROSSING_CLEARANCE_M",
    "FOE_BRAKE",
    "MAX_CROSSING_CLEARANCE_M",
    "MIN_ARRIVAL_SPEED",
    "MOVING_SPEED",
    "YIELD_GAP_S",
    "Crossings",
    "body_clearance",
    "can_stop",
    "clear_time",
    "crossing_clearance",
]

#: [s] a foe with the right of way must arrive this much later than we clear the
#: conflict area for us to go first
YIELD_GAP_S = 1.0
#: [m/s^2] the acceleration assumed for clearing a conflict area (a calm start)
CLEAR_ACCEL = 1.0
#: [m/s^2] the braking assumed of a foe that must give way (SUMO's default passenger-car
#: decel): a foe that can no longer stop before the conflict area with it will not yield
FOE_BRAKE = 4.5
#: [m] before a crossing inside a junction a vehicle keeps this clear of another's path
#: (about a car's width plus a margin; the lanes' centre lines cross at the point)
CROSSING_CLEARANCE_M = 2.5
#: [m] the width kept between two crossing cars' centre lines (two half widths of 1.8 m
#: cars plus 0.4 m)
CAR_WIDTH_M = 2.2
#: [m] the most a car keeps clear of a crossing path (paths that cross at a shallow angle)
MAX_CROSSING_CLEARANCE_M = 12.0
#: [m] the side clearance two crossing cars keep at the least (deadlock breaking)
BODY_MARGIN_M = 0.3
#: [m/s] arrival times at a crossing inside a junction use at least this speed
MIN_ARRIVAL_SPEED = 0.5
#: [m/s] a foe slower than this is not coming (it waits, e.g. at its red light)
MOVING_SPEED = 0.1

def can_stop(v: ArrayLike, dist: ArrayLike, b: ArrayLike, dt: float) -> Any:
    """True where a vehicle at speed ``v`` [m/s] stops within ``dist`` [m] braking at
    ``b`` [m/s^2] from the next step on: ``v dt + v^2 / (2 b) <= dist``."""
    v, dist, b = np.asarray(v, float), np.asarray(dist, float), np.asarray(b, float)
    return v * dt + v * v / (2.0 * b) <= dist


def crossing_clearance(sin_angle: float) -> float:
    """[m] along each path, how far from where two centre lines cross at an angle with
    sine ``sin_angle`` a car keeps clear of the other's path: ``CAR_WIDTH_M / sin``
    (two half widths, projected onto the path), at least CROSSING_CLEARANCE_M and at
    most MAX_CROSSING_CLEARANCE_M (near-parallel paths)."""
    if sin_angle <= 0.0:
        return MAX_CROSSING_CLEARANCE_M
    return min(MAX_CROSSING_CLEARANCE_M, max(CROSSING_CLEARANCE_M, CAR_WIDTH_M / sin_angle))


def body_clearance(sin_angle: float) -> float:
    """[m] how far short of where two centre lines cross (at an angle with sine
    ``sin_angle``) a car's front must stand for its front corners to be
    ``BODY_MARGIN_M`` clear of the side of a car passing on the other path:
    ``(w/2 + (w/2) |cos| + margin) / sin`` with ``w = CAR_WIDTH_M - 0.4`` (1.8 m cars);
    below :func:`crossing_clearance`, which is kept where nobody must wait."""
    if sin_angle <= 0.0:
        return math.inf
    half = (CAR_WIDTH_M - 0.4) / 2.0
    cos = math.sqrt(max(0.0, 1.0 - sin_angle * sin_angle))
    return (half + half * cos + BODY_MARGIN_M) / sin_angle


def clear_time(dist: float, v: float, a: float = CLEAR_ACCEL) -> float:
    """Time [s] to cover ``dist`` [m] from speed ``v`` [m/s] accelerating at ``a``:
    the root of ``v t + a t^2 / 2 = dist``."""
    return (-v + math.sqrt(v * v + 2.0 * a * max(dist, 0.0))) / a


class Crossings:
    """Yield targets at crossings inside junctions, and the order of entry.

    ``entered``: vehicle -> (junction, time [s]) it entered the junction it is inside;
    ``reason``: vehicle -> (foe, rule) behind its last yield target (shared with
    :class:`~acc_sumo.sumo.stops.StopLines`, diagnostics).
    """

    def __init__(self, sim: SumoBridge, reason: dict[str, tuple[str, str]]) -> None:
        self.sim, self.reason = sim, reason
        self.entered: dict[str, tuple[str, float]] = {}
        self._xfoes: dict[str, tuple[tuple[str, float, float, float, float], ...]] = {}

    def forget(self, vids: Sequence[str]) -> None:
        """Drop the state of vehicles that left."""
        for v in vids:
            self.entered.pop(v, None)

    def enter(
        self, t: float, ids: Sequence[str], lanes: list[str], inside: np.ndarray
    ) -> None:
        """Remember when each vehicle entered the junction it is inside (internal lanes
        are named ``:<junction>_<link>_<lane>``): the order of way among controlled
        vehicles that are both inside one junction (:meth:`targets`)."""
        ent = self.entered
        now = set()
        for i in np.flatnonzero(inside).tolist():
            vid = ids[i]
            junction = lanes[i][1:].rsplit("_", 2)[0]
            got = ent.get(vid)
            if got is None or got[0] != junction:
                ent[vid] = (junction, t)
            now.add(vid)
        if len(ent) > len(now):
            for vid in [x for x in ent if x not in now]:
                del ent[vid]

    def targets(
        self,
        ids: Sequence[str],
        v: np.ndarray,
        b: np.ndarray,
        dt: float,
        lanes: list[str],
        end: np.ndarray,
        reach: np.ndarray,
        near: list[int],
        D: np.ndarray,
        kind: list[str],
        next_edge: Callable[[str, str], str | None],
    ) -> None:
        """Yield targets where the vehicle's path through the junction (its internal
        lanes, from where it is or from the end of its lane) crosses the internal lane
        of a vehicle already inside the junction: it stops ``c = crossing_clearance``
        before the crossing when that vehicle

        - occupies it (its front within ``c`` of the crossing, its rear not ``c`` past), or
        - is moving toward it and comes first. Between two controlled vehicles inside
          the same junction the one that entered it first comes first (a total order,
          so two of them never wait for each other), unless the later one can no longer
          stop before the crossing (braking at its own bound). Otherwise by **gap
          acceptance**: this vehicle goes first only if it has cleared the crossing
          (its rear ``c`` past it, accelerating at CLEAR_ACCEL) YIELD_GAP_S before the
          foe arrives ``c`` before it, at ``(d_f - c) / max(v_f, MIN_ARRIVAL_SPEED)``.

        A foe that stands (below MOVING_SPEED) short of the crossing is not in the way:
        it waits for something else (a light, its own right of way), and a vehicle
        that waited for it would wait forever. Where the vehicle can no longer stop
        before the target it goes on (as SUMO's drivers do)."""
        sim = self.sim
        paths: dict[int, list[tuple[str, float]]] = {}
        for i in near:
            ln = lanes[i]
            if ln.startswith(":"):
                start, offset = ln, -(sim.lane_length(ln) - float(end[i]))
            else:
                nxt = next_edge(ids[i], ln)
                via = None if nxt is None else sim.via_lane(ln, nxt)
                if via is None:
                    continue
                start, offset = via, float(end[i])
            legs = []
            for piece in sim.internal_path(start):
                if offset > reach[i]:
                    break  # crossings beyond reach are looked at in a later step
                legs.append((piece, offset))
                offset += sim.lane_length(piece)
            paths[i] = legs
        pieces = {piece for legs in paths.values() for piece, _ in legs}
        foe_lanes = {rec[0] for piece in pieces for rec in self._foes(piece)}
        on_lane: dict[str, tuple[str, ...]] = {}
        if sim.vehicle_count() == len(ids):  # every vehicle is controlled: lanes known
            grouped: dict[str, list[str]] = {}
            for vid, ln in zip(ids, lanes, strict=True):
                if ln in foe_lanes:
                    grouped.setdefault(ln, []).append(vid)
            on_lane = {f: tuple(vs) for f, vs in grouped.items()}
        else:
            for f in foe_lanes:
                got = sim.lane_vehicles(f)
                if got:
                    on_lane[f] = got
        uniq = sorted({x for vs in on_lane.values() for x in vs})
        if not uniq:
            return
        #: per piece, only its crossings with an occupied foe lane
        occupied = {piece: [rec for rec in self._foes(piece) if rec[0] in on_lane]
                    for piece in pieces}  # fmt: skip
        q_of = dict(zip(uniq, sim.lane_positions(uniq).tolist(), strict=True))
        v_of = dict(zip(uniq, sim.speeds(uniq).tolist(), strict=True))
        ent = self.entered
        b_of = {ids[i]: float(b[i]) for i in paths}
        for i, legs in paths.items():
            me, best, why = ids[i], np.inf, ("", "")
            L_me = sim.length(me)
            me_in = ent.get(me)
            for piece, offset in legs:
                for f, s_me, s_f, clear, body in occupied[piece]:
                    d_me = offset + s_me
                    if d_me <= 0.0:
                        continue  # its front is past this crossing
                    for foe in on_lane[f]:
                        if foe == me:
                            continue
                        d_f = s_f - q_of[foe]
                        if d_f > clear:  # the foe has yet to reach it: who is first?
                            vf = v_of[foe]
                            if vf < MOVING_SPEED:
                                continue  # it waits: not in the way
                            foe_in = ent.get(foe)
                            if me_in is not None and foe_in is not None and foe_in[0] == me_in[0]:
                                # both controlled and inside: who entered first; the
                                # later one yields unless it can no longer stop
                                later = (foe_in[1], foe) > (me_in[1], me)
                                stoppable = can_stop(vf, d_f - clear, b_of.get(foe, FOE_BRAKE), dt)
                                if later and stoppable:
                                    continue
                            else:  # gap acceptance: through before it arrives?
                                t_f = (d_f - clear) / max(vf, MIN_ARRIVAL_SPEED)
                                t_me = clear_time(d_me + clear + L_me, float(v[i]))
                                if t_f >= t_me + YIELD_GAP_S:
                                    continue
                        elif q_of[foe] - sim.length(foe) >= s_f + clear:
                            continue  # its rear has cleared the crossing
                        elif d_f > body and v_of[foe] < MOVING_SPEED:
                            # it stands short of our path (its front corners clear of
                            # our side): of two controlled cars inside, the first in goes
                            foe_in = ent.get(foe)
                            if (me_in is not None and foe_in is not None
                                    and foe_in[0] == me_in[0]
                                    and (foe_in[1], foe) > (me_in[1], me)):  # fmt: skip
                                continue
                        if d_me - clear < best:
                            best = d_me - clear
                            why = (foe, "crossing " + ("first" if d_f > clear else "occupied"))
            if np.isfinite(best) and best < D[i] and can_stop(v[i], best, b[i], dt):
                D[i], kind[i] = best, "yield"
                self.reason[me] = why

    def _foes(self, piece: str) -> tuple[tuple[str, float, float, float, float], ...]:
        """The crossing foes of internal lane ``piece`` (``bridge.crossing_foes``), each
        ``(foe lane, s_ego, s_foe, clearance, body)`` with, in place of the sine, the
        clearance kept (:func:`crossing_clearance`) and :func:`body_clearance` (cached)."""
        got = self._xfoes.get(piece)
        if got is None:
            got = self._xfoes[piece] = tuple(
                (f, s_me, s_f, crossing_clearance(sin), body_clearance(sin))
                for f, s_me, s_f, sin in self.sim.crossing_foes(piece)
            )
        return got
