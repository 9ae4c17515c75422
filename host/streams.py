"""What every stream of continuous I2C reports has in common (`host.regulator.PressureStream`,
`host.ads1115.ADS1115Stream`): StandardFirmata sends one report per query every sampling interval,
so a stream counts the board's cadence in ticks and is a context manager that stops the reads it
started, even when the body fails (without hiding the body's own error)."""

from __future__ import annotations

import math


class ReportStream:
    """Base of the report streams: subclasses set `interval_s`, `tick` (-1 before the first
    report), `_started` and `_pending` (a deque of samples read ahead), and implement `start()`,
    `stop()` and `_read()` (wait for the next report and make a sample of it)."""

    interval_s: float
    tick: int = -1
    _started: bool = False

    def start(self) -> "ReportStream":
        raise NotImplementedError

    def stop(self) -> None:
        raise NotImplementedError

    def __enter__(self):
        return self.start()

    def __exit__(self, *exc) -> None:
        try:
            self.stop()
        except Exception:
            if exc[0] is None:
                raise

    def _read(self):
        raise NotImplementedError

    def next(self):
        """The next sample (waits for the board's next report)."""
        if self._pending:
            return self._pending.popleft()
        return self._read()

    def __iter__(self):
        while True:
            yield self.next()

    def frames_for(self, seconds: float) -> list:
        """For the streams that group reports into frames of `frame_s` (`next_frame()`): the frames
        until the cadence has advanced by `seconds` (⌈seconds / frame_s⌉ frames)."""
        n = max(1, math.ceil(seconds / self.frame_s - 1e-9))
        return [self.next_frame() for _ in range(n)]

    def timed_frames(self, duration_s: float):
        """For the streams that group reports into frames (`next_frame()`): `(t, frame)` from the
        next frame on, `t` in seconds since that first frame, until `t` passes `duration_s` (the
        frame past the end is read and dropped, as a control loop ends on it)."""
        t0 = None
        while True:
            frame = self.next_frame()
            if t0 is None:
                t0 = frame.t_s
            t = frame.t_s - t0
            if t > duration_s + 1e-9:
                return
            yield t, frame

    @property
    def t_s(self) -> float:
        """Cadence time of the latest report received from the board."""
        return max(self.tick, 0) * self.interval_s
