"""``softloop``: the command line for boards running StandardFirmata (real or emulated).

Every command takes the port as ``--port PORT`` (or the ``SOFTLOOP_PORT`` environment variable):
a device path, ``socket://``, ``rfc2217://`` or ``softloop://RIG``. Tables are printed for people,
``--json`` prints one JSON document for programs. Errors are one line on stderr; the exit status is
2 for usage and value errors (nothing was sent to the board) and 1 for port and device errors.
"""

from __future__ import annotations

import argparse
import contextlib
import csv
import io
import json
import math
import os
import re
import sys
from typing import Any, Callable, Iterator, Sequence, TextIO

from host import protocols
from host.errors import HostError, OutputError
from host.firmata import DEFAULT_REPLY_TIMEOUT_S, MAX_I2C_QUERIES, PIN_MODES, Firmata
from host.jsonfile import check_writable_whole
from host.regulator import (DEFAULT_INTERVAL_MS, MAX_HALF_BAND, PressureStream, Regulator,
                            check_interval, describe_address, half_band_counts)
from host.units import ASDX_030PD, kpa_to_psi, to_kpa

PROG = "softloop"
DEMO_PORT = "softloop://regulator-bench"
DEMO_ADDRESS = 38
SCAN_FIRST, SCAN_LAST = 8, 119
PORT_ENV = "SOFTLOOP_PORT"


class UsageError(Exception):
    """A command-line mistake; exit status 2."""


# ---------------------------------------------------------------------------------------------
# argument types


def address_arg(text: str) -> int:
    """A 7-bit I2C address in decimal (38) or hex (0x26)."""
    try:
        value = int(text, 10)
    except ValueError:
        try:
            value = int(text, 0)
        except ValueError:
            raise argparse.ArgumentTypeError(f"not an I2C address: {text!r} (use decimal or 0x hex)") from None
    if not 1 <= value <= 127:
        raise argparse.ArgumentTypeError(f"I2C address must be 1..127 (7-bit), got {text}")
    return value


