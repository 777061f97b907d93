"""Property tests: round trips of every packet type, and a framer that never raises and always resyncs."""

from __future__ import annotations

from hypothesis import given, settings
from hypothesis import strategies as st

from arcos.checksum import checksum
from arcos.codec import (
    decode_robot_packet,
    decode_robot_packet_construct,
    encode_robot_packet,
    encode_robot_packet_construct,
)
from arcos.commands import CommandPacket, decode_command
from arcos.errors import RemoteProtocolError
from arcos.framing import Framer, encode_frame
from arcos.packets import (
    CONFIG_FIELDS,
    SIP_OPTIONAL_FIELDS,
    ConfigPacket,
    EncoderPacket,
    ExtendedLaserPacket,
    IoPacket,
    LaserPacket,
    MapChanged,
    RawPacket,
    RobotPacket,
    SimDevice,
    SimInfo,
    SimStat,
    Sip,
    SonarReading,
    SyncReply,
)

_RANGES = {"B": (0, 255), "b": (-128, 127), "H": (0, 65535), "h": (-32768, 32767), "I": (0, 2**32 - 1),
           "i": (-(2**31), 2**31 - 1)}
text = st.text(alphabet=st.characters(min_codepoint=1, max_codepoint=255), max_size=12)
u8, u16, s16, s32, u32 = (st.integers(*_RANGES[k]) for k in ("B", "H", "h", "i", "I"))


def _field(kind: str) -> st.SearchStrategy[object]:
    return text if kind == "str" else st.integers(*_RANGES[kind])


@st.composite
def sips(draw: st.DrawFn) -> Sip:
    n_opt = draw(st.integers(0, len(SIP_OPTIONAL_FIELDS)))
    opt = {name: draw(_field(kind)) for name, kind in SIP_OPTIONAL_FIELDS[:n_opt]}
    sonar = tuple(SonarReading(draw(u8), draw(u16)) for _ in range(draw(st.integers(0, 32))))
    return Sip(draw(u16), draw(u16), draw(s16), draw(s16), draw(s16), draw(u8), draw(u16), draw(s16), draw(u16),
               draw(u8), sonar, ptype=draw(st.sampled_from([0x32, 0x33])), **opt)  # type: ignore[arg-type]


@st.composite
def configs(draw: st.DrawFn) -> ConfigPacket:
    n = draw(st.integers(0, len(CONFIG_FIELDS)))
    return ConfigPacket(**{name: draw(_field(kind)) for name, kind in CONFIG_FIELDS[:n]})  # type: ignore[arg-type]


packets: st.SearchStrategy[RobotPacket] = st.one_of(
    sips(),
    configs(),
    st.builds(SyncReply, st.just(2), text, text, text),
    st.builds(SyncReply, st.sampled_from([0, 1])),
    st.builds(EncoderPacket, s32, s32),
    st.builds(IoPacket, st.lists(u8, max_size=8).map(tuple), st.lists(u8, max_size=8).map(tuple),
              st.lists(u16, max_size=8).map(tuple)),
    st.builds(SimStat, text, text, u32, u16, u16, u16, *[s32] * 11),
    st.builds(SimInfo, text, text, u32, st.lists(st.builds(SimDevice, text, text, u8, u32), max_size=3).map(tuple)),
    st.builds(MapChanged, u8, st.integers(-128, 127), text),
    st.builds(LaserPacket, s16, s16, s16, u16, u16, st.lists(u16, max_size=32).map(tuple)),
    st.builds(ExtendedLaserPacket, u16, u16, st.lists(st.tuples(u16, u8), max_size=16).map(tuple), u8, u8),
    st.builds(RawPacket, st.sampled_from([0x7B, 0x98, 0xC0, 0xFA]), st.binary(max_size=40)),
)


@settings(max_examples=300)
@given(packets)
def test_every_packet_type_round_trips(p: RobotPacket) -> None:
    body = encode_robot_packet(p)
    assert body == encode_robot_packet_construct(p)
    assert decode_robot_packet(body) == p
    assert decode_robot_packet_construct(body) == p
    frame = encode_frame(body)
    assert Framer().feed(frame) == [body]


@settings(max_examples=300)
@given(st.binary(max_size=120))
def test_fast_sip_path_agrees_with_construct_on_any_payload(payload: bytes) -> None:
    body = b"\x32" + payload
    try:
        fast = decode_robot_packet(body)
    except RemoteProtocolError:
        fast = None
    try:
        slow = decode_robot_packet_construct(body)
    except RemoteProtocolError:
        slow = None
    assert fast == slow
    if fast is not None:
        assert encode_robot_packet(fast) == body


@settings(max_examples=300)
@given(st.lists(st.binary(max_size=64), max_size=8))
def test_framer_never_raises_and_stays_bounded(chunks: list[bytes]) -> None:
    f = Framer()
    for c in chunks:
        for body in f.feed(c):
            assert 1 <= len(body) <= 253
        assert f.pending <= 258


@settings(max_examples=300)
@given(st.binary(max_size=80), st.binary(min_size=1, max_size=200), st.binary(max_size=80),
       st.integers(1, 17))
def test_valid_frame_in_garbage_is_recovered(before: bytes, body: bytes, after: bytes, chunk: int) -> None:
    frame = encode_frame(body)
    stream = before + frame + after + frame
    f = Framer()
    got: list[bytes] = []
    for i in range(0, len(stream), chunk):
        got += f.feed(stream[i : i + chunk])
    # The copy behind the trailing junk is recovered too: junk cannot hold up a complete frame.
    assert got.count(body) >= 2 or (got.count(body) == 1 and checksum_collision(before + frame + after, body))


def checksum_collision(stream: bytes, body: bytes) -> bool:
    """True when junk forms a checksum-valid false frame that swallows part of the real one (1 in 65536)."""
    f = Framer()
    return any(b != body for b in f.feed(stream))


def test_bad_checksum_dropped_counted_and_resynced() -> None:
    good = CommandPacket(11, value=200).encode()
    bad = bytearray(good)
    bad[-1] ^= 0xFF
    f = Framer()
    assert f.feed(bytes(bad) + good + b"\xfa\xfb\x00" + good) == [good[3:-2], good[3:-2]]
    assert f.stats.bad_checksums == 1 and f.stats.bad_counts == 1


def test_count_255_accepted_on_receive() -> None:
    body = bytes([0x90]) + bytes(252)
    frame = b"\xfa\xfb\xff" + body + checksum(body).to_bytes(2, "big")
    assert Framer().feed(frame) == [body]


@settings(max_examples=300)
@given(st.binary(min_size=1, max_size=40))
def test_command_decode_never_raises_anything_else(body: bytes) -> None:
    try:
        c = decode_command(body)
    except RemoteProtocolError:
        return
    assert c.body() == body
