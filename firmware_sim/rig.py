"""Rigs: TOML files that say which boards sit on the bus, with which firmware, driving which plant.

A rig file has top-level `name`, `description`, `seed`; a `[bus]` table (`clock_hz`); an `[uno]`
table (`sketch`: a built-in sketch name such as `standard_firmata`, a dotted module path, or a
path to a `.py` file defining a `Sketch` subclass as `SKETCH`); and arrays of device tables:
`[[regulator]]` (`name`, `address`, `profile`, `actuator`, `supply_kpa`, `tube_length_m`,
`tube_bore_m`, `sensor`) and `[[actuator]]` (`name`, `rest_length_m`, `diameter_m`, `load_n`) for
the pneumatic bench; `[[ads1115]]` (`name`, `address`, `vdd_v`) and `[[beam]]` (`name`, `type`:
`prismatic`, `nonprismatic` or `nonhomogeneous`; `ads1115`: the converter its gauges feed;
`left_pin`, `right_pin`: the Uno PWM pins of its coils' drivers; `left_ain`, `right_ain`: the
converter inputs of its gauges; `reference_ain`: 3 where the conditioning board's 2.50 V
reference is wired to AIN3, so that a host can read each gauge differentially against it (AIN3 is
the one input the ADS1115's pairs AIN0-AIN3, AIN1-AIN3, AIN2-AIN3 share; the built-in beam rigs
wire it), -1 where it is not; `overheat_c`: the coil temperature reported as overheating, above
the 22 °C room and below the 390 °C the coils were shape-set at) for the SMA beams of seed
chapter 4; `[[skin_robot]]` (`name`, `preset`: `skin-1seg`, `skin-2seg` or `skin-twist`;
`material`: the segment elastomer of `skin-1seg`; `radius_mm`: the segments' radius, 0 for the
preset's 17.5 mm or 15 mm; `actuator_model`: `polynomial`, eq. 8.6 with Tables C.2-C.3, or
`chou-hannaford`, eq. 8.5; `sensors`: `ch7`, the chapter-7 80 mm sensors riding on the McKibbens,
or `ch8`, appendix C.3.4's 90/60 mm ones, on the parallel skins), `[[capsensor]]` (`name`,
`address`, `robot`, `sensor`: the robot's sensor index) and, on `[[actuator]]`, `robot` and
`robot_actuator` (the robot's actuator whose length the chamber takes) for the robotic skins of
seed chapters 6-8.
Built-in rigs ship in `firmware_sim/rigs/` and are named without the suffix (`regulator-bench`).

Overrides (`softloop-emu RIG --set KEY=VALUE`, `softloop://RIG?KEY=VALUE`) name a parameter:
`seed`; `TABLE.FIELD` (`bus.clock_hz`, `uno.sketch`); `KIND.FIELD` for every device of a kind
(`regulator.profile=c-2019`); `DEVICE.FIELD` for one device by name (`reg38.supply_kpa=150`); or a
bare `FIELD` that only one table or device kind of the rig has (`material=smoothsil935`).
Values are parsed as the type the field already has.

Errors are `RigError`s with one line: `FILE:LINE: message` where the line is known.

Each device draws its random numbers (sensor calibration error) from its own generator seeded by
(rig seed, device name), so adding a device does not change what the others draw.
"""

from __future__ import annotations

import importlib
import importlib.util
import math
import tomllib
import zlib
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any, Callable

import numpy as np

from bus.clock import S, Simulator
from bus.i2c import DuplicateAddress, I2CBus
from firmware_sim.ads1115 import ADS1115
from firmware_sim.asdx import PARTS as ASDX_PARTS
from firmware_sim.arduino.pins import PWM_FREQUENCY_HZ
from firmware_sim.arduino.uno import Sketch, Uno
from firmware_sim.beam_link import REFERENCE, AdcInputs, AngleJigControl, AngleScaleReader, BeamLink
from firmware_sim.capacitive_board import CIRCUIT, CapacitiveBoard, SkinHarness
from firmware_sim.pic_regulator import PROFILES, PicRegulator
from firmware_sim.pneumatic_link import PneumaticLink
from firmware_sim.skin_link import (ActuatorFixtureControl, CameraControl, RulerControl, SkinLink,
                                    TensileFixtureControl)
from firmware_sim.sma_driver import SmaDriver
from firmware_sim.strain_conditioner import StrainConditioner
from plants.beam import BEAMS, Beam
from plants.sma import CoilParams
from plants.mckibben import McKibben, McKibbenParams
from plants.pneumatics import ChannelParams, PneumaticPlant
from plants.segment import MATERIALS
from plants.skin import skin_mckibben_params
from plants.skin_instruments import Camera, Ruler
from plants.skin_robot import ACTUATOR_MODELS, SENSOR_SETS, SKIN_PRESETS, build_robot

RIG_DIR = Path(__file__).with_name("rigs")
#: the coils' room temperature (plants/sma.py), the floor of a beam's `overheat_c`
COIL_AMBIENT_K = CoilParams().ambient_k
SKETCH_PACKAGE = "firmware_sim.sketches"


