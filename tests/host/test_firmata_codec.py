"""Firmata encoding and parsing: byte vectors written out from the protocol documents, round trips,
and a fuzz of the parser (any bytes in: no exception, only well-formed messages out)."""

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from host import firmata as f
from host.firmata import (AnalogMappingResponse, AnalogMessage, CapabilityResponse, DigitalMessage,
                          ExtendedAnalog, FirmataParser, FirmwareQuery, FirmwareReport, I2CConfig,
                          I2CReply, I2CRequest, Malformed, PinStateQuery, PinStateResponse,
                          ProtocolVersion, ReportAnalog, ReportDigital, SamplingInterval, SetPinMode,
                          SetDigitalPinValue, StringData, Sysex, SystemReset, VersionQuery, parse)

H = bytes.fromhex


# ---- byte vectors (i2c.md, protocol.md; 8-bit values as LSB/MSB 7-bit pairs)

@pytest.mark.parametrize("message, wire", [
    # read once from 0x26 (38), register 19, 2 bytes: mode bits 4..3 = 01 -> 0x08
    (I2CRequest(38, f.I2C_READ_ONCE, (19, 2)), "F0 76 26 08 13 00 02 00 F7"),
    # read continuously -> 0x10; stop reading -> 0x18, no data
    (I2CRequest(38, f.I2C_READ_CONTINUOUSLY, (19, 2)), "F0 76 26 10 13 00 02 00 F7"),
    (I2CRequest(38, f.I2C_STOP_READING), "F0 76 26 18 F7"),
    # write [16, 144, 64]: 144 = 0x90 -> 10 01, 64 -> 40 00
    (I2CRequest(38, f.I2C_WRITE, (16, 144, 64)), "F0 76 26 00 10 00 10 01 40 00 F7"),
    # reply from 38, register 19, data 0x91 0x40
    (I2CReply(38, 19, b"\x91\x40"), "F0 77 26 00 13 00 11 01 40 00 F7"),
    # the reply StandardFirmata sends when nothing ACKs: no data, register 0 if none was named
    (I2CReply(38, 0, b""), "F0 77 26 00 00 00 F7"),
    (StringData("I2C"), "F0 71 49 00 32 00 43 00 F7"),
    (FirmwareReport(2, 5, "AB"), "F0 79 02 05 41 00 42 00 F7"),
    (FirmwareQuery(), "F0 79 F7"),
    (ProtocolVersion(2, 5), "F9 02 05"),
    (SamplingInterval(10), "F0 7A 0A 00 F7"),
    (SamplingInterval(200), "F0 7A 48 01 F7"),
    (I2CConfig(0), "F0 78 00 00 F7"),
    (AnalogMessage(3, 1023), "E3 7F 07"),
    (DigitalMessage(1, 0xFF), "91 7F 01"),
    (ReportAnalog(5, 1), "C5 01"),
    (ReportDigital(0, 1), "D0 01"),
    (SetPinMode(13, 1), "F4 0D 01"),
    (SetDigitalPinValue(13, 1), "F5 0D 01"),
    (SystemReset(), "FF"),
    (CapabilityResponse((((0, 1), (1, 1)), ())), "F0 6C 00 01 01 01 7F 7F F7"),
    (AnalogMappingResponse((None, 0, 1)), "F0 6A 7F 00 01 F7"),
    (PinStateQuery(13), "F0 6D 0D F7"),
    (PinStateResponse(13, 1, 1), "F0 6E 0D 01 01 F7"),
    (ExtendedAnalog(20, 300), "F0 6F 14 2C 02 F7"),   # 300 = 2*128 + 44
])
def test_wire_bytes(message, wire):
    assert message.encode() == H(wire)
    assert parse(H(wire)) == [message]


