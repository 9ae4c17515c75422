"""The addressable pneumatic regulator board: PIC16F1825 firmware, ASDX sensor, two valves.

Follows `../shared/specs/pic-regulator.md` (restating seed appendix D and the published firmware). Two
firmware generations are profiles of one model: `asm-2018` (the paper's assembly firmware) and
`c-2019` (the later C firmware).

The board as a target on the I2C bus
------------------------------------
A 32-byte array is the register file (`REGISTERS`). A write's first data byte sets the index;
each further byte is stored at index, index+1, …; bytes aimed at an index ≥ 32 are discarded. A read
returns `array[index++]`, starting at the index left by the last transaction, or at 19 in every read
when the c-2019 ONLY_SEND_PRESSURE byte is 1. The index is one global byte in the firmware, so
successive reads continue where the last stopped. The firmware does not bound-check reads: past
index 31 the real board returns whatever RAM follows; here it returns `READ_PAST_END_FILLER` and
logs a warning naming the index, once per transaction.

Register writes take effect when their byte arrives, and the firmware loop reads SETPOINT_HIGH,
HALF_BAND, OPERATION_MODE and DESIRED_STATE afresh on every iteration, so a write is acted on at the
next sample. Writing PRESSURE_HIGH/LOW is allowed (they are plain array bytes) and holds until the
next iteration overwrites them: the race the original authors noted.

The firmware loop
-----------------
Each iteration computes `top = sp + hb` and `bottom = sp − hb` in the profile's width (8-bit wrap in
asm-2018, 16-bit unsigned in c-2019), samples the 10-bit left-justified ADC, stores ADRESH/ADRESL in
PRESSURE_HIGH/LOW, and in automatic mode applies the 3-state bang-bang rule to the current state;
in manual mode the state is DESIRED_STATE (asm-2018 masks it to 2 bits and 3 does nothing; c-2019
ignores values above 2). One state variable serves both modes, so switching modes carries the valve
state across. At power-up that variable is RAM: 0 (releasing) in asm-2018; c-2019's initialize()
sets manual mode with DESIRED_STATE = 1 (hold).

asm-2018 loops as fast as it can: the paper's 17.8 kHz sample rate (seed D.4). c-2019 ends every
iteration with a 30 ms delay and clears its watchdog (≈ 2 s) once per iteration. A stalled loop
(`inject_stall`, for fault tests: a brown-out or a hung peripheral) keeps the valves where they are;
on c-2019 a stall longer than the watchdog period resets the chip, and the reset re-runs
initialize(): the array goes back to the filler with the C defaults, so the board forgets its set
point and holds in manual mode.

Cheap where the hardware is fast: the loop does not cost a Python call per 56 µs sample. The board
is advanced over an interval with the pressure interpolated linearly between its ends, and whole
runs of samples whose reading and state cannot change are skipped (`advance`); the pneumatic link
(`firmware_sim/pneumatic_link.py`) keeps intervals short near thresholds. Equivalence with the
sample-by-sample loop is tested.

Not modelled: the MSSP's SSPOV/BF error states (the emulated bus never overruns a target), the 2
ADC LSBs' noise, the valve driver's electrical transients (Table D.3 currents are reported by
`supply_current_a`).
"""

from __future__ import annotations

import logging
from dataclasses import dataclass, field
from typing import Callable

import numpy as np

from bus.clock import MS, S, US
from bus.i2c import I2CTarget
from firmware_sim.asdx import AsdxSensor

log = logging.getLogger(__name__)

RELEASE, HOLD, INFLATE = 0, 1, 2
STATE_NAMES = {RELEASE: "release", HOLD: "hold", INFLATE: "inflate"}
AUTOMATIC, MANUAL = 0, 1

ARRAY_SIZE = 32


@dataclass(frozen=True)
class Register:
    index: int
    name: str
    access: str
    meaning: str