class RigError(ValueError):
    """A rig that cannot be built; the message is one line, with FILE:LINE where known."""


# --- schema: field -> (type, default); None default = required ------------------------------
# Defaults are the regulator bench of seed appendix D: ~190 kPa supply (D.5), 30 cm of 3.2 mm
# tubing (D.5.2), the 1 cm x 9 cm McKibben of Fig. D.4; the sensor is the board's ASDXRRX030PDAA5 (D.4).
TOP = {"name": (str, None), "description": (str, ""), "seed": (int, 0)}
TABLES = {
    "bus": {"clock_hz": (float, 100_000.0)},
    "uno": {"sketch": (str, "standard_firmata")},
}
DEVICES = {
    "regulator": {"name": (str, None), "address": (int, None), "profile": (str, "asm-2018"),
                  "actuator": (str, None), "supply_kpa": (float, 190.0),
                  "tube_length_m": (float, 0.30), "tube_bore_m": (float, 0.0032),
                  "sensor": (str, "030PD"), "disconnect_s": (float, -1.0)},
    "actuator": {"name": (str, None), "rest_length_m": (float, 0.09), "diameter_m": (float, 0.01),
                 "load_n": (float, 0.0), "robot": (str, ""), "robot_actuator": (int, -1)},
    # seed ch. 4: ADDR to GND (0x48); drivers on the Timer0 pins 5 and 6 (the "1kHz signal" of 4.5.2)
    "ads1115": {"name": (str, None), "address": (int, 0x48), "vdd_v": (float, 5.0), "disconnect_s": (float, -1.0)},
    "beam": {"name": (str, None), "type": (str, "prismatic"), "ads1115": (str, None),
             "left_pin": (int, 5), "right_pin": (int, 6), "left_ain": (int, 0), "right_ain": (int, 1),
             "reference_ain": (int, -1), "overheat_c": (float, 150.0)},
    # seed ch. 7-8: the skins' segments and their capacitive sensor boards
    # `material`: the segment of skin-1seg (default dragonskin10); the other presets fix theirs
    "skin_robot": {"name": (str, None), "preset": (str, None), "material": (str, ""), "radius_mm": (float, 0.0),
                   "actuator_model": (str, "polynomial"), "sensors": (str, "")},
    "capsensor": {"name": (str, None), "address": (int, None), "robot": (str, None), "sensor": (int, None),
                  "disconnect_s": (float, -1.0)},
}
# `disconnect_s` (regulator, ads1115, capsensor): the virtual instant (s from the rig's start) at
# which the device's wires come off the bus, so that it NACKs from then on; negative, never. A fault
# for testing a host's handling of it (the tests' own, and a lab's before it trusts its code).


def builtin_rigs() -> list[str]:
    return sorted(p.stem for p in RIG_DIR.glob("*.toml"))


def resolve(spec: str) -> Path:
    """A built-in rig name or a path to a TOML file."""
    builtin = RIG_DIR / f"{spec}.toml"
    if builtin.is_file():
        return builtin
    path = Path(spec)
    if path.suffix == ".toml" or "/" in spec:
        if not path.is_file():
            raise RigError(f"{spec}: no such rig file")
        return path
    raise RigError(f"unknown rig {spec!r}; built-in rigs: {', '.join(builtin_rigs())}")


class _Locator:
    """Finds the line of a table or key in the TOML text, for error messages."""

    def __init__(self, path: Path, text: str):
        self.path = path
        self.lines = text.splitlines()

    def line(self, table: str | None = None, index: int | None = None, key: str | None = None) -> int | None:
        current, seen = None, {}
        for n, raw in enumerate(self.lines, 1):
            s = raw.strip()
            if s.startswith("[[") and s.endswith("]]"):
                current = s[2:-2].strip()
                seen[current] = seen.get(current, -1) + 1
                if table == current and index in (None, seen[current]) and key is None:
                    return n
            elif s.startswith("[") and s.endswith("]"):
                current = s[1:-1].strip()
                if table == current and key is None:
                    return n
            elif key is not None and "=" in s and self._key_of(s) == key:
                in_table = current == table and (index is None or seen.get(current) == index)
                if in_table or (table is None and current is None):
                    return n
        return None

    @staticmethod
    def _key_of(line: str) -> str:
        """The first part of a line's key: `"address" = 1` and `foo.bar = 1` give address and foo."""
        return line.split("=", 1)[0].strip().split(".", 1)[0].strip().strip('"').strip("'")

    def mention(self, name: str) -> int | None:
        """The first table header that opens `name` ([name], [[name]], [name.sub]), else the top-level
        key that sets it (a dotted or inline-table key): where a structure the loader refuses is."""
        for n, raw in enumerate(self.lines, 1):
            s = raw.strip()
            head = s.lstrip("[").rstrip("]").strip()
            if s.startswith("[") and (head == name or head.startswith(name + ".")):
                return n
        for n, raw in enumerate(self.lines, 1):
            s = raw.strip()
            if s.startswith("["):
                return None                     # past the top level
            if "=" in s and self._key_of(s) == name:
                return n
        return None

    def error(self, message: str, table=None, index=None, key=None) -> RigError:
        n = self.line(table, index, key)
        if n is None and key is None and table is not None:
            n = self.mention(table)
        if n is None and key is not None and table is None:
            n = self.mention(key)
        where = f"{self.path}:{n}" if n else f"{self.path}"
        return RigError(f"{where}: {message}")


