"""Eq. (4.1) calibration: the randomized sequence, the least-squares fit and its 95 % prediction
interval on synthetic data, the JSON file, and the procedure (jig and operator) on the emulated
SMA beam bench (`softloop://sma-prismatic`; the probes are test_ads1115_driver's)."""

import io
import json
import math
import re

import numpy as np
import pytest
from scipy import stats

from host.beam import BeamSensor
from host.beam_calibration import (CALIBRATION_ANGLES_DEG, Calibration, JigPositioner, OperatorPositioner,
                                   calibrate, calibration_sequence, fit_calibration, load_calibration,
                                   positioner_for, read_gauges)
from host.errors import ExperimentError, NoDevice
from host.firmata import Firmata

from test_ads1115_driver import LSB, bench, hold, moved, open_bench, shared  # noqa: F401 (fixtures)

PIN_MODE_PWM = 3


def test_angles_are_the_thesis_steps():
    assert CALIBRATION_ANGLES_DEG == (-60, -45, -30, -15, 0, 15, 30, 45, 60)


def test_sequence_is_randomized_seeded_and_complete():
    seq = calibration_sequence(3, seed=1)
    assert len(seq) == 27
    assert sorted(seq) == sorted(list(CALIBRATION_ANGLES_DEG) * 3)
    assert seq == calibration_sequence(3, seed=1)
    assert seq != calibration_sequence(3, seed=2)
    assert seq != sorted(seq)
    assert len(calibration_sequence(1, seed=0)) == 9
    with pytest.raises(ValueError, match="repetitions"):
        calibration_sequence(0)
    with pytest.raises(ValueError, match="outside"):
        calibration_sequence(1, angles=(0, 75))


def synthetic(n_rep=3, sd=2.0, seed=0, coef=(-12.0, 40.0, -25.0)):
    """Points whose angle follows eq. 4.1 exactly plus Gaussian noise of `sd` degrees."""
    rng = np.random.default_rng(seed)
    theta = np.repeat(np.array(CALIBRATION_ANGLES_DEG, dtype=float), n_rep)
    v1 = 2.5 + 0.01 * theta + rng.normal(0, 0.05, theta.size)
    v2 = 2.0 + rng.normal(0, 0.3, theta.size)
    y = coef[0] + coef[1] * v1 + coef[2] * v2 + rng.normal(0, sd, theta.size)
    return y, v1, v2


def test_fit_recovers_exact_coefficients():
    y, v1, v2 = synthetic(sd=0.0)
    cal = fit_calibration(y, v1, v2)
    assert cal.coefficients == pytest.approx((-12.0, 40.0, -25.0), abs=1e-9)
    assert cal.residual_sd_deg == pytest.approx(0.0, abs=1e-9)
    assert cal.angle_deg(v1[3], v2[3]) == pytest.approx(y[3])
    assert cal.angle_deg(v1, v2) == pytest.approx(y)


def test_prediction_interval_is_the_textbook_one():
    y, v1, v2 = synthetic(sd=2.0, seed=3)
    cal = fit_calibration(y, v1, v2)
    X = np.column_stack([np.ones_like(v1), v1, v2])
    beta = np.linalg.solve(X.T @ X, X.T @ y)
    s = math.sqrt(((y - X @ beta) ** 2).sum() / (y.size - 3))
    h = np.diag(X @ np.linalg.inv(X.T @ X) @ X.T)
    half = stats.t.ppf(0.975, y.size - 3) * s * np.sqrt(1 + h)
    assert cal.coefficients == pytest.approx(tuple(beta))
    assert cal.residual_sd_deg == pytest.approx(s)
    assert cal.interval95_deg == pytest.approx(half.max())
    assert cal.interval95_at(v1[0], v2[0]) == pytest.approx(half[0])
    assert cal.interval95_pct_fs == pytest.approx(100 * half.max() / 120)
    assert cal.dof == 24


def test_interval_covers_about_95_percent_of_new_points():
    y, v1, v2 = synthetic(sd=2.0, seed=5)
    cal = fit_calibration(y, v1, v2)
    yn, v1n, v2n = synthetic(n_rep=40, sd=2.0, seed=6)
    inside = np.abs(cal.angle_deg(v1n, v2n) - yn) <= cal.interval95_deg
    assert 0.9 < inside.mean() <= 1.0
    # and about t·s wide for a 2° noise: the thesis-sized number for a noisy beam
    assert 3.5 < cal.interval95_deg < 6.5