#: the firmware's register file (../shared/specs/pic-regulator.md, "Register file"); indices 0-15 and 24-31
#: are plain array bytes the firmware never reads
REGISTERS = (
    Register(16, "SETPOINT_HIGH", "rw", "set point in ADRESH counts (127 ≈ atmospheric)"),
    Register(17, "SETPOINT_LOW", "rw", "low byte of the set point (stored, unused by the control law)"),
    Register(18, "DESIRED_STATE", "rw", "manual mode: 0 release, 1 hold, 2 inflate"),
    Register(19, "PRESSURE_HIGH", "r (rw race)", "latest ADRESH, rewritten every loop"),
    Register(20, "PRESSURE_LOW", "r (rw race)", "latest ADRESL & 0b11000000"),
    Register(21, "HALF_BAND", "rw", "half the deadband in ADRESH counts"),
    Register(22, "OPERATION_MODE", "rw", "0 automatic, 1 manual"),
    Register(23, "ONLY_SEND_PRESSURE", "rw", "c-2019: 1 = every read starts at index 19"),
)
REG = {r.name: r.index for r in REGISTERS}

#: c-2019 fills the array before initialize() overwrites indices 16, 18, 21, 22 and 23
C2019_FILLER = bytes.fromhex("FF EE DD CC BB AA 99 88 77 66 55 44 33 22 11 FA "
                             "EA DA CA BA FB FC FD FE 01 02 03 04 05 06 07 08")
READ_PAST_END_FILLER = 0x00


@dataclass(frozen=True)
class Profile:
    name: str
    #: time of one loop iteration
    loop_period_ns: int
    #: register values right after start-up; indices not named are `initial_fill`
    initial_fill: bytes
    initial_registers: dict[int, int] = field(default_factory=dict)
    initial_state: int = RELEASE
    band_bits: int = 8
    only_send_pressure: bool = False
    watchdog_ns: int | None = None
    mask_mode_and_state: bool = True   # asm masks mode to bit 0 and state to 2 bits
    default_address: int = 43
    #: SCL stretch while the SSP interrupt handles a byte (≈30 instructions in asm, ≈60 in XC8 C
    #: with context save, at 8 MIPS: estimates from the instruction counts, not measurements)
    stretch_ns: int = 4 * US


PROFILES = {
    "asm-2018": Profile(
        name="asm-2018",
        loop_period_ns=int(round(S / 17_800)),          # seed D.4: 17.8 kHz sample rate
        initial_fill=bytes(ARRAY_SIZE),                   # uninitialised RAM, emulated as 0x00
        initial_registers={22: AUTOMATIC},                # only OPERATION_MODE written at start-up
        initial_state=RELEASE,
        band_bits=8,
        default_address=43,                               # constant 86 = 2 × 43 in SSP1ADD
        stretch_ns=4 * US,
    ),
    "c-2019": Profile(
        name="c-2019",
        loop_period_ns=30 * MS + 20 * US,                 # 30 ms delay plus the loop body (ADC
                                                          # conversion and ~100 instructions: estimate)
        initial_fill=C2019_FILLER,
        initial_registers={16: 127, 18: HOLD, 21: 10, 22: MANUAL, 23: 1},
        initial_state=HOLD,
        band_bits=16,
        only_send_pressure=True,
        watchdog_ns=2 * S,
        mask_mode_and_state=False,
        default_address=4,                                # constant 8 = 2 × 4
        stretch_ns=8 * US,
    ),
}

#: Table D.3: the board draws 0.022 A holding, 0.105 A with one valve on, at 12 V
CURRENT_HOLD_A = 0.022
CURRENT_VALVE_ON_A = 0.105


def adc_code(volts: float, vref: float = 5.0) -> int:
    """10-bit conversion with Vref = Vdd: floor(V / Vref · 1024), clipped to 0..1023."""
    code = int(volts / vref * 1024.0)
    return 0 if code < 0 else 1023 if code > 1023 else code


