"""Running an experiment: a local process pool or a Dask cluster, resumable, atomic.

Output folder layout (``DIR``)::

    spec.toml            the experiment as loaded (resolved: scenario file inlined)
    runs.csv             one row per run: run_id and its spec columns
    runs/<run_id>/       one finished run: trace.parquet, events.csv, routes, metrics.csv,
                         run.json (its resolved spec), error.txt if it failed
    metrics.csv          one row per run and measured vehicle (spec columns first); it holds
                         no wall-clock numbers, so the same experiment gives the same file
    timings.csv          the wall-clock numbers per run and vehicle (solve-time percentiles,
                         run wall time), which differ from one execution to the next
    summary.csv          metrics.csv grouped by controller and every axis, numeric ones too
                         (:func:`acc_sumo.acc.metrics.summarise`): no mean mixes axis values
    *.units.csv          beside every CSV above: column, unit, description
                         (:mod:`acc_sumo.acc.units`)
    network.csv          runs with SUMO's tripinfo: one row per run and role (throughput,
                         travel times, energy, safety; :func:`acc_sumo.sumo.outputs.run_totals`)
    network_summary.csv  network.csv grouped by controller, every axis (numeric ones too,
                         e.g. a penetration share) and role: mean and spread over the seeds

With SUMO's tripinfo (``[outputs]``, on by default with a scenario source) a run's rows
are its controlled vehicles' (safety metrics and their trip) and one row per other
vehicle's trip (``role = "sumo"``, safety columns empty), so that a run without any
controlled vehicle (a penetration share of 0: SUMO's drivers only) gives the baseline.

Atomicity: a run is executed in ``runs/.<run_id>.tmp-*`` and renamed to ``runs/<run_id>``
only when its ``metrics.csv`` is complete; the top-level CSVs are written to a temporary
file and renamed. A killed batch leaves at most a temporary folder, which the next call
deletes, and running the same command again skips every finished run by its hash.

A run that fails (SUMO error, controller exception) is recorded with ``run_status =
"error"`` and its message, and the batch goes on.
"""

from __future__ import annotations

import errno
import json
import multiprocessing as mp
import os
import shutil
import sys
import traceback
import uuid
from collections.abc import Callable, Iterable, Sequence
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from pathlib import Path
from typing import Any

import pandas as pd

from acc_sumo.acc.metrics import (
    METRICS_VERSION,
    no_events,
    run_metrics,
    summarise,
    vehicle_event_metrics,
)
from acc_sumo.acc.schema import METRIC_COLUMNS
from acc_sumo.acc.units import axis_column, write_units
from acc_sumo.batch.console import Progress
from acc_sumo.batch.experiment import Axis, ExperimentSpec, RunSpec, expand
from acc_sumo.batch.supervise import (
    Interrupted,
    Interrupts,
    OutputLock,
    parent_alive,
    worker_init,
)
from acc_sumo.errors import ConfigError, check_choice
from acc_sumo.io import atomic_write_csv, atomic_write_text, dumps_toml

__all__ = ["EXECUTORS", "TIMING_COLUMNS", "collect", "execute_run", "run_experiment"]

EXECUTORS = ("local", "dask")
#: columns that measure wall-clock time: kept out of metrics.csv (see timings.csv)
TIMING_COLUMNS = ("solve_time_p50_us", "solve_time_p95_us", "wall_time_s")


