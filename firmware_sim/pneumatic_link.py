"""Wiring between regulator boards and the pneumatic plant, in virtual time.

Moves the plant's port pressures into each board's sensor and each board's valve lines into the
plant (`plants/pneumatics.py`). The plant and the boards advance together in ticks:

- While nothing moves (the plant reports itself inactive and every board's next iteration would
  leave its state alone), no tick is scheduled at all: holding regulators cost nothing.
- While something moves, the next tick is chosen from each board's distance to its nearest
  switching threshold and the rate its reading moved at over the last tick: part of the predicted
  time to the crossing (`APPROACH`), never less than the fastest board's sample period nor more than
  `MAX_TICK_NS`. Ticks therefore shrink geometrically towards a crossing and the board acts at the
  sample where its quantised reading crosses, as the firmware does, without a Python call per
  sample elsewhere. Within a tick each board samples the pressure interpolated linearly between the
  tick's ends.
- A read from a board first brings plant and boards up to that instant, so a pressure read
  returns the firmware's latest sample; a board left behind at a fixed point (its pressure has not
  moved) stays behind, as its registers already hold what its latest sample would write. A write
  that stores into a board's register array brings that board up to the instant too (the samples
  before the write still see the old values); a completed write re-plans the next tick.

`tests/firmware_sim/test_pneumatic_link.py` compares this with a sample-by-sample loop.
"""

from __future__ import annotations

import math
from typing import Sequence

from bus.clock import MS, S, Event, Simulator
from firmware_sim.pic_regulator import PicRegulator
from plants.pneumatics import PneumaticPlant

#: longest tick while air flows through a valve; otherwise the plant's own quiet step applies
MAX_TICK_NS = 2 * MS
#: a valve command makes the plant's flows jump; look closely for a while after one
SETTLE_TICKS_AFTER_COMMAND = 1
#: fraction of the predicted time to a threshold crossing that the next tick may cover
APPROACH = 0.75