def test_version_query_is_one_byte_from_the_host():
    assert VersionQuery().encode() == H("F9")
    assert parse(H("F9"), from_host=True) == [VersionQuery()]
    # from the board, F9 is followed by two bytes
    assert parse(H("F9 02 05")) == [ProtocolVersion(2, 5)]
    assert parse(H("F9")) == []


def test_too_few_bytes_string():
    text = "I2C: Too few bytes received"
    wire = StringData(text).encode()
    assert len(wire) == 3 + 2 * len(text)
    assert parse(wire) == [StringData(text)]


def test_firmware_name():
    m = FirmwareReport(2, 5, "StandardFirmata.ino")
    assert parse(m.encode()) == [m]


def test_i2c_request_register_property():
    assert I2CRequest(38, f.I2C_READ_ONCE, (19, 2)).register == 19
    assert I2CRequest(38, f.I2C_READ_ONCE, (2,)).register is None
    assert I2CRequest(38, f.I2C_WRITE, (19, 2)).register is None


def test_encode_refuses_out_of_range():
    with pytest.raises(ValueError):
        SetPinMode(200, 1).encode()
    with pytest.raises(ValueError):
        SamplingInterval(20000).encode()
    with pytest.raises(ValueError):
        I2CRequest(2000, 0).encode()
    with pytest.raises(ValueError):
        AnalogMessage(16, 0).encode()
    with pytest.raises(ValueError):
        CapabilityResponse((((0x7F, 1),),)).encode()


# ---- parser robustness

def test_malformed_replies():
    # odd number of data bytes
    [m] = parse(H("F0 77 26 00 13 00 11 F7"))
    assert isinstance(m, Malformed) and m.command == f.I2C_REPLY
    # a data word above 255
    [m] = parse(H("F0 77 26 00 13 00 11 05 F7"))
    assert isinstance(m, Malformed) and "larger than a byte" in m.reason
    # string with odd length; capability list not terminated; empty frame
    assert isinstance(parse(H("F0 71 41 F7"))[0], Malformed)
    assert isinstance(parse(H("F0 6C 00 01 F7"))[0], Malformed)
    assert isinstance(parse(H("F0 F7"))[0], Malformed)


def test_status_byte_inside_sysex_aborts_the_frame():
    out = parse(H("F0 77 26 00 F9 02 05"))
    assert isinstance(out[0], Malformed) and "interrupted by 0xF9" in out[0].reason
    assert out[1] == ProtocolVersion(2, 5)


def test_truncated_midi_message_is_dropped():
    p = FirmataParser()
    assert p.feed(H("E3 7F F9 02 05")) == [ProtocolVersion(2, 5)]
    assert p.discarded == 2


def test_noise_between_messages_is_discarded():
    good = I2CReply(38, 19, b"\x80\x40").encode()
    out = parse(H("01 02 7F") + good + H("55 F7") + good)
    assert out == [I2CReply(38, 19, b"\x80\x40")] * 2


def test_oversized_sysex():
    p = FirmataParser(max_sysex=16)
    out = p.feed(H("F0 71") + bytes(40) + H("F7 F9 02 05"))
    assert isinstance(out[0], Malformed) and "longer than" in out[0].reason
    assert out[1:] == [ProtocolVersion(2, 5)]


def test_unknown_sysex_is_kept():
    assert parse(H("F0 10 01 02 F7")) == [Sysex(0x10, b"\x01\x02")]


def test_feeding_in_pieces():
    wire = FirmwareReport(2, 5, "StandardFirmata.ino").encode() + I2CReply(38, 19, b"\x91\x40").encode()
    whole = parse(wire)
    p = FirmataParser()
    pieces = [p.feed(wire[i:i + 1]) for i in range(len(wire))]
    assert [m for chunk in pieces for m in chunk] == whole


# ---- hypothesis

b7 = st.integers(0, 0x7F)
byte = st.integers(0, 0xFF)
w14 = st.integers(0, 0x3FFF)
text = st.text(alphabet=st.characters(max_codepoint=0x3FFF, blacklist_categories=("Cs",)), max_size=30)