def execute_run(run: RunSpec, out_root: str, reach_tol: float = 0.1, T_ud: float = 10.0) -> str:
    """Run one experiment run into ``out_root/runs/<run_id>`` (skipped if already there).

    Returns the run's status, ``"ok"``, ``"error"`` or ``"skipped"``. Never raises for a
    failure of the run itself: the error is written to its ``metrics.csv`` and
    ``error.txt``. An ``OSError`` of the file system (e.g. a full disk) is raised after
    the run's temporary folder has been removed; the caller records it. A pool worker
    whose parent has gone publishes nothing (:func:`~acc_sumo.batch.supervise.parent_alive`).
    """
    runs_dir = Path(out_root) / "runs"
    final = runs_dir / run.run_id
    if (final / "metrics.csv").is_file():
        return "skipped"
    tmp = runs_dir / f".{run.run_id}.tmp-{os.getpid()}-{uuid.uuid4().hex[:8]}"
    try:
        tmp.mkdir(parents=True)
        status, rows = _simulate(run, tmp, reach_tol, T_ud)
        atomic_write_csv(pd.DataFrame([{**run.columns(), **r} for r in rows]), tmp / "metrics.csv")
        if final.exists() or not parent_alive():  # a duplicate finished first / orphaned
            shutil.rmtree(tmp, ignore_errors=True)
            return "skipped"
        os.replace(tmp, final)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    return status


def _simulate(
    run: RunSpec, tmp: Path, reach_tol: float, T_ud: float
) -> tuple[str, list[dict[str, Any]]]:
    from acc_sumo.sumo.loop import run_scenario
    from acc_sumo.sumo.scenario import parse_scenario

    meta = {
        "run_id": run.run_id,
        "controller": run.controller,
        "seed": run.seed,
        "axes": dict(run.axes),
        "scenario": run.scenario,
    }
    atomic_write_text(tmp / "run.json", json.dumps(meta, indent=1, default=str))
    status = "ok"
    try:
        spec = parse_scenario(run.scenario, run.base_dir)
        res = run_scenario(spec, tmp)
        if res.error is not None:
            status = "error"
            atomic_write_text(tmp / "error.txt", res.error)
        controlled = run.controlled
        rows, network = _measure(
            run, spec, res.trace(), res.events(), res.tripinfo_path, reach_tol, T_ud
        )
        if not rows:
            raise RuntimeError(f"no trace rows for driver {controlled!r}")
        if network:
            atomic_write_csv(
                pd.DataFrame([{**run.columns(), **r} for r in network]), tmp / "network.csv"
            )
        for r in rows:
            r["run_status"], r["error"] = status, res.error or ""
            r["wall_time_s"] = res.wall_time_s
            r["metrics_version"] = METRICS_VERSION
    except OSError as err:
        if err.errno in _FATAL_ERRNO:
            raise
        status, rows = "error", _error_rows(err, tmp)
    except Exception as err:  # one failing run is recorded, the batch goes on
        status, rows = "error", _error_rows(err, tmp)
    return status, rows


def _measure(
    run: RunSpec,
    spec: Any,
    trace: pd.DataFrame,
    events: pd.DataFrame,
    tripinfo: Path | None,
    reach_tol: float,
    T_ud: float,
) -> tuple[list[dict[str, Any]], list[dict[str, Any]]]:
    """A run's metrics rows and, with a tripinfo, its network rows (per role)."""
    rows = run_metrics(trace, events, spec, run.controlled, reach_tol=reach_tol, T_ud=T_ud)
    if tripinfo is None or not tripinfo.is_file():
        return rows, []
    from acc_sumo.sumo.outputs import merge_trips, read_tripinfo, run_totals

    ctrl = trace.loc[trace["driver"] == run.controlled, "vehicle"].astype(str).unique()
    rows = merge_trips(rows, read_tripinfo(tripinfo), ctrl)
    counts = vehicle_event_metrics(events)
    for r in rows:  # SUMO's vehicles: their collisions and teleports (no trace of theirs)
        if r["role"] == "sumo":
            c = counts.get(str(r["vehicle"])) or no_events()
            r["collisions"], r["teleports"] = c["collisions"], c["teleports"]
            r["junction_collisions"] = c["junction_collisions"]
    return rows, run_totals(pd.DataFrame(rows), float(spec.horizon), events)


#: file-system errors that no later run can escape: the batch stops
_FATAL_ERRNO = (errno.ENOSPC, errno.EDQUOT, errno.EROFS)


def _error_rows(err: BaseException, tmp: Path) -> list[dict[str, Any]]:
    atomic_write_text(tmp / "error.txt", traceback.format_exc())
    return [{"vehicle": "", "run_status": "error", "error": f"{type(err).__name__}: {err}"}]


