"""The virtual clock and event scheduler every emulated part runs on.

Time is an integer number of nanoseconds since the rig was built. Pending work sits in one heap
ordered by (time, priority, sequence): two events at the same instant run in priority order, and
equal priorities run in the order they were scheduled, so a run is reproducible byte for byte.

Work is either a callback (`call_at`, `call_later`) or a process: a generator that yields the number
of nanoseconds it wants to sleep (SimPy-shaped, without SimPy's event algebra, which nothing here
needs). Exceptions raised by callbacks propagate out of `run()`; nothing is swallowed.

`run()` may be called from inside a callback to bring the rest of the world up to a later instant
(the Uno does this when its sketch blocks in `delay()` or on the TWI, see
`firmware_sim/arduino/uno.py`). The nested call processes every other pending event up to that
instant and returns; the outer loop then carries on.

Two modes:
- `Simulator` (fast): no pacing; virtual time jumps from event to event.
- `RealtimeSimulator`: each event waits for its wall-clock deadline, computed from an absolute start
  so that errors do not accumulate; other threads hand in work with `post()` (a pty reader, a TCP
  connection) and the loop wakes at once to run it at the virtual time that corresponds to "now".
  How late events ran behind their deadlines is measured (`lateness`). This class is the only place
  in the emulator that reads the wall clock.
"""

from __future__ import annotations

import heapq
import threading
import time
from collections import deque
from dataclasses import dataclass
from typing import Any, Callable, Generator

NS = 1
US = 1_000
MS = 1_000_000
S = 1_000_000_000


def seconds(t_ns: int) -> float:
    """Virtual nanoseconds to seconds (for reports and plant maths)."""
    return t_ns / S


def ns(t_s: float) -> int:
    """Seconds to the nearest virtual nanosecond."""
    return int(round(t_s * S))


class Event:
    """A scheduled callback. Cancelling leaves it in the heap but makes it a no-op.

    Events are the heap's items themselves, in (time, priority, order scheduled) order: compiled,
    `__lt__` compares three machine integers, where tuples as items cost an allocation per event
    and two generic comparisons per step of the heap."""

    __slots__ = ("time", "priority", "seq", "callback", "args", "cancelled")

    def __init__(self, time_ns: int, priority: int, seq: int, callback: Callable[..., Any], args: tuple):
        self.time = time_ns
        self.priority = priority
        self.seq = seq
        self.callback = callback
        self.args = args
        self.cancelled = False

    def __lt__(self, other: "Event") -> bool:
        if self.time != other.time:
            return self.time < other.time
        if self.priority != other.priority:
            return self.priority < other.priority
        return self.seq < other.seq

    def cancel(self) -> None:
        self.cancelled = True


class Process:
    """A generator driven by the scheduler; each yielded integer is a sleep in nanoseconds."""

    __slots__ = ("sim", "gen", "event", "finished")

    def __init__(self, sim: "Simulator", gen: Generator[int, None, None]):
        self.sim = sim
        self.gen = gen
        self.event: Event | None = None
        self.finished = False

    def _resume(self) -> None:
        self.event = None
        try:
            delay = next(self.gen)
        except StopIteration:
            self.finished = True
            return
        if delay is None:
            delay = 0
        if delay < 0:
            raise ValueError(f"process slept a negative time ({delay} ns)")
        self.event = self.sim.call_later(int(delay), self._resume)

    def cancel(self) -> None:
        if self.event is not None:
            self.event.cancel()
            self.event = None
        self.gen.close()
        self.finished = True