def _number(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a number: {text!r}") from None
    if not math.isfinite(value):
        raise argparse.ArgumentTypeError(f"not a finite number: {text!r}")
    return value


def positive_float(text: str) -> float:
    value = _number(text)
    if value <= 0:
        raise argparse.ArgumentTypeError(f"must be positive, got {text}")
    return value


#: the largest bending stiffness `--kb` takes (kN mm^2): the thesis's segments learn 56-140 (7.4.2-7.4.3);
#: 10 000 is a silicone cylinder of 1 MPa and 60 mm radius, far stiffer than any skin can bend
MAX_KB_KN_MM2 = 10_000.0


def kb_kn_mm2(text: str) -> float:
    value = positive_float(text)
    if value > MAX_KB_KN_MM2:
        raise argparse.ArgumentTypeError(f"{text} kN mm^2 is not a soft segment's bending stiffness "
                                         f"(at most {MAX_KB_KN_MM2:g}; the thesis's are 56-140)")
    return value


def _whole(text: str) -> int:
    try:
        return int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a whole number: {text!r}") from None


def positive_int(text: str) -> int:
    value = _whole(text)
    if value < 1:
        raise argparse.ArgumentTypeError(f"must be at least 1, got {text}")
    return value


def interval_arg(text: str) -> int:
    value = positive_int(text)
    if value > 0x3FFF:
        raise argparse.ArgumentTypeError(f"sampling interval must be 1..16383 ms, got {text}")
    return value


def setpoint_list(text: str) -> list[float]:
    items = [s for s in text.replace(";", ",").split(",") if s.strip()]
    if not items:
        raise argparse.ArgumentTypeError("empty set point list")
    return [_number(s.strip()) for s in items]


def _unit_choice(*units: str) -> Callable[[str], str]:
    canon = {u.lower(): u for u in units}

    def parse(text: str) -> str:
        try:
            return canon[text.lower()]
        except KeyError:
            raise argparse.ArgumentTypeError(f"unit must be one of {', '.join(units)}, got {text!r}") from None
    parse.__name__ = "unit"
    return parse


# ---------------------------------------------------------------------------------------------
# the parser


class _Parser(argparse.ArgumentParser):
    def error(self, message: str) -> None:  # one line instead of usage + message
        where = self.prog[len(PROG):].strip()
        missing = re.fullmatch(r"argument (--[\w-]+): expected one argument", message)
        if missing:   # also what argparse says when it takes a value such as "-5,0,0,0" for an option
            message += f" (if the value starts with '-', write {missing[1]}=VALUE)"
        raise UsageError(f"{where}: {message}" if where else message)


def _common(parser: argparse.ArgumentParser, *, suppress: bool) -> None:
    d = (lambda v: argparse.SUPPRESS) if suppress else (lambda v: v)
    parser.add_argument("--port", default=d(None), metavar="PORT",
                        help=f"serial port or URL (default: ${PORT_ENV})")
    parser.add_argument("--json", action="store_true", default=d(False),
                        help="print one JSON document instead of a table")
    parser.add_argument("--timeout", type=seconds, default=d(DEFAULT_REPLY_TIMEOUT_S), metavar="S",
                        help=f"seconds to wait for a Firmata answer (default {DEFAULT_REPLY_TIMEOUT_S:g})")


def build_parser() -> argparse.ArgumentParser:
    p = _Parser(prog=PROG, description="Talk to StandardFirmata boards and the pneumatic regulators "
                "on their I2C bus (real boards or softloop:// rigs).",
                epilog="Addresses are decimal or 0x hex. Exit status: 0 ok, 1 port or device error, "
                       "2 usage or value error.")
    _common(p, suppress=False)
    sub = p.add_subparsers(dest="command", metavar="COMMAND", required=True, parser_class=_Parser)

    def leaf(parent, name: str, help: str, **kw) -> argparse.ArgumentParser:
        q = parent.add_parser(name, help=help, description=help, **kw)
        _common(q, suppress=True)
        return q

    q = leaf(sub, "info", "firmware name and version, Firmata protocol version")
    q.add_argument("--pins", action="store_true", help="also query the pin capabilities")
    q.set_defaults(func=cmd_info)

    q = leaf(sub, "scan", f"list the I2C addresses {SCAN_FIRST}..{SCAN_LAST} that answer")
    q.set_defaults(func=cmd_scan)

    reg = sub.add_parser("regulator", help="pneumatic regulator commands",
                         description="Pneumatic regulator commands (seed appendix D).")
    rsub = reg.add_subparsers(dest="action", metavar="ACTION", required=True, parser_class=_Parser)

    q = leaf(rsub, "read", "read the pressure")
    q.add_argument("address", type=address_arg, metavar="ADDRESS")
    q.add_argument("--unit", type=_unit_choice("kPa", "psi", "counts"), default="kPa")
    q.set_defaults(func=cmd_read)

    q = leaf(rsub, "set", "write the set point (used in auto mode)")
    q.add_argument("address", type=address_arg, metavar="ADDRESS")
    q.add_argument("value", type=_number, metavar="VALUE")
    q.add_argument("--unit", type=_unit_choice("kPa", "psi"), default="kPa")
    q.set_defaults(func=cmd_set)

    q = leaf(rsub, "mode", "auto (on-board servo) or manual (host sets the valve state)")
    q.add_argument("address", type=address_arg, metavar="ADDRESS")
    q.add_argument("mode", choices=["auto", "manual"])
    q.set_defaults(func=cmd_mode)

    q = leaf(rsub, "state", "valve state in manual mode")
    q.add_argument("address", type=address_arg, metavar="ADDRESS")
    q.add_argument("state", choices=["release", "hold", "inflate"])
    q.set_defaults(func=cmd_state)

    q = leaf(rsub, "band", f"half the bang-bang deadband (0..{MAX_HALF_BAND} counts)")
    q.add_argument("address", type=address_arg, metavar="ADDRESS")
    q.add_argument("half_band", type=_number, metavar="HALF_BAND")
    q.add_argument("--unit", type=_unit_choice("counts", "kPa"), default="counts")
    q.set_defaults(func=cmd_band)

    def step_options(q: argparse.ArgumentParser) -> None:
        q.add_argument("--setpoints", type=setpoint_list, metavar="LIST",
                       default=list(protocols.PAPER_SETPOINTS_KPA),
                       help="comma-separated set points in kPa (default 34,69,103,138,172)")
        q.add_argument("--duration", type=seconds, default=30.0, metavar="S",
                       help="seconds recorded per trial (default 30, as in the paper)")
        q.add_argument("--trials", type=positive_int, default=1, metavar="N", help="trials per set point")
        q.add_argument("--interval-ms", type=interval_arg, default=DEFAULT_INTERVAL_MS, metavar="MS",
                       help=f"sampling interval (default {DEFAULT_INTERVAL_MS} ms)")
        q.add_argument("--csv", metavar="FILE|-", help="write one row per trial as it ends "
                       f"({', '.join(protocols.StepTrial.CSV_HEADER)}); - for stdout")

    q = leaf(rsub, "step-test", "Table D.2: settling time, overshoot, steady-state error")
    q.add_argument("address", type=address_arg, metavar="ADDRESS")
    step_options(q)
    q.set_defaults(func=cmd_step_test)

    q = leaf(rsub, "profile", "Fig. D.6: 5 s holds at 0..172 kPa up and down, then a 45 s ramp")
    q.add_argument("address", type=address_arg, metavar="ADDRESS")
    q.add_argument("--csv", metavar="FILE|-", help="write the trace (time_s, phase, setpoint_kpa, counts10, kPa); "
                   "- for stdout")
    q.add_argument("--hold", type=seconds, default=5.0, metavar="S", help="seconds per hold (default 5)")
    q.add_argument("--ramp", type=seconds, default=45.0, metavar="S", help="ramp duration (default 45)")
    q.add_argument("--interval-ms", type=interval_arg, default=DEFAULT_INTERVAL_MS, metavar="MS")
    q.set_defaults(func=cmd_profile)

    q = leaf(rsub, "disturbance", "Fig. D.7: servo at 103 kPa, a manual regulator inflates 1 s, vents 1 s")
    q.add_argument("servo", type=address_arg, metavar="SERVO")
    q.add_argument("manual", type=address_arg, metavar="MANUAL")
    q.add_argument("--setpoint", type=_number, default=103.0, metavar="KPA", help="servo set point (default 103)")
    q.add_argument("--csv", metavar="FILE|-", help="write the trace (time_s, phase, servo_kPa, manual_kPa); - for "
                   "stdout")
    q.add_argument("--interval-ms", type=interval_arg, default=DEFAULT_INTERVAL_MS, metavar="MS")
    q.set_defaults(func=cmd_disturbance)

    q = leaf(sub, "log", "stream pressure readings to CSV (time_s, address, counts10, kPa)")
    q.add_argument("addresses", type=address_arg, nargs="+", metavar="ADDRESS")
    q.add_argument("--duration", type=seconds, required=True, metavar="S")
    q.add_argument("--csv", metavar="FILE|-", help="CSV file, or - for stdout (the default)")
    q.add_argument("--interval-ms", type=interval_arg, default=DEFAULT_INTERVAL_MS, metavar="MS")
    q.set_defaults(func=cmd_log)

    q = leaf(sub, "demo", f"the Table D.2 step test on {DEMO_PORT}, address {DEMO_ADDRESS}")
    step_options(q)
    q.set_defaults(func=cmd_demo)
    _add_beam_commands(sub, leaf)
    _add_skin_commands(sub, leaf)
    return p


# ---------------------------------------------------------------------------------------------
# output helpers


def _clean(obj: Any) -> Any:
    """NaN/inf → None, numpy scalars → Python numbers, recursively."""
    if isinstance(obj, dict):
        return {k: _clean(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_clean(v) for v in obj]
    if hasattr(obj, "item") and not isinstance(obj, (str, bytes)):
        obj = obj.item()
    if isinstance(obj, float) and not math.isfinite(obj):
        return None
    return obj


def _dump_json(obj: Any, out: TextIO) -> None:
    out.write(json.dumps(_clean(obj), indent=2, allow_nan=False) + "\n")


def _pm(out: TextIO) -> str:
    enc = getattr(out, "encoding", None) or "utf-8"
    try:
        "±".encode(enc)
        return "±"
    except (UnicodeEncodeError, LookupError):
        return "+/-"


def _fmt(value: float, digits: int, signed: bool = False) -> str:
    if value is None or (isinstance(value, float) and math.isnan(value)):
        return "n/a"
    return f"{value:+.{digits}f}" if signed else f"{value:.{digits}f}"


def _fmt_ms(mean: float, sd: float, digits: int, pm: str) -> str:
    if math.isnan(mean):
        return "n/a"
    return _fmt(mean, digits) if math.isnan(sd) else f"{_fmt(mean, digits)} {pm} {_fmt(sd, digits)}"


def _table(headers: Sequence[str], rows: Sequence[Sequence[str]], out: TextIO, align: str = "") -> None:
    """A plain-text table; `align` has one letter per column, l or r (default r)."""
    widths = [max(len(h), *(len(r[i]) for r in rows)) if rows else len(h) for i, h in enumerate(headers)]
    align = align.ljust(len(headers), "r")
    out.write("  ".join(h.ljust(w) for h, w in zip(headers, widths)).rstrip() + "\n")
    out.write("  ".join("-" * w for w in widths) + "\n")
    for r in rows:
        cells = (c.ljust(w) if a == "l" else c.rjust(w) for c, w, a in zip(r, widths, align))
        out.write("  ".join(cells).rstrip() + "\n")


def _progress() -> Callable[[str], None]:
    if sys.stderr.isatty():
        return lambda text: print(f"{PROG}: {text}", file=sys.stderr, flush=True)
    return lambda text: None


def _port(args: argparse.Namespace, default: str | None = None) -> str:
    port = args.port or os.environ.get(PORT_ENV) or default
    if not port:
        raise UsageError(f"no port given: use --port PORT or set {PORT_ENV}")
    return port


def _open_board(args: argparse.Namespace, default_port: str | None = None) -> Firmata:
    return Firmata.open(_port(args, default_port), timeout_s=args.timeout)


class _ResultFile:
    """A CSV result file. The path is checked at once (a directory that does not exist, or one that
    cannot be written, is a ValueError: exit 2), but the file is created only at the first write, so
    a run that fails before it has anything to write leaves an existing file as it was. A write or
    the close that fails later (a full disk, a share gone) raises OutputError naming the file (exit
    1). Used as a context manager: when the block ends in an error, what was written is kept and a
    close that fails too is ignored, so the error in flight (an interrupt, a board that stopped
    answering) is the one reported."""

    def __init__(self, path: str):
        self.path = path
        _check_writable(path)
        where = path if os.path.exists(path) else (os.path.dirname(os.path.abspath(path)) or ".")
        if not os.access(where, os.W_OK):
            raise ValueError(f"cannot write {path}: permission denied")
        self._fh: TextIO | None = None

    def write(self, text: str) -> int:
        if self._fh is None:
            try:
                # line-buffered: each row reaches the file as it is written (a host that dies or loses
                # power keeps what it logged; `tail -f` follows the run)
                self._fh = open(self.path, "w", newline="", encoding="utf-8", buffering=1)
            except OSError as exc:
                raise OutputError(f"cannot write {self.path}: {exc.strerror or exc}") from None
        try:
            return self._fh.write(text)
        except OSError as exc:
            raise self._failed(exc) from None

    def close(self) -> None:
        try:
            if self._fh is not None:
                self._fh.close()
        except OSError as exc:
            raise self._failed(exc) from None

    def __enter__(self) -> "_ResultFile":
        return self

    def __exit__(self, kind, exc, tb) -> None:
        if kind is None:
            self.close()
            return
        try:
            if self._fh is not None:
                self._fh.close()
        except OSError:
            pass

    def _failed(self, exc: OSError) -> OutputError:
        return OutputError(f"cannot write {self.path}: {exc.strerror or exc} (the file is incomplete)")


@contextlib.contextmanager
def _result_file(path: str | None) -> Iterator[_ResultFile | None]:
    """The `--csv` file for a block (None for none or stdout; see `_ResultFile`)."""
    if path is None or path == "-":
        yield None
        return
    with _ResultFile(path) as fh:
        yield fh


class _CsvRows:
    """`--csv` rows written while the run records them (its `on_row`), the header before the first:
    a run that stops on an error keeps every row it got to. A run that records none still writes
    the header when it ends well."""

    def __init__(self, dest: TextIO | _ResultFile, header: Sequence[str]):
        self._writer = csv.writer(dest, lineterminator="\n")
        self.header = tuple(header)
        self.rows = 0

    def __call__(self, row: Sequence[Any]) -> None:
        if self.rows == 0:
            self._writer.writerow(self.header)
        self._writer.writerow(row)
        self.rows += 1

    def finish(self) -> None:
        if self.rows == 0:
            self._writer.writerow(self.header)


@contextlib.contextmanager
def _csv_rows(path: str | None, out: TextIO, header: Sequence[str]) -> Iterator[_CsvRows | None]:
    """The `on_row` for a run's `--csv` (a file, or stdout for "-"); None without --csv."""
    if path is None:
        yield None
        return
    with _result_file(path) as fh:
        rows = _CsvRows(fh if fh is not None else out, header)
        yield rows
        rows.finish()


# ---------------------------------------------------------------------------------------------
# commands: each returns the exit status


def cmd_info(args, out: TextIO) -> int:
    with _open_board(args) as board:
        fw, ver = board.firmware, board.version
        info: dict[str, Any] = {
            "port": board.name,
            "firmware": {"name": fw.name, "version": f"{fw.major}.{fw.minor}"} if fw else None,
            "protocol_version": f"{ver.major}.{ver.minor}" if ver else None,
        }
        if args.pins:
            caps = board.query_capabilities()
            amap = board.query_analog_mapping()
            names = {v: k for k, v in PIN_MODES.items()}
            info["pins"] = [{"pin": i, "modes": {names.get(m, str(m)): r for m, r in modes},
                             "analog_channel": amap.channels[i] if i < len(amap.channels) else None}
                            for i, modes in enumerate(caps.pins)]
    if args.json:
        _dump_json(info, out)
        return 0
    out.write(f"port       {info['port']}\n")
    out.write(f"firmware   {fw.name} {fw.major}.{fw.minor}\n" if fw else "firmware   (unknown)\n")
    out.write(f"protocol   Firmata {info['protocol_version'] or '(unknown)'}\n")
    if args.pins:
        rows = [[str(p["pin"]), "" if p["analog_channel"] is None else f"A{p['analog_channel']}",
                 ", ".join(f"{m}/{r}" for m, r in p["modes"].items())] for p in info["pins"]]
        out.write("\n")
        _table(["pin", "analog", "modes/resolution"], rows, out, align="rll")
    return 0


def cmd_scan(args, out: TextIO) -> int:
    found = []
    with _open_board(args) as board:
        for a in range(SCAN_FIRST, SCAN_LAST + 1):
            reply = board.i2c_read_once(a, 1)
            if reply.data and not reply.short:
                found.append(a)
        port = board.name
    if args.json:
        _dump_json({"port": port, "first": SCAN_FIRST, "last": SCAN_LAST, "addresses": found}, out)
        return 0
    out.write(f"I2C devices on {port} (addresses {SCAN_FIRST}..{SCAN_LAST}):\n")
    for a in found:
        out.write(f"  {describe_address(a)}\n")
    out.write(f"{len(found)} device{'s' if len(found) != 1 else ''} found\n")
    return 0


def cmd_read(args, out: TextIO) -> int:
    with _open_board(args) as board:
        r = Regulator(board, args.address).read()
    doc = {"address": r.address, "counts10": r.counts10, "adresh": r.adresh, "kpa": r.kpa, "psi": r.psi}
    if args.json:
        _dump_json(doc, out)
    elif args.unit == "counts":
        out.write(f"{describe_address(r.address)}: {r.counts10} (10-bit), ADRESH {r.adresh}\n")
    elif args.unit == "psi":
        out.write(f"{describe_address(r.address)}: {r.psi:.3f} psi\n")
    else:
        out.write(f"{describe_address(r.address)}: {r.kpa:.2f} kPa\n")
    return 0


def cmd_set(args, out: TextIO) -> int:
    kpa = ASDX_030PD.check_kpa(to_kpa(args.value, args.unit))   # refused before the port is opened
    with _open_board(args) as board:
        reg = Regulator(board, args.address)
        reg.ensure_present()
        counts = reg.set_setpoint(args.value, args.unit)
    centre = ASDX_030PD.kpa_from_adresh(counts)
    if args.json:
        _dump_json({"address": args.address, "setpoint_kpa": kpa, "setpoint_psi": kpa_to_psi(kpa),
                    "setpoint_counts": counts, "setpoint_counts_kpa": centre}, out)
    else:
        out.write(f"{describe_address(args.address)}: set point {args.value:g} {args.unit} -> ADRESH "
                  f"{counts} ({centre:.2f} kPa); the board servos to it in auto mode\n")
    return 0


def _set_and_report(args, out: TextIO, key: str, setter: str, note: str = "") -> int:
    """Write one of the board's mode registers (`Regulator.<setter>`) and report what was set."""
    value = getattr(args, key)
    with _open_board(args) as board:
        reg = Regulator(board, args.address)
        reg.ensure_present()
        written = getattr(reg, setter)(value)
    if args.json:
        _dump_json({"address": args.address, key: value, "value": int(written)}, out)
    else:
        out.write(f"{describe_address(args.address)}: {key} {value}{note}\n")
    return 0


def cmd_mode(args, out: TextIO) -> int:
    return _set_and_report(args, out, "mode", "set_mode")


def cmd_state(args, out: TextIO) -> int:
    return _set_and_report(args, out, "state", "set_state", " (applied in manual mode)")


def cmd_band(args, out: TextIO) -> int:
    counts = half_band_counts(args.half_band, args.unit)  # validated before the port is opened
    with _open_board(args) as board:
        reg = Regulator(board, args.address)
        reg.ensure_present()
        reg.set_half_band(counts, "counts")
    kpa = counts * ASDX_030PD.kpa_per_adresh
    if args.json:
        _dump_json({"address": args.address, "half_band_counts": counts, "half_band_kpa": kpa}, out)
    else:
        out.write(f"{describe_address(args.address)}: half band {counts} counts "
                  f"(band {_pm(out)}{kpa:.2f} kPa around the set point)\n")
    return 0


def _validate_setpoints(setpoints: Sequence[float]) -> None:
    for sp in setpoints:
        ASDX_030PD.check_kpa(sp)
        if sp <= 0:
            raise ValueError(f"step-test set points must be above atmosphere (> 0 kPa), got {sp:g}")


def _print_step_table(res: protocols.StepTestResult, port: str, out: TextIO) -> None:
    pm = _pm(out)
    out.write(f"Table D.2 step test: regulator {describe_address(res.address)} on {port}\n")
    out.write(f"half band {res.half_band} counts, {res.trials} trial{'s' if res.trials != 1 else ''} of "
              f"{res.duration_s:g} s per set point, {res.interval_ms} ms sampling "
              f"(paper: 10 trials of 30 s)\n\n")
    rows = []
    for r in res.results:
        s = r.summary
        paper = protocols.paper_row(r.setpoint_kpa)
        if paper is None:
            p = ["-", "-", "-"]
        else:
            (ts, ts_sd), (ov, ov_sd), (e, e_sd) = paper
            p = [f"{ts:.2f} {pm} {ts_sd:.2f}", f"{ov:.0f} {pm} {ov_sd:.0f}", f"{e:.1f} {pm} {e_sd:.1f}"]
        rows.append([f"{r.setpoint_kpa:g}", str(r.setpoint_counts),
                     _fmt_ms(*s.settling_time_s, 2, pm), p[0],
                     _fmt_ms(*s.overshoot_pct, 1, pm), p[1],
                     _fmt_ms(*s.steady_state_error, 2, pm), p[2],
                     f"{s.unsettled}/{s.n}" if s.unsettled else ""])
    _table(["set point (kPa)", "ADRESH", "settling (s)", "paper", "overshoot (%)", "paper",
            "SSE (kPa)", "paper", "unsettled"], rows, out)
    out.write("\nsettling: time to enter and stay within ±5 % of the set point; overshoot: peak before "
              "settling;\nSSE: set point minus the mean reading after settling (sensor accuracy "
              f"{pm}{protocols.SENSOR_ACCURACY_KPA} kPa).\n".replace("±", pm))


def _run_step_test(args, out: TextIO, port: str, address: int) -> int:
    _validate_setpoints(args.setpoints)
    check_interval(args.interval_ms, 1)
    got = _run_protocol(args, out, protocols.StepTrial.CSV_HEADER, lambda board, on_row: protocols.step_test(
        board, address, args.setpoints, duration_s=args.duration, trials=args.trials, interval_ms=args.interval_ms,
        progress=_progress(), on_row=on_row), port=port)
    if got is None:
        return 0
    res, name = got
    if args.json:
        _dump_json({"port": name, **res.as_dict()}, out)
    else:
        _print_step_table(res, name, out)
    return 0


def cmd_step_test(args, out: TextIO) -> int:
    return _run_step_test(args, out, _port(args), args.address)


def cmd_demo(args, out: TextIO) -> int:
    # the demo is the emulated bench unless --port names another one (SOFTLOOP_PORT is not used)
    return _run_step_test(args, out, args.port or DEMO_PORT, DEMO_ADDRESS)


def _write_csv(rows, fh: TextIO | _ResultFile) -> None:
    w = csv.writer(fh, lineterminator="\n")
    for row in rows:
        w.writerow(row)


def _run_protocol(args, out: TextIO, header: Sequence[str], run, port: str | None = None):
    """Open the board (`port`, else the one the options name) and run `run(board, on_row)`, its CSV
    rows written where `--csv` says as they come. Returns (result, port name), or None when the CSV
    went to stdout and nothing else is to be printed."""
    if args.json and args.csv == "-":
        raise UsageError("--json and --csv - both want stdout; give --csv a file name")
    with _csv_rows(args.csv, out, header) as on_row:
        with (_open_board(args) if port is None else Firmata.open(port, timeout_s=args.timeout)) as board:
            res = run(board, on_row)
            port = board.name
    return None if args.csv == "-" else (res, port)


def cmd_profile(args, out: TextIO) -> int:
    check_interval(args.interval_ms, 1)
    got = _run_protocol(args, out, protocols.ProfileResult.CSV_HEADER, lambda board, on_row: protocols.profile_test(
        board, args.address, hold_s=args.hold, ramp_s=args.ramp, interval_ms=args.interval_ms,
        progress=_progress(), on_row=on_row))
    if got is None:
        return 0
    res, port = got
    if args.json:
        _dump_json({"port": port, **res.as_dict()}, out)
        return 0
    out.write(f"Fig. D.6 step and ramp profile: regulator {describe_address(res.address)} on {port}, "
              f"{res.interval_ms} ms sampling\n\n")
    rows = [[str(i + 1), f"{h.setpoint_kpa:g}", _fmt(h.settling_time_s, 2), _fmt(h.mean_error_kpa, 2, True),
             _fmt(h.max_abs_error_kpa, 2)] for i, h in enumerate(res.holds)]
    _table(["hold", "set point (kPa)", "settling (s)", "mean error (kPa)", "max |error| (kPa)"], rows, out)
    e = res.ramp_error
    out.write(f"\nramp 0 -> {res.ramp_top_kpa:g} -> 0 kPa over {res.ramp_s:g} s: mean error "
              f"{_fmt(e['mean'], 2, True)} kPa, RMS {_fmt(e['rms'], 2)} kPa, max |error| "
              f"{_fmt(e['max_abs'], 2)} kPa\n")
    out.write(f"errors are reading minus set point after each hold settles; sensor accuracy "
              f"{_pm(out)}{protocols.SENSOR_ACCURACY_KPA} kPa\n")
    return 0


def cmd_disturbance(args, out: TextIO) -> int:
    check_interval(args.interval_ms, 2)
    if args.servo == args.manual:
        raise ValueError("SERVO and MANUAL must be two different addresses")
    ASDX_030PD.check_kpa(args.setpoint)
    got = _run_protocol(args, out, protocols.DisturbanceResult.CSV_HEADER,
                        lambda board, on_row: protocols.disturbance_test(
                            board, args.servo, args.manual, setpoint_kpa=args.setpoint,
                            interval_ms=args.interval_ms, progress=_progress(), on_row=on_row))
    if got is None:
        return 0
    res, port = got
    if args.json:
        _dump_json({"port": port, **res.as_dict()}, out)
        return 0
    out.write(f"Fig. D.7 disturbance test on {port}: servo {describe_address(res.servo)} at "
              f"{res.setpoint_kpa:g} kPa, manual {describe_address(res.manual)} on the same actuator\n\n")
    rows = [
        ["baseline error", f"{_fmt(res.baseline_error_kpa, 2, True)} kPa", ""],
        [f"inflation plateau ({res.pulse_s:g} s)", f"{_fmt(res.inflate_plateau_kpa, 2, True)} kPa",
         "paper: about +10 kPa (servo cannot fully compensate)"],
        ["inflation peak", f"{_fmt(res.inflate_peak_kpa, 2, True)} kPa", ""],
        ["recovery after inflation", f"{_fmt(res.inflate_recovery_s, 2)} s", "to within 5 %"],
        [f"release dip ({res.pulse_s:g} s)", f"{_fmt(res.release_dip_kpa, 2, True)} kPa", ""],
        ["release plateau", f"{_fmt(res.release_plateau_kpa, 2, True)} kPa", ""],
        ["recovery from release start", f"{_fmt(res.release_recovery_s, 2)} s",
         f"paper: settles back to {res.setpoint_kpa:g} kPa"],
        ["final error (last 1 s)", f"{_fmt(res.final_error_kpa, 2, True)} kPa", ""],
    ]
    _table(["quantity", "value", "note"], rows, out, align="lrl")
    out.write("errors are reading minus set point\n")
    return 0


def cmd_log(args, out: TextIO) -> int:
    if len(set(args.addresses)) != len(args.addresses):
        raise ValueError("an address is listed twice")
    if len(args.addresses) > MAX_I2C_QUERIES:
        raise ValueError(f"at most {MAX_I2C_QUERIES} addresses can be logged at once "
                         "(StandardFirmata's MAX_QUERIES)")
    check_interval(args.interval_ms, len(args.addresses))
    if args.json and args.csv == "-":
        raise UsageError("log: --json and --csv - both want stdout; give --csv a file name")
    # CSV to the file, or to stdout unless --json (JSON lines there instead); each row as it comes,
    # so a failure keeps them
    to_csv = args.csv if args.csv is not None else (None if args.json else "-")
    with _csv_rows(to_csv, out, ("time_s", "address", "counts10", "kPa")) as on_row:
        stats: dict[int, list[float]] = {a: [] for a in args.addresses}
        with _open_board(args) as board:
            for a in args.addresses:
                Regulator(board, a).ensure_present()
            with PressureStream(board, args.addresses, args.interval_ms) as stream:
                for s in stream.iter_for(args.duration):
                    stats[s.address].append(s.kpa)
                    if on_row is not None:
                        on_row((f"{s.t_s:.4f}", s.address, s.counts10, f"{s.kpa:.3f}"))
                    else:
                        out.write(json.dumps({"time_s": round(s.t_s, 6), "address": s.address,
                                              "counts10": s.counts10, "kpa": round(s.kpa, 4)}) + "\n")
            port = board.name
    if args.csv not in (None, "-"):
        summary = {a: {"n": len(v), "mean_kpa": sum(v) / len(v) if v else math.nan,
                       "min_kpa": min(v, default=math.nan), "max_kpa": max(v, default=math.nan)}
                   for a, v in stats.items()}
        if args.json:
            _dump_json({"port": port, "csv": args.csv, "duration_s": args.duration,
                        "addresses": {str(a): d for a, d in summary.items()}}, out)
        else:
            out.write(f"logged {args.duration:g} s from {port} to {args.csv}\n")
            _table(["address", "samples", "mean (kPa)", "min (kPa)", "max (kPa)"],
                   [[describe_address(a), str(d["n"]), _fmt(d["mean_kpa"], 2), _fmt(d["min_kpa"], 2),
                     _fmt(d["max_kpa"], 2)] for a, d in summary.items()], out)
    return 0


# ---------------------------------------------------------------------------------------------
# beam: the SMA soft beams of seed chapter 4 (host/beam*.py)


def pwm_cap_arg(text: str) -> int:
    value = pwm_arg(text)
    if value == 0:
        raise argparse.ArgumentTypeError("a PWM cap of 0 leaves both coils off: give 1..255")
    return value


def pwm_arg(text: str) -> int:
    value = _whole(text)
    if not 0 <= value <= 255:
        raise argparse.ArgumentTypeError(f"PWM must be 0..255, got {text}")
    return value


def gain_arg(text: str) -> float:
    value = _number(text)
    if value < 0:
        raise argparse.ArgumentTypeError(f"gains must be ≥ 0, got {text}")
    return value


def gain_list(text: str) -> list[float]:
    items = [s.strip() for s in text.split(",") if s.strip()]
    if not items:
        raise argparse.ArgumentTypeError("empty gain list")
    return [gain_arg(s) for s in items]


def nonnegative_float(text: str) -> float:
    value = _number(text)
    if value < 0:
        raise argparse.ArgumentTypeError(f"must be ≥ 0, got {text}")
    return value


#: the longest time an option takes (s): a week. Longer is a typo (`--duration 1e300`) or a run better
#: split in several; in fast mode a week of virtual time already takes hours of wall time
MAX_SECONDS = 7 * 24 * 3600.0


def _at_most_a_week(value: float, text: str) -> float:
    if value > MAX_SECONDS:
        raise argparse.ArgumentTypeError(f"at most {MAX_SECONDS:g} s (a week), got {text}")
    return value


def seconds(text: str) -> float:
    return _at_most_a_week(positive_float(text), text)


def nonnegative_seconds(text: str) -> float:
    return _at_most_a_week(nonnegative_float(text), text)


def _check_out(path: str | None) -> None:
    """Refuse an `--out` calibration file that could not be written whole, before a run (exit 2)."""
    if path is not None:
        check_writable_whole(path)


def _check_writable(path: str | None) -> None:
    """Refuse an output file whose directory does not exist, before an experiment runs (exit 2)."""
    if path is None or path == "-":
        return
    parent = os.path.dirname(os.path.abspath(path))
    if not os.path.isdir(parent):
        raise ValueError(f"cannot write {path}: no such directory")
    if os.path.isdir(path):
        raise ValueError(f"cannot write {path}: it is a directory")


def _add_beam_commands(sub, leaf) -> None:
    from host.beam import GAUGE_INPUTS, SAFE_MAX_PWM
    from host.beam_control import PAPER_GAINS
    from host.beam_references import OFF_BETWEEN_S

    beam = sub.add_parser("beam", help="SMA soft-beam commands (seed chapter 4)",
                          description="SMA-driven soft beams (seed chapter 4): strain gauges on an ADS1115 "
                                      "at 0x48 (AIN0, AIN1; or each against the 2.5 V reference on AIN3), SMA "
                                      "drivers on PWM pins 5 (coil A, +θ) and 6 (coil B, −θ).")
    bsub = beam.add_subparsers(dest="action", metavar="ACTION", required=True, parser_class=_Parser)

    def max_pwm(q) -> None:
        q.add_argument("--max-pwm", type=pwm_cap_arg, default=SAFE_MAX_PWM, metavar="N",
                       help=f"PWM cap for both coils (default {SAFE_MAX_PWM}: 0.645 A, below the coils' overheating)")

    def outputs(q, what: str = "the trace (time_s, phase, reference_deg, angle_deg, v1, v2, u, pwm_a, pwm_b)",
                plot: str = "a PNG plot") -> None:
        q.add_argument("--csv", metavar="FILE|-", help=f"write {what} as CSV")
        q.add_argument("--plot", metavar="FILE", help=f"write {plot}")

    q = leaf(bsub, "calibrate", "eq. 4.1 angle calibration: -60..+60° in 15° steps, randomized repetitions (4.6)")
    q.add_argument("--out", metavar="FILE", help="save the calibration as JSON (read by --calibration)")
    q.add_argument("--repetitions", type=positive_int, default=3, metavar="N", help="per angle (default 3)")
    q.add_argument("--seed", type=int, default=0, metavar="N", help="seed of the randomized order (default 0)")
    q.add_argument("--settle", type=nonnegative_seconds, default=0.5, metavar="S",
                   help="seconds before reading each angle (default 0.5)")
    q.add_argument("--average", type=seconds, default=1.0, metavar="S",
                   help="seconds of readings averaged per angle (default 1)")
    q.add_argument("--beam", choices=sorted(PAPER_GAINS),
                   help="which beam this is (recorded; pid then takes the thesis's optimal gains for it)")
    q.add_argument("--inputs", choices=sorted(GAUGE_INPUTS), default="single",
                   help="single: AIN0, AIN1 against GND (default); differential: each against AIN3, where the "
                        "board's 2.5 V reference is wired (±2.048 V range). The calibration records it; "
                        "open-loop, pid and tune read the gauges the same way")
    outputs(q, "the points (order, angle_deg, v1, v2, scale_deg, fit_deg, residual_deg)",
            "a PNG plot of estimated against actual angle with the 95 %% interval (Fig. 4.7)")
    q.set_defaults(func=cmd_beam_calibrate)

    q = leaf(bsub, "open-loop", "4.9 open-loop test: a PWM step (or ramp) on one coil, logging the angle")
    q.add_argument("--coil", choices=["a", "b"], required=True, help="a: pin 5, towards +θ; b: pin 6, towards −θ")
    q.add_argument("--pwm", type=pwm_arg, default=30, metavar="N", help="PWM 0..255 (default 30)")
    q.add_argument("--ramp", action="store_true", help="ramp the PWM from 0 to --pwm over the duration")
    q.add_argument("--duration", type=seconds, default=90.0, metavar="S", help="seconds (default 90)")
    q.add_argument("--calibration", metavar="FILE", help="calibration (from beam calibrate) to log angles")
    max_pwm(q)
    q.add_argument("--band", type=positive_float, metavar="DEG",
                   help="step: settling band around the final angle (default ±5 %% of it, at least ±1°)")
    outputs(q)
    q.set_defaults(func=cmd_beam_open_loop)

    def gains(q) -> None:
        q.add_argument("--beam", choices=sorted(PAPER_GAINS),
                       help="take the thesis's optimal gains for this beam (default: the beam the calibration "
                            "names, else prismatic: kp 20, ki 0.4, kd 0.1)")
        q.add_argument("--kp", type=gain_arg, metavar="K")
        q.add_argument("--ki", type=gain_arg, metavar="K")
        q.add_argument("--kd", type=gain_arg, metavar="K")

    q = leaf(bsub, "pid", "closed-loop PID at 10 Hz: a step or ramp to an angle (4.8, 4.9)")
    q.add_argument("--calibration", metavar="FILE", required=True, help="calibration from beam calibrate")
    target = q.add_mutually_exclusive_group(required=True)
    target.add_argument("--step", type=_number, metavar="DEG", help="step from 0° to DEG")
    target.add_argument("--ramp", type=_number, metavar="DEG", help="ramp from 0° to DEG")
    q.add_argument("--ramp-time", type=seconds, metavar="S", help="ramp duration (default: --duration)")
    q.add_argument("--duration", type=seconds, default=90.0, metavar="S", help="seconds (default 90)")
    gains(q)
    max_pwm(q)
    q.add_argument("--band", type=positive_float, metavar="DEG",
                   help="settling band around the target (default ±10 %% of the step, at least ±1°)")
    outputs(q)
    q.set_defaults(func=cmd_beam_pid)

    q = leaf(bsub, "tune", "4.8 gain search: the 27-point grid over the ten reference signals, eq. 4.2 fit")
    q.add_argument("--calibration", metavar="FILE", required=True, help="calibration from beam calibrate")
    q.add_argument("--jobs", type=positive_int, default=1, metavar="N",
                   help="parallel worker processes, each with its own softloop:// bench (real ports: 1)")
    q.add_argument("--signals", metavar="LIST", help="reference signals, e.g. a,b,c (default all ten, a..j)")
    q.add_argument("--kp", type=gain_list, metavar="LIST", help="kp values (default 10,15,20)")
    q.add_argument("--ki", type=gain_list, metavar="LIST", help="ki values (default 0.1,0.4,0.8)")
    q.add_argument("--kd", type=gain_list, metavar="LIST", help="kd values (default 0.1,0.4,0.8)")
    q.add_argument("--off", type=nonnegative_seconds, default=OFF_BETWEEN_S, metavar="S",
                   help=f"seconds with both coils off before each signal (default {OFF_BETWEEN_S:g})")
    q.add_argument("--seed", type=int, metavar="N",
                   help="softloop:// only: every gain set runs on a fresh bench with seed N (default: the "
                        "URL's bench, the one the calibration should come from)")
    max_pwm(q)
    outputs(q, "the grid (gains, per-signal and total errors, fitted error)",
            "a PNG plot of measured against fitted error (Fig. 4.9)")
    q.set_defaults(func=cmd_beam_tune)


def _beam_gains(args, cal):
    """The thesis's optimum for `--beam`, else for the beam the calibration names, else the prismatic
    one; `--kp/--ki/--kd` replace single gains. Returns (beam, gains)."""
    from host.beam_control import PAPER_GAINS, Gains
    beam = args.beam or cal.meta.get("beam") or "prismatic"
    if beam not in PAPER_GAINS:
        raise ValueError(f"the calibration names an unknown beam {beam!r}; give --beam")
    base = PAPER_GAINS[beam]
    return beam, Gains(base.kp if args.kp is None else args.kp, base.ki if args.ki is None else args.ki,
                       base.kd if args.kd is None else args.kd)


def _plot_after_streaming(args, plot) -> bool:
    """The PNG of a run whose CSV rows were written as they came (`_csv_rows`); True when the CSV
    went to stdout (print nothing else)."""
    if args.plot:
        plot(args.plot)
    return args.csv == "-"


def _write_outputs(args, out: TextIO, rows, plot) -> bool:
    """PNG and CSV (file or stdout) of a result made whole at the end; True when the CSV went to
    stdout (print nothing else)."""
    to_stdout = _plot_after_streaming(args, plot)
    with _result_file(args.csv) as fh:
        if fh is not None or to_stdout:
            _write_csv(rows, fh if fh is not None else out)
    return to_stdout


def _check_beam_outputs(args) -> None:
    _check_writable(args.csv)
    _check_writable(args.plot)
    if args.csv == "-" and args.json:
        raise UsageError("beam: --json and --csv - both want stdout; give --csv a file name")


def cmd_beam_calibrate(args, out: TextIO) -> int:
    from host.beam_calibration import Calibration, calibrate
    from host.beam_plot import plot_calibration
    _check_out(args.out)
    _check_beam_outputs(args)
    # a file gets each point as it is read (a calibration that fails keeps them), then the whole
    # table with eq. 4.1's fit once it is made
    with _csv_rows(args.csv if args.csv != "-" else None, out, Calibration.CSV_HEADER) as on_row, \
            _open_board(args) as board:
        cal = calibrate(board, repetitions=args.repetitions, seed=args.seed, settle_s=args.settle,
                        average_s=args.average, inputs=args.inputs, beam=args.beam, progress=_progress(),
                        on_point=None if on_row is None else (lambda p: on_row(Calibration.csv_row(p))))
        port = board.name
    if args.out:
        cal.save(args.out)
    title = f"EQ. 4.1 CALIBRATION: 95 % INTERVAL {cal.interval95_deg:.2f} DEG"
    if _write_outputs(args, out, cal.csv_rows(), lambda p: plot_calibration(cal, p, title)):
        return 0
    if args.json:
        _dump_json({"port": port, "file": args.out, **cal.as_dict()}, out)
        return 0
    pm = _pm(out)
    reps = f"{args.repetitions} randomized repetition{'s' if args.repetitions != 1 else ''}"
    inputs = "V1 = AIN0, V2 = AIN1" if cal.inputs == "single" else "V1 = AIN0 - AIN3, V2 = AIN1 - AIN3"
    out.write(f"eq. 4.1 calibration on {port}: {cal.n} points ({reps} of -60..+60° in 15° steps, "
              f"seed {args.seed}; {cal.inputs} inputs, {inputs})\n\n")
    out.write(f"theta = {cal.a0:.3f} {cal.a1:+.3f}·V1 {cal.a2:+.3f}·V2   (degrees, volts)\n")
    out.write(f"95 % prediction interval {pm}{cal.interval95_deg:.2f}° ({cal.interval95_pct_fs:.2f} % of the "
              f"120° full scale); residual SD {cal.residual_sd_deg:.2f}°, RMSE {cal.rmse_deg:.2f}°\n")
    split = cal.residual_split()
    if split is not None:
        worst = max(cal.residual_by_angle().items(), key=lambda am: abs(am[1]))
        out.write(f"by angle: linearity {split[0]:.2f}° rms (eq. 4.1's mean error at an angle, largest "
                  f"{worst[1]:+.2f}° at {worst[0]:+g}°), repeatability {split[1]:.2f}° rms (the repeats about it)\n")
    out.write("thesis (4.6): prismatic 10.6°, non-prismatic 5.13°, non-homogeneous 7.53°\n\n")
    fitted, resid = cal.fitted(), cal.residuals()
    rows = [[str(p.order + 1), f"{p.angle_deg:+g}", f"{p.v1:.5f}", f"{p.v2:.5f}",
             "" if p.scale_deg is None else f"{p.scale_deg:+.1f}", f"{fitted[k]:+.2f}",
             f"{resid[k]:+.2f}"] for k, p in enumerate(cal.points)]
    _table(["#", "angle (°)", "V1 (V)", "V2 (V)", "scale (°)", "fit (°)", "residual (°)"], rows, out)
    if args.out:
        out.write(f"\nsaved to {args.out}\n")
    return 0


def _note_other_bench(cal, port: str) -> None:
    """One line on stderr when a calibration was made on another port (a beam's eq. 4.1 coefficients
    belong to its gauges and conditioning board, a skin's fits to its sensors and actuators); a note,
    not an error: a real board may come back under another device name."""
    made_on = cal.meta.get("port")
    if made_on and made_on != port:     # (a softloop:// query names another bench too: ?material=, ?seed=)
        print(f"{PROG}: note: the calibration was made on {made_on}; this run is on {port}", file=sys.stderr)


def cmd_beam_open_loop(args, out: TextIO) -> int:
    from host.beam_calibration import load_calibration
    from host.beam_control import ONSET_DEG, Trace, open_loop_ramp_report, open_loop_report, run_open_loop
    from host.beam_plot import plot_trace
    if args.pwm > args.max_pwm:
        raise ValueError(f"PWM {args.pwm} is above the cap of {args.max_pwm} (--max-pwm)")
    if args.ramp and args.band is not None:
        raise UsageError("beam open-loop: --band goes with a step (a ramp does not settle)")
    _check_beam_outputs(args)
    cal = load_calibration(args.calibration) if args.calibration else None
    with _csv_rows(args.csv, out, Trace.CSV_HEADER) as on_row, _open_board(args) as board:
        if cal is not None:
            _note_other_bench(cal, board.name)
        trace = run_open_loop(board, args.coil, args.pwm, args.duration, ramp=args.ramp, calibration=cal,
                              max_pwm=args.max_pwm, on_row=on_row)
        port = board.name
    kind = "ramp" if args.ramp else "step"
    title = f"open-loop PWM {kind} {args.pwm} on coil {args.coil.upper()}"
    if _plot_after_streaming(args, lambda p: plot_trace(trace, p, title)):
        return 0
    rep = open_loop_ramp_report(trace) if args.ramp else open_loop_report(trace.t_s, trace.angle_deg, args.band)
    doc = {"port": port, "coil": args.coil, "pwm": args.pwm, "kind": kind, "duration_s": args.duration,
           "calibrated": cal is not None, **rep.as_dict(), **trace.power_summary(),
           "final_v1": trace.v1[-1] if len(trace) else None, "final_v2": trace.v2[-1] if len(trace) else None}
    if args.json:
        _dump_json(doc, out)
        return 0
    out.write(f"open-loop {kind}: PWM {'0 -> ' if args.ramp else ''}{args.pwm} on coil {args.coil.upper()} "
              f"for {args.duration:g} s on {port}\n\n")
    if cal is None:
        out.write("no --calibration: angles not computed; last gauge voltages "
                  f"V1 {doc['final_v1']:.5f} V, V2 {doc['final_v2']:.5f} V\n")
    elif args.ramp:
        _table(["quantity", "value"], [
            ["angle at the end (°)", _fmt(rep.end_angle_deg, 2, True)],
            ["largest angle (°)", _fmt(rep.peak_angle_deg, 2, True)],
            ["began to move at (s)", _fmt(rep.onset_s, 2)],
            ["... at PWM", _fmt(rep.onset_pwm, 0)],
        ], out, align="lr")
        out.write(f"\nbegan to move: {_pm(out)}{ONSET_DEG:g}° from the starting angle (the coil's activation "
                  "threshold: 4.9's reason for ramps tracking worse than steps)\n")
    else:
        _table(["quantity", "value"], [
            ["final angle (°)", _fmt(rep.final_angle_deg, 2, True)],
            ["settling time (s)", _fmt(rep.settling_time_s, 2)],
            ["largest angle (°)", _fmt(rep.peak_angle_deg, 2, True)],
        ], out, align="lr")
        band = "±5 % of the final angle (at least ±1°)" if args.band is None else f"±{args.band:g}° of the final angle"
        out.write(f"\nsettling: within {band} (the mean of the last 10 %) and staying there; "
                  "thesis open-loop steps settled in 7.5-42.3 s\n".replace("±", _pm(out)))
    return 0


def cmd_beam_pid(args, out: TextIO) -> int:
    from host.beam import CONTROL_HZ, check_angle
    from host.beam_calibration import load_calibration
    from host.beam_control import Trace, run_closed_loop, settling_band, step_report, tracking_report
    from host.beam_plot import plot_trace
    from host.beam_references import ramp, single, step
    target = args.step if args.step is not None else args.ramp
    check_angle(target)                                   # refused before the port is opened
    if args.ramp is not None:
        ramp_s = args.ramp_time if args.ramp_time is not None else args.duration
        if ramp_s > args.duration:
            raise ValueError(f"the ramp ({ramp_s:g} s) is longer than the run ({args.duration:g} s)")
        signal = ramp(target, ramp_s, args.duration)
    else:
        if args.ramp_time is not None:
            raise UsageError("beam pid: --ramp-time goes with --ramp")
        ramp_s = None
        signal = step(target, args.duration)
    _check_beam_outputs(args)
    cal = load_calibration(args.calibration)
    beam, gains = _beam_gains(args, cal)
    with _csv_rows(args.csv, out, Trace.CSV_HEADER) as on_row, _open_board(args) as board:
        _note_other_bench(cal, board.name)
        trace = run_closed_loop(board, cal, single(signal), gains, max_pwm=args.max_pwm, on_row=on_row)
        port = board.name
    kind = "ramp" if args.ramp is not None else "step"
    title = f"PID {kind} to {target:+g} DEG, KP {gains.kp:g} KI {gains.ki:g} KD {gains.kd:g}"
    if _plot_after_streaming(args, lambda p: plot_trace(trace, p, title)):
        return 0
    t = trace.array("t_s")
    ang = trace.array("angle_deg")
    if kind == "step":
        rep = step_report(t, ang, target, args.band)
    else:
        hold = t >= ramp_s - 1e-9
        rep = step_report(t[hold] - ramp_s, ang[hold], target, args.band) if hold.sum() > 1 else None
    track = tracking_report(trace)
    doc = {"port": port, "kind": kind, "target_deg": target, "duration_s": args.duration, "ramp_s": ramp_s,
           "beam": beam, "gains": gains.as_dict(), "max_pwm": args.max_pwm, "control_hz": CONTROL_HZ,
           "settling_band_deg": (None if rep is None                # a ramp cut short: nothing settled
                                 else args.band if args.band is not None else settling_band(target)),
           "anti_windup": "conditional integration",
           "step": rep.as_dict() if rep is not None else None, "tracking_error_deg": track,
           **trace.power_summary()}
    if args.json:
        _dump_json(doc, out)
        return 0
    pm = _pm(out)
    out.write(f"PID {kind} 0 -> {target:+g}°{f' over {ramp_s:g} s' if ramp_s else ''} for {args.duration:g} s "
              f"on {port}: kp {gains.kp:g}, ki {gains.ki:g}, kd {gains.kd:g} ({beam} beam's optimum"
              f"{'' if args.kp is None and args.ki is None and args.kd is None else ', as overridden'}), "
              f"PWM cap {args.max_pwm}\n\n")
    rows = []
    if rep is not None:
        pre = "" if kind == "step" else "after the ramp: "
        rows += [[f"{pre}settling time (s)", _fmt(rep.settling_time_s, 2)],
                 [f"{pre}overshoot (%)", _fmt(rep.overshoot_pct, 1)],
                 [f"{pre}steady-state error (target - angle, °)", _fmt(rep.steady_state_error_deg, 2, True)]]
    rows += [["tracking error (angle - reference), mean (°)", _fmt(track["mean"], 2, True)],
             ["tracking error, RMS (°)", _fmt(track["rms"], 2)],
             ["mean PWM coil A / B", f"{_fmt(doc['mean_pwm_a'], 1)} / {_fmt(doc['mean_pwm_b'], 1)}"]]
    _table(["quantity", "value"], rows, out, align="lr")
    if rep is not None:
        out.write(f"\nsettling: within {pm}{doc['settling_band_deg']:g}° of the target and staying there (default "
                  f"{pm}10 % of the step, at least {pm}1°; --band); steady-state error: target minus the mean angle "
                  "after settling; thesis closed-loop steps settled in 4.5-7.5 s\n")
    return 0


def cmd_beam_tune(args, out: TextIO) -> int:
    from host.beam_calibration import load_calibration
    from host.beam_plot import plot_tuning
    from host.beam_references import signals_by_name
    from host.beam_tuning import GRID_KD, GRID_KI, GRID_KP, TuneResult, gain_grid, tune
    signals = signals_by_name(args.signals)
    grid = gain_grid(args.kp or GRID_KP, args.ki or GRID_KI, args.kd or GRID_KD)
    _check_beam_outputs(args)
    cal = load_calibration(args.calibration)
    port = _port(args)
    _note_other_bench(cal, port)
    # a file gets each gain set's row as it is measured (a search that fails keeps them), then the
    # whole grid with eq. 4.2's fitted errors once the search is done
    names = [s.name for s in signals]
    with _csv_rows(args.csv if args.csv != "-" else None, out, TuneResult.csv_header(names)) as on_row:
        res = tune(port, cal, grid=grid, signals=signals, off_s=args.off, jobs=args.jobs, seed=args.seed,
                   max_pwm=args.max_pwm, timeout_s=args.timeout, progress=_progress(),
                   on_result=None if on_row is None else (lambda r: on_row(TuneResult.csv_row(r, names))))
    if _write_outputs(args, out, res.csv_rows(), lambda p: plot_tuning(res, p, "PID GAIN SEARCH")):
        return 0
    if args.json:
        _dump_json({"port": port, **res.as_dict()}, out)
        return 0
    best = res.best
    out.write(f"4.8 gain search on {port}: {len(grid)} gain sets x {len(signals)} signals "
              f"({','.join(res.signals)}), {args.off:g} s off before each, {args.jobs} job(s)\n")
    out.write("error: sum of |reference - angle| at 3.3 Hz over all signals (degrees)\n\n")
    rows = [[f"{r.gains.kp:g}", f"{r.gains.ki:g}", f"{r.gains.kd:g}", f"{r.total:.1f}",
             _fmt(res.fitted_error(r), 1), "*" if r is best else ""] for r in res.results]
    _table(["kp", "ki", "kd", "error", "eq. 4.2 fit", "best"], rows, out)
    out.write(f"\nbest measured: kp {best.gains.kp:g}, ki {best.gains.ki:g}, kd {best.gains.kd:g} "
              f"(error {best.total:.1f})\n")
    if res.fit is not None:
        m = res.fit.minimum
        out.write(f"eq. 4.2 fit (R² {res.fit.r_squared:.3f}): minimum in the grid's box at kp {m.kp:.2f}, "
                  f"ki {m.ki:.3f}, kd {m.kd:.3f} (fitted error {res.fit.minimum_error:.1f})\n")
    else:
        out.write(f"eq. 4.2 not fitted: {res.fit_note}\n")
    out.write("thesis optimal gains: prismatic 20/0.4/0.1, non-prismatic 15/0.4/0.1, non-homogeneous 20/0.1/0.8\n")
    return 0


# ---------------------------------------------------------------------------------------------
# skin: robotic skins on soft continuum segments, seed chapters 6-8 (host/skin*.py, host/capsensor.py)


def psi_list(text: str) -> list[list[float]]:
    """Four pressures in psi per skin, comma-separated; skins separated by ';' ("20,0,0,0;0,15,0,0")."""
    out = []
    for group in text.split(";"):
        items = [v.strip() for v in group.split(",") if v.strip()]
        if len(items) != 4:
            raise argparse.ArgumentTypeError(f"four pressures (psi) per skin, actuators 1-4, got {group!r}")
        out.append([_number(v) for v in items])
    return out


def _add_skin_commands(sub, leaf) -> None:
    from host.skin_control import CONTROLLERS
    from host.skin_references import TRAJECTORIES

    skin = sub.add_parser("skin", help="robotic skins on continuum segments (seed chapters 6-8)",
                          description="Robotic skins (seed chapters 6-8): regulators at I2C 10-13 (skin 2: 14-17) "
                                      "drive actuators 1-4; capacitive boards at 20-23 (vertical sensors 1-4) and "
                                      "24-25 (horizontal), skin 2 at 26-31.")
    ssub = skin.add_subparsers(dest="action", metavar="ACTION", required=True, parser_class=_Parser)

    def outputs(q) -> None:
        q.add_argument("--csv", metavar="FILE|-", help="write the trace as CSV")
        q.add_argument("--plot", metavar="FILE", help="write a PNG plot")

    q = leaf(ssub, "calibrate", "sensor fits (7.3.1), actuator fits (eq. 7.3), radius (eq. 7.4), initial lengths")
    q.add_argument("--out", metavar="FILE", help="save the calibration as JSON (read by --calibration)")
    q.add_argument("--skins", choices=["auto", "1", "2"], default="auto",
                   help="how many skins (default: skin 2 if its first regulator, I2C 14, answers)")
    q.add_argument("--repeats", type=positive_int, default=10, metavar="N",
                   help="sensor sweeps 95-120 mm (default 10, as 7.3.1)")
    q.add_argument("--sensor-step", type=positive_float, default=2.5, metavar="MM",
                   help="sensor sweep step (default 2.5 mm)")
    q.add_argument("--actuator-step", type=positive_float, default=2.5, metavar="MM",
                   help="actuator holds from 110 to 70 mm every MM (default 2.5)")
    q.add_argument("--offset", type=_number, metavar="PER_M",
                   help="corrective curvature offset of 7.4.1 (default: measured with the rig's camera when "
                        "there is one, else the thesis's 1.5 1/m)")
    q.set_defaults(func=cmd_skin_calibrate)

    q = leaf(ssub, "learn", "learn the bending stiffness: each actuator at 15.0, 18.5, 22.0 psi (eq. 7.2, 7.4.2)")
    q.add_argument("--calibration", metavar="FILE", required=True, help="calibration from skin calibrate")
    q.add_argument("--out", metavar="FILE", help="save the calibration with the learned Kb (may be the same file)")
    q.add_argument("--settle", type=seconds, default=3.0, metavar="S", help="seconds per condition before "
                   "averaging (default 3)")
    q.add_argument("--average", type=seconds, default=1.0, metavar="S", help="seconds averaged (default 1)")
    q.add_argument("--csv", metavar="FILE|-", help="write each of the 12 estimates per skin as it is made "
                   "(- for stdout)")
    q.set_defaults(func=cmd_skin_learn)

    q = leaf(ssub, "estimate", "hold pressures and estimate the state (eqs. 6.1, 6.2, 7.1); Table 7.1")
    q.add_argument("--calibration", metavar="FILE", required=True, help="calibration from skin calibrate")
    which = q.add_mutually_exclusive_group()
    which.add_argument("--pressures", type=psi_list, metavar="LIST",
                       help="psi of actuators 1-4, e.g. 20,0,0,0 (skins separated by ;); default all 0")
    which.add_argument("--table-7-1", action="store_true", help="the seven states of Table 7.1 (skin 1)")
    q.add_argument("--settle", type=seconds, default=3.0, metavar="S", help="seconds before averaging (default 3)")
    q.add_argument("--average", type=seconds, default=1.0, metavar="S", help="seconds averaged (default 1)")
    q.set_defaults(func=cmd_skin_estimate)

    q = leaf(ssub, "track", "follow a reference with feedforward (7.5-7.7), PD feedback (7.8) or both, at 10 Hz")
    q.add_argument("--calibration", metavar="FILE", required=True, help="calibration from skin calibrate / learn")
    q.add_argument("--trajectory", choices=TRAJECTORIES, default="step",
                   help="step (default), spiral (kappa 0-4 1/m, phi 0-4 pi), square, infinity (8.5.2)")
    q.add_argument("--controller", choices=CONTROLLERS, default="combined", help="default combined")
    q.add_argument("--kb", type=kb_kn_mm2, metavar="KN_MM2",
                   help="bending stiffness of a generalized model (7.4.2 uses 60 kN mm^2); default: the learned one")
    q.add_argument("--learn", action="store_true", help="run the learning sequence first (as 7.4.2 did each run)")
    q.add_argument("--duration", type=seconds, metavar="S", help="seconds (default: step 10, others 40)")
    q.add_argument("--kappa", type=nonnegative_float, metavar="PER_M",
                   help="step curvature (default 1) or largest spiral curvature (default 4)")
    q.add_argument("--phi", type=_number, metavar="DEG", help="step direction (default 0°: +kappa_x)")
    q.add_argument("--max-psi", type=positive_float, default=25.0, metavar="PSI",
                   help="pressure limit; set points beyond it are clamped and reported (default 25)")
    q.add_argument("--band", type=positive_float, metavar="PER_M",
                   help="step: settling band (default 10 %% of the step, at least 0.3 1/m)")
    q.add_argument("--truth", action="store_true", help="also record the rig camera's state (emulated rigs)")
    outputs(q)
    q.set_defaults(func=cmd_skin_track)


def _skin_layouts(args, board):
    from host.skin import detect_skins, lab_layouts
    return detect_skins(board) if args.skins == "auto" else lab_layouts(int(args.skins))


def _skins_from(board, cal):
    from host.skin import Skin
    _note_other_bench(cal, board.name)
    return [Skin(board, s.layout, s) for s in cal.skins]


def cmd_skin_calibrate(args, out: TextIO) -> int:
    import numpy as np
    from host.skin_calibration import calibrate
    _check_out(args.out)
    if args.sensor_step > 25 or args.actuator_step > 40:
        raise ValueError("sweep steps must be smaller than the sweeps (95-120 mm, 110-70 mm)")
    sensor_lengths = [float(v) for v in np.arange(95.0, 120.0 + 1e-9, args.sensor_step)]
    act_lengths = [float(v) for v in np.arange(110.0, 70.0 - 1e-9, -args.actuator_step)]
    with _open_board(args) as board:
        layouts = _skin_layouts(args, board)
        cal = calibrate(board, layouts, sensor_repeats=args.repeats, sensor_lengths_mm=sensor_lengths,
                        actuator_lengths_mm=act_lengths, offset_per_m=args.offset, progress=_progress())
        port = board.name
    if args.out:
        cal.save(args.out)
    if args.json:
        _dump_json({"port": port, "file": args.out, **cal.as_dict()}, out)
        return 0
    out.write(f"skin calibration on {port}: {len(cal.skins)} skin(s), {args.repeats} sweep(s) per sensor\n")
    for s in cal.skins:
        out.write(f"\nskin {s.layout.skin}: radius {s.radius_m * 1e3:.2f} mm (eq. 7.4, delta_skin "
                  f"{s.delta_skin_m * 1e3:.1f} mm), l_seg {s.l_seg_m * 1e3:.2f} mm, initial lengths "
                  + ", ".join(f"{v * 1e3:.2f}" for v in s.rest_lengths_m) + " mm, corrective offset "
                  f"{s.offset_per_m:+.2f} 1/m ({cal.meta.get('offset_from')})\n")
        rows = [[str(f.address), f.name, f"{f.a0:.1f}", f"{f.a1:.0f}", f"{f.rmse_ic:.1f}"]
                for f in (s.sensors[a] for a in s.layout.boards)]
        _table(["board", "sensor", "a0 (IC/mm)", "a1 (IC)", "RMSE (IC)"], rows, out, align="rl")
        rows = [[str(f.address), f.name, *(f"{b:.4g}" for b in f.b), f"{f.rmse_n:.3f}"]
                for f in (s.actuators[a] for a in s.layout.regulators)]
        _table(["regulator", "actuator", "b0", "b1", "b2", "b3", "b4", "RMSE (N)"], rows, out, align="rl")
    out.write("\neq. 7.3: F[N] = b0 + b1 p[psi] + b2 l[mm] + b3 p l + b4 l^2; sensors IC = a0 l[mm] + a1\n")
    if args.out:
        out.write(f"saved to {args.out}\n")
    return 0


def cmd_skin_learn(args, out: TextIO) -> int:
    from host.skin_calibration import load_calibration
    from host.skin_learning import LearningPoint, learn
    _check_out(args.out)
    _check_writable(args.csv)
    if args.json and args.csv == "-":
        raise UsageError("--json and --csv - both want stdout; give --csv a file name")
    cal = load_calibration(args.calibration)
    with _csv_rows(args.csv, out, LearningPoint.CSV_HEADER) as on_row, _open_board(args) as board:
        results = learn(board, _skins_from(board, cal), settle_s=args.settle, average_s=args.average,
                        progress=_progress(), on_row=on_row)
        port = board.name
    for r in results:
        cal = cal.with_skin(_with_kb(cal.skin(r.skin), r))
    if args.out:
        cal.save(args.out)
    if args.csv == "-":
        return 0
    if args.json:
        _dump_json({"port": port, "file": args.out, "skins": [r.as_dict() for r in results]}, out)
        return 0
    pm = _pm(out)
    for r in results:
        out.write(f"skin {r.skin}: Kb = {r.kb_kn_mm2:.1f} {pm} {_fmt(r.kb_sd_n_m2 * 1e3, 1)} kN mm^2 "
                  f"(mean of {len(r.points)}, eq. 7.2), E = {r.modulus_pa / 1e3:.0f} kPa (eq. 6.4, "
                  f"I = {r.i_m4 * 1e12:.0f} mm^4)\n")
        rows = [[str(p.actuator), f"{p.setpoint_psi:g}", f"{p.pressure_psi:.2f}", f"{p.length_m * 1e3:.2f}",
                 p.length_from, f"{p.force_n:.3f}", f"{p.kappa:.2f}", f"{p.kb_n_m2 * 1e3:.1f}"] for p in r.points]
        _table(["actuator", "set (psi)", "p (psi)", "l_a (mm)", "from", "F (N)", "kappa (1/m)", "Kb (kN mm^2)"],
               rows, out)
    out.write(f"thesis (7.4.2): Dragon Skin 10 Slow 65 {pm} 4, Smooth-Sil 935 105 {pm} 7 kN mm^2\n")
    if args.out:
        out.write(f"saved to {args.out}\n")
    return 0


def _with_kb(skin_cal, result):
    from dataclasses import replace
    return replace(skin_cal, kb_n_m2=result.kb_n_m2, learning=result.as_dict())


def cmd_skin_estimate(args, out: TextIO) -> int:
    from host.skin_calibration import load_calibration
    from host.skin_control import TABLE_7_1_PSI, check_hold_pressures, hold_pressures
    if args.pressures:
        check_hold_pressures(args.pressures)             # before the port is opened
    cal = load_calibration(args.calibration)
    n = len(cal.skins)
    if args.table_7_1:
        conditions = [[list(map(float, row))] + [[0.0] * 4] * (n - 1) for row in TABLE_7_1_PSI]
    else:
        ps = args.pressures or [[0.0] * 4] * n
        if len(ps) != n:
            raise ValueError(f"the calibration has {n} skin(s): give {n} groups of four pressures")
        conditions = [ps]
    docs = []
    with _open_board(args) as board:
        skins = _skins_from(board, cal)
        for k, cond in enumerate(conditions):
            got = hold_pressures(board, skins, cond, settle_s=args.settle, average_s=args.average,
                                 progress=_progress())
            for d in got:
                d["condition"] = k + 1
            docs += got
        port = board.name
    if args.json:
        _dump_json({"port": port, "states": docs}, out)
        return 0
    out.write(f"state estimation on {port} (eqs. 6.1, 6.2, 7.1 with the corrective offset)\n\n")
    truth = any("kx_true_per_m" in d for d in docs)
    rows = []
    for d in docs:
        row = [str(d["condition"]), str(d["skin"]), ",".join(f"{p:g}" for p in d["pressures_psi"]),
               f"{d['kx_per_m']:+.2f}", f"{d['ky_per_m']:+.2f}", d["sensors"]]
        if truth:
            row += [_fmt(d.get("kx_true_per_m"), 2, True), _fmt(d.get("ky_true_per_m"), 2, True),
                    _fmt(d.get("error_per_m"), 2)]
        rows.append(row)
    head = ["#", "skin", "p1-p4 (psi)", "kx (1/m)", "ky (1/m)", "sensors"]
    if truth:
        head += ["camera kx", "camera ky", "error (1/m)"]
    _table(head, rows, out, align="rrllll")
    for d in docs:
        if d["lost_sensors"]:
            out.write(f"note: condition {d['condition']}: {', '.join(d['lost_sensors'])} "
                      "stopped answering; estimated from the remaining sensors (eq. 6.2)\n")
    if truth:
        worst = max(d.get("error_per_m", 0.0) for d in docs)
        out.write(f"\nlargest error {worst:.2f} 1/m (thesis 7.4.1: at most 0.7 1/m)\n")
    return 0


def cmd_skin_track(args, out: TextIO) -> int:
    from host.skin import REGULATOR_MAX_PSI
    from host.skin_calibration import load_calibration
    from host.skin_control import CONTROL_HZ, KD, KP, TrackResult, track
    from host.skin_learning import kn_mm2_to_n_m2, learn
    from host.skin_plot import plot_track
    from host.skin_references import by_name
    if args.controller == "feedback" and args.kb is not None:
        raise UsageError("skin track: --kb is for the feedforward and combined controllers")
    if args.learn and args.controller == "feedback":
        raise UsageError("skin track: --learn is for the feedforward and combined controllers")
    if args.learn and args.kb is not None:
        raise UsageError("skin track: give --kb (a generalized model) or --learn, not both")
    if args.trajectory != "step":
        for given, option in ((args.phi, "--phi"), (args.band, "--band")):
            if given is not None:
                raise UsageError(f"skin track: {option} goes with --trajectory step (a {args.trajectory} has no "
                                 "step direction and no settling)")
    if args.max_psi > REGULATOR_MAX_PSI:
        raise ValueError(f"--max-psi {args.max_psi:g} is above the regulator sensor's {REGULATOR_MAX_PSI:g} psi")
    _check_writable(args.csv)
    _check_writable(args.plot)
    if args.csv == "-" and args.json:
        raise UsageError("skin track: --json and --csv - both want stdout; give --csv a file name")
    cal = load_calibration(args.calibration)
    ref = by_name(args.trajectory, duration_s=args.duration, kappa=args.kappa, phi_rad=math.radians(args.phi or 0.0),
                  l_seg=cal.skins[0].l_seg_m if math.isfinite(cal.skins[0].l_seg_m) else 0.1)
    kb = kn_mm2_to_n_m2(args.kb) if args.kb is not None else None
    if args.controller != "feedback" and kb is None and not args.learn:
        missing = [s.layout.skin for s in cal.skins if s.kb_n_m2 is None]
        if missing:
            raise ValueError(f"skin {missing[0]} has no learned Kb: give --kb, --learn, or run skin learn first")
    header = TrackResult.csv_header([s.layout.skin for s in cal.skins])
    with _csv_rows(args.csv, out, header) as on_row, _open_board(args) as board:
        skins = _skins_from(board, cal)
        learned = []
        if args.learn:
            learned = learn(board, skins, progress=_progress())
            for s, r in zip(skins, learned):
                s.calibration = _with_kb(s.calibration, r)
        res = track(board, skins, ref, args.controller, kb_n_m2=kb, max_psi=args.max_psi, truth=args.truth,
                    progress=_progress(), on_row=on_row)
        port = board.name
    kind = "generalized" if kb is not None else "learned"
    title = f"{args.controller.upper()} {args.trajectory.upper()}"
    reports = res.report(args.band)
    notes = [f"skin {r['skin']}: desired states beyond reach: pressures clamped at {args.max_psi:g} psi on "
             + ", ".join(f"actuator {i} for {v:.1f} s" for i, v in r["clamped_s"].items())
             for r in reports if r["clamped_s"]] + res.events
    if _plot_after_streaming(args, lambda p: plot_track(res, p, title)):
        for note in notes:                         # stdout is the CSV's: what it cannot say goes to stderr
            print(f"{PROG}: note: {note}", file=sys.stderr)
        return 0
    doc = {"port": port, "trajectory": args.trajectory, "controller": args.controller, "duration_s": ref.duration_s,
           "kb_model": None if args.controller == "feedback" else kind,
           "kb_kn_mm2": {str(k): (None if v is None else v * 1e3) for k, v in res.kb_n_m2.items()},
           "control_hz": CONTROL_HZ, "kp": KP, "kd": KD, "max_psi": args.max_psi, "segments": reports,
           "events": res.events, "learning": [r.as_dict() for r in learned]}
    if args.json:
        _dump_json(doc, out)
        return 0
    out.write(f"{args.controller} control, {args.trajectory} reference for {ref.duration_s:g} s on {port}")
    if args.controller != "feedback":
        out.write(f", {kind} Kb " + ", ".join(f"skin {k}: {v * 1e3:.1f}" for k, v in res.kb_n_m2.items())
                  + " kN mm^2")
    out.write("\n\n")
    step_run = ref.step_s is not None              # only a step settles
    rows = []
    for r in reports:
        rows.append([str(r["skin"]), _fmt(r["mean_error_per_m"], 3)]
                    + ([_fmt(r["settling_time_s"], 2)] if step_run else [])
                    + [_fmt(r.get("mean_true_error_per_m"), 3)])
    _table(["skin", "mean error (1/m)"] + (["settling (s)"] if step_run else []) + ["camera error (1/m)"], rows,
           out, align="rrrr" if step_run else "rrr")
    for r in reports:
        # every second of the run, ten to a line (a spiral's saturating end is where it matters)
        per_s = r["error_per_second_per_m"]
        out.write(f"skin {r['skin']}: average error per second (1/m), from t = 0 s:\n")
        for k in range(0, len(per_s), 10):
            out.write(f"  {k:3d} s: " + " ".join(f"{v:5.2f}" for v in per_s[k:k + 10]) + "\n")
    for note in notes:
        out.write(f"note: {note}\n")
    if step_run:
        out.write(f"settling: error within {_pm(out)}{reports[0]['settling_band_per_m']:.2f} 1/m of the reference and "
                  "staying there (thesis Table 7.2: feedforward 0.4, feedback 1.9-2.1, combined 1.0 s)\n")
    return 0


# ---------------------------------------------------------------------------------------------


def main(argv: Sequence[str] | None = None, *, stdout: TextIO | None = None) -> int:
    """Run the CLI; returns the exit status (console script ``softloop``)."""
    if stdout is None and hasattr(sys.stdout, "reconfigure"):
        # a terminal that cannot show a degree sign must not cost the run's results: escape it
        try:
            sys.stdout.reconfigure(errors="backslashreplace")
        except (ValueError, OSError):   # a closed or broken stdout: the command's output will say so
            pass
    out = stdout if stdout is not None else sys.stdout
    parser = build_parser()
    try:
        try:
            args = parser.parse_args(argv)
        except SystemExit as exc:  # -h / --help
            return int(exc.code or 0)
        return args.func(args, out)
    except UsageError as exc:
        print(f"{PROG}: error: {exc}", file=sys.stderr)
        return 2
    except ValueError as exc:
        print(f"{PROG}: error: {' '.join(str(exc).split())}", file=sys.stderr)
        return 2
    except HostError as exc:
        print(f"{PROG}: error: {' '.join(str(exc).split())}", file=sys.stderr)
        return exc.exit_code
    except KeyboardInterrupt:
        print(f"{PROG}: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:  # `softloop log … | head`: stop quietly
        try:
            os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        except (OSError, ValueError, io.UnsupportedOperation):
            pass
        return 0
    except OSError as exc:  # what no command turned into one of the above
        where = f"{exc.filename}: " if exc.filename else ""
        print(f"{PROG}: error: {where}{exc.strerror or ' '.join(str(exc).split())}", file=sys.stderr)
        return 1


if __name__ == "__main__":
    sys.exit(main())
