"""Replayed idle passes (`Sketch.idle_path`, uno.py) and the runtime's shortcut past nested runs
with nothing due (`Uno._catch_up`) change nothing anyone can observe.

Absorbed passes (`Sketch.absorbs`: a byte StandardFirmata's parser takes without acting, worked out
at once with the idle pass after it) are part of the replays and are compared the same way.

Each scenario runs twice, as the runtime runs it and as a reference (`replay_idle` off and every
catch-up through `Simulator.run`), and the complete traces are compared for equality: every I2C transaction with its virtual timestamp (and the rig's other trace records),
every byte on the 328P's TX pin at its stop bit, every USB delivery to the host at its virtual
instant, every host byte on the RX line at its stop bit, every pin change, and every loop pass of
the runtime (start, end, asleep, when the next pass is due). The host-driven scenarios also compare
what the host computed. A scenario only counts if the enabled run did replay passes.
"""

from __future__ import annotations

import pytest
from hypothesis import HealthCheck, given, settings, strategies as st

from bus.clock import MS, US, Simulator
from bus.i2c import I2CBus
from bus.urlhandler import protocol_softloop
from firmware_sim.arduino import Uno
from firmware_sim.rig import build_rig
from firmware_sim.sketches.standard_firmata import StandardFirmata
from tests.firmware_sim.test_standard_firmata import BLINK_NS, RegisterFile, i2c_request


class Recorder:
    """Everything observable about one Uno and its world, in one list, in the order it happened."""

    def __init__(self) -> None:
        self.log: list[tuple] = []
        self.passes: list[tuple] = []
        self.uno: Uno | None = None

    def trace(self, record: dict) -> None:
        self.log.append(("trace", tuple(sorted((k, repr(v)) for k, v in record.items()))))

    def attach(self, sim: Simulator, uno: Uno, replay: bool) -> None:
        """`replay` False: the reference runtime (no replays, every catch-up a nested run)."""
        self.uno = uno
        uno.replay_idle = replay
        uno.shortcut_catch_up = replay
        log = self.log
        uno.tx_line.tap = lambda t, b: log.append(("tx", t, b))
        uno.rx_line.tap = lambda t, b: log.append(("rx", t, b))
        uno.usb.attach(lambda data: log.append(("usb", sim.now, bytes(data))))
        uno.pins.on_change(lambda pin, s: log.append(("pin", sim.now, pin, s.mode, s.level, s.duty)))
        uno.on_pass = lambda *p: self.passes.append(p)

    def builder(self, replay: bool):
        def build(spec, overrides, seed, sim):
            rig = build_rig(spec, overrides, seed, sim, trace=self.trace)
            self.attach(sim, rig.uno, replay)
            return rig
        return build


def assert_same(on: Recorder, off: Recorder, absorbed: bool = True) -> None:
    """`absorbed`: the enabled run must also have absorbed bytes (`Sketch.absorbs`)."""
    assert off.uno.replayed_passes == 0 and off.uno.absorbed_passes == 0
    assert on.uno.replayed_passes > 0
    assert on.uno.absorbed_passes > 0 or not absorbed
    assert len(on.log) == len(off.log)
    for i, (a, b) in enumerate(zip(on.log, off.log)):
        assert a == b, f"trace record {i} differs: {a} != {b}"
    assert on.log == off.log
    assert on.passes == off.passes


def through_port(monkeypatch, replay: bool, scenario) -> tuple[Recorder, object]:
    from host.firmata import Firmata
    rec = Recorder()
    monkeypatch.setattr(protocol_softloop, "load_rig_builder", lambda: rec.builder(replay))
    scenario_result = scenario(Firmata)
    return rec, scenario_result


# ================================================================================================
# (1) Fig. D.6 on regulator-bench, shortened, through softloop:// and the host's profile_test
# ================================================================================================
def _d6(Firmata):
    from host import protocols
    with Firmata.open("softloop://regulator-bench", timeout_s=10) as board:
        result = protocols.profile_test(board, 38, levels=(0.0, 100.0, 172.0), hold_s=0.6,
                                        ramp_s=1.5)
        return repr(result), board.port.virtual_time_s


def test_fig_d6_protocol_is_identical_with_and_without_replay(monkeypatch):
    on, r_on = through_port(monkeypatch, True, _d6)
    off, r_off = through_port(monkeypatch, False, _d6)
    assert r_on == r_off
    assert_same(on, off)