def _coerce(value: Any, kind: type, what: str) -> Any:
    if kind is float and isinstance(value, (int, float)) and not isinstance(value, bool):
        try:
            number = float(value)
        except OverflowError:          # an integer beyond any float
            number = math.inf
        if not math.isfinite(number):  # TOML has nan and inf; no quantity of a rig is either
            raise TypeError(f"{what} must be a finite number, got {value!r}")
        return number
    if kind is int and isinstance(value, int) and not isinstance(value, bool):
        return value
    if kind is str and isinstance(value, str):
        return value
    raise TypeError(f"{what} must be {kind.__name__}, got {value!r}")


def _parse_override(text: str, kind: type, what: str) -> Any:
    try:
        if kind is int:
            return int(text, 0)
        if kind is float:
            value = float(text)
        else:
            return text
    except ValueError:
        raise RigError(f"override {what}: {text!r} is not a {kind.__name__}") from None
    if not math.isfinite(value):
        raise RigError(f"override {what}: {text!r} is not a finite number")
    return value


def load_config(spec: str, overrides: dict[str, str] | None = None, seed: int | None = None) -> tuple[Path, dict]:
    """Read, validate and override a rig file; returns its path and the normalised config."""
    path = resolve(spec)
    try:
        text = path.read_bytes().decode("utf-8")
    except OSError as e:
        raise RigError(f"{path}: cannot read ({e.strerror})") from None
    except UnicodeDecodeError as e:
        line = e.object[:e.start].count(b"\n") + 1
        raise RigError(f"{path}:{line}: not UTF-8 text (byte 0x{e.object[e.start]:02X} at offset {e.start}): "
                       "a rig file is TOML") from None
    try:
        raw = tomllib.loads(text)
    except tomllib.TOMLDecodeError as e:
        msg = str(e)
        line = getattr(e, "lineno", None)
        if line is None and "line " in msg:
            try:
                line = int(msg.rsplit("line ", 1)[1].split(",")[0].split(")")[0])
            except ValueError:
                line = None
        raise RigError(f"{path}:{line}: {msg.split(' (at')[0]}" if line else f"{path}: {msg}") from None
    loc = _Locator(path, text)
    cfg: dict[str, Any] = {}
    for key in raw:
        if key not in TOP and key not in TABLES and key not in DEVICES:
            raise loc.error(f"unknown key {key!r}", key=key) if not isinstance(raw[key], (dict, list)) \
                else loc.error(f"unknown table [{key}]", table=key)
    for key, (kind, default) in TOP.items():
        cfg[key] = _field(raw, key, kind, default, loc, None, None)
    for table, fields in TABLES.items():
        sub = raw.get(table, {})
        if not isinstance(sub, dict):
            raise loc.error(f"[{table}] must be a table", key=table)
        for key in sub:
            if key not in fields:
                raise loc.error(f"unknown key {key!r} in [{table}]", table, None, key)
        cfg[table] = {k: _field(sub, k, kind, d, loc, table, None) for k, (kind, d) in fields.items()}
    names: dict[str, str] = {}
    for kind_name, fields in DEVICES.items():
        items = raw.get(kind_name, [])
        if not isinstance(items, list):
            raise loc.error(f"[[{kind_name}]] must be an array of tables", key=kind_name)
        out = []
        for i, item in enumerate(items):
            if not isinstance(item, dict):
                raise loc.error(f"[[{kind_name}]] entries must be tables, got {item!r}", key=kind_name)
            for key in item:
                if key not in fields:
                    raise loc.error(f"unknown key {key!r} in [[{kind_name}]]", kind_name, i, key)
            dev = {k: _field(item, k, kind, d, loc, kind_name, i) for k, (kind, d) in fields.items()}
            if dev["name"] in names:
                raise loc.error(f"device name {dev['name']!r} used twice", kind_name, i, "name")
            if dev["name"] in TABLES or dev["name"] in DEVICES or dev["name"] in TOP:
                raise loc.error(f"device name {dev['name']!r} is reserved for a table or kind",
                                kind_name, i, "name")
            names[dev["name"]] = kind_name
            dev["_line"] = loc.line(kind_name, i, "address") or loc.line(kind_name, i)
            out.append(dev)
        cfg[kind_name] = out
    cfg["uno"]["_sketch_line"] = loc.line("uno", None, "sketch") or loc.line("uno")  # for build_rig's errors
    _apply_overrides(cfg, overrides or {})
    if seed is not None:
        cfg["seed"] = int(seed)
    try:
        _check(cfg, loc)
    except RigError as e:
        if overrides:
            raise RigError(f"{e} (with the override{'s' if len(overrides) > 1 else ''} "
                           f"{', '.join(f'{k}={v}' for k, v in overrides.items())})") from None
        raise
    return path, cfg