class _Ramp:
    """The port pressure of one `PicRegulator.advance` interval, moving linearly from `p0_pa` at
    `t0_ns` to `p1_pa` at `t_end_ns`, as the 10-bit code the firmware reads at its sample
    `t_first_ns + i * period_ns`: the sensor's transfer and the conversion (`reading`) inlined with
    the same floating-point operations, as this runs at every pneumatic tick."""

    def __init__(self, sensor: AsdxSensor, t0_ns: int, t_end_ns: int, p0_pa: float, p1_pa: float,
                 t_first_ns: int, period_ns: int):
        self.gain, self.off, self.p_min, self.v_zero = sensor._gain, sensor.offset_pa, sensor._p_min, sensor._v_zero
        self.v_lo, self.v_hi = sensor._v_lo, sensor._v_hi
        self.t0, self.span, self.t_first, self.period = t0_ns, t_end_ns - t0_ns, t_first_ns, period_ns
        self.p0, self.dp, self.p1 = p0_pa, p1_pa - p0_pa, p1_pa

    def code_of(self, p: float) -> int:
        v = self.gain * (p + self.off - self.p_min) + self.v_zero
        v_lo, v_hi = self.v_lo, self.v_hi
        c = int((v_lo if v < v_lo else v_hi if v > v_hi else v) / 5.0 * 1024.0)
        return 0 if c < 0 else 1023 if c > 1023 else c

    def code_at(self, i: int) -> int:
        span = self.span
        p = self.p1 if span <= 0 else self.p0 + self.dp * (self.t_first + i * self.period - self.t0) / span
        return self.code_of(p)


