"""Absolute-deadline periodic clock for the 1 kHz worker loop, and the process real-time policy.

Conventions:
- All times are ``time.monotonic_ns()`` nanoseconds (CLOCK_MONOTONIC, system wide on Linux, so
  comparable between processes).
- Deadlines lie on a fixed grid ``anchor_ns + k * period_ns``; the clock never drifts.
- The wait is hybrid: ``clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME)`` (libc via ctypes) until
  ``deadline - spin_ns``, then a busy spin up to the deadline. Sleeping the bulk keeps CPU use low,
  which matters under SCHED_FIFO: a long pure spin hits RT throttling (measured: a 48 ms stall).
- Overrun rule: when ``wait()`` is called after its deadline by less than one period it returns
  at once with that lateness (a late step, no skip). When it is called one or more whole periods
  after its deadline, the whole periods are skipped (never executed, never caught up in a burst),
  counted in ``misses``, and the step is run against the latest grid deadline already passed, so
  the reported lateness is always less than one period at call time. The caller keeps its
  simulation time locked to wall time by advancing its step index by ``1 + skipped_periods``.
"""

from __future__ import annotations

import contextlib
import ctypes
import ctypes.util
import errno
import gc
import os
import time
from collections.abc import Callable

DEFAULT_SPIN_NS = 150_000  # spin the last 150 us: covers the 50 us SCHED_OTHER timer slack + wakeup
SPIN_PERIOD_FRACTION = 0.15  # at short periods the spin is at most this part of the period
CLOCK_MONOTONIC = 1  # <time.h> clock id on Linux
TIMER_ABSTIME = 1  # <time.h> flag: the timespec is an absolute time
NS_PER_S = 1_000_000_000
MCL_CURRENT = 1  # <sys/mman.h>: lock the pages mapped now
MCL_FUTURE = 2  # <sys/mman.h>: lock the pages mapped from now on


class _Timespec(ctypes.Structure):
    _fields_ = [("tv_sec", ctypes.c_long), ("tv_nsec", ctypes.c_long)]


def _load_libc() -> ctypes.CDLL | None:
    try:
        return ctypes.CDLL(ctypes.util.find_library("c") or "libc.so.6", use_errno=True)
    except OSError:
        return None


_LIBC = _load_libc()
_CLOCK_NANOSLEEP = getattr(_LIBC, "clock_nanosleep", None) if _LIBC is not None else None


def spin_ns(period_ns: int) -> int:
    """The final spin for a loop of ``period_ns``: ``DEFAULT_SPIN_NS``, but at most
    ``SPIN_PERIOD_FRACTION`` of the period (2 kHz: 75 us). A SCHED_FIFO task spinning 150 us of
    every 500 us period plus its work came near the kernel's 95 % real-time budget and was
    throttled for 50 ms (measured at 2 kHz)."""
    return min(DEFAULT_SPIN_NS, int(SPIN_PERIOD_FRACTION * period_ns))