def _field(table: dict, key: str, kind: type, default: Any, loc: _Locator, tname, index) -> Any:
    if key not in table:
        if default is None:
            where = f"[[{tname}]]" if index is not None else (f"[{tname}]" if tname else "the rig")
            raise loc.error(f"{where} is missing required key {key!r}", tname, index)
        return default
    try:
        return _coerce(table[key], kind, key)
    except TypeError as e:
        raise loc.error(str(e), tname, index, key) from None


def _apply_overrides(cfg: dict, overrides: dict[str, str]) -> None:
    for key, text in overrides.items():
        if not text.strip():   # `?material=`: not "the default", which leaving it out already says
            raise RigError(f"override {key}: no value given")
        if key == "seed" or key in TOP:
            cfg[key] = _parse_override(text, TOP[key][0], key)
            continue
        head, _, fname = key.partition(".")
        if not fname:
            # a bare FIELD names the field of the one table or device kind of this rig that has it
            # (`softloop://skin-1seg?material=smoothsil935`)
            owners = [t for t, fields in TABLES.items() if key in fields]
            owners += [k for k, fields in DEVICES.items() if key in fields and key != "name" and cfg[k]]
            if len(owners) != 1:
                hint = (f"it is a field of {' and '.join(owners)}: say which" if owners else
                        "name a parameter as TABLE.FIELD, KIND.FIELD or DEVICE.FIELD")
                raise RigError(f"override {key}: {hint}")
            head, fname = owners[0], key
        if head in TABLES:
            if fname not in TABLES[head]:
                raise RigError(f"override {key}: [{head}] has no field {fname!r}")
            cfg[head][fname] = _parse_override(text, TABLES[head][fname][0], key)
            continue
        if head not in DEVICES and not any(d["name"] == head for k in DEVICES for d in cfg[k]):
            head, _, fname = key.rpartition(".")   # a device whose name has dots: `skin1.v2.disconnect_s`
        targets = cfg[head] if head in DEVICES else [d for k in DEVICES for d in cfg[k] if d["name"] == head]
        if not targets:
            raise RigError(f"override {key}: no table, device kind or device named {head!r} in this rig")
        for dev in targets:
            kind_name = head if head in DEVICES else next(k for k in DEVICES if dev in cfg[k])
            if fname not in DEVICES[kind_name] or fname == "name":
                raise RigError(f"override {key}: a {kind_name} has no settable field {fname!r}")
            dev[fname] = _parse_override(text, DEVICES[kind_name][fname][0], key)


