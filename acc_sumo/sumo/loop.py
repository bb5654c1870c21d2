"""The co-simulation loop: SUMO supplies the traffic, a QP drives each controlled follower.

Per step ``k`` (scenario time ``t_k = k dt``, 0 when the vehicles are inserted):

1. read every traced vehicle from SUMO: speed ``v_f``, leader and bumper gap ``D``
   (``getLeader + minGap``), the leader's speed ``v_l`` and acceleration ``a_L``
   (the commanded ``a(t_k)`` for a scripted leader, so the controller sees exactly what
   the numpy integrator gives it; SUMO's last-step acceleration otherwise);
2. for every controller group (all vehicles of one driver), ONE ``solve_batch`` call
   with the (N, 3) states ``[v_f, v_l, D]`` and ``a_L``. A vehicle without a leader
   within ``leader_range`` gets the virtual state ``[v_f, v_f, NO_LEADER_GAP]``: a
   gap of 10 km far inside every safe set, so that only the goal row acts;
3. command ``a = (u - F_r(v_f)) / M`` (speed mode 32, one-step ``setAcceleration``) to
   every controlled vehicle and ``a(t_k)`` to every scripted one; record the rows;
4. ``simulationStep``; collisions reported by SUMO become events.

Events: ``leader_new``, ``leader_left``, ``cut_in`` (the new leader is closer than the
old one was), ``safe_exit`` / ``safe_return`` (the paper's ``h_S = tau_d v_f - D`` turns
> 0 / back to <= 0; value = time spent outside [s]), ``fallback`` (onset of a QP
fallback), ``collision`` (once per pair and contact; detail says whether the
controlled vehicle was braking fully and since when), ``command_mismatch`` (SUMO did
not apply the commanded speed change), ``arrived``, ``controller_error`` and
``sumo_error`` (the run ends there; the partial trace is kept and the error is in
:attr:`RunResult.error`). Setup errors (bad scenario, a vehicle that never departs)
raise; SUMO is closed on every path.
"""

from __future__ import annotations

import inspect
import math
import shutil
import time as _time
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from ..errors import ConfigError, SimulationError, check_choice
from .bridge import SPEED_MODE_RAW, SumoBridge
from .networks import net_path
from .routes import build_layout
from .scenario import CONTROLLER_KINDS, DriverSpec, ScenarioSpec, load_scenario
from .trace import EventLog, TraceWriter, read_events, read_trace

__all__ = ["NO_LEADER_GAP", "RunResult", "make_controller", "run_scenario", "run_scenario_file"]

#: virtual gap [m] handed to a controller whose vehicle has no leader
NO_LEADER_GAP = 1.0e4
_FULL_BRAKE_TOL = 1e-6  # relative: u <= -u_max (1 - tol) counts as braking fully
_MISMATCH_TOL = 1e-6  # m/s


@dataclass(frozen=True)
class RunResult:
    """Outcome of one scenario run (paths in ``out_dir``; times in s)."""

    name: str
    out_dir: Path
    trace_path: Path
    events_path: Path
    routes_path: Path
    n_steps: int
    sim_time: float
    wall_time_s: float
    error: str | None = None
    event_counts: Mapping[str, int] = field(default_factory=dict)
    timings: Mapping[str, float] = field(default_factory=dict)

    @property
    def ok(self) -> bool:
        """True when the run reached its horizon (or all vehicles left) without error."""
        return self.error is None

    @property
    def n_collisions(self) -> int:
        """Number of collision events."""
        return int(self.event_counts.get("collision", 0))

    def trace(self) -> pd.DataFrame:
        """The per-step trace as a DataFrame (read from the Parquet file)."""
        return read_trace(self.trace_path)

    def events(self) -> pd.DataFrame:
        """The events as a DataFrame (read from events.csv)."""
        return read_events(self.events_path)


def make_controller(driver: DriverSpec) -> Any:
    """Build the controller of a controller-kind driver: ``Class(params, **options)``."""
    import acc_sumo.controllers as ctl

    cls = getattr(ctl, CONTROLLER_KINDS[driver.kind])
    allowed = [n for n in inspect.signature(cls).parameters if n != "params"]
    for key in driver.options:
        check_choice(f"[drivers.{driver.name}] option of {cls.__name__}", key, allowed)
    try:
        return cls(driver.params, **dict(driver.options))
    except (ConfigError, TypeError, ValueError) as err:
        raise ConfigError(f"[drivers.{driver.name}] {cls.__name__}: {err}") from err


