"""Wiring of the SMA beam rig of seed chapter 4, in virtual time.

    Uno PWM pin ─► SMA driver (30 Hz filter, current loop) ─► coil current ─┐
                                                                             ├─► beam (plants/beam.py)
    ADS1115 AINx ◄─ conditioning board (100 mA, diff. amp) ◄─ gauge ohms ◄──┘

The beam is stepped lazily: only when something needs its state (the ADS1115 evaluating a
conversion, a PWM change, an instrument) is it brought up to that instant, in steps of at most
`MAX_STEP_NS` with the coil currents taken at each step's midpoint (the filter's output is known
in closed form, `firmware_sim/sma_driver.py`). Nothing is scheduled, so a beam that nobody looks
at costs nothing, and the cost of a run is its virtual length over `MAX_STEP_NS`.

The ADS1115 asks for its inputs at conversion midpoints, which may lie a little before the instant
the beam has already reached (a PWM change brought it there while a conversion was running): the
gauge resistances of the last `HISTORY_NS` are kept at every step end and interpolated.

Coil overheating (a coil above its plant's limit) is logged once per episode, with the coil and
its temperature, and written to the rig's trace as a `{"kind": "overheat", ...}` record.
"""

from __future__ import annotations

import logging
import math
from bisect import bisect_left
from collections import deque
from typing import Callable, Sequence

from bus.clock import MS, S, Simulator
from firmware_sim.arduino.pins import PinState, average_output_v
from firmware_sim.sma_driver import BenchSupply, SmaDriver
from firmware_sim.strain_conditioner import StrainConditioner
from plants.beam import Beam

log = logging.getLogger(__name__)

#: what `ain_gauges` names for an input wired to the conditioning board's reference (the bench
#: supply's 2.50 V that both amplifiers are referred to, seed 4.5.2)
REFERENCE = "reference"
#: longest beam step: the SMA's thermal time constant is ~3 s and the beam swings at a few Hz; the
#: open-loop transient at 10 ms stays within 0.7° of the same run at 1 ms (tests/firmware_sim/test_beam_rig.py)
MAX_STEP_NS = 10 * MS
#: how far back the ADS1115 may ask: a conversion is worked out when the bus next touches the chip,
#: which a host may leave for a while after a single-shot start (older instants get the oldest kept
#: value, with a warning)
HISTORY_NS = 10 * S


class AdcInputs:
    """An ADS1115's `source`: AIN0..AIN3 at `t_ns` from the beams wired to that chip (each drives
    its own inputs; the rest are grounded). Here rather than in the rig loader, so that it runs
    compiled: the chip asks at every conversion."""

    def __init__(self, links: Sequence["BeamLink"]):
        self.links = list(links)

    def __call__(self, t_ns: int) -> tuple[float, float, float, float]:
        v = [0.0, 0.0, 0.0, 0.0]
        for lk in self.links:
            for i, x in enumerate(lk.ain_v(t_ns)):
                if lk.ain_gauges[i] is not None:
                    v[i] = x
        return v[0], v[1], v[2], v[3]