def test_fit_refusals():
    with pytest.raises(ValueError, match="at least 4 points"):
        fit_calibration([0, 1, 2], [1, 2, 3], [3, 2, 1])
    with pytest.raises(ValueError, match="equal length"):
        fit_calibration([0, 1, 2, 3], [1, 2, 3], [3, 2, 1, 0])
    with pytest.raises(ExperimentError, match="do not vary independently"):
        fit_calibration([0, 15, 30, 45], [2.5] * 4, [2.4] * 4)
    rng = np.random.default_rng(1)
    angles = [a for a in range(-60, 61, 15)] * 3
    with pytest.raises(ExperimentError, match="do not follow the angle"):    # readings unrelated to the angles
        fit_calibration(angles, 3.5 + 1e-4 * rng.standard_normal(27), 3.5 + 1e-4 * rng.standard_normal(27))


def test_residual_split_into_linearity_and_repeatability_by_hand():
    """Fit theta = V1 (a0 = a2 = 0, a1 = 1) and two readings at each of -15, 0, +15 deg whose residuals
    are (+1, -1), (+0.5, +0.5), (0, +1): means 0, 0.5, 0.5, so linearity sqrt(0.5 / 3); the repeats'
    squares about their means 2, 0, 0.5 over 6 - 3 degrees of freedom, so repeatability sqrt(2.5 / 3)."""
    from host.beam_calibration import CalibrationPoint
    readings = [(-15, -14.0), (-15, -16.0), (0, 0.5), (0, 0.5), (15, 15.0), (15, 16.0)]
    pts = tuple(CalibrationPoint(i, float(a), v, 0.0) for i, (a, v) in enumerate(readings))
    cal = Calibration(0.0, 1.0, 0.0, 1.0, 1.0, 1.0, len(pts), ((1.0, 0, 0), (0, 1.0, 0), (0, 0, 1.0)), pts)
    assert cal.residual_by_angle() == {-15.0: 0.0, 0.0: 0.5, 15.0: 0.5}
    assert cal.residual_split() == pytest.approx((math.sqrt(0.5 / 3), math.sqrt(2.5 / 3)))
    doc = cal.as_dict()
    assert doc["linearity_deg"] == pytest.approx(math.sqrt(0.5 / 3))
    assert doc["mean_residual_by_angle_deg"] == {"-15": 0.0, "0": 0.5, "15": 0.5}
    # one reading per angle: nothing to tell the two apart
    single = Calibration(0.0, 1.0, 0.0, 1.0, 1.0, 1.0, 3, cal.xtx_inv, pts[::2])
    assert single.residual_split() is None and "linearity_deg" not in single.as_dict()


def test_file_round_trip(tmp_path):
    y, v1, v2 = synthetic(sd=1.0)
    from host.beam_calibration import CalibrationPoint
    pts = [CalibrationPoint(i, float(a), float(b), float(c), None) for i, (a, b, c) in enumerate(zip(y, v1, v2))]
    cal = fit_calibration(y, v1, v2, points=pts, meta={"seed": 4, "port": "x"})
    path = tmp_path / "cal.json"
    cal.save(path)
    doc = json.loads(path.read_text())
    assert doc["format"] == "softloop-beam-calibration" and doc["coefficients"]["a1"] == cal.a1
    assert len(doc["points"]) == 27 and "residual_deg" in doc["points"][0]
    back = load_calibration(path)
    assert back.coefficients == cal.coefficients
    assert back.interval95_deg == cal.interval95_deg
    assert back.interval95_at(2.5, 2.0) == pytest.approx(cal.interval95_at(2.5, 2.0))
    assert back.points == cal.points and back.meta["seed"] == 4


@pytest.mark.parametrize("text, message", [
    ("not json", "not JSON"),
    ('{"format": "other"}', "not a usable beam calibration"),
    ('{"format": "softloop-beam-calibration", "version": 9}', "version 9"),
    ('{"format": "softloop-beam-calibration", "version": 1, "coefficients": {}}', "no coefficient 'a0'"),
    ('{"format": "softloop-beam-calibration", "version": 1, "coefficients": [0, 0, 0]}', "no coefficient 'a0'"),
])
def test_bad_files_are_one_line_errors(tmp_path, text, message):
    path = tmp_path / "bad.json"
    path.write_text(text)
    with pytest.raises(ValueError, match=message) as e:
        load_calibration(path)
    assert "\n" not in str(e.value)
    with pytest.raises(ValueError, match="cannot read calibration"):
        load_calibration(tmp_path / "missing.json")


