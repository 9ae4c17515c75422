"""``softloop``: the command line for boards running StandardFirmata (real or emulated).

Every command takes the port as ``--port PORT`` (or the ``SOFTLOOP_PORT`` environment variable):
a device path, ``socket://``, ``rfc2217://`` or ``softloop://RIG``. Tables are printed for people,
``--json`` prints one JSON document for programs. Errors are one line on stderr; the exit status is
2 for usage and value errors (nothing was sent to the board) and 1 for port and device errors.
"""

from __future__ import annotations

import argparse
import csv
import io
import json
import math
import os
import sys
from typing import Any, Callable, Sequence, TextIO

from host import protocols
from host.errors import HostError
from host.firmata import DEFAULT_REPLY_TIMEOUT_S, MAX_I2C_QUERIES, PIN_MODES, Firmata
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


def positive_int(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a whole number: {text!r}") from None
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
        raise UsageError(f"{where}: {message}" if where else message)


def _common(parser: argparse.ArgumentParser, *, suppress: bool) -> None:
    d = (lambda v: argparse.SUPPRESS) if suppress else (lambda v: v)
    parser.add_argument("--port", default=d(None), metavar="PORT",
                        help=f"serial port or URL (default: ${PORT_ENV})")
    parser.add_argument("--json", action="store_true", default=d(False),
                        help="print one JSON document instead of a table")
    parser.add_argument("--timeout", type=positive_float, default=d(DEFAULT_REPLY_TIMEOUT_S), metavar="S",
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
        q.add_argument("--duration", type=positive_float, default=30.0, metavar="S",
                       help="seconds recorded per trial (default 30, as in the paper)")
        q.add_argument("--trials", type=positive_int, default=1, metavar="N", help="trials per set point")
        q.add_argument("--interval-ms", type=interval_arg, default=DEFAULT_INTERVAL_MS, metavar="MS",
                       help=f"sampling interval (default {DEFAULT_INTERVAL_MS} ms)")

    q = leaf(rsub, "step-test", "Table D.2: settling time, overshoot, steady-state error")
    q.add_argument("address", type=address_arg, metavar="ADDRESS")
    step_options(q)
    q.set_defaults(func=cmd_step_test)

    q = leaf(rsub, "profile", "Fig. D.6: 5 s holds at 0..172 kPa up and down, then a 45 s ramp")
    q.add_argument("address", type=address_arg, metavar="ADDRESS")
    q.add_argument("--csv", metavar="FILE", help="write the trace (time_s, phase, setpoint_kpa, counts10, kPa)")
    q.add_argument("--hold", type=positive_float, default=5.0, metavar="S", help="seconds per hold (default 5)")
    q.add_argument("--ramp", type=positive_float, default=45.0, metavar="S", help="ramp duration (default 45)")
    q.add_argument("--interval-ms", type=interval_arg, default=DEFAULT_INTERVAL_MS, metavar="MS")
    q.set_defaults(func=cmd_profile)

    q = leaf(rsub, "disturbance", "Fig. D.7: servo at 103 kPa, a manual regulator inflates 1 s, vents 1 s")
    q.add_argument("servo", type=address_arg, metavar="SERVO")
    q.add_argument("manual", type=address_arg, metavar="MANUAL")
    q.add_argument("--setpoint", type=_number, default=103.0, metavar="KPA", help="servo set point (default 103)")
    q.add_argument("--csv", metavar="FILE", help="write the trace (time_s, phase, servo_kPa, manual_kPa)")
    q.add_argument("--interval-ms", type=interval_arg, default=DEFAULT_INTERVAL_MS, metavar="MS")
    q.set_defaults(func=cmd_disturbance)

    q = leaf(sub, "log", "stream pressure readings to CSV (time_s, address, counts10, kPa)")
    q.add_argument("addresses", type=address_arg, nargs="+", metavar="ADDRESS")
    q.add_argument("--duration", type=positive_float, required=True, metavar="S")
    q.add_argument("--csv", metavar="FILE|-", help="CSV file, or - for stdout (the default)")
    q.add_argument("--interval-ms", type=interval_arg, default=DEFAULT_INTERVAL_MS, metavar="MS")
    q.set_defaults(func=cmd_log)

    q = leaf(sub, "demo", f"the Table D.2 step test on {DEMO_PORT}, address {DEMO_ADDRESS}")
    step_options(q)
    q.set_defaults(func=cmd_demo)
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


def _open_output(path: str | None) -> TextIO | None:
    """Open a CSV output before an experiment runs, so a bad path fails at once (exit 2)."""
    if path is None or path == "-":
        return None
    try:
        return open(path, "w", newline="", encoding="utf-8")
    except OSError as exc:
        raise ValueError(f"cannot write {path}: {exc.strerror or exc}") from None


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
    with Firmata.open(port, timeout_s=args.timeout) as board:
        res = protocols.step_test(board, address, args.setpoints, duration_s=args.duration,
                                  trials=args.trials, interval_ms=args.interval_ms, progress=_progress())
        name = board.name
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


def _write_csv(rows, fh: TextIO) -> None:
    w = csv.writer(fh, lineterminator="\n")
    for row in rows:
        w.writerow(row)


def _run_protocol(args, out: TextIO, run):
    """Open the board, run `run(board)` and write its CSV rows where `--csv` says. Returns
    (result, port name), or None when the CSV went to stdout and nothing else is to be printed."""
    fh = _open_output(args.csv)
    try:
        with _open_board(args) as board:
            res = run(board)
            port = board.name
        if fh is not None:
            _write_csv(res.csv_rows(), fh)
        elif args.csv == "-":
            _write_csv(res.csv_rows(), out)
            return None
    finally:
        if fh is not None:
            fh.close()
    return res, port


def cmd_profile(args, out: TextIO) -> int:
    check_interval(args.interval_ms, 1)
    got = _run_protocol(args, out, lambda board: protocols.profile_test(
        board, args.address, hold_s=args.hold, ramp_s=args.ramp, interval_ms=args.interval_ms,
        progress=_progress()))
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
    got = _run_protocol(args, out, lambda board: protocols.disturbance_test(
        board, args.servo, args.manual, setpoint_kpa=args.setpoint, interval_ms=args.interval_ms,
        progress=_progress()))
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
    fh = _open_output(args.csv)
    try:
        to_stdout_csv = fh is None and not args.json
        writer = csv.writer(fh if fh is not None else out, lineterminator="\n")
        if fh is not None or to_stdout_csv:
            writer.writerow(("time_s", "address", "counts10", "kPa"))
        stats: dict[int, list[float]] = {a: [] for a in args.addresses}
        with _open_board(args) as board:
            for a in args.addresses:
                Regulator(board, a).ensure_present()
            with PressureStream(board, args.addresses, args.interval_ms) as stream:
                for s in stream.run_for(args.duration):
                    stats[s.address].append(s.kpa)
                    if fh is not None or to_stdout_csv:
                        writer.writerow((f"{s.t_s:.4f}", s.address, s.counts10, f"{s.kpa:.3f}"))
                    elif args.json:
                        out.write(json.dumps({"time_s": round(s.t_s, 6), "address": s.address,
                                              "counts10": s.counts10, "kpa": round(s.kpa, 4)}) + "\n")
            port = board.name
    finally:
        if fh is not None:
            fh.close()
    if fh is not None:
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


def main(argv: Sequence[str] | None = None, *, stdout: TextIO | None = None) -> int:
    """Run the CLI; returns the exit status (console script ``softloop``)."""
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


if __name__ == "__main__":
    sys.exit(main())