def _check(cfg: dict, loc: _Locator) -> None:
    actuators = {a["name"] for a in cfg["actuator"]}
    for i, r in enumerate(cfg["regulator"]):
        if r["profile"] not in PROFILES:
            raise loc.error(f"unknown regulator profile {r['profile']!r} (known: {', '.join(PROFILES)})",
                            "regulator", i, "profile")
        if not 0 <= r["address"] <= 0x7F:
            raise loc.error(f"I2C address {r['address']} is not 7-bit (0..127)", "regulator", i, "address")
        if r["actuator"] not in actuators:
            raise loc.error(f"regulator {r['name']!r} feeds unknown actuator {r['actuator']!r}",
                            "regulator", i, "actuator")
        if r["sensor"] not in ASDX_PARTS:
            raise loc.error(f"unknown ASDX part {r['sensor']!r} (known: {', '.join(sorted(ASDX_PARTS))})",
                            "regulator", i, "sensor")
        for k in ("supply_kpa", "tube_length_m", "tube_bore_m"):
            if not r[k] > 0:
                raise loc.error(f"{k} must be positive, got {r[k]}", "regulator", i, k)
    for i, a in enumerate(cfg["actuator"]):
        for k in ("rest_length_m", "diameter_m"):
            if not a[k] > 0:
                raise loc.error(f"{k} must be positive, got {a[k]}", "actuator", i, k)
        if a["load_n"] < 0:
            raise loc.error(f"load_n must be >= 0, got {a['load_n']}", "actuator", i, "load_n")
    adcs = {a["name"] for a in cfg["ads1115"]}
    for i, a in enumerate(cfg["ads1115"]):
        if not 0 <= a["address"] <= 0x7F:
            raise loc.error(f"I2C address {a['address']} is not 7-bit (0..127)", "ads1115", i, "address")
        if not 2.0 <= a["vdd_v"] <= 5.5:
            raise loc.error(f"vdd_v must be within the ADS1115's 2.0..5.5 V, got {a['vdd_v']}",
                            "ads1115", i, "vdd_v")
    used: dict[tuple[str, int], str] = {}
    for i, b in enumerate(cfg["beam"]):
        if b["type"] not in BEAMS:
            raise loc.error(f"unknown beam type {b['type']!r} (known: {', '.join(BEAMS)})", "beam", i, "type")
        if b["ads1115"] not in adcs:
            raise loc.error(f"beam {b['name']!r} feeds unknown ads1115 {b['ads1115']!r}", "beam", i, "ads1115")
        for k in ("left_pin", "right_pin"):
            if b[k] not in PWM_FREQUENCY_HZ:
                raise loc.error(f"{k} {b[k]} is not a PWM pin of the Uno ({sorted(PWM_FREQUENCY_HZ)})",
                                "beam", i, k)
            if ("pin", b[k]) in used:
                raise loc.error(f"pin {b[k]} drives both {used[('pin', b[k])]} and {b['name']}", "beam", i, k)
            used[("pin", b[k])] = b["name"]
        for k in ("left_ain", "right_ain", "reference_ain"):
            if k == "reference_ain":
                if b[k] == -1:
                    continue
                if b[k] != 3:
                    raise loc.error(f"reference_ain must be 3 (the ADS1115's differential pairs against one "
                                    f"input all use AIN3) or -1 (not wired), got {b[k]}", "beam", i, k)
            elif not 0 <= b[k] <= 3:
                raise loc.error(f"{k} must be an ADS1115 input 0..3, got {b[k]}", "beam", i, k)
            if (b["ads1115"], b[k]) in used:
                raise loc.error(f"{b['ads1115']} AIN{b[k]} is wired twice", "beam", i, k)
            used[(b["ads1115"], b[k])] = b["name"]
        room_c, shape_set_c = COIL_AMBIENT_K - 273.15, 390.0     # plants/sma.py; appendix A.1.3
        if not room_c < b["overheat_c"] < shape_set_c:
            raise loc.error(f"overheat_c must lie between the {room_c:g} °C room and the {shape_set_c:g} °C "
                            f"the coils were shape-set at, got {b['overheat_c']:g}", "beam", i, "overheat_c")
    robots = {r["name"] for r in cfg["skin_robot"]}
    for i, r in enumerate(cfg["skin_robot"]):
        if r["preset"] not in SKIN_PRESETS:
            raise loc.error(f"unknown skin robot preset {r['preset']!r} (known: {', '.join(SKIN_PRESETS)})",
                            "skin_robot", i, "preset")
        if r["material"] and r["preset"] != "skin-1seg":
            raise loc.error(f"preset {r['preset']!r} fixes its segments' materials: drop material",
                            "skin_robot", i, "material")
        if r["material"] and r["material"] not in MATERIALS:
            raise loc.error(f"unknown segment material {r['material']!r} (known: {', '.join(MATERIALS)})",
                            "skin_robot", i, "material")
        if r["radius_mm"] and not 5.0 <= r["radius_mm"] <= 50.0:
            raise loc.error(f"radius_mm must be 5..50 mm (0: the preset's), got {r['radius_mm']:g}",
                            "skin_robot", i, "radius_mm")
        if r["actuator_model"] not in ACTUATOR_MODELS:
            raise loc.error(f"unknown actuator model {r['actuator_model']!r} (known: {', '.join(ACTUATOR_MODELS)})",
                            "skin_robot", i, "actuator_model")
        if r["sensors"] and (r["preset"] == "skin-twist" or r["sensors"] not in SENSOR_SETS):
            what = ("skin-twist carries its own sensors: drop sensors" if r["preset"] == "skin-twist"
                    else f"unknown sensor set {r['sensors']!r} (known: {', '.join(SENSOR_SETS)})")
            raise loc.error(what, "skin_robot", i, "sensors")
    for i, a in enumerate(cfg["actuator"]):
        if a["robot"] and a["robot"] not in robots:
            raise loc.error(f"actuator {a['name']!r} belongs to unknown skin robot {a['robot']!r}",
                            "actuator", i, "robot")
        if a["robot"] and a["robot_actuator"] < 0:
            raise loc.error(f"actuator {a['name']!r} of robot {a['robot']!r} needs robot_actuator (0, 1, ...)",
                            "actuator", i, "robot")
        if not a["robot"] and a["robot_actuator"] >= 0:
            raise loc.error(f"actuator {a['name']!r} has robot_actuator but no robot", "actuator", i,
                            "robot_actuator")
    for i, c in enumerate(cfg["capsensor"]):
        if not 0 <= c["address"] <= 0x7F:
            raise loc.error(f"I2C address {c['address']} is not 7-bit (0..127)", "capsensor", i, "address")
        if c["robot"] not in robots:
            raise loc.error(f"capsensor {c['name']!r} reads unknown skin robot {c['robot']!r}",
                            "capsensor", i, "robot")
        if c["sensor"] < 0:
            raise loc.error(f"sensor must be a sensor index >= 0, got {c['sensor']}", "capsensor", i, "sensor")
    if not cfg["bus"]["clock_hz"] > 0:
        raise loc.error("clock_hz must be positive", "bus", None, "clock_hz")


def device_rng(seed: int, name: str) -> np.random.Generator:
    return np.random.default_rng([seed & 0xFFFFFFFF, zlib.crc32(name.encode())])


