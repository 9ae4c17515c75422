"""PID gain search of seed sect. 4.8 and its quadratic error model, eq. (4.2).

The grid of 4.8: kp ∈ {10, 15, 20}, ki ∈ {0.1, 0.4, 0.8}, kd ∈ {0.1, 0.4, 0.8} (27 gain sets). Each
set drives the ten step-and-ramp reference signals (``host/beam_references.py``, Fig. A.3 style),
in alphabetical order, with ten seconds off before each. Its score is "the sum of the error between
the desired and actual angle at 3.3 Hz", summed over all ten signals: here the absolute error of
every third 10 Hz control frame of each signal (10 Hz / 3 = 3.3 Hz), in degrees.

The scores are then fitted by least squares to the quadratic of eq. (4.2). The thesis prints it as

    E = a0 + a1 kp² + a2 ki² + a3 kd² + a4 kp ki + a5 kp kd + a6 ki kd + a7 kd + a8 ki + a9 kd

with ``a7 kd`` where the full quadratic needs ``a7 kp`` (kd would appear twice and kp not at all,
leaving the model rank-deficient); the full quadratic is used:

    E = a0 + a1 kp² + a2 ki² + a3 kd² + a4 kp ki + a5 kp kd + a6 ki kd + a7 kp + a8 ki + a9 kd

As the thesis does, the reported optimum is the best *measured* gain set (its fit showed a noise
floor, so it "selected the optimal from the discrete set"); the fitted surface's minimum inside the
grid's box is reported beside it.

Parallel runs: every gain set is an independent experiment. With an emulated bench
(``softloop://RIG``) each one opens its own port to a fresh copy of the same bench (the URL's
seed, or ``seed=`` when given: the bench the calibration was made on, so that its per-board
tolerances match the calibration), so results do not depend on how many jobs ran them, in a
worker process of a :class:`concurrent.futures.ProcessPoolExecutor` (``jobs`` workers). A real port
is one bench: jobs must be 1 and the gain sets run one after the other on it.
"""

from __future__ import annotations

import concurrent.futures
import itertools
import math
from dataclasses import dataclass
from typing import Callable, Sequence
from urllib.parse import parse_qsl, quote

import numpy as np
from scipy import optimize

from host.beam import SAFE_MAX_PWM
from host.beam_calibration import Calibration
from host.beam_control import Gains, Trace, check_program, run_closed_loop
from host.beam_references import OFF_BETWEEN_S, ReferenceSignal, signals_by_name, thesis_program
from host.firmata import DEFAULT_REPLY_TIMEOUT_S, Firmata
from host.transport import scheme_of

GRID_KP = (10.0, 15.0, 20.0)
GRID_KI = (0.1, 0.4, 0.8)
GRID_KD = (0.1, 0.4, 0.8)
#: every third 10 Hz frame: 3.3 Hz
ERROR_DECIMATION = 3
#: eq. (4.2) terms, in coefficient order a0 … a9
EQ42_TERMS = ("1", "kp^2", "ki^2", "kd^2", "kp*ki", "kp*kd", "ki*kd", "kp", "ki", "kd")


def gain_grid(kp: Sequence[float] = GRID_KP, ki: Sequence[float] = GRID_KI,
              kd: Sequence[float] = GRID_KD) -> list[Gains]:
    """Every combination, kp slowest (the order of the table)."""
    for name, values in (("kp", kp), ("ki", ki), ("kd", kd)):
        if not values:
            raise ValueError(f"no {name} values for the gain grid")
        if len(set(values)) != len(values):
            raise ValueError(f"a {name} value is listed twice")
    return [Gains(float(p), float(i), float(d)) for p, i, d in itertools.product(kp, ki, kd)]


def error_sum(reference: Sequence[float], angle: Sequence[float], decimation: int = ERROR_DECIMATION) -> float:
    """Σ |θ_ref − θ| over every `decimation`-th sample (from the first)."""
    r = np.asarray(reference, dtype=float)[::decimation]
    a = np.asarray(angle, dtype=float)[::decimation]
    return float(np.abs(r - a).sum())


def signal_errors(trace: Trace, names: Sequence[str]) -> dict[str, float]:
    """The 3.3 Hz error sum of each signal phase of a trace."""
    wanted = set(names)
    out: dict[str, float] = {}
    for name, i, j in trace.phase_indices():
        if name in wanted:
            out[name] = out.get(name, 0.0) + error_sum(trace.reference_deg[i:j], trace.angle_deg[i:j])
    return out


# ---------------------------------------------------------------------------------------------
# eq. (4.2)


def eq42_design(kp, ki, kd) -> np.ndarray:
    kp, ki, kd = (np.asarray(v, dtype=float) for v in (kp, ki, kd))
    return np.column_stack([np.ones_like(kp), kp ** 2, ki ** 2, kd ** 2, kp * ki, kp * kd, ki * kd,
                            kp, ki, kd])