# ---- the procedure on the bench


def nearest_step(angle_deg: float) -> float:
    return min(CALIBRATION_ANGLES_DEG, key=lambda a: abs(a - angle_deg))


def test_read_gauges_averages_both_inputs(bench):
    hold(bench, 30.0)
    v1, v2 = read_gauges(BeamSensor(bench.board), settle_s=0.2, average_s=1.0)
    assert (v1, v2) == pytest.approx(bench.ain_v()[:2], abs=4 * LSB)   # AIN0 is V1, AIN1 is V2
    bench.board.sync()
    assert bench.sketch.queryIndex == -1                          # the stream was stopped


@pytest.fixture
def fresh():
    b = open_bench()
    yield b
    b.close()


def test_differential_inputs_read_each_gauge_against_the_reference(fresh, tmp_path):
    """`inputs="differential"`: AIN0 - AIN3 and AIN1 - AIN3 on the ±2.048 V range, AIN3 being the
    board's 2.5 V reference; a calibration made so records it, and the PID reads the same way."""
    bench = fresh                         # (a bench of its own: the PID leaves the coils warm)
    hold(bench, 30.0)
    sensor = BeamSensor(bench.board, inputs="differential")
    v1, v2 = read_gauges(sensor, settle_s=0.2, average_s=1.0)
    a = bench.ain_v()
    assert (v1, v2) == pytest.approx((a[0] - a[3], a[1] - a[3]), abs=4 * LSB / 2)
    bench.jig.release()
    cal = calibrate(bench.board, repetitions=1, seed=3, inputs="differential")
    assert cal.inputs == "differential" and cal.meta["channels"] == {"v1": "AIN0_AIN3", "v2": "AIN1_AIN3"}
    assert cal.meta["pga_v"] == 2.048 and cal.interval95_deg < 11.0
    assert all(0.3 < p.v1 < 1.5 and 0.3 < p.v2 < 1.5 for p in cal.points)     # the gauge drops alone
    cal.save(tmp_path / "d.json")
    again = Calibration.load(tmp_path / "d.json")
    assert again.inputs == "differential"
    from host.beam_control import PAPER_GAINS, run_closed_loop
    from host.beam_references import step
    trace = run_closed_loop(bench.board, again, step(20.0, 8.0), PAPER_GAINS["prismatic"])
    assert trace.angle_deg[-1] == pytest.approx(20.0, abs=2.0)
    assert bench.link.beam.angle_rad == pytest.approx(math.radians(20.0), abs=math.radians(3.0))
    doc = again.as_dict()
    doc["inputs"] = "quadrature"
    with pytest.raises(ValueError, match="unknown gauge inputs 'quadrature'"):
        Calibration.from_dict(doc)
    with pytest.raises(ValueError, match="unknown gauge inputs"):
        BeamSensor(bench.board, inputs="diff")
    with pytest.raises(ValueError, match="made with differential gauge inputs; the sensor reads single"):
        run_closed_loop(bench.board, again, step(20.0, 1.0), PAPER_GAINS["prismatic"], sensor=BeamSensor(bench.board))


def test_differential_inputs_without_the_reference_wired_say_so():
    bench = open_bench("reference_ain=-1")
    try:
        with pytest.raises(ExperimentError) as e:
            read_gauges(BeamSensor(bench.board, inputs="differential"), settle_s=0.0, average_s=0.5)
        text = str(e.value)
        assert "\n" not in text and "AIN0_AIN3 reads its full scale (+32767, ±2.048 V)" in text
        assert "is the conditioning board's 2.5 V reference wired to AIN3?" in text
    finally:
        bench.close()