def record_failure(run: RunSpec, out_root: Path, reason: str) -> bool:
    """Record ``run`` as failed with ``reason`` (when its worker died, or a file system
    error stopped it) so that metrics.csv lists it and a rerun retries it. Returns False
    when even that could not be written (e.g. the disk is full)."""
    runs_dir = out_root / "runs"
    tmp = runs_dir / f".{run.run_id}.tmp-{os.getpid()}-{uuid.uuid4().hex[:8]}"
    row = {**run.columns(), "vehicle": "", "run_status": "error", "error": reason}
    try:
        tmp.mkdir(parents=True)
        atomic_write_text(tmp / "error.txt", reason + "\n")
        atomic_write_csv(pd.DataFrame([row]), tmp / "metrics.csv")
        _discard(runs_dir / run.run_id)
        os.replace(tmp, runs_dir / run.run_id)
    except OSError:
        shutil.rmtree(tmp, ignore_errors=True)
        return False
    return True


def _discard(folder: Path) -> None:
    """Remove a run folder (renamed first, so a reader never sees half of it)."""
    if folder.exists():
        gone = folder.with_name(f".{folder.name}.tmp-old-{uuid.uuid4().hex[:8]}")
        os.replace(folder, gone)
        shutil.rmtree(gone, ignore_errors=True)


def _failed(run_dir: Path) -> bool:
    """A finished run whose metrics say it failed (a rerun retries it)."""
    try:
        status = pd.read_csv(run_dir / "metrics.csv", usecols=["run_status"])["run_status"]
    except (OSError, ValueError, pd.errors.ParserError):
        return True
    return bool((status != "ok").any())


def _local(
    todo: Sequence[RunSpec],
    out: Path,
    workers: int,
    spec: ExperimentSpec,
    tick: Callable[[str], None],
    intr: Interrupts,
    pools: list[ProcessPoolExecutor],
    runner_fn: Callable[[RunSpec, str, float, float], str] = execute_run,
) -> None:
    """Run ``todo`` in-process (``workers == 1``) or in a pool of spawned workers.

    A worker that dies (segfault, out of memory, killed) breaks the pool and every run in
    it. The runs that were in flight (their temporary folders are left behind) become
    suspects and are run again one at a time, each in a pool of its own; a suspect whose
    worker dies again is recorded as failed with the reason. The other runs go on at full
    width, so one bad run costs one failure, not the batch.
    """
    if workers <= 1:
        for run in todo:
            if intr.stop.is_set():
                break
            tick(_guarded(run, out, spec, intr))
        return
    ctx = mp.get_context("spawn")  # one fresh interpreter per worker (one libsumo each)
    pending, suspects = list(todo), list[RunSpec]()
    runs_dir = out / "runs"
    while (pending or suspects) and not intr.stop.is_set():
        solo = bool(suspects)
        batch = [suspects.pop(0)] if solo else pending
        if not solo:
            pending = []
        pool = ProcessPoolExecutor(
            max_workers=1 if solo else min(workers, len(batch)),
            mp_context=ctx,
            initializer=worker_init,
            initargs=(os.getpid(),),
        )
        pools.append(pool)
        try:
            broken = _drain(pool, batch, out, spec, tick, intr, runner_fn)
        finally:
            pool.shutdown(wait=True, cancel_futures=True)
            pools.remove(pool)
        if not broken:
            continue
        in_flight = set()
        for stale in runs_dir.glob(".*.tmp-*"):
            in_flight.add(stale.name[1:].split(".tmp-")[0])
            shutil.rmtree(stale, ignore_errors=True)
        left = [r for r in batch if not (runs_dir / r.run_id / "metrics.csv").is_file()]
        if solo:
            record_failure(batch[0], out, f"its worker process died while running it ({broken})")
            tick("error")
            continue
        suspects += [r for r in left if r.run_id in in_flight]
        pending += [r for r in left if r.run_id not in in_flight]
        print(
            f"\na worker died ({broken}); {len(suspects)} runs in flight are run again one "
            f"at a time, {len(pending)} others go on",
            file=sys.stderr,
        )


