"""`softloop-emu`: run a rig in real time and serve its Uno's USB port to host programs.

    softloop-emu RIG [--seed N] [--set KEY=VALUE ...] [--describe]
                     [--pty [--link PATH]] [--tcp PORT] [--rfc2217 PORT] [--bind ADDR]
                     [--speed F] [--duration S] [--trace FILE]

RIG is a built-in rig's name (`regulator-bench`) or the path of a rig TOML file.

Output: one line on stdout per endpoint, in this order, flushed before the emulation starts:
the pty's path (the symlink when `--link` is given), then `socket://HOST:PORT` for `--tcp` and
`rfc2217://HOST:PORT` for `--rfc2217` (PORT 0 picks a free port; the line gives the real one). With
`--pty` alone the first line is the path alone, ready for `serial.Serial(path)`.

The emulation runs paced to the wall clock times `--speed` until SIGINT or SIGTERM (exit 0) or
until `--duration S` seconds of virtual time have passed (exit 0). At exit a summary of how late
events ran behind their wall-clock deadlines goes to stderr. Every error is one line on stderr
and a non-zero exit: 2 for bad arguments, 1 for everything else (unknown rig, bad override, port
in use, a failure inside the emulation).

Several endpoints may serve the same port at once; each open resets the board, and the board's
bytes go to every endpoint with a host connected.

`--trace FILE` writes JSON lines: every byte through the USB port with its virtual time, opens and
closes, and the rig's own records (I2C transactions) when its builder takes a `trace` callback.

`--builder MODULE:FUNC` builds the rig with FUNC(spec, overrides, seed, sim) instead of the
built-in `firmware_sim.rig.build_rig` (rigs written in Python, and the tests' echo rig).
"""

from __future__ import annotations

import argparse
import math
import importlib
import inspect
import json
import signal
import sys
from typing import Any, Callable, NoReturn, Sequence

from bus.clock import RealtimeSimulator, S, Simulator, StopRealtime, ns

PROG = "softloop-emu"


class CliError(Exception):
    """An error to report as one line, with exit status `status`."""

    def __init__(self, message: str, status: int = 1):
        super().__init__(message)
        self.status = status


class _Parser(argparse.ArgumentParser):
    def error(self, message: str) -> NoReturn:  # one line, not usage + message
        raise CliError(f"{message} (see {PROG} --help)", status=2)


def _key_value(text: str) -> tuple[str, str]:
    key, sep, value = text.partition("=")
    if not sep or not key.strip():
        raise argparse.ArgumentTypeError(f"--set wants KEY=VALUE, got {text!r}")
    return key.strip(), value


def _port_number(text: str) -> int:
    try:
        port = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a TCP port number: {text!r}") from None
    if not 0 <= port <= 65535:
        raise argparse.ArgumentTypeError(f"TCP port out of range 0..65535: {port}")
    return port


#: the longest run `--duration` takes (virtual s): a week, as the host CLI's time options
MAX_DURATION_S = 7 * 24 * 3600.0