def load_sketch(spec: str) -> type[Sketch]:
    """A built-in sketch name, a dotted module path, or a .py file; the module's `SKETCH`."""
    try:
        if spec.endswith(".py"):
            mod_spec = importlib.util.spec_from_file_location(Path(spec).stem, spec)
            if mod_spec is None or not Path(spec).is_file():
                raise RigError(f"sketch file {spec!r} not found")
            module = importlib.util.module_from_spec(mod_spec)
            mod_spec.loader.exec_module(module)
        else:
            name = spec if "." in spec else f"{SKETCH_PACKAGE}.{spec}"
            module = importlib.import_module(name)
    except RigError:
        raise
    except Exception as e:     # not found, a syntax error, a module that raises on import: one line
        text = " ".join(str(e).split())
        raise RigError(f"cannot load sketch {spec!r}: {type(e).__name__}: {text}") from None
    sketch = getattr(module, "SKETCH", None)
    if not (isinstance(sketch, type) and issubclass(sketch, Sketch)):
        raise RigError(f"sketch {spec!r} defines no SKETCH (a firmware_sim.arduino.Sketch subclass)")
    return sketch


@dataclass
class Rig:
    name: str
    path: Path
    config: dict
    sim: Simulator
    bus: I2CBus
    uno: Uno
    regulators: dict[str, PicRegulator]
    actuators: dict[str, McKibben]
    #: actuator name -> the pneumatic network (plant and link) of that actuator and its regulators
    pneumatics: dict[str, PneumaticLink]
    adcs: dict[str, ADS1115] = field(default_factory=dict)
    beams: dict[str, Beam] = field(default_factory=dict)
    beam_links: dict[str, BeamLink] = field(default_factory=dict)
    skin_robots: dict[str, Any] = field(default_factory=dict)
    skin_links: dict[str, SkinLink] = field(default_factory=dict)
    capsensors: dict[str, CapacitiveBoard] = field(default_factory=dict)
    #: the rig's ground-truth instruments (reached by tests and calibration, never through the port)
    instruments: dict[str, Any] = field(default_factory=dict)
    started: bool = field(default=False)

    @property
    def usb(self):
        return self.uno.usb

    @property
    def seed(self) -> int:
        return self.config["seed"]

    def start(self) -> None:
        """Power on: every board boots at the current virtual time."""
        if self.started:
            return
        self.started = True
        for r in self.regulators.values():
            r.power_on(self.sim.now)
        self.uno.power_on()
        for link in self.pneumatics.values():
            link.start()
        for link in self.skin_links.values():
            link.start()

    def describe(self) -> dict:
        cfg = self.config
        return {
            "rig": self.name,
            "description": cfg["description"],
            "file": str(self.path),
            "seed": cfg["seed"],
            "bus": {"name": self.bus.name, "clock_hz": cfg["bus"]["clock_hz"]},
            "devices": [
                {"name": self.uno.name, "kind": "arduino-uno", "sketch": cfg["uno"]["sketch"],
                 "serial": "usb"},
                *({"name": r["name"], "kind": "pic-regulator", "address": r["address"],
                   "address_hex": f"0x{r['address']:02X}", "profile": r["profile"],
                   "sensor": f"ASDXRRX{r['sensor']}AA5",
                   "plant": {"actuator": r["actuator"], "supply_kpa": r["supply_kpa"],
                             "tube_length_m": r["tube_length_m"], "tube_bore_m": r["tube_bore_m"]}}
                  for r in cfg["regulator"]),
                *({"name": a["name"], "kind": "mckibben-actuator", "rest_length_m": a["rest_length_m"],
                   "diameter_m": a["diameter_m"], "load_n": a["load_n"]} for a in cfg["actuator"]),
                *({"name": a["name"], "kind": "ads1115", "address": a["address"],
                   "address_hex": f"0x{a['address']:02X}", "vdd_v": a["vdd_v"],
                   "rate_error": round(self.adcs[a["name"]].rate_error, 5)} for a in cfg["ads1115"]),
                *({"name": b["name"], "kind": "sma-beam", "type": b["type"], "ads1115": b["ads1115"],
                   "coils": {"left": {"pin": b["left_pin"], "driver": "sma-current-driver"},
                             "right": {"pin": b["right_pin"], "driver": "sma-current-driver"}},
                   "gauges": {"left": {"ain": b["left_ain"]}, "right": {"ain": b["right_ain"]}},
                   "reference_ain": None if b["reference_ain"] < 0 else b["reference_ain"],
                   "overheat_c": b["overheat_c"]} for b in cfg["beam"]),
                *({"name": r["name"], "kind": "skin-robot", "preset": r["preset"],
                   "segments": [seg.material.name for seg in self.skin_robots[r["name"]].params.segments],
                   "radius_mm": [round(seg.radius_m * 1e3, 3) for seg in self.skin_robots[r["name"]].params.segments],
                   "actuator_model": r["actuator_model"],
                   "actuators": list(self.skin_robots[r["name"]].actuator_names),
                   "sensors": list(self.skin_robots[r["name"]].sensor_names)} for r in cfg["skin_robot"]),
                *({"name": c["name"], "kind": "capacitive-board", "address": c["address"],
                   "address_hex": f"0x{c['address']:02X}", "robot": c["robot"],
                   "sensor": self.skin_robots[c["robot"]].sensor_names[c["sensor"]]}
                  for c in cfg["capsensor"]),
            ],
            "instruments": sorted(self.instruments),
        }


