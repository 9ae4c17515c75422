"""Line-level VCD of I2C traffic, for logic-analyzer decoders (sigrok's `i2c` decoder, PulseView).

Takes the transaction records the bus traces (`bus/i2c.py`: `t_ns`, `addr`, `rw`, `data`, `acks`,
`addr_ack`, `end`, `period_ns`, `stretch_ns`) and draws SCL and SDA with a timescale of 1 ns. Each
bit takes one SCL period: SDA changes an eighth of a period in, while SCL is low; SCL is high for
the middle half. START and STOP take one period each, as the bus charges them; a repeated START
begins with SDA released while SCL is low. Clock stretching appears as SCL held low after a
byte's ACK bit. Idle lines are high (pull-ups).
"""

from __future__ import annotations

from typing import IO, Iterable

SCL, SDA = "!", '"'


def _segment(rec: dict, restart: bool) -> list[tuple[int, str, int]]:
    t, T = rec["t_ns"], rec["period_ns"]
    ev: list[tuple[int, str, int]] = []
    # START (or repeated START): SDA falls while SCL is high
    if restart:
        ev += [(t, SDA, 1), (t + T // 4, SCL, 1)]
    ev += [(t + T // 2, SDA, 0), (t + 3 * T // 4, SCL, 0)]
    t += T
    first = (rec["addr"] << 1) | (1 if rec["rw"] == "r" else 0)
    frames = [(first, rec["addr_ack"])] + list(zip(rec["data"], rec["acks"]))
    for byte, ack in frames:
        bits = [(byte >> (7 - i)) & 1 for i in range(8)] + [0 if ack else 1]
        for bit in bits:
            ev += [(t + T // 8, SDA, bit), (t + T // 4, SCL, 1), (t + 3 * T // 4, SCL, 0)]
            t += T
        t += rec.get("stretch_ns", 0) if rec["addr_ack"] else 0
    if rec["end"] == "stop":
        ev += [(t + T // 8, SDA, 0), (t + T // 4, SCL, 1), (t + T // 2, SDA, 1)]
    return ev


def write_vcd(records: Iterable[dict], out: IO[str], bus: str | None = None) -> int:
    """Write the I2C records (of one bus, if named) as VCD; returns the number of segments."""
    events: list[tuple[int, str, int]] = []
    restart, n = False, 0
    for rec in records:
        if rec.get("kind", "i2c") != "i2c" or (bus is not None and rec.get("bus") != bus):
            continue
        events += _segment(rec, restart)
        restart = rec["end"] == "restart"
        n += 1
    out.write("$timescale 1ns $end\n$scope module i2c $end\n"
              f"$var wire 1 {SCL} scl $end\n$var wire 1 {SDA} sda $end\n"
              "$upscope $end\n$enddefinitions $end\n#0\n1!\n1\"\n")
    level = {SCL: 1, SDA: 1}
    current = 0
    for t, sig, v in sorted(events, key=lambda e: e[0]):
        if level[sig] == v:
            continue
        level[sig] = v
        if t != current:
            out.write(f"#{t}\n")
            current = t
        out.write(f"{v}{sig}\n")
    return n