def _drain(
    pool: ProcessPoolExecutor,
    batch: Sequence[RunSpec],
    out: Path,
    spec: ExperimentSpec,
    tick: Callable[[str], None],
    intr: Interrupts,
    runner_fn: Callable[[RunSpec, str, float, float], str],
) -> str:
    """Submit ``batch`` and wait for it; returns the reason if the pool broke, else ""."""
    futs = {pool.submit(runner_fn, r, str(out), spec.reach_tol, spec.T_ud): r for r in batch}
    not_done: set[Future[str]] = set(futs)
    cancelled, broken = False, ""
    while not_done:
        done, not_done = wait(not_done, timeout=0.2, return_when=FIRST_COMPLETED)
        for f in done:
            if f.cancelled():
                continue
            try:
                tick(f.result())
            except BrokenProcessPool as err:
                broken = f"{type(err).__name__}: {err}"
            except OSError as err:
                tick(_fs_failure(futs[f], out, err, intr))
        if intr.stop.is_set() and not cancelled:
            for f in not_done:
                f.cancel()
            cancelled = True
    return broken


def _guarded(run: RunSpec, out: Path, spec: ExperimentSpec, intr: Interrupts) -> str:
    try:
        return execute_run(run, str(out), spec.reach_tol, spec.T_ud)
    except OSError as err:
        return _fs_failure(run, out, err, intr)


def _fs_failure(run: RunSpec, out: Path, err: OSError, intr: Interrupts) -> str:
    """A file-system error ended ``run``: record it; stop the batch if no run can go on."""
    reason = f"file system error: {type(err).__name__}: {err}"
    recorded = record_failure(run, out, reason)
    if err.errno in _FATAL_ERRNO and not intr.stop.is_set():
        intr.stop.set()
        intr.signal_name = "file system"
        print(
            f"\n{reason}: stopping the batch{'' if recorded else ' (could not record it)'}; "
            "make room and run the same command again to resume",
            file=sys.stderr,
        )
    return "error"


def _dask(
    todo: Sequence[RunSpec],
    out: Path,
    workers: int,
    spec: ExperimentSpec,
    tick: Callable[[str], None],
    scheduler: str | None,
    intr: Interrupts,
) -> None:
    try:
        from distributed import Client, LocalCluster
        from distributed import as_completed as dask_completed
    except ImportError as err:  # pragma: no cover - dependency declared
        raise ConfigError("--executor dask needs the 'distributed' package") from err
    cluster = None
    if scheduler is None:
        cluster = LocalCluster(
            n_workers=workers, threads_per_worker=1, processes=True, dashboard_address=None
        )
        client = Client(cluster)
    else:
        client = Client(scheduler)
    try:
        futs = client.map(
            execute_run,
            list(todo),
            out_root=str(out),
            reach_tol=spec.reach_tol,
            T_ud=spec.T_ud,
            pure=False,
        )
        for f in dask_completed(futs):
            tick(f.result())
            if intr.stop.is_set():
                client.cancel(futs)
                break
    finally:
        client.close()
        if cluster is not None:
            cluster.close()