def _disconnect_later(sim: Simulator, bus: I2CBus, device: dict, target: Any) -> None:
    """The device's `disconnect_s`, if it has one: its wires come off the bus then."""
    if device["disconnect_s"] >= 0:
        sim.call_at(round(device["disconnect_s"] * S), bus.detach, target)


def build_rig(spec: str, overrides: dict[str, str] | None = None, seed: int | None = None,
              sim: Simulator | None = None, trace: Callable[[dict], None] | None = None) -> Rig:
    """Build a rig on `sim` (a new fast-mode Simulator if none). The rig is not started."""
    path, cfg = load_config(spec, overrides, seed)
    sim = Simulator() if sim is None else sim
    bus = I2CBus(lambda: sim.now, clock_hz=cfg["bus"]["clock_hz"], trace=trace)
    try:
        sketch = load_sketch(cfg["uno"]["sketch"])
    except RigError as e:
        line = cfg["uno"]["_sketch_line"]
        raise RigError(f"{path}:{line}: uno.sketch: {e}" if line else f"{path}: uno.sketch: {e}") from None
    uno = Uno(sim, bus, sketch)
    regulators: dict[str, PicRegulator] = {}
    for r in cfg["regulator"]:
        board = PicRegulator(r["name"], r["profile"], r["address"], rng=device_rng(cfg["seed"], r["name"]),
                             sensor_part=r["sensor"])
        try:
            bus.attach(board)
        except DuplicateAddress as e:
            raise RigError(f"{path}:{r['_line']}: {e}") from None
        _disconnect_later(sim, bus, r, board)
        regulators[r["name"]] = board
    actuators = {a["name"]: McKibben(_actuator_params(a), load_n=a["load_n"]) for a in cfg["actuator"]}
    # one pneumatic network per actuator and the regulators that feed it: networks share no air, so
    # each advances on ticks of its own (a board switching on one actuator does not step the others)
    pneumatics: dict[str, PneumaticLink] = {}
    for name, actuator in actuators.items():
        feeding = [r for r in cfg["regulator"] if r["actuator"] == name]
        if feeding:
            channels = [ChannelParams(supply_gauge_pa=r["supply_kpa"] * 1e3,
                                      tube_length_m=r["tube_length_m"], tube_bore_m=r["tube_bore_m"])
                        for r in feeding]
            plant = PneumaticPlant(channels, [actuator], [0] * len(feeding))
            pneumatics[name] = PneumaticLink(sim, plant, [regulators[r["name"]] for r in feeding])
    rig = Rig(cfg["name"], path, cfg, sim, bus, uno, regulators, actuators, pneumatics)
    _build_beams(rig, cfg, path, trace)
    _build_skins(rig, cfg, path, trace)
    return rig


def _build_skins(rig: Rig, cfg: dict, path: Path, trace: Callable[[dict], None] | None) -> None:
    """The robotic skins of seed chapters 6-8: a robot per `[[skin_robot]]`, its actuators' lengths
    imposed on the regulators' chambers, its sensors read by capacitive boards on the bus."""
    seed = cfg["seed"]

    def loc(kind: str, i: int) -> str:
        return f"{path}:{cfg[kind][i]['_line']}"

    for r in cfg["skin_robot"]:
        chosen = {"material": r["material"], "sensors": r["sensors"] or None,
                  "radius_m": r["radius_mm"] / 1e3 if r["radius_mm"] else None}
        robot = build_robot(r["preset"], rng=device_rng(seed, r["name"]), actuator_model=r["actuator_model"],
                            **{k: v for k, v in chosen.items() if v})
        wired: dict[int, tuple[int, dict]] = {}
        for i, a in enumerate(cfg["actuator"]):
            if a["robot"] != r["name"]:
                continue
            k = a["robot_actuator"]
            if k in wired:
                raise RigError(f"{loc('actuator', i)}: actuator {k} of robot {r['name']!r} is taken by both "
                               f"{wired[k][1]['name']!r} and {a['name']!r}")
            wired[k] = (i, a)
        for index, (i, a) in wired.items():
            if index >= robot.n_actuators:
                raise RigError(f"{loc('actuator', i)}: robot {r['name']!r} has actuators 0..{robot.n_actuators - 1}, "
                               f"not {index}")
        missing = [robot.actuator_names[k] for k in range(robot.n_actuators) if k not in wired]
        if missing:
            raise RigError(f"{path}: robot {r['name']!r} has actuators without a chamber: {', '.join(missing)}")
        feeds = {reg["actuator"] for reg in cfg["regulator"]}
        for index, (i, a) in wired.items():
            if a["name"] not in feeds:
                raise RigError(f"{loc('actuator', i)}: no regulator feeds actuator {a['name']!r}")
        chambers = [rig.actuators[wired[k][1]["name"]] for k in range(robot.n_actuators)]
        link = SkinLink(rig.sim, robot, chambers,
                        [rig.pneumatics[wired[k][1]["name"]] for k in range(robot.n_actuators)],
                        name=r["name"], trace=trace)
        rig.skin_robots[r["name"]] = robot
        rig.skin_links[r["name"]] = link
        harnesses: dict[int, SkinHarness] = {}
        sensor_of_address: dict[int, int] = {}
        taken: dict[int, str] = {}
        for i, c in enumerate(cfg["capsensor"]):
            if c["robot"] != r["name"]:
                continue
            if c["sensor"] >= robot.n_sensors:
                raise RigError(f"{loc('capsensor', i)}: robot {r['name']!r} has sensors 0..{robot.n_sensors - 1}, "
                               f"not {c['sensor']}")
            if c["sensor"] in taken:
                raise RigError(f"{loc('capsensor', i)}: sensor {c['sensor']} is read by both {taken[c['sensor']]} "
                               f"and {c['name']}")
            taken[c["sensor"]] = c["name"]
            skin = robot.sensor_skin(c["sensor"])
            harness = harnesses.setdefault(skin, SkinHarness(name=f"{r['name']}.skin{skin + 1}"))
            # the robot draws each sensor's own fabrication spread: the board keeps the nominal gain
            # (capacitive_board.py, "Per-board calibration spread")
            board = CapacitiveBoard(rig.sim, link.capacitance_source(c["sensor"]), device_rng(seed, c["name"]),
                                    c["address"], name=c["name"], harness=harness,
                                    gain_ic_per_farad=CIRCUIT.gain_ic_per_farad)
            try:
                rig.bus.attach(board)
            except DuplicateAddress as e:
                raise RigError(f"{loc('capsensor', i)}: {e}") from None
            _disconnect_later(rig.sim, rig.bus, c, board)
            rig.capsensors[c["name"]] = board
            sensor_of_address[c["address"]] = c["sensor"]
        actuator_of_address = {reg["address"]: k for reg in cfg["regulator"] for k in range(robot.n_actuators)
                               if wired[k][1]["name"] == reg["actuator"]}
        suffix = "" if len(cfg["skin_robot"]) == 1 else f".{r['name']}"
        rig.instruments[f"tensile_fixture{suffix}"] = TensileFixtureControl(link, sensor_of_address)
        rig.instruments[f"actuator_fixture{suffix}"] = ActuatorFixtureControl(link, actuator_of_address)
        rig.instruments[f"camera{suffix}"] = CameraControl(Camera(robot, rng=device_rng(seed, f"{r['name']}.camera")))
        rig.instruments[f"ruler{suffix}"] = RulerControl(Ruler(robot, rng=device_rng(seed, f"{r['name']}.ruler")))