# ================================================================================================
# (2) the beam's 10 Hz PID on sma-prismatic, shortened (tests/benchmarks/run.py beam_pid_rtf)
# ================================================================================================
def _beam(Firmata):
    from host.beam_calibration import calibrate
    from host.beam_control import PAPER_GAINS, run_closed_loop
    from host.beam_references import Phase, Program, step
    with Firmata.open("softloop://sma-prismatic", timeout_s=10) as board:
        cal = calibrate(board)
        program = Program(tuple(Phase(f"step {a:+g}", 1.5, step(a, 1.5)) for a in (30.0, -30.0)))
        trace = run_closed_loop(board, cal, program, PAPER_GAINS["prismatic"])
        return repr(cal), repr(trace), board.port.virtual_time_s


def test_beam_pid_is_identical_with_and_without_replay(monkeypatch):
    on, r_on = through_port(monkeypatch, True, _beam)
    off, r_off = through_port(monkeypatch, False, _beam)
    assert r_on == r_off
    assert_same(on, off)


# ================================================================================================
# (3) random Firmata host traffic and pin changes at random virtual instants
# ================================================================================================
_pin = st.integers(0, 21)
_message = st.one_of(
    st.builds(lambda p, m: bytes([0xF4, p, m]), _pin,
              st.sampled_from([0, 1, 2, 3, 4, 6, 0x0A, 0x0B, 0x7F, 0x55])),
    st.builds(lambda ch, v: bytes([0xC0 | ch, v]), st.integers(0, 7), st.integers(0, 1)),
    st.builds(lambda port, v: bytes([0xD0 | port, v]), st.integers(0, 3), st.integers(0, 1)),
    st.builds(lambda port, v: bytes([0x90 | port, v & 0x7F, v >> 7]), st.integers(0, 3),
              st.integers(0, 0x3FFF)),
    st.builds(lambda p, v: bytes([0xE0 | p, v & 0x7F, v >> 7]), st.integers(0, 15),
              st.integers(0, 0x3FFF)),
    st.builds(lambda p, v: bytes([0xF5, p, v]), _pin, st.integers(0, 1)),
    st.builds(lambda ms: bytes([0xF0, 0x7A, ms & 0x7F, ms >> 7, 0xF7]),
              st.one_of(st.integers(0, 40), st.integers(0, 0x3FFF))),
    st.builds(lambda us: bytes([0xF0, 0x78, us & 0x7F, us >> 7, 0xF7]), st.integers(0, 500)),
    st.builds(lambda a, m, d: i2c_request(a, m, *d), st.sampled_from([0x42, 0x42, 0x50]),
              st.sampled_from([0x00, 0x08, 0x10, 0x18, 0x48, 0x50, 0x20]),
              st.lists(st.integers(0, 260), max_size=3)),
    st.sampled_from([b"\xF9", b"\xFF", b"\xF0\x79\xF7", b"\xF0\x6B\xF7", b"\xF0\x69\xF7",
                     b"\xF0\x6D\x0D\xF7", b"\xF0\x76\x42", b"\xF0\xF7", b"\xF7"]),
    st.binary(min_size=1, max_size=12),
)
_delay = st.one_of(st.integers(0, 12 * US), st.integers(0, 400 * US), st.integers(0, 40 * MS))
_step = st.one_of(
    st.tuples(_delay, st.just("write"), st.lists(_message, min_size=1, max_size=3).map(b"".join)),
    st.tuples(_delay, st.just("pin"), st.tuples(st.integers(2, 19),
                                                st.sampled_from([0.0, 5.0, 2.4, None]))),
)


def _sampling_uno(replay: bool, interval_ms: int, regs: RegisterFile | None = None):
    """A booted Uno (recorded) with a register file at 0x42 read continuously every `interval_ms`
    from 20 ms after the blink; returns (sim, uno, recorder)."""
    sim = Simulator()
    rec = Recorder()
    bus = I2CBus(lambda: sim.now, trace=rec.trace)
    bus.attach(regs or RegisterFile())
    uno = Uno(sim, bus, StandardFirmata)
    rec.attach(sim, uno, replay)
    uno.power_on()
    sim.run(until=BLINK_NS + 20 * MS)
    uno.usb.host_write(bytes([0xF0, 0x7A, interval_ms, 0, 0xF7]) + i2c_request(0x42, 0x10, 0x10, 2))
    return sim, uno, rec