@dataclass(frozen=True)
class Eq42Fit:
    coefficients: tuple[float, ...]     # a0 … a9
    r_squared: float
    rms_residual: float
    minimum: Gains                      # of the fitted surface inside the grid's box
    minimum_error: float

    def predict(self, kp, ki, kd):
        return eq42_design(np.atleast_1d(kp), np.atleast_1d(ki), np.atleast_1d(kd)) @ np.asarray(self.coefficients)

    def as_dict(self) -> dict:
        return {"terms": list(EQ42_TERMS), "coefficients": list(self.coefficients), "r_squared": self.r_squared,
                "rms_residual": self.rms_residual, "minimum": self.minimum.as_dict(),
                "minimum_error": self.minimum_error}


def fit_eq42(gains: Sequence[Gains], errors: Sequence[float]) -> Eq42Fit:
    """Least squares of eq. (4.2) (the full quadratic, see the module docstring) and the fitted
    minimum inside the box spanned by `gains`."""
    kp = np.array([g.kp for g in gains])
    ki = np.array([g.ki for g in gains])
    kd = np.array([g.kd for g in gains])
    y = np.asarray(errors, dtype=float)
    if y.shape != kp.shape:
        raise ValueError("one error per gain set")
    X = eq42_design(kp, ki, kd)
    if y.size < X.shape[1] or np.linalg.matrix_rank(X) < X.shape[1]:
        raise ValueError(f"eq. (4.2) has {X.shape[1]} coefficients: it needs at least three values of each "
                         f"gain and {X.shape[1]} gain sets, got {y.size}")
    coef, *_ = np.linalg.lstsq(X, y, rcond=None)
    resid = y - X @ coef
    ss_tot = float(((y - y.mean()) ** 2).sum())
    r2 = 1.0 - float(resid @ resid) / ss_tot if ss_tot > 0 else 1.0
    bounds = [(v.min(), v.max()) for v in (kp, ki, kd)]

    def f(x):
        return float((eq42_design([x[0]], [x[1]], [x[2]]) @ coef)[0])

    starts = [np.array([g.kp, g.ki, g.kd]) for g in (gains[int(np.argmin(y))],)]
    starts.append(np.array([(lo + hi) / 2 for lo, hi in bounds]))
    starts.extend(np.array(c) for c in itertools.product(*bounds))   # the box's corners
    best = None
    for x0 in starts:
        r = optimize.minimize(f, x0, method="L-BFGS-B", bounds=bounds)
        if best is None or r.fun < best.fun:
            best = r
    assert best is not None
    return Eq42Fit(tuple(float(c) for c in coef), r2, math.sqrt(float(resid @ resid) / y.size),
                   Gains(*(float(v) for v in best.x)), float(best.fun))


# ---------------------------------------------------------------------------------------------
# running the grid


@dataclass(frozen=True)
class GainResult:
    index: int
    gains: Gains
    errors: dict[str, float]          # per signal
    port: str

    @property
    def total(self) -> float:
        return float(sum(self.errors.values()))

    def as_dict(self) -> dict:
        return {"index": self.index, **self.gains.as_dict(), "total_error": self.total,
                "errors": dict(self.errors), "port": self.port}


@dataclass
class TuneResult:
    results: list[GainResult]
    signals: list[str]
    off_s: float
    max_pwm: int
    fit: Eq42Fit | None
    fit_note: str = ""
    jobs: int = 1

    @property
    def best(self) -> GainResult:
        return min(self.results, key=lambda r: r.total)

    def fitted_error(self, r: GainResult) -> float:
        if self.fit is None:
            return math.nan
        return float(self.fit.predict(r.gains.kp, r.gains.ki, r.gains.kd)[0])

    def as_dict(self) -> dict:
        return {"signals": self.signals, "off_s": self.off_s, "max_pwm": self.max_pwm, "jobs": self.jobs,
                "error_rate_hz": 10.0 / ERROR_DECIMATION, "error_unit": "deg (sum of |error|)",
                "grid": [{**r.as_dict(), "fitted_error": self.fitted_error(r)} for r in self.results],
                "best": {**self.best.gains.as_dict(), "total_error": self.best.total, "index": self.best.index},
                "eq42": self.fit.as_dict() if self.fit is not None else None, "eq42_note": self.fit_note}

    @staticmethod
    def csv_header(signals: Sequence[str]) -> tuple[str, ...]:
        return ("index", "kp", "ki", "kd", *(f"error_{s}" for s in signals), "total_error", "fitted_error")

    @staticmethod
    def csv_row(r: GainResult, signals: Sequence[str], fitted: float | None = None) -> tuple:
        return (r.index, f"{r.gains.kp:g}", f"{r.gains.ki:g}", f"{r.gains.kd:g}",
                *(f"{r.errors.get(s, math.nan):.3f}" for s in signals), f"{r.total:.3f}",
                "" if fitted is None else f"{fitted:.3f}")

    def csv_rows(self):
        yield self.csv_header(self.signals)
        for r in self.results:
            yield self.csv_row(r, self.signals, None if self.fit is None else self.fitted_error(r))


