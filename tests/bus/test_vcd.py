"""The VCD of I2C traffic decodes, with sigrok's own I2C decoder, to the bytes that were sent."""

import io
import shutil
import subprocess

import pytest

from bus.i2c import I2CBus, I2CTarget
from bus.vcd import write_vcd


class Echo(I2CTarget):
    name = "echo"
    stretch_ns = 3_000

    def on_read(self):
        return 0xA5


def traffic():
    now = [0]
    records = []
    bus = I2CBus(lambda: now[0], trace=records.append)
    bus.attach(Echo(), 0x26)
    t = 1_000_000
    for _ in range(2):
        now[0] = t
        t += bus.start(); t += bus.address(0x26, False)[1]; t += bus.write(0x13)[1]
        now[0] = t
        t += bus.start(); t += bus.address(0x26, True)[1]
        t += bus.read(True)[1]; t += bus.read(False)[1]; t += bus.stop()
        now[0] = t
        t += bus.start(); t += bus.address(0x31, False)[1]; t += bus.stop()   # NACKed
        t += 50_000
    return records


def test_segments_are_timed_as_the_bus_charged():
    recs = traffic()
    buf = io.StringIO()
    assert write_vcd(recs, buf) == 6
    text = buf.getvalue()
    assert text.startswith("$timescale 1ns")
    times = [int(line[1:]) for line in text.splitlines() if line.startswith("#")]
    assert times == sorted(times)
    assert times[-1] <= recs[-1]["t_ns"] + recs[-1]["duration_ns"]


@pytest.mark.skipif(shutil.which("sigrok-cli") is None, reason="sigrok-cli not installed (.ci/run installs it)")
def test_sigrok_decodes_the_vcd(tmp_path):
    path = tmp_path / "i2c.vcd"
    with path.open("w") as f:
        write_vcd(traffic(), f)
    out = subprocess.run(["sigrok-cli", "-I", "vcd", "-i", str(path), "-P", "i2c:scl=scl:sda=sda",
                          "-A", "i2c=address-read:address-write:data-read:data-write:ack:nack"],
                         capture_output=True, text=True, timeout=60, check=True).stdout
    lines = [l.split(":", 1)[1].strip() for l in out.splitlines() if ":" in l]
    lines = [l for l in lines if l not in ("Read", "Write")]   # the decoder's direction rows
    one_round = ["Address write: 26", "ACK", "Data write: 13", "ACK",
                 "Address read: 26", "ACK", "Data read: A5", "ACK", "Data read: A5", "NACK",
                 "Address write: 31", "NACK"]
    assert lines == one_round * 2