def _run_random(steps, replay: bool, absorb: bool = False, at_instants: bool = False) -> Recorder:
    """`at_instants` False: the host acts whenever its `run(until=…)` returns, at `now` (which a
    pass's catch-up may have carried a few µs past `until`); True: each step is an event at its
    own instant, the running sum of the delays."""
    regs = RegisterFile()
    regs.regs[:] = bytes(range(256))
    # a continuous read at a short interval from the start, so the sampling passes (and the
    # passes after them) are many whatever the host does next
    sim, uno, rec = _sampling_uno(replay, 3, regs)
    uno.absorb_bytes = absorb
    t = sim.now
    for delay, kind, arg in steps:
        action = uno.usb.host_write if kind == "write" else lambda a: uno.pins.set_input_voltage_v(*a)
        if at_instants:
            t += delay
            sim.call_at(t, action, arg)
        else:
            sim.run(until=sim.now + delay)
            action(arg)
            t = sim.now
    sim.run(until=t + 60 * MS)
    return rec


@settings(max_examples=120, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(steps=st.lists(_step, max_size=25))
def test_random_firmata_traffic_is_identical_with_and_without_replay(steps):
    on, off = _run_random(steps, True), _run_random(steps, False)
    assert_same(on, off, absorbed=False)


@settings(max_examples=120, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(steps=st.lists(_step, max_size=25))
def test_random_firmata_traffic_at_set_instants_is_identical_with_absorbed_bytes(steps):
    """Absorbed passes do not carry the scheduler's `now` to their read instants (uno.py): a
    host acting at whatever `now` a run left could act a few µs earlier than with the passes run.
    So here the host's bytes and pin changes come at instants of their own."""
    on = _run_random(steps, True, absorb=True, at_instants=True)
    off = _run_random(steps, False, at_instants=True)
    assert_same(on, off, absorbed=False)


def _sampling_bench(replay: bool, byte_at: int | None = None) -> Recorder:
    """Continuous reads of the register file every 10 ms; with `byte_at`, REPORT_VERSION from the
    host whose stop bit ends at that instant."""
    sim, uno, rec = _sampling_uno(replay, 10)
    if byte_at is not None:
        sim.run(until=byte_at - uno.rx_line.byte_ns)
        uno.usb.host_write(b"\xF9")
    sim.run(until=BLINK_NS + 100 * MS)
    return rec


def test_a_byte_arriving_inside_a_replayed_pass_is_read_by_it():
    """A byte whose stop bit ends between the end of a pass with an effect and the serial read of
    the pass after it is read by that pass, replayed or not (so the replay falls back to the
    sketch), and one arriving just after the read wakes the sleeping CPU as usual."""
    plain = _sampling_bench(False)
    start = BLINK_NS + 50 * MS
    # a sampling pass (it has an effect) and the idle pass after it, which starts where it ends
    i = next(i for i, (s, e, asleep, _) in enumerate(plain.passes)
             if s > start and not asleep and plain.passes[i + 1][2])
    end = plain.passes[i][1]
    assert plain.passes[i + 1][0] == end
    base = _sampling_bench(True).uno.replay_fallbacks
    for offset in range(-1 * US, 3 * US, 125):
        on, off = _sampling_bench(True, end + offset), _sampling_bench(False, end + offset)
        assert_same(on, off)
        # the replayed pass reads at 1 µs (Serial.available() after checkDigitalInputs); a byte
        # that came after the sampling pass looked at the ring is in it by then
        assert on.uno.replay_fallbacks == base + (offset <= 1 * US)


def _absorb_bench(replay: bool, pin_at: int | None = None) -> Recorder:
    """Sampling every 10 ms, then a 17-byte I2C write from the host; with `pin_at`, a pin change
    (as an event) at that instant."""
    sim, uno, rec = _sampling_uno(replay, 10)
    sim.run(until=BLINK_NS + 45 * MS)
    uno.usb.host_write(i2c_request(0x42, 0x00, *range(6)))
    if pin_at is not None:
        sim.call_at(pin_at, uno.pins.set_input_voltage_v, 7, 5.0)
    sim.run(until=BLINK_NS + 100 * MS)
    return rec


def test_a_pin_change_anywhere_in_absorbed_passes_changes_nothing():
    """The pin change comes at every instant from just before a mid-message byte arrives to just
    after the idle pass after the one that reads it: in the runtime's run the two passes are
    absorbed (worked out when the byte arrives) unless the change is already scheduled inside
    them, and the traces are the same as with every pass run."""
    plain = _absorb_bench(False)
    msg = BLINK_NS + 45 * MS
    # the 8th byte's pass (it consumes the byte: an effect) and the idle pass after it
    passes = [(i, p) for i, p in enumerate(plain.passes) if p[0] > msg and not p[2]]
    i, (start, _, _, _) = passes[7]
    end = plain.passes[i + 1][1]
    arrival = start - 4 * US
    runs = 0
    for t in range(arrival - 2 * US, end + 3 * US, 500):
        on, off = _absorb_bench(True, t), _absorb_bench(False, t)
        assert_same(on, off)
        runs += on.uno.absorbed_passes
    assert runs > 0


def _pass_starts(rec: Recorder, after: int, long_ns: int = 0) -> list[int]:
    """Starts of the passes after `after` that had an effect (longer than `long_ns`)."""
    return [p[0] for p in rec.passes if p[0] > after and not p[2] and p[1] - p[0] > long_ns]


def test_a_pin_change_made_between_runs_inside_absorbed_passes_changes_nothing():
    """As above, but the pin changes when the caller's `run(until=…)` returns (not as an event
    already queued, which `_absorb` would see): from the byte's arrival to the absorbing pass's
    start the CPU counts as running (`wake()` does nothing, as the pass already due comes first
    with the passes run), after the idle pass as asleep. (Between the two, a caller acting at
    `now` acts a few µs earlier than with the passes run, whose nested catch-ups carry `now`
    past `until`: the one difference uno.py documents.)"""
    def bench(replay, pin_at):
        sim, uno, rec = _sampling_uno(replay, 10)
        sim.run(until=BLINK_NS + 45 * MS)
        uno.usb.host_write(i2c_request(0x42, 0x00, *range(6)))
        sim.run(until=pin_at)
        uno.pins.set_input_voltage_v(7, 5.0)
        sim.run(until=BLINK_NS + 100 * MS)
        return rec

    plain = bench(False, BLINK_NS + 99 * MS)
    i = plain.passes.index(next(p for p in plain.passes if p[0] == _pass_starts(plain, BLINK_NS + 45 * MS)[7]))
    start, end = plain.passes[i][0], plain.passes[i + 1][1]      # the byte's pass, its idle pass
    absorbed = 0
    for t in [*range(start - 6 * US, start + 1, 250), *range(end, end + 4 * US, 250)]:
        on, off = bench(True, t), bench(False, t)
        assert_same(on, off, absorbed=False)
        absorbed += on.uno.absorbed_passes
    assert absorbed > 0


def test_a_message_starting_across_a_sampling_instant_changes_nothing():
    """The first byte of a host message arrives at every instant around a sampling pass: millis()
    reaches the sampling time inside the passes that would take it, and then they are run."""
    def bench(replay, arrival):
        sim, uno, rec = _sampling_uno(replay, 10)
        sim.call_at(arrival - uno.rx_line.byte_ns, uno.usb.host_write, bytes([0xF0, 0x7A, 10, 0, 0xF7]))
        sim.run(until=BLINK_NS + 120 * MS)
        return rec

    sampling = _pass_starts(bench(False, BLINK_NS + 100 * MS), BLINK_NS + 60 * MS, 50 * US)[0]
    absorbed = 0
    for t in range(sampling - 20 * US, sampling + 2 * US, 500):
        on, off = bench(True, t), bench(False, t)
        assert_same(on, off, absorbed=False)
        absorbed += on.uno.absorbed_passes
    assert absorbed > 0


def test_replay_switched_on_mid_run_learns_absorbed_passes_from_the_right_pass():
    """With replays switched on while a continuous read runs, the first byte that may be absorbed
    can come just before a sampling pass, which reads it and reports: that pass must not be
    learned as one that only absorbed a byte (every later absorbed pass would be misplaced)."""
    def bench(replay_at, arrival):
        sim, uno, rec = _sampling_uno(False, 10)
        if replay_at is not None:
            sim.call_at(replay_at, setattr, uno, "replay_idle", True)
        sim.call_at(arrival - uno.rx_line.byte_ns, uno.usb.host_write, b"\xF0")
        sim.call_at(arrival + 3 * MS, uno.usb.host_write, bytes([0x7A, 10, 0, 0xF7]))
        sim.run(until=BLINK_NS + 200 * MS)
        return rec

    sampling = _pass_starts(bench(None, BLINK_NS + 190 * MS), BLINK_NS + 100 * MS, 50 * US)[0]
    for d in range(0, 8 * US, 500):
        on, off = bench(BLINK_NS + 60 * MS, sampling - d), bench(None, sampling - d)
        assert on.uno.absorbed_passes > 0
        assert on.log == off.log and on.passes == off.passes, d


@pytest.mark.parametrize("replay", [True, False])
def test_replay_switch_and_counter(replay):
    sim = Simulator()
    uno = Uno(sim, I2CBus(lambda: sim.now), StandardFirmata)
    uno.replay_idle = replay
    uno.power_on()
    sim.run(until=BLINK_NS + 20 * MS)
    for _ in range(5):
        uno.usb.host_write(b"\xF9")
        sim.run(until=sim.now + 10 * MS)
    assert (uno.replayed_passes > 0) == replay