def port_with_seed(port: str, seed: int) -> str:
    """``softloop://RIG?k=v`` with ``seed=`` replaced by `seed` (other keys kept, in order)."""
    base, _, query = port.partition("?")
    pairs = [(k, v) for k, v in parse_qsl(query, keep_blank_values=True) if k != "seed"]
    pairs.append(("seed", str(int(seed))))
    return base + "?" + "&".join(f"{quote(k, safe='')}={quote(v, safe='')}" for k, v in pairs)


def is_emulated(port: str) -> bool:
    return scheme_of(port) == "softloop"


def _run_gain_set(job: dict) -> dict:
    """Worker: one gain set on its own port (top level, so a process pool can pickle it)."""
    cal = Calibration.from_dict(job["calibration"])
    signals = signals_by_name(job["signals"])
    program = thesis_program(signals, job["off_s"])
    gains = Gains(*job["gains"])
    with Firmata.open(job["port"], timeout_s=job["timeout_s"]) as board:
        trace = run_closed_loop(board, cal, program, gains, max_pwm=job["max_pwm"])
    errors = signal_errors(trace, [s.name for s in signals])
    return {"index": job["index"], "errors": errors, "port": job["port"]}


def tune(port: str, calibration: Calibration, *, grid: Sequence[Gains] | None = None,
         signals: Sequence[ReferenceSignal] | None = None, off_s: float = OFF_BETWEEN_S,
         jobs: int = 1, seed: int | None = None, max_pwm: int = SAFE_MAX_PWM,
         timeout_s: float = DEFAULT_REPLY_TIMEOUT_S, board: Firmata | None = None,
         progress: Callable[[str], None] = lambda s: None,
         on_result: Callable[[GainResult], None] | None = None) -> TuneResult:
    """Sect. 4.8's grid search on the bench at `port` (see the module docstring); `on_result` gets
    each gain set's result as it is measured (a search that fails keeps them)."""
    grid = list(gain_grid() if grid is None else grid)
    signals = list(signals_by_name(None) if signals is None else signals)
    check_program(thesis_program(signals, off_s))
    if isinstance(jobs, bool) or not isinstance(jobs, int) or jobs < 1:
        raise ValueError(f"jobs must be a whole number ≥ 1, got {jobs!r}")
    emulated = is_emulated(port)
    if not emulated and jobs != 1:
        raise ValueError(f"{port} is one real bench: gain sets run one after the other (use --jobs 1)")
    if not emulated and seed is not None:
        raise ValueError(f"{port} is a real bench: a seed applies to softloop:// rigs only")
    names = [s.name for s in signals]
    # every gain set on a fresh copy of the same bench: the one the calibration was made on
    bench = port_with_seed(port, seed) if emulated and seed is not None else port
    job_list = [{"index": i, "gains": (g.kp, g.ki, g.kd), "calibration": calibration.as_dict(),
                 "signals": names, "off_s": off_s, "max_pwm": max_pwm, "timeout_s": timeout_s,
                 "port": bench}
                for i, g in enumerate(grid)]
    done: dict[int, dict] = {}

    def record(res: dict) -> None:
        done[res["index"]] = res
        g = grid[res["index"]]
        progress(f"{len(done)}/{len(grid)}: kp {g.kp:g}, ki {g.ki:g}, kd {g.kd:g}: "
                 f"error {sum(res['errors'].values()):.1f}")
        if on_result is not None:
            on_result(GainResult(res["index"], g, res["errors"], res["port"]))

    if not emulated:
        own = board is None
        b = Firmata.open(port, timeout_s=timeout_s) if own else board
        try:
            for job in job_list:
                trace = run_closed_loop(b, calibration, thesis_program(signals, off_s), Gains(*job["gains"]),
                                        max_pwm=max_pwm)
                record({"index": job["index"], "errors": signal_errors(trace, names), "port": port})
        finally:
            if own:
                b.close()
    elif jobs == 1:
        for job in job_list:
            record(_run_gain_set(job))
    else:
        with concurrent.futures.ProcessPoolExecutor(max_workers=jobs) as pool:
            futures = [pool.submit(_run_gain_set, job) for job in job_list]
            try:
                for fut in concurrent.futures.as_completed(futures):
                    record(fut.result())
            except BaseException:
                for fut in futures:
                    fut.cancel()
                raise
    results = [GainResult(i, grid[i], done[i]["errors"], done[i]["port"]) for i in range(len(grid))]
    fit, note = None, ""
    try:
        fit = fit_eq42([r.gains for r in results], [r.total for r in results])
    except ValueError as exc:
        note = str(exc)
    return TuneResult(results, names, off_s, max_pwm, fit, note, jobs)


__all__ = ["EQ42_TERMS", "Eq42Fit", "GRID_KD", "GRID_KI", "GRID_KP", "GainResult", "TuneResult", "error_sum",
           "eq42_design", "fit_eq42", "gain_grid", "port_with_seed", "signal_errors", "tune"]
