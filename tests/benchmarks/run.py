"""softloop's speed figures. Prints them; asserts nothing about wall time.

Run from the repository root:   python -m tests.benchmarks.run  [--quick]

1. Real-time factor (virtual seconds per wall second) of `regulator-bench` running the Fig. D.6
   protocol (5 s holds at 0 … 172 … 0 kPa, then the 45 s ramp) through the host's own
   `profile_test` over `softloop://`, in fast mode, asm-2018 firmware.
2. Scaling: N regulators (1, 8, 32, 127) on one bus, all in automatic mode holding 103 kPa on
   their own actuators, while the host streams one of them at 10 ms for 30 s of virtual time.
3. Raw virtual I2C throughput: complete pressure-read transactions (write [19], repeated START,
   read 2) against a regulator board, per wall second.
4. Real-time factor of `sma-prismatic` under the host's 10 Hz PID (seed sect. 4.8, the thesis's
   gains) for 120 s of virtual time: ±30° steps, one after the other, through `softloop://`.
5. The gain search of sect. 4.8 (27 gain sets x the ten reference signals, 10 s off between) in
   fast mode with both cores (`tune(..., jobs=2)`): its wall time (skipped with --quick).
6. Real-time factor of `skin-2seg` (8 asm-2018 regulators, 12 capacitive boards) tracking the
   spiral of seed 8.5.2 for 60 s of virtual time (10 s with --quick) under one combined
   feedforward + feedback controller per segment (generalized Kb = 60 kN mm^2, seed 7.4.2),
   through `softloop://` after a shortened calibration that is not timed (each run on a fresh rig).

Each figure but the gain search is the fastest of `RUNS` (3) runs, every run printed (one run with
--quick): the machine's speed moves by up to a factor of two within minutes, and the fastest run is
the one it slowed least.

Every figure but the gain search runs pinned to one CPU (`one_core`, where the OS allows it), and
every figure with one BLAS thread (set at the top of this module): "on one core" in the issues'
sense. The first line says which build ran: the compiled modules (setup.py, `softloop_native.py`) or the
Python sources (`SOFTLOOP_PURE=1 python -m tests.benchmarks.run` measures the latter on a compiled
install).
"""

from __future__ import annotations

import argparse
import contextlib
import os
import sys
import tempfile
import time
from pathlib import Path

# "On one core" means one: numpy's and scipy's OpenBLAS each start worker threads that spin on the
# other core around the plants' small products (perf stat on the skin run: 1.10 CPUs busy, 1.00
# with one BLAS thread, the same wall time). Set before numpy loads; a value already set is kept.
for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import softloop_native  # noqa: E402  (after the thread settings above, as is everything below)
from bus.i2c import I2CBus  # noqa: E402
from firmware_sim.pic_regulator import PicRegulator
from host import protocols
from host.firmata import Firmata
from host.regulator import PressureStream, Regulator
from host import beam_calibration as beam_calibration_mod
from host.beam_calibration import Calibration
from host.beam_control import PAPER_GAINS, run_closed_loop
from host.beam_references import Phase, Program, step
from host.beam_tuning import tune
from host.skin import Skin, lab_layouts
from host.skin_calibration import calibrate as skin_calibrate
from host.skin_control import track
from host.skin_learning import kn_mm2_to_n_m2
from host.skin_references import spiral


def profile_rtf(hold_s: float, ramp_s: float) -> tuple[float, float, float]:
    with Firmata.open("softloop://regulator-bench", timeout_s=10) as board:
        v0, w0 = board.port.virtual_time_s, time.perf_counter()
        protocols.profile_test(board, 38, hold_s=hold_s, ramp_s=ramp_s)
        v, w = board.port.virtual_time_s - v0, time.perf_counter() - w0
    return v, w, v / w


def addresses(n: int) -> list[int]:
    """The 112 unreserved addresses first; 127 boards need the reserved ones too (seed D.4)."""
    usable = list(range(0x08, 0x78))
    return usable[:n] if n <= len(usable) else list(range(1, n + 1))


