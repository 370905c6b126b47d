"""What the franka_control loop reports about itself: cycle periods, late cycles, reflexes, memory.

The loop thread calls :meth:`LoopStats.record` once per cycle (two stores into preallocated
arrays, no allocation); another thread calls :meth:`LoopStats.summary` to get the figures of the
cycles since its previous call and of the whole run.  The node publishes the summary as JSON
text on ``/franka_control/loop_stats`` (std_msgs/String) once per wall second, which is what
``make bench`` (the flood benchmark), the soak and the fault suite read.
"""

from __future__ import annotations

import json
import os
import threading
import time

import numpy as np

#: Periods kept for one summary window: a minute of cycles at 1 kHz.
DEFAULT_WINDOW = 60_000
#: Histogram of the window's periods: bins of HIST_BIN_MS, the last one holds everything longer.
HIST_BIN_MS = 0.01
HIST_BINS = 501


def rss_kb(pid: int | str = "self") -> int:
    """Resident set size of a process (kB) from /proc; 0 where /proc is not available."""
    try:
        with open(f"/proc/{pid}/status") as fh:
            for line in fh:
                if line.startswith("VmRSS:"):
                    return int(line.split()[1])
    except (OSError, ValueError, IndexError):
        pass
    return 0


class LoopStats:
    """Period record of the control loop (periods in seconds in, milliseconds out).

    Writes and reads come from different threads without a lock: the reader copies the window
    and may see one cycle more or less than exactly ``cycles``; the figures are statistics, so
    that is fine, and the loop never waits.
    """

    def __init__(self, window: int = DEFAULT_WINDOW):
        if window < 1:
            raise ValueError(f"window must be >= 1 cycle, got {window!r}")
        self._periods = np.zeros(int(window))
        self._n = 0  # cycles recorded since start
        self._late = 0  # cycles with robot milliseconds stepped without a command
        self._lost = 0  # those milliseconds
        self._read_n = 0  # _n at the previous summary
        self._read_late = 0
        self._read_lost = 0
        self._max_all = 0.0
        self.time = 0.0  # loop time of the last cycle (s)

    def record(self, time: float, period: float, missed: int = 0) -> None:
        """Loop thread, once per cycle."""
        self._periods[self._n % self._periods.size] = period
        self._n += 1
        self.time = time
        if missed:
            self._late += 1
            self._lost += missed

    @property
    def cycles(self) -> int:
        return self._n

    def summary(self, extra: dict | None = None) -> dict:
        """Figures of the cycles since the previous call (``window_*``) and since start."""
        n, late, lost = self._n, self._late, self._lost
        count = min(n - self._read_n, self._periods.size)
        out = {"time": self.time, "cycles": n, "late_cycles": late, "lost_packets": lost,
               "window_cycles": count, "window_late_cycles": late - self._read_late,
               "window_lost_packets": lost - self._read_lost}
        if count > 0:
            end = n % self._periods.size
            idx = np.arange(end - count, end) % self._periods.size
            p = self._periods[idx] * 1e3
            pmax = float(p.max())
            self._max_all = max(self._max_all, pmax)
            out["window_period_ms"] = {"p50": float(np.percentile(p, 50)), "p99": float(np.percentile(p, 99)),
                                       "max": pmax, "mean": float(p.mean())}
            bins = np.bincount(np.minimum((p / HIST_BIN_MS).astype(np.int64), HIST_BINS - 1), minlength=HIST_BINS)
            out["window_hist"] = {str(i): int(c) for i, c in enumerate(bins) if c}
        out["max_period_ms"] = self._max_all
        self._read_n, self._read_late, self._read_lost = n, late, lost
        if extra:
            out.update(extra)
        return out


def merge_hist(summaries) -> np.ndarray:
    """The period histograms of several summaries added up (counts per HIST_BIN_MS bin)."""
    total = np.zeros(HIST_BINS, dtype=np.int64)
    for s in summaries:
        for k, c in (s.get("window_hist") or {}).items():
            total[int(k)] += int(c)
    return total


def hist_percentile(hist: np.ndarray, q: float) -> float:
    """The q-th percentile (0..100) of a merged histogram, in ms (upper edge of its bin); NaN if empty."""
    n = int(hist.sum())
    if n == 0:
        return float("nan")
    rank = q / 100.0 * n
    k = int(np.searchsorted(np.cumsum(hist), max(rank, 1), side="left"))
    return (k + 1) * HIST_BIN_MS


def encode(summary: dict) -> str:
    return json.dumps(summary, sort_keys=True)


def decode(text: str) -> dict:
    """The summary published on loop_stats (ValueError if it is not one)."""
    data = json.loads(text)
    if not isinstance(data, dict) or "cycles" not in data:
        raise ValueError(f"not a loop_stats summary: {text[:80]!r}")
    return data


def process_summary() -> dict:
    """Memory and CPU time (s, all threads) of this process."""
    return {"rss_kb": rss_kb(), "pid": os.getpid(), "cpu_s": time.process_time()}


class GcWatch:
    """The garbage collector's collections, timed through ``gc.callbacks``: a collection runs in
    whichever thread allocates and holds the interpreter lock throughout, so a long one stalls the
    loop whichever thread it runs in.  :meth:`window` gives, since the previous call, how many
    collections ran, how many of them were of the oldest generation, and the longest (ms)."""

    def __init__(self, now=time.perf_counter):
        self._now = now
        self._start = None
        self._count = self._gen2 = 0
        self._max_ms = 0.0
        self._lock = threading.Lock()

    def install(self) -> GcWatch:
        import gc

        if self._callback not in gc.callbacks:
            gc.callbacks.append(self._callback)
        return self

    def uninstall(self) -> None:
        import gc

        if self._callback in gc.callbacks:
            gc.callbacks.remove(self._callback)

    def _callback(self, phase: str, info: dict) -> None:
        if phase == "start":
            self._start = self._now()
            return
        if self._start is None:
            return
        ms = (self._now() - self._start) * 1e3
        self._start = None
        with self._lock:
            self._count += 1
            self._gen2 += info.get("generation") == 2
            self._max_ms = max(self._max_ms, ms)

    def window(self) -> dict:
        with self._lock:
            out = {"gc_collections": self._count, "gc_gen2": self._gen2, "gc_max_ms": round(self._max_ms, 3)}
            self._count = self._gen2 = 0
            self._max_ms = 0.0
        return out