class _Loop:
    """State of one run (not public): vehicles, groups, previous-step memory."""

    def __init__(self, spec: ScenarioSpec, sim: SumoBridge, tw: TraceWriter, ev: EventLog,
                 controllers: Mapping[str, Any]) -> None:
        self.spec, self.sim, self.tw, self.ev = spec, sim, tw, ev
        self.dt = spec.step_length
        self.drivers = spec.driver_of()
        rec_all = spec.record == "platoons"
        self.traced = [v for v, d in self.drivers.items()
                       if rec_all or d.controlled or d.kind in ("sumo_acc", "sumo_cacc")]
        self.scripted = [v for v, d in self.drivers.items() if d.scripted]
        self.controllers = controllers
        self.prev_leader: dict[str, str | None] = {}
        self.prev_gap: dict[str, float] = {}
        self.outside_since: dict[str, float | None] = {}
        self.prev_fallback: dict[str, bool] = {}
        self.full_brake_since: dict[str, float | None] = {}
        self.expected_v: dict[str, float] = {}
        self.ongoing: set[tuple[str, str]] = set()
        self.t_sumo = self.t_ctrl = 0.0

    def check_departed(self) -> None:
        alive = set(self.sim.vehicle_ids())
        missing = [v for v in self.drivers if v not in alive]
        if missing:
            pending = set(self.sim.pending_ids())
            why = ("insertion blocked (occupied or invalid position/speed)"
                   if pending & set(missing) else "not loaded or already gone")
            raise SimulationError(
                f"controlled/platoon vehicles {missing} did not depart at t = 0: {why}; "
                "check their front/gaps/speeds against the network and vehicle lengths"
            )
        raw = [v for v in self.drivers if self.drivers[v].controlled or self.drivers[v].scripted]
        self.sim.set_speed_mode(raw, SPEED_MODE_RAW)
        self.sim.set_lane_change_mode(raw, 0)
        for v, d in self.drivers.items():
            if d.desired_speed is not None:
                self.sim.set_max_speed([v], d.desired_speed)

    def step(self, k: int, last: bool) -> str | None:
        """One step; returns an error message when the run must end."""
        t = k * self.dt
        alive = set(self.sim.vehicle_ids())
        for v in [v for v in self.traced if v not in alive]:
            self.ev.add(t, v, "arrived", detail="left the network")
            self.traced.remove(v)
        self.scripted = [v for v in self.scripted if v in alive]
        a_script = {v: self.drivers[v].profile.accel(t, self.dt)  # type: ignore[union-attr]
                    for v in self.scripted}
        ids = list(self.traced)
        n = len(ids)
        vf = self.sim.speeds(ids)
        leaders, D = self.sim.leaders(ids, self.spec.leader_range)
        uniq = sorted({lv for lv in leaders if lv is not None})
        lv_speed = dict(zip(uniq, self.sim.speeds(uniq).tolist(), strict=True))
        unscripted = [lv for lv in uniq if lv not in a_script]
        lv_acc = dict(zip(unscripted, self.sim.accelerations(unscripted).tolist(), strict=True))
        lv_acc.update({lv: a_script[lv] for lv in uniq if lv in a_script})
        has = np.array([lv is not None for lv in leaders], dtype=bool)
        vl = np.array([lv_speed[lv] if lv is not None else vf[i]
                       for i, lv in enumerate(leaders)], dtype=float)
        aL = np.array([lv_acc[lv] if lv is not None else 0.0 for lv in leaders], dtype=float)
        u = np.full(n, np.nan)
        a = np.full(n, np.nan)
        d1, d2, st = np.full(n, np.nan), np.full(n, np.nan), ["sumo"] * n
        fb, ts = np.zeros(n, dtype=bool), np.full(n, np.nan)
        groups: dict[str, list[int]] = {}
        for i, v in enumerate(ids):
            drv = self.drivers[v]
            if drv.controlled:
                groups.setdefault(drv.name, []).append(i)
            elif drv.scripted:
                a[i], st[i] = a_script[v], "scripted"
        sumo_idx = [i for i, v in enumerate(ids)
                    if not (self.drivers[ids[i]].controlled or self.drivers[v].scripted)]
        if sumo_idx:
            a[sumo_idx] = self.sim.accelerations([ids[i] for i in sumo_idx])
        t0 = _time.perf_counter()
        for name, idx in groups.items():
            ix = np.array(idx)
            X = np.column_stack([vf[ix], np.where(has[ix], vl[ix], vf[ix]),
                                 np.where(has[ix], D[ix], NO_LEADER_GAP)])
            try:
                res = self.controllers[name].solve_batch(X, a_L=np.where(has[ix], aL[ix], 0.0))
                ug = np.asarray(res.u, dtype=float).reshape(len(ix), -1)[:, 0]
                if not np.all(np.isfinite(ug)):
                    raise SimulationError(f"controller returned non-finite u = {ug.tolist()}")
            except Exception as err:
                msg = f"controller {name!r} failed at t = {t:.4f} s: {type(err).__name__}: {err}"
                self.ev.add(t, ",".join(ids[i] for i in idx), "controller_error", detail=msg)
                return msg
            u[ix] = ug
            a[ix] = self.drivers[ids[idx[0]]].params.accel(ug, vf[ix])
            if res.delta1.size:
                d1[ix] = np.asarray(res.delta1).reshape(len(ix), -1)[:, 0]
            if res.delta2.size:
                d2[ix] = np.asarray(res.delta2).reshape(len(ix), -1)[:, 0]
            for j, i in enumerate(idx):
                st[i] = str(res.status[j])
            fb[ix] = np.asarray(res.fallback, dtype=bool)
            ts[ix] = np.asarray(res.solve_time_s, dtype=float)
        self.t_ctrl += _time.perf_counter() - t0
        tau = np.array([self.drivers[v].params.tau_d if self.drivers[v].controlled
                        else self.spec.params.tau_d for v in ids])
        vd = np.array([self.drivers[v].params.v_d if self.drivers[v].controlled
                       else self.spec.params.v_d for v in ids])
        hS = np.where(has, tau * vf - D, -np.inf)
        self._events(t, ids, leaders, D, hS, u, fb, st, vf)
        self.tw.append(t, ids, [self.drivers[v].name for v in ids],
                       [lv or "" for lv in leaders], st, fb, v_f=vf, v_l=vl, D=D, a_L=aL,
                       h_S=hS, h_G=(vf - vd) ** 2, u=u, a=a, delta1=d1, delta2=d2,
                       solve_time_s=ts)
        if last:
            return None
        cmd_ids = [ids[i] for i in range(n) if self.drivers[ids[i]].controlled]
        cmd_a = a[[i for i in range(n) if self.drivers[ids[i]].controlled]]
        s_ids = list(a_script)
        s_a = np.array([a_script[v] for v in s_ids], dtype=float)
        self.sim.set_accelerations(cmd_ids + s_ids, np.concatenate([cmd_a, s_a]))
        v_now = dict(zip(ids, vf.tolist(), strict=True))
        v_now.update(zip(s_ids, self.sim.speeds(s_ids).tolist(), strict=True))
        self.expected_v = {v: max(0.0, v_now[v] + ak * self.dt)
                           for v, ak in zip(cmd_ids + s_ids, np.concatenate([cmd_a, s_a]),
                                            strict=True)}
        t0 = _time.perf_counter()
        collisions = self.sim.step()
        self.t_sumo += _time.perf_counter() - t0
        self._collisions(t + self.dt, collisions)
        self._mismatch(t + self.dt)
        return None

    def _events(self, t: float, ids: list[str], leaders: list[str | None], D: np.ndarray,
                hS: np.ndarray, u: np.ndarray, fb: np.ndarray, st: list[str],
                vf: np.ndarray) -> None:
        for i, v in enumerate(ids):
            lv, first = leaders[i], v not in self.prev_leader
            old = self.prev_leader.get(v)
            if not first and lv != old:
                if lv is None:
                    self.ev.add(t, v, "leader_left", old or "", detail=f"old leader {old}")
                elif old is None:
                    self.ev.add(t, v, "leader_new", lv, D[i], "gap [m]")
                elif D[i] < self.prev_gap.get(v, math.inf):
                    self.ev.add(t, v, "cut_in", lv, D[i], f"gap [m]; old leader {old}")
                else:
                    self.ev.add(t, v, "leader_left", lv, D[i],
                                f"gap [m] to the new leader; old leader {old}")
            self.prev_leader[v], self.prev_gap[v] = lv, D[i]
            out = bool(hS[i] > 0)
            since = self.outside_since.get(v)
            if out and since is None:
                self.outside_since[v] = t
                self.ev.add(t, v, "safe_exit", lv or "", hS[i],
                            "h_S [m]" + ("; outside at start" if first else ""))
            elif not out and since is not None:
                self.outside_since[v] = None
                self.ev.add(t, v, "safe_return", lv or "", t - since, "time outside [s]")
            drv = self.drivers[v]
            if drv.controlled:
                if fb[i] and not self.prev_fallback.get(v, False):
                    self.ev.add(t, v, "fallback", lv or "", u[i], f"u [N]; status {st[i]}")
                self.prev_fallback[v] = bool(fb[i])
                full = bool(u[i] <= -drv.params.u_max * (1 - _FULL_BRAKE_TOL))
                if full and self.full_brake_since.get(v) is None:
                    self.full_brake_since[v] = t
                elif not full:
                    self.full_brake_since[v] = None

    def _collisions(self, t: float, collisions: list[Any]) -> None:
        now = set()
        for c in collisions:
            pair = (c.collider, c.victim)
            now.add(pair)
            if pair in self.ongoing:
                continue
            parts = [f"closing speed [m/s]; type {c.kind}; lane {c.lane}"]
            for role, vid in (("collider", c.collider), ("victim", c.victim)):
                drv = self.drivers.get(vid)
                if drv is not None and drv.controlled:
                    since = self.full_brake_since.get(vid)
                    parts.append(f"{role} {vid} braking_fully={since is not None}"
                                 + (f" for {t - since:.3f} s" if since is not None else ""))
            self.ev.add(t, c.collider, "collision", c.victim,
                        c.collider_speed - c.victim_speed, "; ".join(parts))
        self.ongoing = now

    def _mismatch(self, t: float) -> None:
        alive = set(self.sim.vehicle_ids())
        ids = [v for v in self.expected_v if v in alive]
        got = self.sim.speeds(ids)
        for v, g in zip(ids, got.tolist(), strict=True):
            if abs(g - self.expected_v[v]) > _MISMATCH_TOL:
                self.ev.add(t, v, "command_mismatch", "", g - self.expected_v[v],
                            "speed error [m/s] (SUMO did not apply the command)")