def _positive(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a number: {text!r}") from None
    if not (value > 0 and math.isfinite(value)):
        raise argparse.ArgumentTypeError(f"must be a positive number: {text!r}")
    return value


def _duration(text: str) -> float:
    value = _positive(text)
    if value > MAX_DURATION_S:
        raise argparse.ArgumentTypeError(f"at most {MAX_DURATION_S:g} s (a week), got {text}")
    return value


def build_parser() -> argparse.ArgumentParser:
    p = _Parser(prog=PROG, description="Run an emulated rig in real time and serve its Uno's "
                                         "USB serial port on a pty and/or TCP.")
    p.add_argument("rig", metavar="RIG", help="built-in rig name (e.g. regulator-bench) or rig TOML path")
    p.add_argument("--seed", type=int, help="random seed of the rig (default: the rig's own)")
    p.add_argument("--set", dest="overrides", metavar="KEY=VALUE", type=_key_value, action="append",
                   default=[], help="override a rig parameter (repeatable)")
    p.add_argument("--describe", action="store_true", help="print the rig as JSON and exit")
    p.add_argument("--pty", action="store_true", help="serve the port on a pseudo-terminal")
    p.add_argument("--link", metavar="PATH", help="with --pty: a symlink to the pty's path")
    p.add_argument("--tcp", metavar="PORT", type=_port_number, help="serve raw TCP on PORT (0: any free)")
    p.add_argument("--rfc2217", metavar="PORT", type=_port_number, help="serve RFC 2217 on PORT (0: any free)")
    p.add_argument("--bind", metavar="ADDR", default="127.0.0.1", help="address to listen on (default 127.0.0.1)")
    p.add_argument("--speed", metavar="F", type=_positive, default=1.0,
                   help="virtual seconds per wall-clock second (default 1)")
    p.add_argument("--duration", metavar="S", type=_duration, help="stop after S seconds of virtual time")
    p.add_argument("--trace", metavar="FILE", help="write a JSON-lines trace of the port (and the rig) to FILE")
    p.add_argument("--builder", metavar="MODULE:FUNC",
                   help="build the rig with FUNC(spec, overrides, seed, sim) (default: the built-in rigs)")
    return p


def _load_builder(name: str | None) -> tuple[Callable[..., Any], tuple[type[BaseException], ...]]:
    """The rig builder and the exception types it raises for bad rigs."""
    if name is None:
        try:
            from firmware_sim.rig import RigError, build_rig
        except ImportError as e:
            raise CliError(f"the built-in rigs are not available: {e}") from e
        return build_rig, (RigError,)
    module_name, sep, func_name = name.partition(":")
    if not sep or not module_name or not func_name:
        raise CliError(f"--builder wants MODULE:FUNC, got {name!r}", status=2)
    try:
        module = importlib.import_module(module_name)
        builder = getattr(module, func_name)
    except (ImportError, AttributeError) as e:
        raise CliError(f"--builder {name}: {e}") from e
    errors = getattr(module, "RigError", None)
    return builder, ((errors,) if isinstance(errors, type) else ()) + (ValueError, KeyError)


def _build(args: argparse.Namespace, sim: Simulator, trace: Callable[[dict], None] | None = None) -> Any:
    builder, rig_errors = _load_builder(args.builder)
    overrides = dict(args.overrides)
    kwargs = {}
    if trace is not None and "trace" in inspect.signature(builder).parameters:
        kwargs["trace"] = trace          # the rig's own records (I2C transactions)
    try:
        return builder(args.rig, overrides, args.seed, sim, **kwargs)
    except rig_errors as e:
        raise CliError(str(e) or type(e).__name__) from e


def _os_error(e: OSError) -> str:
    if e.strerror and e.filename:
        return f"{e.filename}: {e.strerror}"
    return e.strerror or str(e)


def _lateness_line(sim: RealtimeSimulator) -> str:
    s = sim.lateness.summary()
    return (f"{PROG}: ran {sim.now / S:.3f} s of virtual time at speed {sim.speed:g}: "
            f"{s['events']} events, {s['late_events']} late by more than "
            f"{sim.LATE_THRESHOLD_S * 1e3:g} ms (max {s['max_late_ms']:.2f} ms, "
            f"mean {s['mean_late_ms']:.2f} ms)")


def _run(args: argparse.Namespace) -> int:
    if args.describe:
        rig = _build(args, Simulator())
        print(json.dumps(rig.describe(), indent=2))
        return 0
    if args.link and not args.pty:
        raise CliError("--link needs --pty", status=2)

    # bus.endpoints imports nothing of firmware_sim; importing it here keeps --describe light
    from bus.endpoints import SerialTrace, json_lines_writer
    from bus.endpoints.pty import PtyEndpoint
    from bus.endpoints.tcp import Rfc2217Endpoint, TcpEndpoint

    sim = RealtimeSimulator(speed=args.speed)
    endpoints: list[Any] = []
    trace_file = None
    record = None
    stop_signals: dict[int, Any] = {}
    started = False
    try:
        if args.trace:
            try:
                trace_file = open(args.trace, "w", encoding="utf-8")
            except OSError as e:
                raise CliError(f"cannot write trace {args.trace}: {e.strerror}") from e
            record = json_lines_writer(trace_file)
        rig = _build(args, sim, record)
        device = rig.usb if record is None else SerialTrace(rig.usb, sim, record)
        try:
            if args.pty:
                endpoints.append(PtyEndpoint(sim, device, link=args.link))
            if args.tcp is not None:
                endpoints.append(TcpEndpoint(sim, device, args.tcp, bind=args.bind))
            if args.rfc2217 is not None:
                endpoints.append(Rfc2217Endpoint(sim, device, args.rfc2217, bind=args.bind))
        except OSError as e:
            raise CliError(_os_error(e)) from e

        def on_signal(signum: int, frame: Any) -> None:
            sim.stop_soon()

        for sig in (signal.SIGINT, signal.SIGTERM):
            stop_signals[sig] = signal.signal(sig, on_signal)
        rig.start()
        started = True
        for ep in endpoints:
            print(ep.port if isinstance(ep, PtyEndpoint) else ep.url)
        sys.stdout.flush()
        try:
            if args.duration is not None:
                sim.run(until=ns(args.duration))
            else:
                while True:
                    sim.run(until=sim.now + 3600 * S)
        except StopRealtime:
            pass
        return 0
    finally:
        for sig, old in stop_signals.items():
            signal.signal(sig, old)
        for ep in reversed(endpoints):
            ep.close()
        if trace_file is not None:
            trace_file.close()
        if started:
            print(_lateness_line(sim), file=sys.stderr)


def main(argv: Sequence[str] | None = None) -> int:
    try:
        args = build_parser().parse_args(argv)
        return _run(args)
    except CliError as e:
        print(f"{PROG}: error: {' '.join(str(e).split())}", file=sys.stderr)
        return e.status
    except KeyboardInterrupt:
        return 130
    except BrokenPipeError:
        return 1
    except Exception as e:  # a failure inside the emulation: still one line
        print(f"{PROG}: error: {type(e).__name__}: {' '.join(str(e).split())}", file=sys.stderr)
        return 1


if __name__ == "__main__":
    sys.exit(main())
