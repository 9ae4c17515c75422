"""Rig files: loading, overrides, describe, errors with file and line, determinism."""

import io
import json
import logging

import pytest

from bus.clock import MS, S
from bus.trace import JsonlTrace
from firmware_sim.rig import RigError, build_rig, builtin_rigs

GOOD = """\
name = "t"
seed = 3

[bus]
clock_hz = 400000

[uno]
sketch = "standard_firmata"

[[regulator]]
name = "a"
address = 40
profile = "c-2019"
actuator = "m"

[[regulator]]
name = "b"
address = 41
actuator = "m"

[[actuator]]
name = "m"
"""


def write(tmp_path, text, name="rig.toml"):
    p = tmp_path / name
    p.write_text(text)
    return str(p)


def test_builtin_rigs_and_describe():
    assert {"regulator-bench", "regulator-disturbance"} <= set(builtin_rigs())
    d = build_rig("regulator-bench").describe()
    json.dumps(d)
    regs = [x for x in d["devices"] if x["kind"] == "pic-regulator"]
    assert [(r["address"], r["profile"]) for r in regs] == [(38, "asm-2018"), (39, "asm-2018")]
    assert all(r["plant"]["supply_kpa"] == 190.0 for r in regs)
    assert d["bus"]["clock_hz"] == 100000
    rig = build_rig("regulator-disturbance")
    assert list(rig.pneumatics) == ["mckibben"] and rig.pneumatics["mckibben"].plant.connections == (0, 0)
    assert len(build_rig("regulator-bench").pneumatics) == 2      # two actuators: two networks


def test_a_rig_file_builds_what_it_says(tmp_path):
    rig = build_rig(write(tmp_path, GOOD))
    assert rig.bus.clock_hz == 400000 and rig.seed == 3
    assert rig.regulators["a"].profile.name == "c-2019" and rig.regulators["b"].profile.name == "asm-2018"
    assert sorted(rig.bus.targets()) == [40, 41]


def test_overrides_by_table_kind_and_device(tmp_path):
    path = write(tmp_path, GOOD)
    rig = build_rig(path, {"regulator.profile": "asm-2018", "b.supply_kpa": "150", "bus.clock_hz": "100000",
                           "seed": "9"})
    assert {r.profile.name for r in rig.regulators.values()} == {"asm-2018"}
    assert rig.config["regulator"][1]["supply_kpa"] == 150.0 and rig.config["regulator"][0]["supply_kpa"] == 190.0
    assert rig.bus.clock_hz == 100000 and rig.seed == 9
    for bad, msg in [({"nope.x": "1"}, "no table, device kind or device named 'nope'"),
                     ({"a.colour": "1"}, "no settable field 'colour'"),
                     ({"b.address": "forty"}, "not a int"),
                     ({"colour": "1"}, "TABLE.FIELD"),
                     ({"a.supply_kpa": ""}, "override a.supply_kpa: no value given")]:
        with pytest.raises(RigError, match=msg):
            build_rig(path, bad)


def test_a_device_can_be_disconnected_at_an_instant(tmp_path):
    """`disconnect_s`: the device's wires come off the bus then; it ACKs before and NACKs after."""
    def acks(bus, addr):
        bus.start()
        ok = bus.address(addr, read=False)[0]
        bus.stop()
        return ok
    rig = build_rig(write(tmp_path, GOOD), {"a.disconnect_s": "0.5"})
    rig.start()
    rig.sim.run(until=400 * MS)
    assert acks(rig.bus, 40) and acks(rig.bus, 41)
    rig.sim.run(until=600 * MS)
    assert not acks(rig.bus, 40) and acks(rig.bus, 41)
    # a device whose name has dots is named up to its last dot
    skin = build_rig("skin-1seg", {"skin1.v2.disconnect_s": "0"})
    skin.start()
    skin.sim.run(until=1 * MS)
    assert not acks(skin.bus, 21) and acks(skin.bus, 20)


def test_a_bare_field_names_the_one_table_or_kind_that_has_it(tmp_path):
    path = write(tmp_path, GOOD)
    rig = build_rig(path, {"supply_kpa": "150", "clock_hz": "400000"})
    assert [r["supply_kpa"] for r in rig.config["regulator"]] == [150.0, 150.0]
    assert rig.bus.clock_hz == 400000
    # `address` belongs to regulators and converters alike once the rig has both
    both = GOOD + '\n[[ads1115]]\nname = "adc"\naddress = 72\n'
    with pytest.raises(RigError, match="field of regulator and ads1115: say which"):
        build_rig(write(tmp_path, both), {"address": "9"})


