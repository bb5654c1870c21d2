"""Stop lines: signals and right of way as a standing obstacle for the controllers.

A controlled vehicle must not pass a red or yellow light it can still stop for, nor
enter a junction where it must yield. Both are handed to its controller as what they
physically are, a **standing obstacle at the stop line**: the state

    x_stop = [v_f, v_l = 0, D_stop],   a_L = 0,
    D_stop = (distance from the front bumper to the stop line) - STOP_LINE_MARGIN_M,

with the driver's own barrier and standstill distance ``d0`` (so a controller with
``d0 = 2 m`` comes to rest 2 m before the line; stop-and-go at signals is where a zero
standstill gap breaks). The controllers keep one safety row: per vehicle and step the
loop hands them the **more binding** of the two obstacles, the leader or the stop line,
i.e. the one whose safety function ``h_S`` (the driver's barrier, ``<= 0`` safe) is
larger. That is the CBF row of the nonsmooth barrier ``h = max(h_leader, h_stop)``
imposed on its active piece (Glotfelter, Cortes and Egerstedt, IEEE L-CSS 2017): where
the row holds for the active piece, neither piece can cross zero without becoming the
active one first. What the controller saw is in the trace (``obstacle``, ``D_stop``).

Where a stop target comes from (per controlled vehicle and step):

- **signals** (``vehicle.getNextTLS``, the first light ahead; read only where it can
  matter: inside a junction, where the end of the lane is within ``reach`` (below), or
  for a vehicle a light stopped at the last step, since ``getNextTLS`` walks the whole
  remaining route and costs ~5 us a call on an 8 x 8 grid):
  states ``r`` (red) and ``u`` (red-yellow) always; ``y`` (yellow) unless the vehicle is
  in the **dilemma zone**: when it first sees the yellow of a link it decides once,
  stopping if ``v dt + v^2 / (2 b) <= D_stop`` with ``b = u_max / M`` (its braking bound
  without the help of the driving resistance), otherwise going on (a ``dilemma_pass``
  event, value = the deceleration a stop would need [m/s^2]), as SUMO's own drivers do;
- **right of way** (``vehicle.getJunctionFoes``, asked only inside a junction or once
  the end of the lane is within ``reach = v dt + v^2/(2b) + tau_d v + d0 +
  LOOKAHEAD_MARGIN_M``, and only where no signal already stops the vehicle): the
  conflict area with a foe's path is the stop line when the foe is inside it, or when
  the foe is moving, arrives (``foe_dist / v_foe``) less than ``YIELD_GAP_S`` after
  this vehicle could have cleared the area (its length past the area's end,
  accelerating at ``CLEAR_ACCEL`` from its speed), and either has the right of way
  (``ego_yields``) or must give way but can no longer stop for it (braking at
  ``FOE_BRAKE``: defensive driving, as SUMO's drivers brake for a foe already
  committed to the junction); provided this vehicle can still stop before the area
  (else it goes on, as SUMO's drivers do). SUMO lists some conflicts only for one of
  the two vehicles (the crossing at a left turn's internal junction appears for the
  straight-on one only), so the conflicts of two controlled vehicles are completed
  from either's list. Unsignalised stop signs (``s`` links) and pedestrians are left to
  SUMO (speed-mode bit 3);
- **the end of the lane** where the lane has no link to the route's next edge (the
  vehicle must change lanes first; SUMO's lane changer does that, and would otherwise
  stop the vehicle dead at the lane's end): kind ``lane_end``; the nearest controlled
  vehicle behind it on the lane it must change to lets it in (kind ``merge``), and one
  that has stood there REROUTE_AFTER_S takes a detour (:mod:`.merging`).

Checks after every step (events): ``red_light`` (a controlled vehicle's front bumper
crossed a stop line whose link was red, ``r`` or ``u``, during the step: a violation,
value = speed [m/s]); ``yellow_pass`` (crossed on yellow; allowed, counted). The signal
state that applied to a step's movement is the one read after it (SUMO switches its
lights at the start of a step, before the vehicles move; checked in the tests with
SUMO's own drivers, who never cross on red).

SUMO keeps the last word: controlled vehicles run on speed mode
:data:`~acc_sumo.sumo.bridge.SPEED_MODE_CONTROLLED` (24: right of way and red lights
respected by SUMO, no safe-speed or acceleration clamps), so where the controller's
command would still run a red light or enter a junction against a foe, SUMO brakes and
the difference is an ``override`` event (:mod:`.control`).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from acc_sumo.sumo.bridge import JunctionFoe, SumoBridge
from acc_sumo.sumo.merging import LaneEnds, target_lane
from acc_sumo.sumo.trace import EventLog

__all__ = [
    "LOOKAHEAD_MARGIN_M",
    "RED_STATES",
    "STOP_LINE_MARGIN_M",
    "STOP_STATES",
    "StopLines",
    "StopView",
    "can_stop",
]

#: signal states a vehicle must stop for (red, red-yellow) or may stop for (yellow)
STOP_STATES = frozenset("ruy")
#: signal states whose crossing is a red-light violation
RED_STATES = frozenset("ru")
#: [m] the standing obstacle sits this far before the stop line, so that round-off never
#: puts a stopped front bumper over the line (SUMO's own drivers stop 0.1 m before it)
STOP_LINE_MARGIN_M = 0.1
#: [m] added to the stopping distance when deciding whether to ask for right of way
LOOKAHEAD_MARGIN_M = 5.0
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
#: [m] a stop line this close (plus one step's travel) counts as crossable in one step
_CROSS_SLACK_M = 1.0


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


def _mirror(foes: dict[int, list[JunctionFoe]], ids: Sequence[str]) -> None:
    """Add to each vehicle the conflicts that only its foe's query lists (SUMO lists the
    crossing at a left turn's internal junction for the straight-on vehicle, not for the
    turning one), with the roles swapped."""
    pos = {ids[i]: i for i in foes}
    have = {(ids[i], f.foe) for i, fs in foes.items() for f in fs}
    extra: list[tuple[int, JunctionFoe]] = []
    for i, fs in foes.items():
        for f in fs:
            j = pos.get(f.foe)
            if j is not None and (f.foe, ids[i]) not in have:
                extra.append(
                    (j, JunctionFoe(ids[i], f.foe_dist, f.ego_dist, f.foe_exit, f.ego_exit,
                                    f.foe_yields, f.ego_yields))
                )  # fmt: skip
    for j, f in extra:
        foes[j].append(f)


@dataclass(frozen=True)
class StopView:
    """The stop targets of one step (arrays over the controlled vehicles asked for).

    ``D`` [m]: distance to the standing obstacle (``inf`` where there is none);
    ``kind``: "red", "yellow", "yield", "lane_end" or "" (none); ``lanes``: their lane ids
    now; ``zone``: True inside a junction or where the lane's end is within reach.
    """

    D: np.ndarray
    kind: list[str]
    lanes: list[str]
    zone: np.ndarray


class StopLines:
    """Finds the stop targets of the controlled vehicles and checks their crossings.

    Remembers, per vehicle, the first light ahead at the last step (for the crossing
    check) and its once-taken yellow decisions.
    """

    def __init__(self, sim: SumoBridge, dt: float, ev: EventLog, leader_range: float) -> None:
        self.sim, self.dt, self.ev, self.leader_range = sim, dt, ev, leader_range
        self.prev_tls: dict[str, tuple[str, int, float, str]] = {}
        #: vehicle -> (tls, link index, "stop" / "go"): its decision at that yellow
        self.decision: dict[str, tuple[str, int, str]] = {}
        self._next: dict[str, tuple[str, str | None]] = {}  # vehicle -> (edge, next edge)
        #: vehicles a light stopped at the last step: their light is read again, however
        #: slow they have become (their reach shrinks with their speed)
        self.held: set[str] = set()
        self.lane_ends = LaneEnds(sim, ev)
        self._xfoes: dict[str, tuple[tuple[str, float, float, float, float], ...]] = {}
        #: vehicle -> (junction, time [s]) when it entered the junction it is inside
        self.entered: dict[str, tuple[str, float]] = {}
        #: vehicle -> (foe, rule) behind its "yield" target of the last step (diagnostics)
        self.reason: dict[str, tuple[str, str]] = {}

    def forget(self, vids: Sequence[str]) -> None:
        """Drop the state of vehicles that left."""
        for v in vids:
            self.prev_tls.pop(v, None)
            self.decision.pop(v, None)
            self._next.pop(v, None)
            self.held.discard(v)
            self.reason.pop(v, None)
            self.entered.pop(v, None)
        self.lane_ends.forget(vids)

    def _next_edge(self, vid: str, lane: str) -> str | None:
        """The edge after ``lane``'s on ``vid``'s route, asked once per edge it drives
        (a route changed on the way, by rerouting, is seen from its next edge on)."""
        edge = lane.rpartition("_")[0]
        got = self._next.get(vid)
        if got is None or got[0] != edge:
            got = (edge, self.sim.next_edge(vid))
            self._next[vid] = got
        return got[1]

    def observe(
        self,
        t: float,
        ids: Sequence[str],
        v: np.ndarray,
        b: np.ndarray,
        tau_d: np.ndarray,
        d0: np.ndarray,
    ) -> StopView:
        """Stop targets of ``ids`` (speeds ``v``, braking bounds ``b`` [m/s^2], time
        headways ``tau_d`` [s], standstill distances ``d0`` [m]); emits the crossing
        events of the step that ended at ``t``."""
        n = len(ids)
        D = np.full(n, np.inf)
        kind = [""] * n
        if n == 0:
            return StopView(D, kind, [], np.zeros(0, dtype=bool))
        sim, dt = self.sim, self.dt
        lanes = sim.lane_ids(ids)
        pos = sim.lane_positions(ids)
        end = np.array([sim.lane_length(ln) for ln in lanes]) - pos  # to the lane's end [m]
        reach = np.minimum(
            v * dt + v * v / (2.0 * b) + tau_d * v + d0 + LOOKAHEAD_MARGIN_M, self.leader_range
        )
        inside = np.array([ln.startswith(":") for ln in lanes], dtype=bool)
        self._entries(t, ids, lanes, inside)
        held = np.fromiter((vid in self.held for vid in ids), bool, n)
        ask = np.flatnonzero(inside | (end <= reach) | held).tolist()
        tls = self._lights(ids, lanes, end, ask)
        self._crossings(t, ids, v, tls)
        for i, (vid, rec) in enumerate(zip(ids, tls, strict=True)):
            if rec is None:
                self.decision.pop(vid, None)
                continue
            tl, idx, dist, st = rec
            if st not in STOP_STATES or dist > self.leader_range:
                if st not in STOP_STATES:
                    self.decision.pop(vid, None)
                continue
            d_stop = dist - STOP_LINE_MARGIN_M
            if st == "y":
                dec = self.decision.get(vid)
                if dec is None or dec[:2] != (tl, idx):
                    ok = bool(can_stop(v[i], d_stop, b[i], dt))
                    dec = (tl, idx, "stop" if ok else "go")
                    self.decision[vid] = dec
                    if not ok:
                        need = v[i] ** 2 / (2.0 * max(d_stop - v[i] * dt, 1e-9))
                        self.ev.add(
                            t, vid, "dilemma_pass", tl, need,
                            f"deceleration a stop would need [m/s^2]; link {idx}, "
                            f"{dist:.2f} m to the line at {v[i]:.2f} m/s",
                        )  # fmt: skip
                if dec[2] == "go":
                    continue
                D[i], kind[i] = d_stop, "yellow"
            else:
                dec = self.decision.get(vid)
                if dec is not None and dec[:2] == (tl, idx) and dec[2] == "go":
                    continue  # committed at its yellow: it goes on
                D[i], kind[i] = d_stop, "red"
        self.held = {ids[i] for i in range(n) if kind[i]}
        zone, needers = self._right_of_way(ids, v, b, dt, lanes, end, reach, D, kind)
        if needers:
            self.lane_ends.let_in(ids, lanes, pos, v, b, dt, needers, D, kind, self.reason)
            for vid in self.lane_ends.detour(t, ids, v, lanes, needers):
                self._next.pop(vid, None)
        elif self.lane_ends.since:
            self.lane_ends.since.clear()
        return StopView(D, kind, lanes, zone)

    def _entries(
        self, t: float, ids: Sequence[str], lanes: list[str], inside: np.ndarray
    ) -> None:
        """Remember when each vehicle entered the junction it is inside (internal lanes
        are named ``:<junction>_<link>_<lane>``): the order of way among controlled
        vehicles that are both inside one junction (:meth:`_inside`)."""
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

    def _lights(
        self, ids: Sequence[str], lanes: list[str], end: np.ndarray, ask: list[int]
    ) -> list[tuple[str, int, float, str] | None]:
        """The first light ahead of the vehicles ``ask`` (None for the others): where a
        light controls the end of the vehicle's lane toward its route's next edge, that
        link, at the lane's end, with the state read once per light and step; elsewhere
        (inside a junction, or a lane ending without a light) ``vehicle.getNextTLS``."""
        sim = self.sim
        out: list[tuple[str, int, float, str] | None] = [None] * len(ids)
        states: dict[str, str] = {}
        slow: list[int] = []
        for i in ask:
            ln = lanes[i]
            if ln.startswith(":") or not sim.lane_ends_at_light(ln):
                slow.append(i)
                continue
            nxt = self._next_edge(ids[i], ln)
            link = None if nxt is None else sim.tls_link(ln, nxt)
            if link is None:
                continue  # its lane does not lead on (a lane_end stop), or the route ends
            tl, idx = link
            st = states.get(tl)
            if st is None:
                st = states[tl] = sim.tls_state(tl)
            out[i] = (tl, idx, float(end[i]), st[idx])
        if slow:
            for i, rec in zip(slow, sim.next_tls([ids[i] for i in slow]), strict=True):
                out[i] = rec
        return out

    def _right_of_way(
        self,
        ids: Sequence[str],
        v: np.ndarray,
        b: np.ndarray,
        dt: float,
        lanes: list[str],
        end: np.ndarray,
        reach: np.ndarray,
        D: np.ndarray,
        kind: list[str],
    ) -> tuple[np.ndarray, list[tuple[int, str]]]:
        """Yield targets at the conflict areas of the junctions ahead (see the module
        docstring): a foe is inside the area, or it has the right of way and reaches the
        area before this vehicle could have cleared it; returns which vehicles are in a
        junction zone (inside a junction, or the end of the lane within reach), and the
        vehicles whose lane does not lead on, with the lane they must change to."""
        sim = self.sim
        needers: list[tuple[int, str]] = []
        meets = [sim.lane_meets_others(ln) if ln else False for ln in lanes]
        zone = np.array(
            [ln.startswith(":") and m for ln, m in zip(lanes, meets, strict=True)], dtype=bool
        )
        outside = [i for i, ln in enumerate(lanes) if meets[i] and not ln.startswith(":")]
        for i in outside:
            if end[i] > reach[i]:
                continue
            zone[i] = True
            nxt = self._next_edge(ids[i], lanes[i])
            if nxt is None or nxt in sim.lane_leads_to(lanes[i]):
                continue
            tg = target_lane(sim, lanes[i], nxt)  # the lane does not lead on
            if tg is not None:
                needers.append((i, tg))
            d_stop = end[i] - STOP_LINE_MARGIN_M
            if d_stop < D[i] and can_stop(v[i], d_stop, b[i], dt):
                D[i], kind[i] = d_stop, "lane_end"
        near = set(np.flatnonzero(zone).tolist())
        if not near:
            return zone, needers
        self._inside(ids, v, b, dt, lanes, end, reach, sorted(near), D, kind)
        foes = {i: sim.junction_foes(ids[i], reach[i]) for i in sorted(near)}
        _mirror(foes, ids)
        uniq = sorted({f.foe for fs in foes.values() for f in fs})
        if not uniq:
            return zone, needers
        v_of = dict(zip(uniq, sim.speeds(uniq).tolist(), strict=True))
        for i, fs in foes.items():
            L_ego = sim.length(ids[i])
            best, why = np.inf, ("", "")
            for f in fs:
                if f.ego_dist <= STOP_LINE_MARGIN_M:
                    continue  # already at or in the conflict area: clear it
                vf = v_of[f.foe]
                inside = f.foe_dist <= 0.0 < f.foe_exit + sim.length(f.foe)
                if not inside:
                    if vf < MOVING_SPEED:
                        continue  # it is not coming (it waits, e.g. at its red light)
                    if f.foe_yields and can_stop(vf, f.foe_dist, FOE_BRAKE, dt):
                        continue  # it gives way to us, and still can
                    if not (f.ego_yields or f.foe_yields):
                        continue
                    t_foe = f.foe_dist / vf
                    if t_foe >= clear_time(f.ego_exit + L_ego, float(v[i])) + YIELD_GAP_S:
                        continue  # we are through before it arrives
                d_stop = f.ego_dist - STOP_LINE_MARGIN_M
                if d_stop < best and can_stop(v[i], d_stop, b[i], dt):
                    best, why = d_stop, (f.foe, "inside" if inside else "arrives first")
            if np.isfinite(best) and best < D[i]:
                D[i], kind[i] = best, "yield"
                self.reason[ids[i]] = why
        return zone, needers

    def _inside(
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
                nxt = self._next_edge(ids[i], ln)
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
        on_lane: dict[str, tuple[str, ...]] = {}
        if sim.vehicle_count() == len(ids):  # every vehicle is controlled: lanes known
            grouped: dict[str, list[str]] = {}
            for vid, ln in zip(ids, lanes, strict=True):
                if ln.startswith(":"):
                    grouped.setdefault(ln, []).append(vid)
            for legs in paths.values():
                for piece, _ in legs:
                    for f, *_ in self._foes(piece):
                        on_lane[f] = tuple(grouped.get(f, ()))
        else:
            for legs in paths.values():
                for piece, _ in legs:
                    for f, *_ in self._foes(piece):
                        if f not in on_lane:
                            on_lane[f] = sim.lane_vehicles(f)
        uniq = sorted({x for vs in on_lane.values() for x in vs})
        if not uniq:
            return
        q_of = dict(zip(uniq, sim.lane_positions(uniq).tolist(), strict=True))
        v_of = dict(zip(uniq, sim.speeds(uniq).tolist(), strict=True))
        ent = self.entered
        b_of = {ids[i]: float(b[i]) for i in paths}
        for i, legs in paths.items():
            me, best, why = ids[i], np.inf, ("", "")
            L_me = sim.length(me)
            me_in = ent.get(me)
            for piece, offset in legs:
                for f, s_me, s_f, clear, body in self._foes(piece):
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

    def _crossings(
        self,
        t: float,
        ids: Sequence[str],
        v: np.ndarray,
        tls: list[tuple[str, int, float, str] | None],
    ) -> None:
        """``red_light`` / ``yellow_pass`` events for the stop lines crossed in the step
        that ended at ``t`` (the first light ahead changed, and it was within reach).
        ``tls[i]`` is None where the light was not read this step (the lane's end is
        beyond reach): a remembered light right ahead was then crossed."""
        prev = self.prev_tls
        states: dict[str, str] = {}
        for i, (vid, rec) in enumerate(zip(ids, tls, strict=True)):
            p = prev.get(vid)
            if p is None and rec is None:
                continue
            if rec is None:
                prev.pop(vid, None)
            else:
                prev[vid] = rec
            if p is None:
                continue
            passed = rec is None or rec[0] != p[0] or rec[2] > p[2] + 1e-6
            if not passed or p[2] > v[i] * self.dt + _CROSS_SLACK_M:
                continue
            tl, idx = p[0], p[1]
            if tl not in states:
                states[tl] = self.sim.tls_state(tl)
            st = states[tl][idx] if idx < len(states[tl]) else "?"
            if st in RED_STATES:
                self.ev.add(
                    t, vid, "red_light", tl, v[i],
                    f"speed [m/s]; crossed link {idx} on state {st!r} (a violation)",
                )  # fmt: skip
            elif st == "y":
                self.ev.add(t, vid, "yellow_pass", tl, v[i], f"speed [m/s]; link {idx}")
            dec = self.decision.get(vid)
            if dec is not None and dec[:2] == (tl, idx):
                del self.decision[vid]