class Simulator:
    """Fast mode: virtual time jumps straight to the next event."""

    #: True where `run()` must wait for each event's deadline (`_wait_for`)
    paced = False

    def __init__(self) -> None:
        self.now = 0
        self._heap: list[Event] = []
        self._seq = 0
        self._requested = False   # `request_stop()` since the last `run(until_request=True)` saw it

    # --- scheduling -------------------------------------------------------------------------
    def call_at(self, time_ns: int, callback: Callable[..., Any], *args: Any, priority: int = 0) -> Event:
        if time_ns < self.now:
            raise ValueError(f"cannot schedule in the past ({time_ns} ns < now {self.now} ns)")
        self._seq += 1
        ev = Event(time_ns, priority, self._seq, callback, args)
        heapq.heappush(self._heap, ev)
        return ev

    def call_later(self, delay_ns: int, callback: Callable[..., Any], *args: Any, priority: int = 0) -> Event:
        return self.call_at(self.now + delay_ns, callback, *args, priority=priority)

    def process(self, gen: Generator[int, None, None]) -> Process:
        """Start a generator process now (its first step runs as an event at the current time)."""
        proc = Process(self, gen)
        proc.event = self.call_later(0, proc._resume)
        return proc

    def request_stop(self) -> None:
        """Make a `run(..., until_request=True)` return True after the event in progress, or the next
        such run at once. For a caller whose wait ends on something an event does (bytes arriving):
        the event says so, instead of the run asking a `stop()` after every event. A bool store, so
        another thread may call it too; a paced run (`RealtimeSimulator`) waiting for a deadline sees
        it only when that wait ends (the URL handler, its one user, runs the fast simulator)."""
        self._requested = True

    def peek(self) -> int | None:
        """Time of the next live event, or None when nothing is pending."""
        heap = self._heap
        while heap and heap[0].cancelled:
            heapq.heappop(heap)
        return heap[0].time if heap else None

    # --- running ----------------------------------------------------------------------------
    def run(self, until: int | None = None, stop: Callable[[], bool] | None = None,
            until_request: bool = False, stop_every: int = 1) -> bool:
        """Run events up to and including time `until` (ns), or until `stop()` is true (asked before
        the first event and then before every `stop_every`-th), or (with `until_request`) until
        `request_stop()` has been called, which this run then clears. Runs nested in an event's
        callback without `until_request` leave a request to it.

        Returns True when `stop` or a request ended the run. When the run reaches `until`, `now` is
        set to it even if no event falls exactly there, so callers can treat `until` as "time has
        passed".
        """
        if until is not None and until < self.now:
            raise ValueError(f"run(until={until}) is before now ({self.now})")
        if stop_every < 1:
            raise ValueError(f"stop_every must be >= 1, got {stop_every}")
        heap = self._heap
        pop = heapq.heappop
        paced = self.paced
        ask = 1
        while True:
            if until_request and self._requested:
                self._requested = False
                return True
            ask -= 1
            if stop is not None and ask == 0:
                ask = stop_every
                if stop():
                    return True
            while heap and heap[0].cancelled:   # peek(), inlined: this loop is the hot path
                pop(heap)
            if not heap or (until is not None and heap[0].time > until):
                if until is None:
                    return False
                # nothing due before `until`: wait for it (real time), unless posted work
                # arrives first and may have scheduled something earlier: then look again
                if paced and not self._wait_for(until):
                    continue
                if until > self.now:
                    self.now = until
                return False
            if paced:
                if not self._wait_for(heap[0].time):
                    continue
                if heap[0].cancelled:        # posted work (while waiting) cancelled it
                    continue
            ev = pop(heap)
            self.now = ev.time
            ev.callback(*ev.args)

    def _wait_for(self, t: int) -> bool:
        """Fast mode never waits. Real time waits for `t`'s deadline; False means 'look again'."""
        return True


@dataclass
class Lateness:
    """How far behind their wall-clock deadlines events ran (real-time mode)."""

    events: int = 0
    late_events: int = 0
    max_s: float = 0.0
    total_s: float = 0.0

    def record(self, late_s: float) -> None:
        self.events += 1
        if late_s > 0.0:
            self.late_events += 1
            self.total_s += late_s
            self.max_s = max(self.max_s, late_s)

    def summary(self) -> dict[str, float | int]:
        mean = self.total_s / self.late_events if self.late_events else 0.0
        return {"events": self.events, "late_events": self.late_events,
                "max_late_ms": self.max_s * 1e3, "mean_late_ms": mean * 1e3}


class RealtimeSimulator(Simulator):
    """Real-time mode: virtual time follows the wall clock times `speed`.

    Deadlines are absolute (`start_wall + t / speed`), so a slow event makes the following ones
    late rather than shifting the whole timeline. Work posted from other threads runs at the
    virtual time corresponding to the wall clock when it is picked up, never before `now` and never
    after the next pending event.
    """

    paced = True
    #: events later than this behind their deadline count as late (scheduler jitter below it is noise)
    LATE_THRESHOLD_S = 1e-3

    def __init__(self, speed: float = 1.0) -> None:
        if not speed > 0:
            raise ValueError(f"speed factor must be positive, got {speed}")
        super().__init__()
        self.speed = speed
        self.lateness = Lateness()
        self._posted: deque[tuple[Callable[..., Any], tuple]] = deque()
        self._cond = threading.Condition()
        self._start_wall: float | None = None
        self._stopping = False

    def _wall(self) -> float:
        return time.monotonic()

    def _virtual_now(self) -> int:
        if self._start_wall is None:
            self._start_wall = self._wall() - self.now / S / self.speed
        return int((self._wall() - self._start_wall) * self.speed * S)

    def post(self, callback: Callable[..., Any], *args: Any) -> None:
        """Hand work in from another thread; the loop runs it as soon as it can (thread-safe)."""
        with self._cond:
            self._posted.append((callback, args))
            self._cond.notify()

    def stop_soon(self) -> None:
        """Ask a running loop to stop (thread-safe): `run()` then raises `StopRealtime`."""
        with self._cond:
            self._stopping = True
            self._cond.notify()

    @property
    def stopping(self) -> bool:
        return self._stopping

    def _drain_posted(self, limit_ns: int) -> bool:
        with self._cond:
            items = list(self._posted)
            self._posted.clear()
        if not items:
            return False
        self.now = max(self.now, min(self._virtual_now(), limit_ns))
        for callback, args in items:
            callback(*args)
        return True

    def _wait_for(self, t: int) -> bool:
        if self._start_wall is None:
            self._virtual_now()
        while True:
            if self._stopping:
                raise StopRealtime()
            if self._drain_posted(t):
                return False  # posted work may have scheduled something earlier: look again
            assert self._start_wall is not None     # set by _virtual_now() above
            deadline = self._start_wall + t / S / self.speed
            remaining = deadline - self._wall()
            if remaining <= 0:
                late = -remaining
                self.lateness.record(late if late > self.LATE_THRESHOLD_S else 0.0)
                return True
            with self._cond:
                if not self._posted and not self._stopping:
                    self._cond.wait(min(remaining, 0.5))


class StopRealtime(Exception):
    """Raised out of `RealtimeSimulator.run()` after `stop_soon()`."""