@pytest.mark.parametrize("text, line, msg", [
    (GOOD.replace('address = 41', 'address = 40'), 18, "claimed by both a and b"),
    (GOOD.replace('clock_hz = 400000', 'clock_hz = = 4'), 5, "Invalid value"),
    (GOOD.replace('profile = "c-2019"', 'profile = "c-2020"'), 13, "unknown regulator profile 'c-2020'"),
    (GOOD.replace('actuator = "m"\n\n[[regulator]]', 'actuator = "q"\n\n[[regulator]]'), 14, "unknown actuator 'q'"),
    (GOOD.replace('seed = 3', 'seed = 3\ncolour = "red"'), 3, "unknown key 'colour'"),
    (GOOD.replace('address = 41', 'address = 141'), 18, "not 7-bit"),
    (GOOD.replace('address = 41\n', ''), 16, "missing required key 'address'"),
    (GOOD.replace('address = 40', 'address = "forty"'), 12, "address must be int"),
    (GOOD + 'load_n = nan\n', 23, "load_n must be a finite number, got nan"),
    (GOOD + 'rest_length_m = inf\n', 23, "rest_length_m must be a finite number, got inf"),
    (GOOD + 'load_n = 100000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000'
     '000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000'
     '000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000'
     '0000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000\n', 23,
     "load_n must be a finite number"),
    (GOOD.replace('actuator = "m"\n\n[[regulator]]', 'actuator = "m"\nsupply_kpa = inf\n\n[[regulator]]'), 15,
     "supply_kpa must be a finite number"),
    (GOOD + '\n[[stepper]]\nname = "s"\n', 24, "unknown table [stepper]"),
    (GOOD.replace('seed = 3', 'seed = 3\nfoo = {bar = 1}'), 3, "unknown table [foo]"),
    (GOOD.replace('seed = 3', 'seed = 3\nfoo.bar = 1'), 3, "unknown table [foo]"),
    (GOOD.replace('[[actuator]]', '[actuator]'), 21, "[[actuator]] must be an array of tables"),
    (GOOD.replace('actuator = "m"\n\n[[regulator]]', 'actuator = "m"\nsensor = "bogus"\n\n[[regulator]]'), 15,
     "unknown ASDX part 'bogus'"),
    (GOOD.replace('sketch = "standard_firmata"', 'sketch = "nope"'), 8, "uno.sketch: cannot load sketch 'nope'"),
    (GOOD.replace('sketch = "standard_firmata"', 'sketch = "..x"'), 8, "uno.sketch: cannot load sketch '..x': "),
])
def test_broken_rig_files_name_file_and_line(tmp_path, text, line, msg):
    path = write(tmp_path, text)
    with pytest.raises(RigError) as e:
        build_rig(path)
    text_ = str(e.value)
    assert "\n" not in text_
    assert text_.startswith(f"{path}:{line}:"), text_
    assert msg in text_


def test_a_rig_file_that_is_not_utf8_and_a_sketch_that_does_not_compile(tmp_path):
    p = tmp_path / "bin.toml"
    p.write_bytes(b'name = "t"\n\xff\xfe')
    with pytest.raises(RigError, match=r"bin\.toml:2: not UTF-8 text \(byte 0xFF at offset 11\)"):
        build_rig(str(p))
    bad = tmp_path / "badsketch.py"
    bad.write_text("def (:\n")
    with pytest.raises(RigError) as e:
        build_rig(write(tmp_path, GOOD.replace('sketch = "standard_firmata"', f'sketch = "{bad}"')))
    assert "\n" not in str(e.value) and ":8: uno.sketch: cannot load sketch" in str(e.value)
    assert "SyntaxError: invalid syntax" in str(e.value)
    loud = tmp_path / "loud.py"
    loud.write_text("raise RuntimeError('boom\\nsecond line')\n")
    with pytest.raises(RigError) as e:
        build_rig(write(tmp_path, GOOD.replace('sketch = "standard_firmata"', f'sketch = "{loud}"')))
    assert str(e.value).endswith("RuntimeError: boom second line")


def test_non_finite_overrides_are_refused(tmp_path):
    for key, text in (("a.supply_kpa", "inf"), ("m.load_n", "nan")):
        with pytest.raises(RigError, match=f"override {key}: '{text}' is not a finite number"):
            build_rig(write(tmp_path, GOOD), {key: text})


def test_unknown_rig_and_missing_file():
    with pytest.raises(RigError, match="unknown rig 'nope'; built-in rigs: .*regulator-bench"):
        build_rig("nope")
    with pytest.raises(RigError, match="no such rig file"):
        build_rig("/tmp/does/not/exist.toml")


def test_reserved_address_warns_at_load(tmp_path, caplog):
    with caplog.at_level(logging.WARNING):
        build_rig(write(tmp_path, GOOD.replace("address = 41", "address = 120")))
    assert "reserved I2C address 0x78" in caplog.text


def run_traced(seed):
    out = io.StringIO()
    rig = build_rig("regulator-bench", seed=seed, trace=JsonlTrace(out))
    host = []
    rig.usb.attach(lambda d: host.append((rig.sim.now, d)))
    rig.start()
    rig.usb.host_open()
    sim = rig.sim
    # the host's bytes at fixed virtual times: I2C config, set point 160 counts on 38, auto mode,
    # half band 2, then continuous reads of the pressure of both boards
    def at(t, data):
        sim.call_at(t, rig.usb.host_write, bytes(data))
    at(3500 * MS, [0xF0, 0x78, 0, 0, 0xF7])
    at(3600 * MS, [0xF0, 0x76, 38, 0, 21, 0, 2, 0, 0xF7])
    at(3700 * MS, [0xF0, 0x76, 38, 0, 16, 0, 160 & 0x7F, 1, 0xF7])
    at(3800 * MS, [0xF0, 0x76, 38, 0, 22, 0, 0, 0, 0xF7])
    at(3900 * MS, [0xF0, 0x76, 38, 0x10, 19, 0, 2, 0, 0xF7])
    at(3900 * MS, [0xF0, 0x76, 39, 0x10, 19, 0, 2, 0, 0xF7])
    sim.run(until=6 * S)
    return out.getvalue(), host


def test_same_seed_same_trace_byte_for_byte():
    a, host_a = run_traced(11)
    b, host_b = run_traced(11)
    assert a == b and host_a == host_b
    assert a.count('"kind":"i2c"') > 100            # the continuous reads ran
    c, _ = run_traced(12)
    assert c != a                                     # another seed: other sensor errors