def run_experiment(
    spec: ExperimentSpec,
    out_dir: Path | str,
    *,
    workers: int | None = None,
    executor: str = "local",
    scheduler: str | None = None,
    progress: bool = True,
) -> pd.DataFrame:
    """Run every run of ``spec`` not yet finished in ``out_dir``; write the outputs.

    Returns the metrics table (also written to ``out_dir/metrics.csv``).
    """
    check_choice("executor", executor, EXECUTORS)
    if scheduler is not None and executor != "dask":
        raise ConfigError("--scheduler needs --executor dask")
    n_workers = workers if workers is not None else (os.cpu_count() or 1)
    if n_workers < 1:
        raise ConfigError(f"workers must be >= 1, got {n_workers}")
    out = Path(out_dir)
    runs_dir = out / "runs"
    pools: list[ProcessPoolExecutor] = []
    with OutputLock(out), Interrupts(on_hard=lambda: _kill_workers(pools)) as intr:
        runs_dir.mkdir(parents=True, exist_ok=True)
        for stale in runs_dir.glob(".*.tmp-*"):  # left by a killed batch
            shutil.rmtree(stale, ignore_errors=True)
        runs = expand(spec)
        atomic_write_text(out / "spec.toml", dumps_toml(_resolved(spec)))
        atomic_write_csv(pd.DataFrame([r.columns() for r in runs]), out / "runs.csv")
        retry = [
            r
            for r in runs
            if (runs_dir / r.run_id / "metrics.csv").is_file() and _failed(runs_dir / r.run_id)
        ]
        for r in retry:  # failed before: run again
            _discard(runs_dir / r.run_id)
        todo = [r for r in runs if not (runs_dir / r.run_id / "metrics.csv").is_file()]
        width = min(n_workers, max(len(todo), 1)) if executor == "local" else n_workers
        if progress and (len(todo) < len(runs) or retry):
            print(
                f"{len(runs) - len(todo)} of {len(runs)} runs already finished (same hash): "
                f"skipped; {len(retry)} failed runs retried",
                file=sys.stderr,
            )
        bar = Progress(len(runs), done=len(runs) - len(todo), workers=width, enabled=progress)
        try:
            if executor == "local":
                _local(todo, out, width, spec, bar.tick, intr, pools)
            else:
                _dask(todo, out, n_workers, spec, bar.tick, scheduler, intr)
        finally:
            bar.close()
        metrics = collect(out, runs, spec.reach_tol, spec.T_ud, axes=spec.axes)
        if intr.stop.is_set():
            n_done = sum((runs_dir / r.run_id / "metrics.csv").is_file() for r in runs)
            raise Interrupted(
                f"{intr.signal_name}: stopped with {n_done} of {len(runs)} runs finished; "
                f"{out / 'metrics.csv'} holds them. Run the same command again to resume "
                "(finished runs are skipped, failed ones retried)."
            )
    return metrics


def _kill_workers(pools: list[ProcessPoolExecutor]) -> None:
    for pool in list(pools):
        for proc in list(getattr(pool, "_processes", {}).values()):
            try:
                proc.kill()
            except (OSError, AttributeError):
                pass


def _resolved(spec: ExperimentSpec) -> dict[str, Any]:
    raw = {k: v for k, v in spec.raw.items() if k != "scenario_file"}
    raw["scenario"] = dict(spec.scenario)
    raw["controllers"] = dict(spec.controllers)  # presets resolved to kind and options
    return raw


def _stale(df: pd.DataFrame) -> bool:
    """A finished run measured by an older definition of the metrics (and not failed)."""
    if "metrics_version" not in df.columns:
        return bool((df.get("run_status", pd.Series(["ok"])) == "ok").any())
    ok = df["run_status"] == "ok"
    return bool((df.loc[ok, "metrics_version"] != METRICS_VERSION).any())


def _remeasure(
    run: RunSpec, run_dir: Path, old: pd.DataFrame, reach_tol: float, T_ud: float
) -> pd.DataFrame:
    """Recompute a finished run's metrics from its trace and events (no simulation)."""
    from acc_sumo.sumo.outputs import TRIPINFO_FILE
    from acc_sumo.sumo.scenario import parse_scenario
    from acc_sumo.sumo.trace import read_events, read_trace

    spec = parse_scenario(run.scenario, run.base_dir)
    rows, network = _measure(
        run,
        spec,
        read_trace(run_dir / "trace.parquet"),
        read_events(run_dir / "events.csv"),
        run_dir / TRIPINFO_FILE if spec.outputs.tripinfo else None,
        reach_tol,
        T_ud,
    )
    if network:
        atomic_write_csv(
            pd.DataFrame([{**run.columns(), **r} for r in network]), run_dir / "network.csv"
        )
    keep = old.set_index("vehicle")[["run_status", "error", "wall_time_s"]]
    for r in rows:
        for col in ("run_status", "error", "wall_time_s"):
            r[col] = keep.loc[r["vehicle"], col] if r["vehicle"] in keep.index else None
        r["metrics_version"] = METRICS_VERSION
    df = pd.DataFrame([{**run.columns(), **r} for r in rows])
    atomic_write_csv(df, run_dir / "metrics.csv")
    return pd.read_csv(run_dir / "metrics.csv", keep_default_na=True, dtype={"vehicle": str})