def sleep_until_ns(deadline_ns: int) -> None:
    """Sleep until the monotonic time ``deadline_ns`` (absolute; retried on EINTR).

    Uses libc ``clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME)`` when available, otherwise a
    relative ``time.sleep`` (which may drift by the call overhead, never by accumulation since the
    deadline itself is absolute). Returns at once for a deadline already passed.
    """
    if _CLOCK_NANOSLEEP is None:
        remaining_ns = deadline_ns - time.monotonic_ns()
        if remaining_ns > 0:
            time.sleep(remaining_ns / NS_PER_S)
        return
    ts = _Timespec(deadline_ns // NS_PER_S, deadline_ns % NS_PER_S)
    while _CLOCK_NANOSLEEP(CLOCK_MONOTONIC, TIMER_ABSTIME, ctypes.byref(ts), None) == errno.EINTR:
        pass  # a signal interrupted the sleep; the deadline is absolute, so just sleep again


class PeriodicClock:
    """Fixed-period deadline clock: ``wait()`` once per step.

    ``period_ns``: step period [ns] (1 kHz -> 1_000_000). ``spin_ns``: final busy-spin span [ns],
    ``0 <= spin_ns < period_ns``. ``clock_ns`` / ``sleep_until``: time source and absolute sleep,
    replaceable in tests (a fake clock gives deterministic overruns).

    The grid is anchored by ``reset()`` or lazily by the first ``wait()`` (first deadline = one
    period after the anchor), so time spent between construction and the loop is not a miss.
    Counters: ``periods`` (wait() returns = steps run), ``misses`` (grid periods skipped in total),
    ``overruns`` (wait() calls that skipped at least one period), ``deadline_ns`` (grid deadline
    of the step just released), ``deadline_index`` (its grid index, 1 for the first step).
    """

    def __init__(
        self,
        period_ns: int,
        spin_ns: int = DEFAULT_SPIN_NS,
        *,
        clock_ns: Callable[[], int] = time.monotonic_ns,
        sleep_until: Callable[[int], None] = sleep_until_ns,
    ) -> None:
        if period_ns <= 0:
            raise ValueError(f"period_ns must be positive, got {period_ns}")
        if not 0 <= spin_ns < period_ns:
            raise ValueError(f"spin_ns must be in [0, period_ns={period_ns}), got {spin_ns}")
        self.period_ns = int(period_ns)
        self.spin_ns = int(spin_ns)
        self._clock_ns = clock_ns
        self._sleep_until = sleep_until
        self._anchor_ns: int | None = None
        self._next_ns = 0
        self.deadline_ns = 0
        self.deadline_index = 0
        self.periods = 0
        self.misses = 0
        self.overruns = 0

    def reset(self, anchor_ns: int | None = None) -> None:
        """Anchor the grid at ``anchor_ns`` (default: now) and zero the counters."""
        self._anchor_ns = self._clock_ns() if anchor_ns is None else int(anchor_ns)
        self._next_ns = self._anchor_ns + self.period_ns
        self.deadline_ns = self._anchor_ns
        self.deadline_index = 0
        self.periods = 0
        self.misses = 0
        self.overruns = 0

    @property
    def next_deadline_ns(self) -> int:
        """Grid deadline the next ``wait()`` targets [ns] (0 before the anchor is set)."""
        return self._next_ns

    def wait(self) -> tuple[int, int]:
        """Block until the next deadline; return ``(lateness_ns, skipped_periods)``.

        ``lateness_ns >= 0`` is the release time minus the grid deadline of this step.
        ``skipped_periods`` whole periods were skipped before this step (see module docstring).
        """
        clock_ns = self._clock_ns
        if self._anchor_ns is None:
            self.reset()
        deadline = self._next_ns
        now = clock_ns()
        skipped = 0
        if now >= deadline + self.period_ns:
            skipped = (now - deadline) // self.period_ns
            deadline += skipped * self.period_ns
            self.misses += skipped
            self.overruns += 1
        elif now < deadline:
            wake_ns = deadline - self.spin_ns
            if now < wake_ns:
                self._sleep_until(wake_ns)
            now = clock_ns()
            while now < deadline:
                now = clock_ns()
        self.periods += 1
        self.deadline_index += 1 + skipped
        self.deadline_ns = deadline
        self._next_ns = deadline + self.period_ns
        return now - deadline, skipped


def _describe(exc: BaseException) -> str:
    return f"{type(exc).__name__}: {exc}"


def _apply_affinity(cpu: int) -> str | None:
    if not hasattr(os, "sched_setaffinity"):
        return "sched_setaffinity not available on this platform"
    # no check against the current affinity: isolcpus= or a unit's CPUAffinity= keep the
    # worker's CPU out of every process's set, and only sched_setaffinity can move it there
    try:
        os.sched_setaffinity(0, {cpu})
    except OSError as exc:
        allowed = sorted(os.sched_getaffinity(0))
        return f"cpu {cpu}: {_describe(exc)} (allowed now: {allowed})"
    return None


def _apply_fifo(priority: int) -> str | None:
    if not hasattr(os, "sched_setscheduler"):
        return "SCHED_FIFO not available on this platform"
    low = os.sched_get_priority_min(os.SCHED_FIFO)
    high = os.sched_get_priority_max(os.SCHED_FIFO)
    if not low <= priority <= high:
        return f"priority {priority} outside the SCHED_FIFO range {low}..{high}"
    try:
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(priority))
    except OSError as exc:
        return _describe(exc)
    return None


