"""The capacitive sensor board of the robotic skins: a PIC16F1825 timing a soft capacitor, on I2C.

Follows `../shared/specs/capacitive-board.md` and the seed thesis: 6.3.1 and 7.3.1 (the reading is a
count of instruction cycles, IC, while the sensor charges and discharges, linear in sensor length:
IC = a0·l + a1), appendix C.3.4 with Tables C.4-C.5 (a0 = 152...228 IC/mm, a1 = 5,360...10,200 IC for
the 90 mm and 60 mm sensors), 8.4.1 (reading the sensors as fast as possible couples them; a pause of
about 10 ms between reads removes the coupling), appendix E (end: the grounded outer layers of the
5-layer sensor reduce environmental noise without removing it). The lab's driver `cap_sensor_driver.ino`
(2019-2021, via the spec) requests 2 bytes and gets the board's *previous* reading, big-endian.

The circuit (`Circuit`, `CIRCUIT`)
----------------------------------
A comparator relaxation oscillator: the sensor (plus the board's stray capacitance) charges and
discharges through one resistor R from a charge/discharge pin, between two comparator thresholds.
With the thresholds of the later firmware comments, V_lo = Vdd/21 and V_hi = 11·Vdd/21, one period is

    T = R·C·[ln((Vdd - V_lo)/(Vdd - V_hi)) + ln(V_hi/V_lo)] = R·C·(ln 2 + ln 11) = R·C·ln 22

and the firmware counts instruction cycles (Timer1 at Fosc/4 = 8 MHz, PIC16F1825 at 32 MHz) over a
window of N periods, so  IC = K·C_total  with  K = f_cy·N·R·ln 22  and  C_total = C_sensor(t) + C_stray.
Neither R nor N is published: R = 953 kΩ (an E96 value) and N = 16 periods give K = 3.77e14 IC/F,
which with the plant's sensors (C0 = 45 pF at l0 = 90 mm, 30 pF at 60 mm: 0.5 pF/mm) makes
a0 = K·C0/l0 = 188.5 IC/mm, the middle of Tables C.4-C.5; C_stray = 20 pF (the PIC's pin and comparator
input, traces, the copper-on-Kapton leads of 6.2.1) gives a1 = K·C_stray = 7,540 IC (tables: mean 7,270).
A typical 110 mm reading is then ~28,300 IC, a 3.5 ms measurement.

Per-board calibration spread. Component tolerances alone (1 % resistor, comparator offsets on the
thresholds) would give a few percent; the tables' ±20 % spread of a0 is mostly the sensors' own
(electrode overlap, dielectric thickness of the rod coating). The plant's sensor model is nominal, so the
board carries the whole board-plus-sensor spread as its calibration, drawn once from the board's
generator: the gain K = K_nom·(1 + u), u uniform in ±19 % (`GAIN_SPREAD`), then C_stray uniform in
17.6 ... 22.7 pF (`STRAY_RANGE_F`). With 0.5 pF/mm sensors every board lands inside both tables:
a0 in 152.7 ... 224.4 IC/mm and a1 in 5,375 ... 10,186 IC. Uniform draws, because the 24 published
sensors look uniform over their range and a Gaussian would put some boards outside it. Explicit
`gain_ic_per_farad` / `stray_farads` override the draws (a rig whose plant draws its own sensor spread
should pass the nominal gain).

When a measurement runs (the firmware's main loop)
---------------------------------------------------
A new measurement is started by each read: the MSSP interrupt, on an address match for a read, loads
the transmit buffer with the last completed result and raises a "measure" flag; the main loop sees the
flag and runs one measurement, whose result the *next* read returns. Why this and not measurements back
to back:
- the spec's "answers its previous reading" and 7.3.1's "within a measurement query" describe a
  measurement per query;
- 8.4.1: with back-to-back measurements every board on a skin would always be charging, so the boards
  would overlap (and couple) whatever the host did; a 10 ms pause between reads could not remove the
  coupling. With one measurement per read, a board's measurement (at most 8.2 ms, see saturation) is
  over before the next board is read 10 ms later: the coupling vanishes exactly as the thesis says.
Consequences the host sees: the first read after power-up returns 0 (the result variable starts zeroed
and no measurement has run); a reading is as old as the previous read of that board; a read that
arrives while a measurement runs gets the previous completed result again (never a half-done count)
and sets the flag again, so one more measurement starts the instant the running one ends (several
reads during one measurement set the one flag: one more measurement).
Time: the bus does not advance the clock inside a transaction, so the measurement starts at the
transaction's start instant (up to one transaction, ~0.3 ms at 100 kHz, early; the few microseconds from
the interrupt to the main loop are folded into that). It takes count/8 MHz: count·125 ns.

The sensor's capacitance comes from the rig's wiring as `sensor_capacitance_f(t_ns) -> farads` (the
board never imports a plant), called once per measurement, at its start, with t = sim.now (a constant
capacitance over one 2-8 ms window: the skins move far slower). None means no sensor is connected:
the board counts its stray capacitance alone (logged once). A non-finite or negative value is logged and
taken as 0 F.

Count, noise, saturation
------------------------
count = floor(K·(C_sensor + C_stray) + σ·z_n + coupling), z_n the n-th standard normal of the board's
own stream (n counts measurements since construction, so noise does not depend on when the host reads).
σ = `NOISE_SIGMA_IC` = 4 IC (a choice: "a few IC"; the seed gives no figure for the 5-layer sensors).
Timer1 is 16 bits: the firmware stops counting at its overflow (TMR1IF) and reports 65535, so a
measurement never lasts more than 65536 IC = 8.192 ms. Each saturated measurement is counted in
`saturations`; the first is logged (warning), once per board.

Cross-talk (`SkinHarness`)
--------------------------
The boards of one skin register with one `SkinHarness`, which keeps every board's recent measurement
windows in virtual time. While board B measures, its charge pin drives its electrode (idle, the pin is
an input and the electrode floats), so the mutual capacitance C_m between neighbouring sensors loads
board A's sensor during the overlap. A's count gains

    ΔIC_A = Σ_B K_A · C_m(A, B) · overlap(A, B) / duration(A)

i.e. C_m added to A's capacitance for the overlapping fraction of A's window. The default
C_m = 0.4 pF for every pair (`COUPLING_FARADS`; settable per pair with `set_coupling`) gives about
150 IC at full overlap, so reading six boards back to back adds a few hundred IC: clearly visible next
to the 4 IC of noise, small next to a0·Δl over the working range. The magnitude is a modelling choice;
the seed only says the coupling exists and vanishes with a 10 ms pause. Overlaps are taken over the
windows without the coupling term (a first-order approximation: the term lengthens a window by
tens of microseconds, and that lengthening does not couple again). Boards on different skins never
couple (one harness per skin); a board built without a harness has one of its own.

The board on the I2C bus
------------------------
`TX_BUFFER` is the whole register map: two bytes, COUNT_HIGH then COUNT_LOW, latched together at the
address match, so the two bytes of one read always belong to one count. What the MSSP slave firmware does
with other traffic (never raising):
- Every read (any length, also zero bytes, also after a repeated START) starts a measurement as above.
  Byte 0 is COUNT_HIGH, byte 1 COUNT_LOW; the index restarts at each address match. Beyond the second
  byte the interrupt keeps loading SSPBUF from the RAM after the buffer; the emulation returns 0x00
  (`READ_PAST_END_FILLER`) and logs a warning once per transaction.
- Writes: the MSSP ACKs the address and every byte (the firmware reads SSPBUF to clear BF) and the
  firmware discards them; no measurement starts. Logged (warning), once per transaction.
- General call: not enabled (GCEN = 0), so address 0x00 is not ACKed by the board.
- Clock stretching: SCL held `STRETCH_NS` = 8 µs per byte while the interrupt reloads SSPBUF and
  releases CKP (an estimate, the same as the XC8 regulator firmware's; not a measurement).

Not modelled
------------
The interrupt's cycles inside a running measurement (a software-timed count would grow by them); the
comparator's offset, hysteresis and propagation delay (lumped into a1); temperature and supply drift;
the sensors' response to pressure (seed 9.2) and mains pickup beyond the Gaussian term; the electrode's
charge history between measurements; the MSSP's SSPOV/BF error states (the emulated bus never overruns
a target); brown-out and reset of the board.
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass
from typing import Callable

import numpy as np
from mypy_extensions import mypyc_attr

from bus.clock import US, Event, Simulator
from bus.i2c import I2CTarget

log = logging.getLogger(__name__)


# --- the circuit and the firmware's constants ---------------------------------------------------------

@dataclass(frozen=True)
class Circuit:
    """The relaxation oscillator and the count window (module docstring, "The circuit")."""

    #: instruction clock: PIC16F1825 at 32 MHz, Fosc/4 (spec, "MCU clock")
    f_cy_hz: float = 8_000_000.0
    #: charge/discharge resistor (not published; E96 value chosen to land a0 on Tables C.4-C.5)
    r_charge_ohm: float = 953e3
    #: comparator thresholds as fractions of Vdd (spec, "charge circuit": the later Vdd/21, 11·Vdd/21)
    v_low_frac: float = 1.0 / 21.0
    v_high_frac: float = 11.0 / 21.0
    #: oscillation periods counted per measurement (not published; chosen with r_charge_ohm)
    periods_counted: int = 16

    @property
    def ln_period(self) -> float:
        """T / (R·C): charge from V_lo to V_hi towards Vdd, then discharge from V_hi to V_lo towards 0."""
        lo, hi = self.v_low_frac, self.v_high_frac
        return math.log((1.0 - lo) / (1.0 - hi)) + math.log(hi / lo)

    @property
    def gain_ic_per_farad(self) -> float:
        """K = f_cy · N · R · ln(...): instruction cycles counted per farad of total capacitance."""
        return self.f_cy_hz * self.periods_counted * self.r_charge_ohm * self.ln_period

    @property
    def ns_per_ic(self) -> int:
        return int(round(1e9 / self.f_cy_hz))


CIRCUIT = Circuit()
#: per-board gain spread: K = K_nom · (1 + u), u uniform in ±GAIN_SPREAD (board plus sensor, see docstring)
GAIN_SPREAD = 0.19
#: per-board stray capacitance, uniform in this range (farads); 20 pF nominal
STRAY_RANGE_F = (17.6e-12, 22.7e-12)
NOMINAL_STRAY_F = 20e-12
#: Gaussian count noise (IC, one sigma): "a few IC", a choice
NOISE_SIGMA_IC = 4.0
#: Timer1 is 16 bits; the firmware stops at its overflow and reports the largest count
COUNTER_OVERFLOW = 1 << 16
SATURATED = COUNTER_OVERFLOW - 1
#: mutual capacitance between the sensors of two boards of one skin while both measure (a choice)
COUPLING_FARADS = 0.4e-12
#: SCL stretch per byte while the MSSP interrupt reloads SSPBUF (estimate, as the c-2019 regulator)
STRETCH_NS = 8 * US
NOISE_CHUNK = 1024


@dataclass(frozen=True)
class TxByte:
    index: int
    name: str
    meaning: str


#: the board's whole I2C register map: what a read clocks out, in order
TX_BUFFER = (
    TxByte(0, "COUNT_HIGH", "last completed count, bits 15..8"),
    TxByte(1, "COUNT_LOW", "last completed count, bits 7..0"),
)
#: what a read past the buffer returns (the real firmware sends the RAM that follows)
READ_PAST_END_FILLER = 0x00


# --- one measurement ----------------------------------------------------------------------------------

class Measurement:
    """One measurement of one board: its window in virtual time and its count once resolved.

    `t_start` .. `base_end` is the window without the cross-talk term (what the harness overlaps);
    `coupling_ic`, `count` and `t_end` exist once the window is over (`resolved`)."""

    __slots__ = ("board", "index", "t_start", "capacitance_f", "base_ic", "base_end", "coupling_ic",
                 "count", "t_end", "saturated")

    def __init__(self, board: "CapacitiveBoard", index: int, t_start: int, capacitance_f: float,
                 base_ic: float):
        self.board = board
        self.index = index
        self.t_start = t_start
        self.capacitance_f = capacitance_f
        self.base_ic = base_ic
        cycles = max(1, min(COUNTER_OVERFLOW, math.floor(base_ic)))
        self.base_end = t_start + cycles * board.circuit.ns_per_ic
        self.coupling_ic: float | None = None
        self.count: int | None = None
        self.t_end: int | None = None
        self.saturated = False

    @property
    def resolved(self) -> bool:
        return self.count is not None

    @property
    def duration_ns(self) -> int | None:
        return None if self.t_end is None else self.t_end - self.t_start

    def __repr__(self) -> str:
        return (f"Measurement({self.board.name} #{self.index}, t={self.t_start}..{self.t_end}, "
                f"count={self.count}, coupling={self.coupling_ic})")


@mypyc_attr(allow_interpreted_subclasses=True)   # tests record what it is told
class SkinHarness:
    """The boards of one skin and their recent measurement windows, for the cross-talk term.

    Build one per skin and pass it to every board of that skin (`CapacitiveBoard(..., harness=h)`).
    Every pair couples with `coupling_farads` unless `set_coupling` says otherwise."""

    def __init__(self, coupling_farads: float = COUPLING_FARADS, name: str = "skin"):
        if not coupling_farads >= 0:
            raise ValueError(f"{name}: coupling capacitance must be >= 0 F, got {coupling_farads!r}")
        self.name = name
        self.coupling_farads = float(coupling_farads)
        self.boards: list[CapacitiveBoard] = []
        self._pairs: dict[frozenset, float] = {}
        self._windows: list[Measurement] = []      # in order of start

    def add(self, board: "CapacitiveBoard") -> None:
        if board not in self.boards:
            self.boards.append(board)

    def set_coupling(self, a: "CapacitiveBoard", b: "CapacitiveBoard", farads: float) -> None:
        """Mutual capacitance between the sensors of boards `a` and `b` (e.g. 0 for far-apart sensors)."""
        if not farads >= 0:
            raise ValueError(f"{self.name}: coupling capacitance must be >= 0 F, got {farads!r}")
        self._pairs[frozenset((id(a), id(b)))] = float(farads)

    def coupling_between(self, a: "CapacitiveBoard", b: "CapacitiveBoard") -> float:
        if a is b:
            return 0.0
        return self._pairs.get(frozenset((id(a), id(b))), self.coupling_farads)

    def windows(self) -> list[Measurement]:
        """The measurement windows the harness still holds (oldest first)."""
        return list(self._windows)

    # --- used by the boards ------------------------------------------------------------------
    def _register(self, m: Measurement, now: int) -> None:
        """A measurement starts at `now` (== m.t_start): every window that started before is known."""
        pending_start = now
        for w in self._windows:
            if not w.resolved:
                if w.base_end <= now:
                    w.board._resolve(w)
                else:
                    pending_start = min(pending_start, w.t_start)
        # a window matters while it can overlap a measurement not yet resolved (all start >= pending_start)
        self._windows = [w for w in self._windows if w.base_end > pending_start]
        self._windows.append(m)

    def _coupling_ic(self, m: Measurement) -> float:
        length = m.base_end - m.t_start
        total = 0.0
        for w in self._windows:
            if w.board is m.board or w.t_start >= m.base_end:
                continue
            overlap = min(m.base_end, w.base_end) - max(m.t_start, w.t_start)
            if overlap > 0:
                total += self.coupling_between(m.board, w.board) * overlap
        return m.board.gain_ic_per_farad * total / length


# --- the board ----------------------------------------------------------------------------------------

class CapacitiveBoard(I2CTarget):
    """One capacitive sensor board: PIC16F1825 firmware, relaxation oscillator, I2C slave."""

    responds_to_general_call = False     # GCEN = 0
    stretch_ns = STRETCH_NS

    def __init__(self, sim: Simulator, sensor_capacitance_f: Callable[[int], float] | None, rng: np.random.Generator,
                 address: object, *, name: str = "capboard", harness: SkinHarness | None = None,
                 circuit: Circuit = CIRCUIT, gain_ic_per_farad: float | None = None,
                 stray_farads: float | None = None, noise_scale: float = 1.0):
        # `address: object`: whatever a rig passes is checked here, compiled or not
        if isinstance(address, bool) or not isinstance(address, (int, np.integer)) or not 0 <= address <= 0x7F:
            raise ValueError(f"{name}: I2C address must be 7-bit (0..127), got {address!r}")
        self.sim = sim
        self.name = name
        self.address = int(address)
        self.circuit = circuit
        #: the wiring's input: virtual time (ns) -> sensor capacitance (F); None: no sensor connected
        self.sensor_capacitance_f = sensor_capacitance_f
        self.rng = rng
        # calibration: drawn in this order from the board's generator, so an override of one keeps the other
        gain_u = float(rng.uniform(-GAIN_SPREAD, GAIN_SPREAD))
        stray = float(rng.uniform(*STRAY_RANGE_F))
        #: K, instruction cycles per farad of total capacitance (the slope of IC vs C)
        self.gain_ic_per_farad = (circuit.gain_ic_per_farad * (1.0 + gain_u) if gain_ic_per_farad is None
                                  else float(gain_ic_per_farad))
        #: the board's own capacitance in parallel with the sensor (F)
        self.stray_farads = stray if stray_farads is None else float(stray_farads)
        if not self.gain_ic_per_farad > 0 or not self.stray_farads >= 0:
            raise ValueError(f"{name}: gain must be > 0 and stray capacitance >= 0, got "
                             f"{self.gain_ic_per_farad!r}, {self.stray_farads!r}")
        #: multiplies NOISE_SIGMA_IC; 0 gives a noiseless board
        self.noise_scale = float(noise_scale)
        self.harness = harness if harness is not None else SkinHarness(name=f"{name}.alone")
        self.harness.add(self)
        #: measurements started since construction (the index of the noise stream)
        self.measurements = 0
        #: measurements whose count overflowed the 16-bit timer (reported as 65535)
        self.saturations = 0
        #: calls made to `sensor_capacitance_f`
        self.source_calls = 0
        self._last_completed: Measurement | None = None
        self._result = 0                     # the firmware's result variable: zeroed at start-up
        self._current: Measurement | None = None
        self._restart = False                # the "measure" flag raised while a measurement runs
        self._restart_event: Event | None = None
        self._z = np.empty(0)
        self._z_base = 0
        self._warned: set[str] = set()
        self._reading = False
        self._read_index = 0
        self._word = 0
        self._wrote = False

    # --- public API ----------------------------------------------------------------------------
    def ideal_count(self, c_sensor_farads: float) -> float:
        """K·(C_sensor + C_stray): the count without noise, cross-talk or the 16-bit limit."""
        return self.gain_ic_per_farad * (c_sensor_farads + self.stray_farads)

    def calibration(self, farads_per_mm: float) -> tuple[float, float]:
        """(a0 in IC/mm, a1 in IC) of this board with a sensor of `farads_per_mm` (C = C0·l/l0)."""
        return self.gain_ic_per_farad * farads_per_mm, self.gain_ic_per_farad * self.stray_farads

    @property
    def last_count(self) -> int:
        """What a read would return now (the last completed count), without a read's side effects."""
        self._update(self.sim.now)
        return self._result

    @property
    def last_completed(self) -> Measurement | None:
        """The measurement whose count a read returns now (None before the first one has ended)."""
        self._update(self.sim.now)
        return self._last_completed

    def measuring(self) -> bool:
        """True while a measurement is running at `sim.now`."""
        self._update(self.sim.now)
        return self._current is not None

    # --- I2C target hooks ----------------------------------------------------------------------
    def on_start(self, read: bool) -> None:
        self._reading = read
        self._read_index = 0
        self._wrote = False
        if read:
            now = self.sim.now
            self._update(now)
            self._word = self._result
            self._request_measurement(now)

    def on_write(self, byte: int) -> bool:
        if not self._wrote:
            self._wrote = True
            log.warning("%s: write of 0x%02X ignored: the board has no writable registers (the MSSP ACKs, "
                        "the firmware discards the bytes)", self.name, byte & 0xFF)
        return True

    def on_read(self) -> int:
        i = self._read_index
        self._read_index = i + 1
        if i == 0:
            return (self._word >> 8) & 0xFF
        if i == 1:
            return self._word & 0xFF
        if i == 2:
            log.warning("%s: read past the 2-byte count; the real firmware sends the RAM after its buffer, "
                        "the emulation 0x%02X", self.name, READ_PAST_END_FILLER)
        return READ_PAST_END_FILLER

    def on_stop(self) -> None:
        self._reading = False
        self._wrote = False

    # --- the firmware's main loop --------------------------------------------------------------
    def _request_measurement(self, now: int) -> None:
        if self._current is None:
            self._start(now)
        elif not self._restart:
            self._restart = True
            m = self._current
            if m.resolved:
                assert m.t_end is not None              # set when the window resolves
                self._restart_event = self.sim.call_at(m.t_end, self._restart_tick)
            else:
                self._restart_event = self.sim.call_at(m.base_end, self._plan_restart)

    def _plan_restart(self) -> None:
        self._restart_event = None
        self._update(self.sim.now)
        m = self._current
        if m is None:                        # already taken (a peek at this instant): start now
            self._restart_tick()
        else:
            assert m.t_end is not None                  # its base window is over: resolved
            self._restart_event = self.sim.call_at(m.t_end, self._restart_tick)

    def _restart_tick(self) -> None:
        self._restart_event = None
        now = self.sim.now
        self._update(now)
        if self._restart and self._current is None:
            self._start(now)

    def _start(self, now: int) -> None:
        self._restart = False
        if self._restart_event is not None:
            self._restart_event.cancel()
            self._restart_event = None
        c = self._capacitance(now)
        n = self.measurements
        self.measurements = n + 1
        base = self.gain_ic_per_farad * (c + self.stray_farads)
        if self.noise_scale:
            base += self.noise_scale * NOISE_SIGMA_IC * self._normal(n)
        m = Measurement(self, n, now, c, base)
        self._current = m
        self.harness._register(m, now)

    def _capacitance(self, now: int) -> float:
        f = self.sensor_capacitance_f
        if f is None:
            self._warn_once("open", "%s: no sensor connected; counting the stray capacitance alone", self.name)
            return 0.0
        self.source_calls += 1
        c = float(f(now))
        if not math.isfinite(c) or c < 0:
            self._warn_once("bad", "%s: sensor capacitance %r F is not a capacitance; measured as 0 F "
                            "(logged once)", self.name, c)
            return 0.0
        return c

    def _update(self, now: int) -> None:
        """Take the running measurement into the result once it has ended by `now`."""
        m = self._current
        if m is None or now < m.base_end:
            return
        self._resolve(m)
        if m.t_end is not None and m.t_end <= now and m.count is not None:
            self._result = m.count
            self._last_completed = m
            self._current = None

    def _resolve(self, m: Measurement) -> None:
        """The count of `m`, once its window is over (every overlapping window has started by then)."""
        if m.resolved:
            return
        coupling = self.harness._coupling_ic(m)
        total = math.floor(m.base_ic + coupling)
        m.coupling_ic = coupling
        if total >= COUNTER_OVERFLOW:
            m.saturated = True
            m.count = SATURATED
            cycles = COUNTER_OVERFLOW
            self.saturations += 1
            self._warn_once("saturated", "%s: count %d overflows 16 bits; reported as %d (first saturation of "
                            "this board; see `saturations`)", self.name, total, SATURATED)
        else:
            m.count = max(0, total)
            cycles = max(1, total)
        m.t_end = m.t_start + cycles * self.circuit.ns_per_ic

    def _normal(self, n: int) -> float:
        """The n-th standard normal of this board's noise stream (n never decreases between calls)."""
        while n >= self._z_base + len(self._z):
            self._z_base += len(self._z)
            self._z = self.rng.standard_normal(NOISE_CHUNK)
        return float(self._z[n - self._z_base])

    def _warn_once(self, key: str, msg: str, *args) -> None:
        if key not in self._warned:
            self._warned.add(key)
            log.warning(msg, *args)