def collect(
    out: Path,
    runs: Iterable[RunSpec],
    reach_tol: float = 0.1,
    T_ud: float = 10.0,
    *,
    axes: Sequence[Axis] = (),
) -> pd.DataFrame:
    """Concatenate finished runs' metrics (in expansion order); write metrics/summary CSV.

    A run measured by an older version of :mod:`acc_sumo.metrics` is measured again from
    its trace and events (``METRICS_VERSION``), so that every row obeys the same
    definitions; nothing is simulated again. Every table written gets its units sidecar
    (``metrics.units.csv``, ...: :mod:`acc_sumo.acc.units`); ``axes`` (the experiment's)
    describe the axis columns.
    """
    runs = list(runs)
    frames, network = [], []
    for r in runs:
        path = out / "runs" / r.run_id / "metrics.csv"
        if path.is_file():  # vehicle ids are text, also SUMO's numeric ones ("0", "1")
            df = pd.read_csv(path, keep_default_na=True, dtype={"vehicle": str})
            if _stale(df):
                df = _remeasure(r, path.parent, df, reach_tol, T_ud)
            frames.append(df)
            if (path.parent / "network.csv").is_file():
                network.append(pd.read_csv(path.parent / "network.csv", keep_default_na=True))
    both = _in_table_order(pd.concat(frames, ignore_index=True) if frames else pd.DataFrame())
    timing = [c for c in TIMING_COLUMNS if c in both.columns]
    keys = [c for c in ("run_id", "controller", "vehicle") if c in both.columns]
    ax = _axis_units(runs, axes)
    tables = [(both[keys + timing], "timings")]
    metrics = both.drop(columns=timing)
    summary = summarise(metrics)
    tables += [(metrics, "metrics"), (summary, "summary")]
    if network:
        from acc_sumo.sumo.outputs import summarise_network

        net = pd.concat(network, ignore_index=True)
        tables += [(net, "network"), (summarise_network(net), "network_summary")]
    for df, kind in tables:
        atomic_write_csv(df, out / f"{kind}.csv")
        write_units(out / f"{kind}.csv", df.columns, kind, ax)
    if (out / "runs.csv").is_file():
        write_units(out / "runs.csv", pd.read_csv(out / "runs.csv", nrows=0).columns, "runs", ax)
    return metrics


def _axis_units(runs: Sequence[RunSpec], axes: Sequence[Axis]) -> dict[str, tuple[str, str]]:
    """Axis column -> (unit, description): from the experiment's axes (their paths into
    the scenario), else a bare "experiment axis" for the axis names the runs carry."""
    out = {a.name: axis_column(a.path, a.values) for a in axes}
    for r in runs:
        for name in r.axes:
            out.setdefault(name, ("", f"experiment axis {name!r} (its path was not given)"))
    return out


def _in_table_order(df: pd.DataFrame) -> pd.DataFrame:
    """The run columns (up to ``vehicle``), then the metric columns in the order of
    :data:`acc_sumo.acc.schema.METRIC_COLUMNS`, then the rest (status, version): runs
    whose rows have different columns (e.g. SUMO's trips only) concatenate in one order."""
    if "vehicle" not in df.columns:
        return df
    cols = list(df.columns)
    head = cols[: cols.index("vehicle")]
    known = [c for c in METRIC_COLUMNS if c in df.columns and c not in head]
    rest = [c for c in cols if c not in head and c not in known]
    return df[head + known + rest]
