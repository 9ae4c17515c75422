"""Wall time of StandardFirmata in fast mode: 10 s of virtual time with two continuous I2C queries
(2 bytes each) at a 10 ms sampling interval, against a register-file target.

Run from the repository root:  python -m tests.benchmarks.bench_standard_firmata
Prints figures; asserts nothing about wall time.
"""

from __future__ import annotations

import time

from bus.clock import MS, S, Simulator
from bus.i2c import I2CBus
from firmware_sim.arduino import Uno
from firmware_sim.sketches.standard_firmata import StandardFirmata
from tests.firmware_sim.test_standard_firmata import RegisterFile


def run(virtual_s: float = 10.0) -> dict:
    sim = Simulator()
    bus = I2CBus(lambda: sim.now)
    bus.attach(RegisterFile(0x42))
    bus.attach(RegisterFile(0x43))
    uno = Uno(sim, bus, StandardFirmata)
    received = bytearray()
    uno.usb.attach(received.extend)
    uno.power_on()
    sim.run(until=2200 * MS)
    uno.usb.host_write(bytes([0xF0, 0x78, 0, 0, 0xF7,                 # I2C_CONFIG
                              0xF0, 0x7A, 10, 0, 0xF7,                # SAMPLING_INTERVAL 10 ms
                              0xF0, 0x76, 0x42, 0x10, 0x00, 0x00, 0x02, 0x00, 0xF7,
                              0xF0, 0x76, 0x43, 0x10, 0x04, 0x00, 0x02, 0x00, 0xF7]))
    sim.run(until=sim.now + 50 * MS)
    received.clear()
    start_ns = sim.now
    t0 = time.perf_counter()
    sim.run(until=start_ns + int(virtual_s * S))
    wall = time.perf_counter() - t0
    replies = received.count(0x77)    # 0x77 appears only as the I2C_REPLY command byte here
    return {"virtual_s": virtual_s, "wall_s": wall, "speed_x": virtual_s / wall,
            "i2c_replies": replies, "bytes_to_host": len(received),
            "i2c_transactions": bus.transactions}


if __name__ == "__main__":
    r = run()
    print(f"StandardFirmata, 2 continuous I2C queries (2 bytes) at 10 ms: "
          f"{r['virtual_s']:.0f} s virtual in {r['wall_s']:.3f} s wall "
          f"({r['speed_x']:.0f}x real time); {r['i2c_replies']} I2C_REPLY messages, "
          f"{r['bytes_to_host']} bytes to the host, {r['i2c_transactions']} I2C segments")