messages = st.one_of(
    st.builds(DigitalMessage, st.integers(0, 15), w14),
    st.builds(AnalogMessage, st.integers(0, 15), w14),
    st.builds(ReportAnalog, st.integers(0, 15), b7),
    st.builds(ReportDigital, st.integers(0, 15), b7),
    st.builds(SetPinMode, b7, b7),
    st.builds(SetDigitalPinValue, b7, b7),
    st.builds(ProtocolVersion, b7, b7),
    st.just(SystemReset()),
    st.just(FirmwareQuery()),
    st.builds(FirmwareReport, b7, b7, text),
    st.builds(StringData, text),
    st.builds(CapabilityResponse, st.lists(st.lists(st.tuples(st.integers(0, 0x7E), b7), max_size=4)
                                           .map(tuple), max_size=5).map(tuple)),
    st.builds(AnalogMappingResponse, st.lists(st.one_of(st.none(), st.integers(0, 0x7E)), max_size=20)
              .map(tuple)),
    st.builds(PinStateQuery, b7),
    st.builds(PinStateResponse, b7, b7, st.integers(0, 2 ** 28)),
    st.builds(ExtendedAnalog, b7, st.integers(0, 2 ** 28)),
    st.builds(SamplingInterval, w14),
    st.builds(I2CConfig, w14, st.binary(max_size=4).map(lambda b: bytes(x & 0x7F for x in b))),
    st.builds(I2CRequest, st.integers(0, 0x3FF), st.integers(0, 3), st.lists(w14, max_size=6).map(tuple),
              st.booleans(), st.booleans()),
    st.builds(I2CReply, w14, w14, st.binary(max_size=32)),
    st.builds(Sysex, st.sampled_from([0x01, 0x10, 0x5F]), st.binary(max_size=10)
              .map(lambda b: bytes(x & 0x7F for x in b))),
)


@given(messages)
def test_round_trip(m):
    wire = m.encode()
    assert wire[0] >= 0x80 and all(b < 0x80 for b in wire[1:-1])
    assert parse(wire) == [m]


@given(st.lists(messages, max_size=8), st.lists(st.binary(max_size=6).map(
    lambda b: bytes(x & 0x7F for x in b)), min_size=9, max_size=9))
def test_messages_survive_data_noise_between_them(ms, noise):
    wire = b"".join(noise[i] + m.encode() for i, m in enumerate(ms)) + noise[-1]
    assert parse(wire) == ms


def _well_formed(m) -> bool:
    """A parsed message re-encodes to bytes that parse back to itself."""
    if isinstance(m, Malformed):
        return m.raw[:1] == b"\xF0"
    try:
        return parse(m.encode()) == [m]
    except ValueError:
        return False


@settings(max_examples=500)
@given(st.binary(max_size=300))
def test_fuzz_any_bytes(data):
    out = FirmataParser().feed(data)
    assert all(isinstance(m, f.Message) for m in out)
    assert all(_well_formed(m) for m in out)


@settings(max_examples=200)
@given(st.binary(max_size=200), st.lists(st.integers(0, 200), max_size=10))
def test_fuzz_chunking_does_not_matter(data, cuts):
    whole = FirmataParser().feed(data)
    p = FirmataParser()
    got = []
    prev = 0
    for c in sorted(set(cuts)) + [len(data)]:
        got += p.feed(data[prev:c])
        prev = max(prev, c)
    assert got == whole


@settings(max_examples=300)
@given(st.lists(st.one_of(st.sampled_from([0xF0, 0xF7, 0xF9, 0xE0, 0x90, 0x77, 0x76, 0x71, 0x79]),
                          byte), max_size=200))
def test_fuzz_protocol_flavoured_bytes(data):
    out = FirmataParser().feed(bytes(data))
    assert all(_well_formed(m) for m in out)