def _actuator_params(a: dict) -> McKibbenParams:
    """A skin's actuator is the skins' 1/4 in braid McKibben (theta0 30 deg, appendix C.1), so the
    chamber takes every length its robot imposes; the others are the bench's (Fig. D.4)."""
    if a["robot"]:
        return replace(skin_mckibben_params(a["rest_length_m"]), rest_diameter_m=a["diameter_m"])
    return McKibbenParams(rest_length_m=a["rest_length_m"], rest_diameter_m=a["diameter_m"])


def _build_beams(rig: Rig, cfg: dict, path: Path, trace: Callable[[dict], None] | None) -> None:
    """The SMA beams of seed chapter 4: converters on the bus, drivers on the Uno's pins."""
    sim, seed = rig.sim, cfg["seed"]
    wired: dict[str, list[BeamLink]] = {}      # ads1115 name -> the beams whose gauges it reads
    for b in cfg["beam"]:
        params = BEAMS[b["type"]]
        params = replace(params, coil=replace(params.coil, overheat_limit_k=b["overheat_c"] + 273.15))
        beam = Beam(params, rng=device_rng(seed, b["name"]))
        conditioners = [StrainConditioner(f"{b['name']}.{side}", device_rng(seed, f"{b['name']}.{side}"))
                        for side in ("left", "right")]
        ain: list[int | str | None] = [None] * 4
        ain[b["left_ain"]], ain[b["right_ain"]] = 0, 1
        if b["reference_ain"] >= 0:
            ain[b["reference_ain"]] = REFERENCE
        link = BeamLink(sim, beam, SmaDriver(f"{b['name']}.left", b["left_pin"]),
                        SmaDriver(f"{b['name']}.right", b["right_pin"]), conditioners, ain, trace=trace)
        rig.uno.pins.on_change(link.on_pin)
        rig.beams[b["name"]] = beam
        rig.beam_links[b["name"]] = link
        wired.setdefault(b["ads1115"], []).append(link)
        suffix = "" if len(cfg["beam"]) == 1 else f".{b['name']}"
        rig.instruments[f"angle_jig{suffix}"] = AngleJigControl(link)
        rig.instruments[f"angle_scale{suffix}"] = AngleScaleReader(link)
    for a in cfg["ads1115"]:
        adc = ADS1115(sim, AdcInputs(wired.get(a["name"], [])), device_rng(seed, a["name"]),
                      address=a["address"], vdd_v=a["vdd_v"], name=a["name"])
        try:
            rig.bus.attach(adc)
        except DuplicateAddress as e:
            raise RigError(f"{path}:{a['_line']}: {e}") from None
        _disconnect_later(sim, rig.bus, a, adc)
        rig.adcs[a["name"]] = adc