def scaling_rig(n: int, directory: Path) -> Path:
    lines = ['name = "scaling"', "seed = 1", "[bus]", "clock_hz = 100000", "[uno]",
             'sketch = "standard_firmata"']
    for i, a in enumerate(addresses(n)):
        lines += ["[[regulator]]", f'name = "reg{i + 1}"', f"address = {a}", 'profile = "asm-2018"',
                  f'actuator = "act{i + 1}"', "[[actuator]]", f'name = "act{i + 1}"']
    path = directory / f"scaling-{n}.toml"
    path.write_text("\n".join(lines) + "\n")
    return path


def scaling_rtf(n: int, directory: Path, stream_s: float) -> tuple[float, float]:
    path = scaling_rig(n, directory)
    with Firmata.open(f"softloop://{path}", timeout_s=10) as board:
        regs = [Regulator(board, a) for a in addresses(n)]
        for r in regs:
            r.set_half_band(2)
            r.set_setpoint(103.0, "kPa")
            r.set_mode("auto")
        board.sync()
        stream = PressureStream(board, [addresses(n)[0]], interval_ms=10)
        stream.start()
        stream.run_for(5.0)           # let every regulator reach its set point
        v0, w0 = board.port.virtual_time_s, time.perf_counter()
        stream.run_for(stream_s)
        v, w = board.port.virtual_time_s - v0, time.perf_counter() - w0
        stream.stop()
    return v / w, w / v


def i2c_throughput(transactions: int) -> float:
    bus = I2CBus(lambda: 0)
    board = PicRegulator("reg", "asm-2018", 38)
    board.power_on(0)
    bus.attach(board)
    t0 = time.perf_counter()
    for _ in range(transactions):
        bus.start()
        bus.address(38, False)
        bus.write(19)
        bus.start()
        bus.address(38, True)
        bus.read(True)
        bus.read(False)
        bus.stop()
    return transactions / (time.perf_counter() - t0)


def beam_calibration(board: Firmata) -> Calibration:
    return beam_calibration_mod.calibrate(board)


def beam_pid_rtf(duration_s: float) -> tuple[float, float, float]:
    with Firmata.open("softloop://sma-prismatic", timeout_s=10) as board:
        cal = beam_calibration(board)
        half = duration_s / 4
        program = Program(tuple(Phase(f"step {a:+g}", half, step(a, half))
                                for a in (30.0, -30.0, 30.0, -30.0)))
        v0, w0 = board.port.virtual_time_s, time.perf_counter()
        run_closed_loop(board, cal, program, PAPER_GAINS["prismatic"])
        v, w = board.port.virtual_time_s - v0, time.perf_counter() - w0
    return v, w, v / w


def gain_search_wall_s(jobs: int) -> tuple[float, int]:
    with Firmata.open("softloop://sma-prismatic", timeout_s=10) as board:
        cal = beam_calibration(board)
    w0 = time.perf_counter()
    result = tune("softloop://sma-prismatic", cal, jobs=jobs)
    return time.perf_counter() - w0, len(result.results)


#: runs of each figure but the gain search (the fastest is reported, every one printed): the machine's
#: speed moves by up to a factor of two within minutes, and the fastest run is the one it slowed least
RUNS = 3

#: the shortened calibration of tests/host/test_skin_e2e.py (two sweeps in 5 mm steps)
QUICK_SKIN_CALIBRATION = dict(sensor_repeats=2, sensor_lengths_mm=[95.0 + 5.0 * k for k in range(6)],
                              actuator_lengths_mm=[110.0 - 5.0 * k for k in range(9)])


def skin_spiral_rtf(duration_s: float, runs: int = 1) -> list[tuple[float, float, float]]:
    """(virtual s, wall s, real-time factor) of each run, each on a fresh rig calibrated first (not
    timed): a calibration belongs to the sensors it stretched, which keep a plastic set (eq. 8.8)."""
    out = []
    for _ in range(runs):
        with Firmata.open("softloop://skin-2seg", timeout_s=10) as board:
            cal = skin_calibrate(board, lab_layouts(2), **QUICK_SKIN_CALIBRATION)
            skins = [Skin(board, s.layout, s) for s in cal.skins]
            v0, w0 = board.port.virtual_time_s, time.perf_counter()
            track(board, skins, spiral(duration_s), "combined", kb_n_m2=kn_mm2_to_n_m2(60.0))
            v, w = board.port.virtual_time_s - v0, time.perf_counter() - w0
        out.append((v, w, v / w))
    return out