def test_calibrate_with_the_jig(bench):
    energy = bench.link.energy_j
    cal = calibrate(bench.board, repetitions=3, seed=7)
    order = calibration_sequence(3, seed=7)
    assert [p.angle_deg for p in cal.points] == order and [p.order for p in cal.points] == list(range(27))
    assert not bench.jig.holding                                  # released at the end
    # the jig really held each angle: the scale, read after each hold, shows that step
    assert all(nearest_step(p.scale_deg) == p.angle_deg for p in cal.points)
    assert cal.n == 27 and math.isfinite(cal.interval95_deg) and cal.interval95_deg > 0
    refit = fit_calibration([p.angle_deg for p in cal.points], [p.v1 for p in cal.points],
                            [p.v2 for p in cal.points])
    assert refit.coefficients == pytest.approx(cal.coefficients)  # eq. 4.1 of exactly these readings
    # the fit reads the beam: an angle between the steps, held in the jig, comes back from the gauges
    hold(bench, 20.0)
    v1, v2 = read_gauges(BeamSensor(bench.board), 0.0, 1.0)
    assert cal.angle_deg(v1, v2) == pytest.approx(20.0, abs=2 * cal.interval95_deg + 0.5)
    # both coils were set to PWM mode and kept at 0: no current ever reached them
    firmata = bench.sketch.Firmata
    assert firmata.getPinMode(5) == firmata.getPinMode(6) == PIN_MODE_PWM
    assert all(v == 0 for _, _, v in bench.pwm) and bench.pin_value(5) == bench.pin_value(6) == 0
    assert bench.link.energy_j == energy
    assert cal.meta["seed"] == 7 and cal.meta["channels"] == {"v1": "AIN0", "v2": "AIN1"}
    assert cal.meta["port"] == bench.url


class Operator:
    """A person at the bench: reads the last prompt and sets the beam there (with the jig's clamp)."""

    def __init__(self, jig, prompts: io.StringIO, stop_after: int | None = None):
        self.jig, self.prompts, self.left = jig, prompts, stop_after
        self.set: list[float] = []

    def readline(self) -> str:
        if self.left is not None:
            if self.left == 0:
                return ""
            self.left -= 1
        last = self.prompts.getvalue().splitlines()[-1]
        m = re.fullmatch(r"set the beam to ([+-]\d+)° on the scale and press Enter", last)
        assert m, last
        self.jig.hold_deg(float(m.group(1)))
        self.set.append(float(m.group(1)))
        return "\n"


def test_calibrate_with_an_operator(bench):
    prompts = io.StringIO()
    person = Operator(bench.jig, prompts)
    cal = calibrate(bench.board, OperatorPositioner(person, prompts), repetitions=1, seed=0)
    lines = prompts.getvalue().splitlines()
    order = calibration_sequence(1, 0)
    assert lines[:-1] == [f"set the beam to {a:+g}° on the scale and press Enter" for a in order]
    assert "set the beam to +15° on the scale and press Enter" in lines
    assert lines[-1].startswith("calibration readings done")
    assert person.set == order
    assert cal.n == 9 and all(p.scale_deg is None for p in cal.points)


def test_an_operator_who_never_moves_the_beam_gets_no_calibration(bench):
    """Enter pressed at every prompt with the beam left at rest: the gauges read noise, which eq. 4.1
    would fit to a 'calibration' wider than the scale; it is refused instead."""
    prompts = io.StringIO()
    answers = io.StringIO("\n" * 27)
    read = []
    with pytest.raises(ExperimentError) as e:
        calibrate(bench.board, OperatorPositioner(answers, prompts), repetitions=3, seed=0, on_point=read.append)
    assert [p.order for p in read] == list(range(27))     # each point reached the caller as it was read
    text = str(e.value)
    assert "\n" not in text and text.startswith("the gauges do not follow the angle (eq. 4.1 explains ")
    assert text.endswith("of its variance): was the beam at each angle when it was read?")
    assert bench.pin_value(5) == bench.pin_value(6) == 0


def test_operator_who_leaves(bench):
    prompts = io.StringIO()
    energy = bench.link.energy_j
    with pytest.raises(ExperimentError, match="input ended before the beam was set to"):
        calibrate(bench.board, OperatorPositioner(Operator(bench.jig, prompts, stop_after=3), prompts),
                  repetitions=1)
    assert prompts.getvalue().splitlines()[-1] == "calibration stopped after 3 of 9 points: release the beam"
    bench.board.sync()
    assert bench.pin_value(5) == bench.pin_value(6) == 0 and bench.link.energy_j == energy
    assert bench.sketch.queryIndex == -1                          # no stream left running