class PicRegulator(I2CTarget):
    """One regulator board: register file on the bus, firmware loop, sensor, valve outputs."""

    def __init__(self, name: str, profile: str = "asm-2018", address: int | None = None,
                 rng: np.random.Generator | None = None, sensor_part: str = "030PD"):
        if profile not in PROFILES:
            raise ValueError(f"unknown regulator profile {profile!r}; known: {', '.join(PROFILES)}")
        self.name = name
        self.profile = PROFILES[profile]
        self.address = self.profile.default_address if address is None else address
        self.stretch_ns = self.profile.stretch_ns
        self.sensor = AsdxSensor(sensor_part, rng=rng)
        # callback(release_on, inflate_on), set by the wiring
        self.on_valves: Callable[[bool, bool], None] | None = None
        # callback("read" | "sync" | "stored"), set by the wiring: catch up for a read, catch up
        # before a change, re-plan after one
        self.on_bus: Callable[[str], None] | None = None
        self.resets = 0
        self._stall_until = -1
        self._boot(0)

    # --- start-up -----------------------------------------------------------------------------
    def _boot(self, now_ns: int) -> None:
        p = self.profile
        self.regs = bytearray(p.initial_fill)
        for i, v in p.initial_registers.items():
            self.regs[i] = v
        self.index = 0
        self.state = p.initial_state
        self.next_sample_ns = now_ns
        self.sample_ns = now_ns   # time of the iteration being run (valid inside `advance`)
        # (reading, state, registers) at which an iteration is a no-op
        self._fixed_point: tuple[int, int, bytes] | None = None
        # (state, SETPOINT_HIGH, DESIRED_STATE, HALF_BAND, MODE) of `_stay`
        self._stay_key: tuple[int, int, int, int, int] | None = None
        self._stay = (0, 255)
        self._first_byte = False
        self._stored = False
        self._warned_past_end = False
        self._last_wdt_clear = now_ns
        self._set_valves(self.state)

    def power_on(self, now_ns: int) -> None:
        self._boot(now_ns)

    # --- inputs and outputs -------------------------------------------------------------------
    @property
    def release_on(self) -> bool:
        return self.valves[0]

    @property
    def inflate_on(self) -> bool:
        return self.valves[1]

    def supply_current_a(self) -> float:
        return CURRENT_VALVE_ON_A if any(self.valves) else CURRENT_HOLD_A

    def _set_valves(self, state: int) -> None:
        valves = (state == RELEASE, state == INFLATE)   # RC4 = SOL1 release, RC5 = SOL2 inflate
        if getattr(self, "valves", None) != valves:
            self.valves = valves
            if self.on_valves is not None:
                self.on_valves(*valves)

    # --- I2C target hooks ---------------------------------------------------------------------
    def on_start(self, read: bool) -> None:
        # a read returns the latest sample: the wiring brings the loop up to this instant first
        if read and self.on_bus is not None:
            self.on_bus("read")
        self._first_byte = not read
        self._stored = False
        self._warned_past_end = False
        if read and self.profile.only_send_pressure and self.regs[REG["ONLY_SEND_PRESSURE"]] == 1:
            self.index = REG["PRESSURE_HIGH"]

    def on_write(self, byte: int) -> bool:
        if self._first_byte:
            self._first_byte = False
            self.index = byte
            return True
        if self.index < ARRAY_SIZE:
            if not self._stored and self.on_bus is not None:
                self.on_bus("sync")     # the samples before this write still see the old values
            self._stored = True
            self.regs[self.index] = byte
        self.index = (self.index + 1) & 0xFF
        return True

    def on_read(self) -> int:
        i = self.index
        self.index = (i + 1) & 0xFF
        if i < ARRAY_SIZE:
            return self.regs[i]
        if not self._warned_past_end:
            self._warned_past_end = True
            log.warning("%s: read past the register array (index %d); the real firmware returns "
                        "RAM beyond it, the emulation returns 0x%02X", self.name, i, READ_PAST_END_FILLER)
        return READ_PAST_END_FILLER

    def on_stop(self) -> None:
        if self._stored and self.on_bus is not None:
            self.on_bus("stored")       # the loop acts on new values from its next sample
        self._stored = False

    # --- faults -------------------------------------------------------------------------------
    def inject_stall(self, now_ns: int, duration_ns: int) -> None:
        """Freeze the firmware loop for `duration_ns` from `now_ns` (valves stay as they are).

        The loop first runs up to `now_ns` (through the wiring, when there is one), so the
        watchdog counts from the last iteration before the stall, not from an older one."""
        if self.on_bus is not None:
            self.on_bus("sync")
        self._stall_until = max(self._stall_until, now_ns + duration_ns)
        if self.on_bus is not None:
            self.on_bus("stored")       # the wiring must look again when the stall ends

    # --- the firmware loop --------------------------------------------------------------------
    def reading(self, pressure_pa: float) -> int:
        """The 10-bit ADC code the firmware would sample at this port pressure."""
        return adc_code(self.sensor.output_v(pressure_pa))

    def decide(self, code10: int) -> int:
        """The state one loop iteration at this reading leads to (no side effects)."""
        mode, desired = self._mode_and_desired()
        s = self.state
        if mode == AUTOMATIC:
            adresh = code10 >> 2
            sp, top, bottom = self._band()
            if s == RELEASE:
                if adresh < sp:
                    s = HOLD
            elif s == HOLD:
                if adresh > top:
                    s = RELEASE
                elif adresh < bottom:
                    s = INFLATE
            elif adresh > sp:
                s = HOLD
        elif mode == MANUAL and desired <= INFLATE:
            s = desired
        return s

    def _mode_and_desired(self) -> tuple[int, int]:
        """MODE and DESIRED_STATE as the loop sees them (c-2019 masks them to their low bits)."""
        mode, desired = self.regs[22], self.regs[18]
        if self.profile.mask_mode_and_state:
            return mode & 1, desired & 0b11
        return mode, desired

    def _band(self) -> tuple[int, int, int]:
        """Set point and the unsaturated band edges, in the profile's arithmetic width."""
        sp, hb = self.regs[16], self.regs[21]
        mask = 0xFF if self.profile.band_bits == 8 else 0xFFFF
        return sp, (sp + hb) & mask, (sp - hb) & mask

    def iterate(self, code10: int) -> None:
        """One loop iteration with the ADC returning `code10`."""
        self.regs[19] = code10 >> 2
        self.regs[20] = (code10 & 0b11) << 6
        self.state = self.decide(code10)
        self._set_valves(self.state)

    def stay_range(self) -> tuple[int, int]:
        """The ADRESH readings [lo, hi] at which one loop iteration leaves the state as it is
        (lo > hi: none does). The same rule as `decide`, as an interval: the pneumatic link
        predicts the next crossing with it and `advance` bisects to it."""
        r = self.regs
        key = (self.state, r[16], r[18], r[21], r[22])
        if key != self._stay_key:      # cached: the loop asks at every tick, the inputs rarely move
            self._stay = self._stay_range()
            self._stay_key = key
        return self._stay

    def _stay_range(self) -> tuple[int, int]:
        mode, desired = self._mode_and_desired()
        s = self.state
        if mode == AUTOMATIC:
            sp, top, bottom = self._band()
            if s == RELEASE:
                return sp, 255
            if s == HOLD:
                return bottom, min(top, 255)
            return 0, sp
        if mode == MANUAL and desired <= INFLATE and desired != s:
            return 256, 255
        return 0, 255

    def advance(self, t_end_ns: int, t0_ns: int, p0_pa: float, p1_pa: float) -> None:
        """Run every loop iteration due up to `t_end_ns`, the port pressure moving linearly from
        `p0_pa` at `t0_ns` to `p1_pa` at `t_end_ns`."""
        period = self.profile.loop_period_ns
        t = self.next_sample_ns
        if t > t_end_ns:
            return
        if self._stall_until >= t:
            t, watchdog = self._resume_time(t)
            if t > t_end_ns:
                return
            self._stall_until = -1
            if watchdog:
                self.resets += 1
                log.warning("%s: watchdog reset after a stall of more than %.1f s", self.name,
                            (self.profile.watchdog_ns or 0) / S)   # set whenever it fired
                self._boot(t)
        ramp = _Ramp(self.sensor, t0_ns, t_end_ns, p0_pa, p1_pa, t, period)
        code_end = ramp.code_of(p1_pa)
        regs = self.regs
        if ramp.dp == 0.0 and self._fixed_point == (code_end, self.state, bytes(regs[16:23])):
            # the last interval ended on a reading at which an iteration changes nothing, and
            # neither the reading nor the registers have moved since: skip straight to the end
            self.next_sample_ns = t + ((t_end_ns - t) // period + 1) * period
            self._last_wdt_clear = self.next_sample_ns - period
            return
        self._fixed_point = None
        n_last = (t_end_ns - t) // period          # samples t + i * period, i = 0 .. n_last
        t_first = t

        # The pressure moves monotonically, so the readings do, and the readings at which the state
        # persists form one interval (`stay_range`): a run of samples inside it only rewrites
        # ADRESH/ADRESL, so of such a run only the last sample need be iterated. The first sample
        # that leaves the interval (found by bisection) is iterated, and the rule applies afresh.
        i = 0
        while i <= n_last:
            lo_code, hi_code = self.stay_range()
            lo_code, hi_code = 4 * lo_code, 4 * hi_code + 3
            c = ramp.code_at(i)
            if lo_code <= c <= hi_code:
                last = c if i == n_last else ramp.code_at(n_last)
                if lo_code <= last <= hi_code:
                    # no more switching: iterating at the final reading again changes nothing but
                    # ADRESH/ADRESL (`iterate` at a reading inside the stay range, inlined)
                    self.sample_ns = t_first + n_last * period
                    regs[19] = last >> 2
                    regs[20] = (last & 0b11) << 6
                    state = self.state
                    if self.valves != (state == RELEASE, state == INFLATE):
                        self._set_valves(state)
                    if last == code_end:
                        self._fixed_point = (last, state, bytes(regs[16:23]))
                    break
                lo, hi = i, n_last                  # the state persists at lo, leaves it at hi
                while hi - lo > 1:
                    mid = (lo + hi) // 2
                    if lo_code <= ramp.code_at(mid) <= hi_code:
                        lo = mid
                    else:
                        hi = mid
                i, c = hi, ramp.code_at(hi)
            self.sample_ns = t_first + i * period   # a switching sample
            self.iterate(c)
            i += 1
        t = t_first + (n_last + 1) * period
        self.next_sample_ns = t
        self._last_wdt_clear = t - period

    def at_rest(self) -> bool:
        """True when the last iteration ended at a fixed point: at the same reading, more
        iterations change neither state nor registers (until a write, a stall or a new reading)."""
        fp = self._fixed_point
        return (fp is not None and self._stall_until < self.next_sample_ns
                and fp[1] == self.state and fp[2] == bytes(self.regs[16:23]))

    def _resume_time(self, t: int) -> tuple[int, bool]:
        """When the loop runs again after a stall covering sample time `t`, and whether it is the
        c-2019 watchdog (not cleared for longer than its period) that ends the stall."""
        period = self.profile.loop_period_ns
        resume = t + (-(-(self._stall_until - t) // period)) * period
        wdt = self.profile.watchdog_ns
        if wdt is not None and resume - self._last_wdt_clear > wdt:
            return self._last_wdt_clear + wdt, True
        return resume, False

    def stall_end_ns(self, now_ns: int) -> int | None:
        """When the loop next runs after an injected stall covering `now_ns` (the watchdog
        reset's instant when that comes first), or None when the loop is running."""
        if self._stall_until < now_ns:
            return None
        return self._resume_time(max(self.next_sample_ns, now_ns))[0]