def run_scenario(spec: ScenarioSpec, out_dir: Path | str, *,
                 controllers: Mapping[str, Any] | None = None, chunk_rows: int = 10_000,
                 quiet: bool = True) -> RunResult:
    """Run ``spec`` in SUMO; write routes, ``trace.parquet`` and ``events.csv`` to out_dir.

    ``controllers`` maps driver names to ready controller objects (used instead of
    :func:`make_controller`, e.g. for custom controllers in tests).
    """
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    wall0 = _time.perf_counter()
    net = net_path(spec.network)
    layout = build_layout(spec, net)
    routes = layout.write(out / "routes.rou.xml")
    given = dict(controllers or {})
    ctrls = {n: given[n] if n in given else make_controller(d)
             for n, d in spec.drivers.items() if d.controlled}
    trace_path, events_path = out / "trace.parquet", out / "events.csv"
    error, k = None, 0
    sim = SumoBridge(net, [routes], step_length=spec.step_length, seed=spec.seed,
                     log_file=out / "sumo.log", quiet=quiet)
    with sim, TraceWriter(trace_path, chunk_rows) as tw, EventLog(events_path) as ev:
        sim.step()  # inserts the vehicles departing at 0 (they do not move in this step)
        loop = _Loop(spec, sim, tw, ev, ctrls)
        loop.check_departed()
        n = spec.n_steps
        t_loop = _time.perf_counter()
        for k in range(n + 1):
            try:
                error = loop.step(k, last=k == n)
            except SimulationError as err:
                error = f"SUMO failed at t = {k * spec.step_length:.4f} s: {err}"
                ev.add(k * spec.step_length, "", "sumo_error", detail=error)
            if error is not None or not loop.traced:
                break
        t_loop = _time.perf_counter() - t_loop
        counts = dict(ev.counts)
    return RunResult(spec.name, out, trace_path, events_path, routes, k,
                     k * spec.step_length, _time.perf_counter() - wall0, error, counts,
                     {"sumo_step_s": loop.t_sumo, "control_s": loop.t_ctrl, "loop_s": t_loop})


def run_scenario_file(path: Path | str, out_dir: Path | str, **kwargs: Any) -> RunResult:
    """Load a scenario TOML, copy it to ``out_dir/scenario.toml`` and run it."""
    spec = load_scenario(path)
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    shutil.copyfile(path, out / "scenario.toml")
    return run_scenario(spec, out, **kwargs)