def test_positioner_is_the_jig_when_the_port_has_one(bench):
    pos = positioner_for(bench.board, answers=io.StringIO(), prompt_to=io.StringIO())
    assert isinstance(pos, JigPositioner)
    reading = pos.move_to(-30)
    assert bench.jig.holding and bench.scale.true_deg() == pytest.approx(-30.0)
    assert nearest_step(reading) == -30 and reading == pytest.approx(round(reading))   # 1° divisions
    pos.release(1, 1)
    assert not bench.jig.holding
    with Firmata.open("softloop://regulator-bench") as other:          # a bench without a jig
        assert isinstance(positioner_for(other, answers=io.StringIO(), prompt_to=io.StringIO()),
                          OperatorPositioner)


def test_calibrate_without_the_adc(moved):
    assert abs(calibration_sequence(3, 0)[0]) >= 15                # the jig would have moved the beam
    before = moved.scale.true_deg()
    with pytest.raises(NoDevice, match=r"^no ADS1115 ACKs at I2C address 72 \(0x48\)$"):
        calibrate(moved.board)
    assert not moved.jig.holding and abs(moved.scale.true_deg() - before) < 1.0   # it never did


def good_doc(**changes):
    doc = {"format": "softloop-beam-calibration", "version": 1, "coefficients": {"a0": 0, "a1": 1, "a2": 2},
           "residual_sd_deg": 1, "n": 27, "xtx_inv": [[1, 0, 0], [0, 1, 0], [0, 0, 1]], "interval95_deg": 1,
           "inputs": "single", "address": 0x48, "pga_v": 4.096}
    doc.update(changes)
    return doc


@pytest.mark.parametrize("changes, message", [
    ({"n": 2}, "2 points: eq. 4.1's three coefficients need at least 4"),
    ({"n": 27.5}, "'n' is 27.5, not a whole number"),
    ({"n": float("inf")}, "'n' is inf, not a finite number"),
    ({"n": float("nan")}, "'n' is nan, not a finite number"),
    ({"coefficients": {"a0": 0, "a1": "1", "a2": 2}}, "coefficient 'a1' is '1', not a finite number"),
    ({"coefficients": {"a0": 0, "a1": True, "a2": 2}}, "coefficient 'a1' is True, not a finite number"),
    ({"interval95_deg": None}, "'interval95_deg' is None, not a finite number"),
    ({"points": [{"order": 1e400, "angle_deg": 15, "v1": 3.4, "v2": 3.5}]}, "point 'order' is inf"),
    ({"points": [{"order": 1.5, "angle_deg": 15, "v1": 3.4, "v2": 3.5}]}, "point 'order' is 1.5, not a whole"),
    ({"xtx_inv": [[1, 0], [0, 1]]}, "not a 3 x 3 list"),
    ({"xtx_inv": [[1, 0, 0], [0, 1, 0], [0, 0, "x"]]}, "xtx_inv entry 2 is 'x'"),
    ({"points": {"a": 1}}, "\"points\" is not a list"),
    ({"points": [{"order": 0, "angle_deg": 15, "v1": 3.4}]}, "no point 'v2'"),
    ({"address": 999}, "ADS1115 address 999 is not one of 0x48-0x4B"),
    ({"pga_v": 2.048}, "made at ±2.048 V; single gauge inputs are read at ±4.096 V"),
])
def test_calibration_files_are_checked_field_by_field(changes, message):
    assert Calibration.from_dict(good_doc()).address == 0x48
    with pytest.raises(ValueError) as e:
        Calibration.from_dict(good_doc(**changes), "cal.json")
    text = str(e.value)
    assert text.startswith("cal.json: not a usable beam calibration (") and message in text and "\n" not in text


def test_the_controller_reads_the_converter_the_calibration_was_made_on(bench):
    from host.beam_control import PAPER_GAINS, ControlStopped, run_closed_loop
    from host.beam_references import step
    cal = Calibration.from_dict(good_doc(address=0x49))
    with pytest.raises(ControlStopped, match=r"^no ADS1115 ACKs at I2C address 73 \(0x49\)"):   # the bench's is at 0x48
        run_closed_loop(bench.board, cal, step(20.0, 1.0), PAPER_GAINS["prismatic"])
    with pytest.raises(ValueError, match="made on the ADS1115 at 0x49; the sensor reads the one at 0x48"):
        run_closed_loop(bench.board, cal, step(20.0, 1.0), PAPER_GAINS["prismatic"], sensor=BeamSensor(bench.board))
