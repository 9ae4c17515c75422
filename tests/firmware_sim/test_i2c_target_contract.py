"""One bus-protocol suite, rerun for every I2C target the emulator has: whatever a master does on
the bus, a target answers bytes in 0..255, never raises, and keeps working afterwards."""

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from bus.clock import Simulator
from bus.i2c import I2CBus
from firmware_sim.ads1115 import ADS1115
from firmware_sim.capacitive_board import CapacitiveBoard, SkinHarness
from firmware_sim.pic_regulator import PicRegulator


def regulator_asm():
    b = PicRegulator("reg", "asm-2018", 38)
    b.power_on(0)
    return b


def regulator_c():
    b = PicRegulator("reg", "c-2019", 38)
    b.power_on(0)
    return b


def ads1115():
    return ADS1115(Simulator(), lambda t_ns: (1.0, 0.25, 0.5, 0.125), np.random.default_rng(7))


def ads1115_listening():
    chip = ADS1115(Simulator(), lambda t_ns: (1.0, 0.25, 0.5, 0.125), np.random.default_rng(7), addr_pin="SCL")
    chip.on_alert = lambda level, t_ns: None
    return chip


def capacitive_board():
    return CapacitiveBoard(Simulator(), lambda t_ns: 60e-12, np.random.default_rng(7), 0x20)


def capacitive_board_on_a_skin():
    # a neighbour on the same skin, measuring (its windows overlap every read of the board under test)
    sim = Simulator()
    skin = SkinHarness()
    neighbour = CapacitiveBoard(sim, lambda t_ns: 300e-12, np.random.default_rng(8), 0x21, harness=skin)
    neighbour.on_start(True)
    return CapacitiveBoard(sim, lambda t_ns: 60e-12, np.random.default_rng(7), 0x20, harness=skin)


TARGETS = {"pic-regulator/asm-2018": regulator_asm, "pic-regulator/c-2019": regulator_c,
           "ads1115": ads1115, "ads1115/on_alert": ads1115_listening,
           "capacitive-board": capacitive_board, "capacitive-board/skin": capacitive_board_on_a_skin}

ops = st.lists(st.one_of(
    st.just(("start",)), st.just(("stop",)),
    st.tuples(st.just("addr"), st.integers(0, 127), st.booleans()),
    st.tuples(st.just("write"), st.integers(0, 255)),
    st.tuples(st.just("read"), st.booleans()),
), max_size=60)


@pytest.mark.parametrize("factory", TARGETS.values(), ids=TARGETS.keys())
@settings(max_examples=150, deadline=None)
@given(seq=ops)
def test_any_master_behaviour_is_survived(factory, seq):
    target = factory()
    bus = I2CBus(lambda: 0)
    bus.attach(target)
    open_ = writing = False
    for op in seq:
        if op[0] == "start":
            assert bus.start() > 0
            open_, writing = True, False
        elif op[0] == "stop":
            assert bus.stop() > 0
            open_ = writing = False
        elif op[0] == "addr":
            ack, cost = bus.address(op[1], op[2])
            # a target that listens to the general call (0x00, write) ACKs it as well
            general = op[1] == 0 and not op[2] and target.responds_to_general_call
            assert ack == (open_ and (op[1] == target.address or general)) and cost > 0
            writing = ack and not op[2]
        elif op[0] == "write":
            ack, _ = bus.write(op[1])
            # the MSSP ACKs every byte written to it (the firmware discards what it cannot
            # store); nobody ACKs a byte outside an addressed write
            assert ack == writing
        else:
            byte, _ = bus.read(op[1])
            assert 0 <= byte <= 255
    bus.stop()
    # still a working target: the contract every board honours is ACK on its address
    bus.start()
    assert bus.address(target.address, False)[0]
    bus.stop()