def set_fifo_priority(tid: int, priority: int) -> str | None:
    """Run thread or process ``tid`` (a native thread id or a pid; 0: the calling thread) under
    SCHED_FIFO at ``priority``, or back under SCHED_OTHER when ``priority`` is 0. Returns None,
    or why it was refused (never raises)."""
    if not hasattr(os, "sched_setscheduler"):
        return "sched_setscheduler not available on this platform"
    try:
        if priority > 0:
            os.sched_setscheduler(tid, os.SCHED_FIFO, os.sched_param(priority))
        else:
            os.sched_setscheduler(tid, os.SCHED_OTHER, os.sched_param(0))
    except OSError as exc:
        return _describe(exc)
    return None


def _apply_mlockall() -> str | None:
    if _LIBC is None or not hasattr(_LIBC, "mlockall"):
        return "mlockall not available (no libc)"
    if _LIBC.mlockall(MCL_CURRENT | MCL_FUTURE) != 0:
        code = ctypes.get_errno()
        return f"mlockall failed: {errno.errorcode.get(code, code)} {os.strerror(code)}"
    return None


def thread_ids(pid: int = 0) -> list[int]:
    """Native ids of every thread of process ``pid`` (0: this one) now; [] when unreadable.
    Scheduling policy and affinity are per thread: setting them on a pid alone reaches only
    its main thread."""
    try:
        return [int(t) for t in os.listdir(f"/proc/{'self' if pid == 0 else pid}/task")]
    except OSError:
        return []


def keep_off_cpu(cpu: int, pid: int = 0) -> dict[int, set[int]]:
    """Move every thread of process ``pid`` (0: this one) off ``cpu``, onto the CPUs it may use
    now but that one. Returns the previous affinity of each thread moved (for
    ``restore_affinity``); empty when nothing was moved (no such CPU, or it was the only one).

    The worker's CPU then runs the worker, its idle poller and the kernel: on a kernel without
    full preemption (this VM's is ``preempt=none``) any other task there can hold the CPU in a
    long kernel section for tens of milliseconds, during which even a SCHED_FIFO worker waits.
    Never raises (a thread that ended meanwhile is skipped)."""
    if cpu < 0 or not hasattr(os, "sched_setaffinity"):
        return {}
    moved: dict[int, set[int]] = {}
    for tid in thread_ids(pid):
        try:
            before = os.sched_getaffinity(tid)
            if cpu in before and len(before) > 1:
                os.sched_setaffinity(tid, before - {cpu})
                moved[tid] = before
        except OSError:
            continue
    return moved


def restore_affinity(moved: dict[int, set[int]]) -> None:
    """Undo ``keep_off_cpu`` for the threads that still exist."""
    for tid, before in moved.items():
        with contextlib.suppress(OSError):
            os.sched_setaffinity(tid, before)


def apply_realtime_policy(cpu: int | None, fifo_priority: int | None, lock_memory: bool) -> dict:
    """Try to pin the calling process to ``cpu``, run it SCHED_FIFO at ``fifo_priority`` and lock
    its memory (mlockall current + future). ``None`` / ``False`` means "do not ask".

    Never raises. Returns ``{"applied": {item: value}, "refused": {item: reason}}`` with items
    ``"cpu"``, ``"fifo_priority"``, ``"lock_memory"``; every requested item is in exactly one of
    the two. Call it in the worker process only (it changes the calling process).
    """
    applied: dict[str, object] = {}
    refused: dict[str, str] = {}
    requests: list[tuple[str, object, Callable[[], str | None]]] = []
    if cpu is not None:
        requests.append(("cpu", cpu, lambda: _apply_affinity(int(cpu))))
    if fifo_priority is not None:
        requests.append(("fifo_priority", fifo_priority, lambda: _apply_fifo(int(fifo_priority))))
    if lock_memory:
        requests.append(("lock_memory", True, _apply_mlockall))
    for item, value, apply in requests:
        try:
            reason = apply()
        except Exception as exc:  # never raise: report the refusal instead
            reason = _describe(exc)
        if reason is None:
            applied[item] = value
        else:
            refused[item] = reason
    return {"applied": applied, "refused": refused}


def freeze_gc() -> int:
    """Collect, move every live object to the permanent generation and disable the cyclic GC
    (a full collection during a run stalled the loop 102-115 ms). Returns the frozen count.
    Call after setup, before the loop; undo with ``unfreeze_gc()`` between runs."""
    gc.collect()
    gc.freeze()
    gc.disable()
    return gc.get_freeze_count()


def unfreeze_gc() -> None:
    """Undo ``freeze_gc()``: unfreeze, re-enable the GC and collect."""
    gc.unfreeze()
    gc.enable()
    gc.collect()