class BeamLink:
    def __init__(self, sim: Simulator, beam: Beam, left: SmaDriver, right: SmaDriver,
                 conditioners: Sequence[StrainConditioner], ain_gauges: Sequence[int | str | None],
                 supply: BenchSupply = BenchSupply(), trace: Callable[[dict], None] | None = None):
        """`conditioners[k]` reads gauge k (0 = left, 1 = right); `ain_gauges[i]` names the
        gauge whose conditioner output reaches ADS1115 input AINi, or `REFERENCE` for the
        conditioning board's 2.50 V reference (None: the input is grounded)."""
        self.sim = sim
        self.beam = beam
        self.left, self.right = left, right
        self.conditioners = list(conditioners)
        self.ain_gauges = list(ain_gauges)
        self.supply = supply
        self.trace = trace
        self.t = sim.now
        self.steps = 0
        self.energy_j = 0.0                       # delivered to the coils (Joule heat)
        self._history: deque[tuple[int, float, float]] = deque()
        self._history_t: deque[int] = deque()
        self._overheated = [False, False]
        self._warned_history = False
        self._record()

    # --- the Uno's side ---------------------------------------------------------------------
    def on_pin(self, pin: int, state: PinState) -> None:
        for driver in (self.left, self.right):
            if driver.pin == pin:
                self.advance_to(self.sim.now)
                driver.set_input_v(self.sim.now, average_output_v(pin, state), state.pwm_hz)

    # --- the ADS1115's side -----------------------------------------------------------------
    def ain_v(self, t_ns: int) -> tuple[float, float, float, float]:
        """AIN0..AIN3 at `t_ns` (the ADS1115's `source`)."""
        if t_ns > self.t:
            self.advance_to(t_ns)
        r = self._resistances_at(t_ns)
        out = [0.0, 0.0, 0.0, 0.0]
        for i, g in enumerate(self.ain_gauges):
            if g is REFERENCE:
                out[i] = self.conditioners[0].params.reference_v
            elif isinstance(g, int):
                out[i] = self.conditioners[g].output_v(r[g])
        return out[0], out[1], out[2], out[3]

    # --- advancing --------------------------------------------------------------------------
    def advance_to(self, t_ns: int) -> None:
        beam = self.beam
        left_coil, right_coil = beam.left_coil, beam.right_coil
        demand_l, demand_r, share = self.left.demand_a, self.right.demand_a, self.supply.share
        while self.t < t_ns:
            dt = t_ns - self.t
            if dt > MAX_STEP_NS:
                dt = MAX_STEP_NS
            mid = self.t + dt // 2
            i_left, i_right = share(demand_l(mid, left_coil.resistance_ohm),
                                    demand_r(mid, right_coil.resistance_ohm))
            dt_s = dt / S
            beam.step(dt_s, i_left, i_right)
            self.t += dt
            self.steps += 1
            self.energy_j += beam.electrical_power_w * dt_s
            self._record()
            if left_coil.overheated or right_coil.overheated or self._overheated[0] or self._overheated[1]:
                self._watch_temperatures()

    def _record(self) -> None:
        r_left, r_right = self.beam.gauge_resistances_ohm()
        t = self.t
        self._history.append((t, r_left, r_right))
        ht = self._history_t
        ht.append(t)
        while ht[0] < t - HISTORY_NS:
            self._history.popleft()
            ht.popleft()

    def _resistances_at(self, t_ns: int) -> tuple[float, float]:
        h, ht = self._history, self._history_t
        if t_ns >= ht[-1]:
            return h[-1][1], h[-1][2]
        k = bisect_left(ht, t_ns)
        if k == 0:
            if t_ns < ht[0] and not self._warned_history:
                self._warned_history = True   # a host that reads a conversion very late
                log.warning("beam: gauges asked for at %.3f s, kept only from %.3f s: the oldest "
                            "kept value stands in (HISTORY_NS = %g s)", t_ns / S, ht[0] / S,
                            HISTORY_NS / S)
            return h[0][1], h[0][2]
        (t0, a0, b0), (t1, a1, b1) = h[k - 1], h[k]
        w = (t_ns - t0) / (t1 - t0)
        return a0 + (a1 - a0) * w, b0 + (b1 - b0) * w

    def _watch_temperatures(self) -> None:
        for k, coil in enumerate((self.beam.left_coil, self.beam.right_coil)):
            hot = coil.overheated
            if hot and not self._overheated[k]:
                side = ("left", "right")[k]
                log.warning("beam: %s coil overheated: %.1f °C (limit %.0f °C)", side,
                            coil.temperature_k - 273.15, coil.params.overheat_limit_k - 273.15)
                if self.trace is not None:
                    self.trace({"t_ns": self.t, "kind": "overheat", "coil": side,
                                "temperature_k": round(coil.temperature_k, 2),
                                "limit_k": coil.params.overheat_limit_k})
            self._overheated[k] = hot


class AngleJigControl:
    """The calibration jig as the rig's operator uses it (seed 4.6: the structure "was held at
    angles between -60° and 60°"): the beam is first brought up to now, so the hold starts at
    the present instant."""

    def __init__(self, link: BeamLink):
        self._link = link

    def hold_deg(self, angle_deg: float) -> None:
        if not -60.0 <= angle_deg <= 60.0:
            raise ValueError(f"the jig holds -60..60 degrees, not {angle_deg:g}")
        self._link.advance_to(self._link.sim.now)
        self._link.beam.jig.hold(math.radians(angle_deg))

    def release(self) -> None:
        self._link.advance_to(self._link.sim.now)
        self._link.beam.jig.release()

    @property
    def holding(self) -> bool:
        return self._link.beam.jig.holding


class AngleScaleReader:
    """The printed angular scale under the beam (seed 4.5.1), read by eye: the true angle at
    the present instant with the scale's reading error."""

    def __init__(self, link: BeamLink):
        self._link = link

    def read_deg(self) -> float:
        self._link.advance_to(self._link.sim.now)
        return self._link.beam.scale.read_deg()

    def true_deg(self) -> float:
        """The exact angle (for tests)."""
        self._link.advance_to(self._link.sim.now)
        return math.degrees(self._link.beam.angle_rad)
