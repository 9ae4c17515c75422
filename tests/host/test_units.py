"""The ASDX 030PD transfer function and the regulator's counts, against hand-computed values.

Hand computation (Vs = Vref = 5 V, Pmin = -30 psi, Pmax = +30 psi):
    V(P) = 0.8*5*(P + 30)/60 + 0.5 = (P + 30)/15 + 0.5        [P in psi]
    10-bit code = floor(V/5 * 1024) = floor(204.8 * V);  ADRESH = code >> 2 = floor(51.2 * V)

    0 psi:   V = 30/15 + 0.5 = 2.5 V exactly; 204.8*2.5 = 512 exactly -> code 512, ADRESH 128
             (0 psi is the boundary between ADRESH 127 and 128).
    30 psi:  V = 60/15 + 0.5 = 4.5 V; 204.8*4.5 = 921.6 -> code 921, ADRESH 230
    -30 psi: V = 0.5 V; 204.8*0.5 = 102.4 -> code 102, ADRESH 25
    5 psi:   V = 35/15 + 0.5 = 2.8333 V; 204.8*2.8333 = 580.27 -> code 580, ADRESH 145
    34 kPa = 34/6.894757 = 4.93128 psi: V = 34.93128/15 + 0.5 = 2.82875 V; *204.8 = 579.33
             -> code 579, ADRESH 144 (579 >> 2)
    one ADRESH count = 5/256 V = 0.01953125 V = 0.29296875 psi (15 psi/V) = 2.01995 kPa
    bin centre of code 512: V = 512.5*5/1024 = 2.50244 V -> (2.00244*15 - 30) psi = 0.036621 psi
             = 0.25249 kPa
"""

import math

import pytest

from host.units import (ASDX_030PD, KPA_PER_PSI, SensorTransfer, decode_pressure, kpa_to_psi,
                        psi_to_kpa, to_kpa)

T = ASDX_030PD


def test_psi_kpa():
    assert psi_to_kpa(1.0) == pytest.approx(6.894757, abs=1e-6)
    assert kpa_to_psi(6.894757293168361) == pytest.approx(1.0)
    assert psi_to_kpa(30) == pytest.approx(206.8427, abs=1e-4)
    assert to_kpa(5, "psi") == pytest.approx(34.4738, abs=1e-4)
    assert to_kpa(34, "KPA") == 34.0
    with pytest.raises(ValueError):
        to_kpa(1, "bar")


@pytest.mark.parametrize("psi, volts, code, adresh", [
    (0.0, 2.5, 512, 128),
    (30.0, 4.5, 921, 230),
    (-30.0, 0.5, 102, 25),
    (5.0, 2.8333333333, 580, 145),
])
def test_transfer_function(psi, volts, code, adresh):
    assert T.volts_from_psi(psi) == pytest.approx(volts, abs=1e-9)
    kpa = psi_to_kpa(psi)
    assert T.counts10_from_kpa(kpa) == code
    assert T.adresh_from_kpa(kpa) == adresh


def test_zero_psi_is_exact_and_sits_on_the_127_128_boundary():
    assert T.volts_from_psi(0.0) == 2.5          # exactly, no rounding
    assert T.adresh_from_kpa(0.0) == 128
    assert T.adresh_from_kpa(-0.01) == 127       # a hair below atmosphere reads 127


def test_paper_setpoints_in_counts():
    # 34 kPa by hand above; the rest follow from the same formula
    assert T.adresh_from_kpa(34) == 144
    assert [T.adresh_from_kpa(k) for k in (69, 103, 138, 172)] == [162, 178, 196, 213]


def test_count_sizes():
    assert T.kpa_per_adresh == pytest.approx(0.29296875 * KPA_PER_PSI, rel=1e-12)
    assert T.kpa_per_adresh == pytest.approx(2.01995, abs=1e-5)
    assert T.kpa_per_count10 == pytest.approx(T.kpa_per_adresh / 4)


def test_bin_centres():
    assert T.kpa_from_counts10(512) == pytest.approx(0.036621094 * KPA_PER_PSI, abs=1e-6)
    assert T.kpa_from_counts10(512) == pytest.approx(0.25249, abs=1e-5)
    # an ADRESH bin centre equals the centre of its four 10-bit codes
    assert T.kpa_from_adresh(128) == pytest.approx((T.kpa_from_counts10(513) + T.kpa_from_counts10(514)) / 2)
    # a set point's count centre is within half a count of the requested pressure
    for kpa in range(-200, 201, 7):
        assert abs(T.kpa_from_adresh(T.adresh_from_kpa(kpa)) - kpa) <= T.kpa_per_adresh / 2 + 1e-9


def test_round_trip_counts():
    for code in range(102, 922):
        assert T.counts10_from_kpa(T.kpa_from_counts10(code)) == code


def test_adc_clamps():
    assert T.code_from_volts(-1.0) == 0
    assert T.code_from_volts(5.0) == 1023
    assert T.code_from_volts(7.0) == 1023


def test_half_band_in_counts():
    assert T.adresh_from_kpa_delta(4.0) == 2       # the paper: a 2-bit band is 4 kPa
    assert T.adresh_from_kpa_delta(2.9) == 1
    assert T.adresh_from_kpa_delta(3.1) == 2


def test_range_check():
    lo, hi = T.range_kpa
    assert (lo, hi) == (pytest.approx(-206.8427, abs=1e-4), pytest.approx(206.8427, abs=1e-4))
    assert T.check_kpa(206.0) == 206.0
    with pytest.raises(ValueError, match=r"outside .* range -206.8 to 206.8 kPa"):
        T.check_kpa(207.0)
    with pytest.raises(ValueError):
        T.check_kpa(-300)
    with pytest.raises(ValueError):
        T.check_kpa(math.nan)


def test_decode_pressure():
    assert decode_pressure(0x80, 0x00) == 512
    assert decode_pressure(0x80, 0x40) == 513
    assert decode_pressure(0xFF, 0xC0) == 1023
    assert decode_pressure(0x00, 0x00) == 0
    # the low six bits of ADRESL are not part of the reading
    assert decode_pressure(0x80, 0x3F) == 512


def test_other_part():
    # a gauge part (0..30 psi): 0 psi -> 0.5 V
    g = SensorTransfer(pmin_psi=0.0, pmax_psi=30.0, name="ASDX 030PG")
    assert g.volts_from_psi(0.0) == pytest.approx(0.5)
    assert g.volts_from_psi(15.0) == pytest.approx(2.5)
