"""Fixtures for endpoint tests: the echo rig on a real-time simulator running in a thread."""

from __future__ import annotations

import threading
import time

import pytest

import echo_rig
from bus.clock import S, RealtimeSimulator, StopRealtime

SPEED = 5.0


class RunningRig:
    """An echo rig in real time, its simulator running in a background thread."""

    def __init__(self, speed: float = SPEED, **overrides: str):
        self.sim = RealtimeSimulator(speed=speed)
        self.rig = echo_rig.build_echo_rig("echo", overrides, None, self.sim)
        self.error: BaseException | None = None
        self._thread = threading.Thread(target=self._run, daemon=True, name="realtime sim")

    def start(self) -> "RunningRig":
        self.rig.start()
        self._thread.start()
        return self

    def _run(self) -> None:
        try:
            while True:
                self.sim.run(until=self.sim.now + 3600 * S)
        except StopRealtime:
            pass
        except BaseException as e:  # reported by stop()
            self.error = e

    def call(self, fn, *args):
        """Run fn in the simulation thread and return its result (for inspecting the rig)."""
        done = threading.Event()
        box = {}

        def work():
            box["value"] = fn(*args)
            done.set()

        self.sim.post(work)
        assert done.wait(10), "the simulation thread did not answer"
        return box["value"]

    def wait_until(self, predicate, what: str, timeout_s: float = 10.0) -> None:
        """Wait (a failure bound, not a timing assertion) for a condition in the sim thread."""
        end = time.monotonic() + timeout_s
        while not self.call(predicate):
            assert time.monotonic() < end, f"timed out waiting for {what}"
            time.sleep(0.005)

    def stop(self) -> None:
        if not self._thread.is_alive() and self._thread.ident is None:
            return                                   # never started
        self.sim.stop_soon()
        self._thread.join(10)
        assert not self._thread.is_alive()
        if self.error is not None:
            raise self.error


@pytest.fixture
def running():
    """Factory: running(**overrides) -> RunningRig, started; all are stopped after the test."""
    rigs: list[RunningRig] = []

    def make(**overrides: str) -> RunningRig:
        r = RunningRig(**overrides)
        rigs.append(r)
        return r

    yield make
    for r in rigs:
        r.stop()
