"""What a batch tells a person on the console: a progress bar and small aligned tables.

:class:`Progress` counts finished runs of a batch of ``total`` runs executed by ``workers``
processes, from the moment the batch starts (``0/N`` is shown at once), on standard error:

- **on a terminal** one line redrawn in place (``\\r``), refreshed every second by a
  daemon thread so that the elapsed time moves while the first runs are still going;
- **elsewhere** (a log file, a pipe, a CI log) one complete line per update, at most one
  per ``interval`` seconds (10 s) plus one per tenth of the batch and the last one, so
  that a log of a long batch has a few dozen lines, never one line of piled-up ``\\r``.

ETA. Let ``t`` be the elapsed time, ``k`` the runs finished by this batch (runs skipped
because an earlier call finished them do not count: they cost nothing), ``w`` the workers
and ``r = total - done`` the runs left. Nothing is said before the first run finishes
(``k = 0``): no estimate exists. The mean run duration is estimated as

    d = t w / max(k, w)

While the first wave is running (``k < w``) every worker has been busy since the start, so
a run lasts about ``t`` (``d = t``); afterwards ``w`` workers have spent ``w t`` seconds on
``k`` runs (``d = w t / k``). The runs left then take ``r d / min(w, r)`` seconds: with
``k >= w`` and ``r >= w`` that is the familiar ``r t / k``. The usual rate estimate
``r t / k`` alone is ``w`` times too long at the first finish (one run done after one run
duration, although ``w`` were going at once).

:func:`describe` renders a result record (a mapping such as a study's summary) as a title
and an aligned ``name  value`` table; :func:`format_duration` writes seconds for a person.
"""

from __future__ import annotations

import math
import shutil
import sys
import threading
import time
from collections.abc import Callable, Mapping, Sequence
from typing import Any, TextIO

__all__ = ["Progress", "aligned", "describe", "format_duration", "format_value"]


def format_duration(seconds: float) -> str:
    """``"42 s"``, ``"3 min 05 s"``, ``"2 h 07 min"`` (rounded to whole seconds)."""
    s = max(0, round(seconds))
    if s < 60:
        return f"{s} s"
    if s < 3600:
        return f"{s // 60} min {s % 60:02d} s"
    return f"{s // 3600} h {s % 3600 // 60:02d} min"


def format_value(value: Any, *, max_items: int = 8) -> str:
    """One value for a person: yes/no, 4 significant digits, lists joined by commas."""
    if value is None:
        return "-"
    if isinstance(value, bool):
        return "yes" if value else "no"
    if isinstance(value, float):
        return "nan" if math.isnan(value) else f"{value:.4g}"
    if isinstance(value, Mapping):
        return ", ".join(f"{k} {format_value(v)}" for k, v in value.items()) or "none"
    if isinstance(value, list | tuple):
        items = [format_value(v) for v in value[:max_items]]
        more = len(value) - max_items
        return ", ".join(items) + (f", ... ({more} more)" if more > 0 else "") or "none"
    return str(value)


def aligned(rows: Sequence[tuple[str, str]], indent: str = "  ") -> str:
    """Rows of ``(name, value)`` as lines with the values in one column."""
    width = max((len(n) for n, _ in rows), default=0)
    return "\n".join(f"{indent}{n.ljust(width)}  {v}".rstrip() for n, v in rows)


def describe(title: str, record: Mapping[str, Any]) -> str:
    """``title`` and an aligned table of ``record`` (its keys as written: the names of the
    same values in the files, e.g. ``summary.json``).

    A nested mapping becomes an indented block of its own; a list of mappings (e.g. one
    record per agent) one block per item, named by its ``name`` when it has one.
    """
    lines, rows = [title], list[tuple[str, str]]()

    def flush() -> None:
        if rows:
            lines.append(aligned(rows))
            rows.clear()

    for key, value in record.items():
        name = str(key)
        blocks = value if isinstance(value, list) and value else [value]
        if all(isinstance(b, Mapping) for b in blocks) and len(blocks) <= 12:
            for i, b in enumerate(blocks):
                flush()
                label = f"{name} {b.get('name', i + 1)}" if len(blocks) > 1 else name
                lines.append(f"  {label}:")
                inner = [(str(k), format_value(v)) for k, v in b.items() if k != "name"]
                lines.append(aligned(inner, indent="    "))
        elif all(isinstance(b, Mapping) for b in blocks):
            rows.append((name, f"{len(blocks)} rows"))
        else:
            rows.append((name, format_value(value)))
    flush()
    return "\n".join(lines)