def _runs(results: list, digits: int) -> str:
    """' (the fastest of N runs: a, b, c)' for the real-time factors (last element) of N > 1 runs."""
    if len(results) < 2:
        return ""
    return f" (the fastest of {len(results)} runs: {', '.join(f'{r[-1]:.{digits}f}' for r in results)})"


@contextlib.contextmanager
def one_core():
    """Run the enclosed figures on one CPU (the lowest this process may use), then give the others
    back (the gain search runs its workers on both)."""
    if not hasattr(os, "sched_setaffinity"):
        yield None
        return
    allowed = os.sched_getaffinity(0)
    cpu = min(allowed)
    os.sched_setaffinity(0, {cpu})
    try:
        yield cpu
    finally:
        os.sched_setaffinity(0, allowed)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="shorter protocol and fewer sizes, one run each")
    args = ap.parse_args(argv)
    runs = 1 if args.quick else RUNS
    hold, ramp = (1.0, 9.0) if args.quick else (5.0, 45.0)
    print("build: " + ("compiled (mypyc)" if softloop_native.compiled() else "Python sources"))
    with one_core() as cpu:
        print(f"one core: CPU {cpu}" if cpu is not None else "one core: not pinned (no sched_setaffinity)",
              f"for every figure but the gain search; BLAS threads {os.environ['OPENBLAS_NUM_THREADS']}")
        single_core_figures(args.quick, runs, hold, ramp)
    if not args.quick:
        wall, n = gain_search_wall_s(jobs=2)
        print(f"gain search (sect. 4.8, {n} gain sets x 10 signals, 2 workers): {wall:.0f} s wall "
              f"({wall / 60:.1f} min)")
    with one_core():
        got = skin_spiral_rtf(10.0 if args.quick else 60.0, runs=runs)
    v, w, rtf = max(got, key=lambda r: r[-1])
    print(f"skin-2seg tracking the spiral (combined control, 8 regulators, 12 boards): {v:.1f} s virtual "
          f"in {w:.2f} s wall -> real-time factor {rtf:.1f}{_runs(got, 1)}")
    return 0


def single_core_figures(quick: bool, runs: int, hold: float, ramp: float) -> None:
    """Figures 1-4 (module docstring)."""
    got = [profile_rtf(hold, ramp) for _ in range(runs)]
    v, w, rtf = max(got, key=lambda r: r[-1])
    print(f"Fig. D.6 on regulator-bench (asm-2018): {v:.1f} s virtual in {w:.2f} s wall -> "
          f"real-time factor {rtf:.0f}{_runs(got, 0)}")
    sizes = (1, 8) if quick else (1, 8, 32, 127)
    print("regulators holding | real-time factor | wall s per virtual s" + (f" (the fastest of {runs} runs)" if runs > 1 else ""))
    with tempfile.TemporaryDirectory() as d:
        for n in sizes:
            rtf_n, cost = max((scaling_rtf(n, Path(d), 5.0 if quick else 30.0) for _ in range(runs)),
                              key=lambda r: r[0])
            print(f"{n:18d} | {rtf_n:16.0f} | {cost:.4f}")
    rates = [i2c_throughput(20_000 if quick else 100_000) for _ in range(runs)]
    print(f"virtual I2C: {max(rates):,.0f} pressure-read transactions per wall second"
          + ("" if runs < 2 else f" (the fastest of {runs} runs: {', '.join(f'{r / 1e6:.2f}' for r in rates)} million)"))
    got = [beam_pid_rtf(30.0 if quick else 120.0) for _ in range(runs)]
    v, w, rtf = max(got, key=lambda r: r[-1])
    print(f"sma-prismatic under the 10 Hz PID: {v:.1f} s virtual in {w:.2f} s wall -> "
          f"real-time factor {rtf:.0f}{_runs(got, 0)}")


if __name__ == "__main__":
    sys.exit(main())
