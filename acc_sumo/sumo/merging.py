"""Lane ends: letting in a car that must change lanes, and a detour for one that cannot.

A controlled vehicle whose lane has no link to its route's next edge must change lanes
before the lane ends. SUMO's lane changer makes the change (controlled vehicles keep
SUMO's strategic lane changing), and meanwhile the vehicle stops at the end of its lane
(the ``lane_end`` stop target of :mod:`.stops`). Among controlled vehicles two more
things are needed, because they do not follow the speed advice of SUMO's cooperative
lane changing (their speed is their controller's), so nobody would make the gap:

- **letting in**: the nearest controlled vehicle behind the one that must change (its
  front behind that one's front) on the lane it must change to gets a standing obstacle
  at that one's rear, kind ``merge``, where it can still stop for it: it leaves the gap
  the lane change needs. The order along the road is a total order (ties by vehicle
  id), so of two vehicles that want each other's lanes the one behind lets the one
  ahead in first, and then changes into the lane that one has left;
- **a detour**: a vehicle that has stood at the end of such a lane for REROUTE_AFTER_S
  (e.g. side by side with one that wants its lane, where no gap can open) takes a link
  its lane has, with the fastest route from there to its destination
  (``simulation.findRoute``, ``vehicle.setRoute``): a ``reroute`` event, value = the
  time it stood [s]. SUMO's own drivers would be teleported instead; the detour shows
  in the trip's route length and travel time (tripinfo).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from acc_sumo.sumo.bridge import SumoBridge
from acc_sumo.sumo.junctions import can_stop
from acc_sumo.sumo.trace import EventLog

__all__ = ["REROUTE_AFTER_S", "LaneEnds", "target_lane"]

#: [s] a vehicle standing this long at the end of a lane that does not lead on detours
REROUTE_AFTER_S = 20.0
#: [m/s] below this a vehicle stands
_STANDING = 0.1


def target_lane(sim: SumoBridge, lane: str, nxt: str) -> str | None:
    """The neighbouring lane of ``lane`` toward the lanes of its edge that lead to edge
    ``nxt`` (the nearest such lane decides the side), None if no lane of the edge does."""
    edge, _, idx_s = lane.rpartition("_")
    idx, n = int(idx_s), sim.lane_count(edge)
    for d in range(1, n):
        for k in (idx + d, idx - d):
            if 0 <= k < n and nxt in sim.lane_leads_to(f"{edge}_{k}"):
                return f"{edge}_{idx + (1 if k > idx else -1)}"
    return None


class LaneEnds:
    """Letting in and detours for the controlled vehicles that must change lanes."""

    def __init__(self, sim: SumoBridge, ev: EventLog) -> None:
        self.sim, self.ev = sim, ev
        #: vehicle -> time [s] since which it stands at the end of a lane not leading on
        self.since: dict[str, float] = {}

    def forget(self, vids: Sequence[str]) -> None:
        """Drop the state of vehicles that left."""
        for v in vids:
            self.since.pop(v, None)

    def let_in(
        self,
        ids: Sequence[str],
        lanes: list[str],
        pos: np.ndarray,
        v: np.ndarray,
        b: np.ndarray,
        dt: float,
        needers: list[tuple[int, str]],
        D: np.ndarray,
        kind: list[str],
        reason: dict[str, tuple[str, str]],
    ) -> None:
        """Give the nearest controlled follower on each needer's target lane a standing
        obstacle at the needer's rear (``needers``: (index, target lane))."""
        if not needers:
            return
        targets = {tg for _, tg in needers}
        on: dict[str, list[int]] = {tg: [] for tg in targets}
        for j, ln in enumerate(lanes):
            if ln in on:
                on[ln].append(j)
        for n, tg in needers:
            p_n, me = float(pos[n]), ids[n]
            behind = [j for j in on[tg] if (float(pos[j]), ids[j]) < (p_n, me)]
            if not behind:
                continue
            j = max(behind, key=lambda k: (float(pos[k]), ids[k]))
            d = p_n - self.sim.length(me) - float(pos[j])
            if d < D[j] and can_stop(v[j], d, b[j], dt):
                D[j], kind[j] = d, "merge"
                reason[ids[j]] = (me, "lets in")

    def detour(
        self, t: float, ids: Sequence[str], v: np.ndarray, lanes: list[str],
        needers: list[tuple[int, str]],
    ) -> list[str]:  # fmt: skip
        """Reroute the needers that have stood REROUTE_AFTER_S; returns their ids."""
        now = {ids[n] for n, _ in needers if v[n] < _STANDING}
        for vid in [x for x in self.since if x not in now]:
            del self.since[vid]
        out = []
        for n, _ in needers:
            vid = ids[n]
            if vid not in now:
                continue
            t0 = self.since.setdefault(vid, t)
            if t - t0 < REROUTE_AFTER_S:
                continue
            route = self.sim.reroute_from_lane(vid, lanes[n])
            del self.since[vid]
            if route is None:
                continue
            self.ev.add(
                t, vid, "reroute", route[1], t - t0,
                f"time it stood at the end of lane {lanes[n]} [s]; new route "
                + " ".join(route),
            )  # fmt: skip
            out.append(vid)
        return out