class Progress:
    """The progress of a batch of ``total`` runs (see the module docstring).

    Args:
        total: runs of the batch, those already finished included.
        done: runs already finished before this call (skipped; shown as done, no ETA weight).
        workers: processes running at once (for the ETA).
        enabled: False: count only, print nothing.
        stream: where to write (default ``sys.stderr``); a terminal when ``isatty()``.
        interval: [s] least time between two lines off a terminal.
        refresh: [s] redraw period on a terminal (0: no thread, redraw on ticks only).
        clock: monotonic seconds (tests pass a fake one).
    """

    def __init__(
        self,
        total: int,
        *,
        done: int = 0,
        workers: int = 1,
        enabled: bool = True,
        stream: TextIO | None = None,
        interval: float = 10.0,
        refresh: float = 1.0,
        clock: Callable[[], float] = time.monotonic,
    ) -> None:
        self.total, self.done, self.skipped, self.failed = total, done, done, 0
        self.workers, self.enabled = max(1, workers), enabled
        self.stream = stream if stream is not None else sys.stderr
        self.interval, self.clock = interval, clock
        self.tty = bool(getattr(self.stream, "isatty", lambda: False)())
        self.t0 = clock()
        self._last_line, self._decile, self._pending = -math.inf, self._tenth(), False
        self._lock, self._stop = threading.Lock(), threading.Event()
        self._thread: threading.Thread | None = None
        if not enabled:
            return
        self._draw(force=True)
        if self.tty and refresh > 0:
            self._thread = threading.Thread(target=self._refresh, args=(refresh,), daemon=True)
            self._thread.start()

    def _tenth(self) -> int:
        return 10 * self.done // max(self.total, 1)

    def eta(self) -> float | None:
        """[s] time left, or None before the first run of this batch finished."""
        k, left = self.done - self.skipped, self.total - self.done
        if k <= 0:
            return None
        if left <= 0:
            return 0.0
        w = self.workers
        d = (self.clock() - self.t0) * w / max(k, w)
        return left * d / min(w, left)

    def line(self) -> str:
        """The current state in words (the log form; the terminal form adds a bar)."""
        pct = 100 * self.done // max(self.total, 1)
        eta = self.eta()
        parts = [
            f"runs {self.done}/{self.total} ({pct} %)",
            f"{self.failed} failed" if self.failed else "",
            f"{self.skipped} skipped" if self.skipped else "",
            f"elapsed {format_duration(self.clock() - self.t0)}",
            "ETA after the first run" if eta is None else f"ETA {format_duration(eta)}",
        ]
        return ", ".join(p for p in parts if p)

    def _draw(self, force: bool = False) -> None:
        with self._lock:
            now = self.clock()
            if self.tty:
                cols = shutil.get_terminal_size((80, 24)).columns - 1
                text = self.line()
                width = max(10, min(30, cols - len(text) - 3))
                fill = width * self.done // max(self.total, 1)
                shown = f"[{'#' * fill}{'-' * (width - fill)}] {text}"[:cols]
                print("\r" + shown.ljust(cols), end="", file=self.stream, flush=True)
                return
            tenth = self._tenth()
            due = now - self._last_line >= self.interval or tenth > self._decile
            if force or due or self.done >= self.total:
                print(self.line(), file=self.stream, flush=True)
                self._last_line, self._decile, self._pending = now, tenth, False
            else:
                self._pending = True

    def _refresh(self, period: float) -> None:
        while not self._stop.wait(period):
            self._draw()

    def tick(self, status: str) -> None:
        """One run finished with ``status`` (``"ok"``, ``"error"``, ``"skipped"``)."""
        self.done += 1
        self.failed += status == "error"
        if self.enabled:
            self._draw()

    def close(self) -> None:
        """Stop the refresh; end the terminal line, or write the last state to a log."""
        self._stop.set()
        if self._thread is not None:
            self._thread.join()
        if not self.enabled:
            return
        if self.tty:
            self._draw()
            print(file=self.stream, flush=True)
        elif self._pending:
            self._draw(force=True)