class PneumaticLink:
    def __init__(self, sim: Simulator, plant: PneumaticPlant, boards: Sequence[PicRegulator],
                 channels: Sequence[int] | None = None):
        self.sim = sim
        self.plant = plant
        self.boards = list(boards)
        self.channels = list(range(len(self.boards))) if channels is None else list(channels)
        self.fast_tick_ns = min(b.profile.loop_period_ns for b in self.boards)
        self.t = sim.now
        self._p = [plant.port_pressure_pa(c) for c in self.channels]
        self._x = [_counts(b, p) for b, p in zip(self.boards, self._p)]   # fractional ADRESH
        self._rate = [0.0] * len(self.boards)   # ADRESH counts per ns over the last tick
        self._t_board = [sim.now] * len(self.boards)   # how far each board's loop has run
        self._event: Event | None = None
        self._tick_cb = self._tick  # bound once: a method read as a value is a new object each time
        self._recent_command = 0
        self.ticks = 0
        for i, b in enumerate(self.boards):
            b.on_valves = self._valve_callback(i)
            b.on_bus = self._bus_callback(i)
            plant.command(self.channels[i], b.inflate_on, b.release_on)

    def start(self) -> None:
        self._plan()

    def shape_changed(self) -> None:
        """Another plant moved a chamber's imposed length (a skin bending its actuators): the
        plant is active again, so plan the next tick anew."""
        self._plan()

    # --- callbacks from the boards ----------------------------------------------------------
    def _valve_callback(self, i: int):
        def on_valves(release_on: bool, inflate_on: bool) -> None:
            self.plant.command(self.channels[i], inflate_on, release_on)
            self._recent_command = SETTLE_TICKS_AFTER_COMMAND
        return on_valves

    def _bus_callback(self, i: int):
        def on_bus(phase: str) -> None:
            if phase == "read":
                self.sync()
            elif phase == "sync":
                self.sync(force=i)
            else:
                self._plan()
        return on_bus

    # --- advancing --------------------------------------------------------------------------
    def sync(self, force: int | None = None) -> None:
        """Advance plant and boards from the last tick to now. A board whose pressure has not
        moved and whose loop sits at a fixed point is left behind (its iterations would change
        nothing) and caught up at constant pressure when it next matters; `force` names a board
        that must be brought up to now (its registers are about to change)."""
        now = self.sim.now
        if now > self.t:
            t0, dt = self.t, now - self.t
            plant = self.plant
            plant.step(dt / S)
            self.t = now
            self.ticks += 1
            ps, xs, rates, t_board, channels = self._p, self._x, self._rate, self._t_board, self.channels
            for i, b in enumerate(self.boards):
                p0, p1 = ps[i], plant.port_pressure_pa(channels[i])
                if p1 == p0 and i != force and b.at_rest():
                    rates[i] = 0.0
                    continue
                if t_board[i] < t0:
                    self._catch_up(i, t0)      # at p0, where it was left
                if p1 != p0:
                    ps[i] = p1
                    x1 = _counts(b, p1)
                    rates[i] = (x1 - xs[i]) / dt
                    xs[i] = x1
                else:
                    rates[i] = 0.0
                b.advance(now, t0, p0, p1)
                t_board[i] = now
        if force is not None and self._t_board[force] < now:
            self._catch_up(force, now)

    def _catch_up(self, i: int, t_ns: int) -> None:
        """Run a board left behind up to `t_ns` at the pressure it was left at (a board is only
        left behind while its pressure stays put)."""
        if self._t_board[i] < t_ns:
            p = self._p[i]
            self.boards[i].advance(t_ns, self._t_board[i], p, p)
            self._t_board[i] = t_ns

    def _tick(self) -> None:
        self._event = None
        self.sync()
        if self._recent_command:
            self._recent_command -= 1
        self._plan()

    def _plan(self) -> None:
        if self._event is not None:
            self._event.cancel()
            self._event = None
        now = self.sim.now
        dt = self._next_tick_ns(now)
        if dt is not None:
            self._event = self.sim.call_at(now + dt, self._tick_cb)

    def _next_tick_ns(self, now: int) -> int | None:
        moving = self.plant.active()
        best = math.inf      # the nearest need of the boards counted (`counted`)
        counted = False
        t_board = self._t_board
        xs = self._x
        for i, b in enumerate(self.boards):
            stall_end = b.stall_end_ns(now) if b._stall_until >= now else None
            if stall_end is not None:
                need = float(max(stall_end - now, 1))
            elif t_board[i] < now:
                continue                     # left behind at a fixed point: nothing to plan
            else:
                lo, hi = b.stay_range()
                code = int(xs[i] * 4.0)      # _code10(x) >> 2, inlined
                adresh = 0 if code < 0 else 255 if code > 1023 else code >> 2
                if not lo <= adresh <= hi:   # the next iteration switches
                    need = float(max(b.next_sample_ns - now, 0))
                elif not moving:
                    continue
                else:
                    need = max(b.next_sample_ns - now, self._time_to_threshold(i, lo, hi))
            if not counted or need < best:
                best = need
            counted = True
        cap = MAX_TICK_NS
        if not self.plant.flowing():
            cap = max(cap, int(self.plant.max_quiet_step_s() * S))
        if not counted:
            return None if not moving else cap
        if self._recent_command:
            best = min(best, self.fast_tick_ns)
        return int(max(self.fast_tick_ns if moving else 1, min(cap, best)))

    def _time_to_threshold(self, i: int, lo: int, hi: int) -> float:
        """Part (`APPROACH`) of the time the reading, moving at its last rate, takes to leave
        the ADRESH range [lo, hi] in which the board's state persists."""
        x = self._x[i]
        rate = self._rate[i]
        if rate > 0 and hi < 255:
            return APPROACH * max(hi + 1 - x, 0.0) / rate
        if rate < 0 and lo > 0:
            return APPROACH * max(x - lo, 0.0) / -rate
        return float("inf")


def _counts(b: PicRegulator, pressure_pa: float) -> float:
    """The board's reading as a fractional ADRESH count (the quantiser's input)."""
    return b.sensor.output_v(pressure_pa) / 5.0 * 256.0


def _code10(x: float) -> int:
    """The 10-bit ADC code of a fractional ADRESH count (`adc_code` of the same voltage)."""
    code = int(x * 4.0)
    return 0 if code < 0 else 1023 if code > 1023 else code
