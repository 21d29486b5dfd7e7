"""ARCOS packets against the reference's byte vectors (arcos-protocol.md section 1), round trips, and
the receiver's handling of a damaged stream."""

import random

import pytest

from robot_agent.arcos import packets as P
from robot_agent.arcos.packets import Packet, Receiver, Sip

# the reference's worked examples; the starred ones were captured from ARIA
VECTORS = [
    ((P.PULSE, None), "fa fb 03 00 00 00"),
    ((P.OPEN, None), "fa fb 03 01 00 01"),
    ((P.CLOSE, None), "fa fb 03 02 00 02"),
    ((P.OPEN, 1), "fa fb 06 01 3b 01 00 02 3b"),
    ((P.CLOSE, 1), "fa fb 06 02 3b 01 00 03 3b"),
    ((P.ENABLE, 1), "fa fb 06 04 3b 01 00 05 3b"),
    ((P.ENABLE, 0), "fa fb 06 04 3b 00 00 04 3b"),
    ((P.VEL, 250), "fa fb 06 0b 3b fa 00 05 3b"),
    ((P.VEL, -200), "fa fb 06 0b 1b c8 00 d3 1b"),
    ((P.RVEL, 10), "fa fb 06 15 3b 0a 00 1f 3b"),
    ((P.RVEL, -10), "fa fb 06 15 1b 0a 00 1f 1b"),
    ((P.SETV, 1200), "fa fb 06 06 3b b0 04 b6 3f"),
    ((P.SETA, -300), "fa fb 06 05 1b 2c 01 31 1c"),
    ((P.CONFIG, 1), "fa fb 06 12 3b 01 00 13 3b"),
    ((P.IOREQUEST, 2), "fa fb 06 28 3b 02 00 2a 3b"),
    ((P.VEL2, -1275), "fa fb 06 20 1b fb 04 1b 1f"),  # left -5, right +5 wheel units
]
SYNC2_REPLY = ("fa fb 22 02 4d6f62696c6553696d00 50696f6e65657200 706174726f6c626f742d736800 2d 0d")
# the reference's example SIP (x 1000 mm, y -200 mm, th 90 deg, v 250 mm/s, w 10 deg/s, motors on); the
# reference prints a stray 0x37 after its checksum (N = 0x22 ends the packet at 0x17), which a receiver skips
SIP_EXAMPLE = ("fa fb 22 33 e8 03 38 7f 00 04 da 00 19 01 82 00 00 00 00 01 00 00 00 00 00 00 00 00 82 00 00 64 00"
               " 00 00 22 17 37")


def h(text):
    return bytes.fromhex(text.replace(" ", ""))


@pytest.mark.parametrize("args,wire", VECTORS, ids=[w for _, w in VECTORS])
def test_commands_match_the_reference_bytes(args, wire):
    assert P.command(*args) == h(wire)
    [packet] = Receiver().feed(h(wire), 0.0)
    assert (packet.id, P.command_argument(packet)) == args


def test_the_sync2_reply_matches_the_bytes_aria_accepted():
    assert P.sync2_reply("MobileSim", "Pioneer", "patrolbot-sh").encode() == h(SYNC2_REPLY)
    [packet] = Receiver().feed(h(SYNC2_REPLY), 0.0)
    assert P.identity(packet) == ("MobileSim", "Pioneer", "patrolbot-sh")


def test_the_reference_sip_decodes_and_encodes_back():
    rx = Receiver()
    [packet] = rx.feed(h(SIP_EXAMPLE), 0.0)
    sip = Sip.decode(packet)
    assert (sip.x, sip.y, sip.th, sip.left, sip.right) == (1000, 0x7F38, 1024, 218, 281)
    assert (sip.battery, sip.flags, sip.rotvel, sip.moving) == (130, 1, 100, True)
    assert sip.y == (-200) & 0x7FFF and sip.th * P.ANGLE_CONV == pytest.approx(3.14159265 / 2)
    assert sip.packet().encode() == h(SIP_EXAMPLE)[:-1]
    assert rx.counts == {"garbage_bytes": 1}


def test_a_sip_that_ends_after_the_sonar_count_has_no_rotvel():
    short = Packet(P.SIP_STOPPED, Sip(5, 6, 7, 8, 9).packet().payload)
    assert Sip.decode(short) == Sip(5, 6, 7, 8, 9, rotvel=None)
    with pytest.raises(P.PacketError):
        Sip.decode(Packet(P.SIP_STOPPED, b"\0" * 18))


def test_int_commands_round_trip_over_the_whole_range():
    rng = random.Random(1)
    values = [0, 1, -1, 32767, -32767] + [rng.randint(-32767, 32767) for _ in range(2000)]
    rx = Receiver()
    stream = b"".join(P.command(rng.randrange(256), v) for v in values)
    got = [P.command_argument(p) for p in rx.feed(stream, 0.0)]
    assert got == values and not rx.counts


@pytest.mark.parametrize("bad", [32768, -32768, 1.5, "x" * 194])
def test_arguments_out_of_range_are_refused(bad):
    with pytest.raises(P.PacketError):
        P.command(P.VEL, bad)


def test_string_commands_round_trip():
    rng = random.Random(2)
    for _ in range(200):
        text = "".join(chr(rng.randrange(32, 127)) for _ in range(rng.randrange(0, 120)))
        [packet] = Receiver().feed(P.command(15, text), 0.0)
        assert P.command_argument(packet) == text


def test_random_packets_round_trip_split_anywhere():
    """Any packets, cut into chunks at random points, come out whole and in order."""
    rng = random.Random(3)
    sent = [Packet(rng.randrange(256), bytes(rng.randrange(256) for _ in range(rng.randrange(0, 190))))
            for _ in range(300)]
    stream = b"".join(p.encode() for p in sent)
    rx, got, i = Receiver(), [], 0
    while i < len(stream):
        j = i + rng.randrange(1, 40)
        got += rx.feed(stream[i:j], 0.0)
        i = j
    assert got == sent and not rx.counts


def test_config_round_trips_and_a_short_one_reads_as_zeros():
    values = {"robot_class": "Pioneer", "subclass": "patrolbot-sh", "serial": "SIM", "trans_vel_max": 2200,
              "rot_vel_max": 150, "sip_cycle": 20, "watchdog": 2000, "auto_baud": 2, "drift_factor": -3,
              "firmware": "S.0"}
    config = P.decode_config(P.config_packet(values))
    assert {k: config[k] for k in values} == values and config["trans_accel"] == 0
    cut = Packet(P.CONFIG_PACKET, P.config_packet(values).payload[:30])
    short = P.decode_config(cut)
    assert short["robot_class"] == "Pioneer" and short["watchdog"] == 0 and short["firmware"] == ""
    with pytest.raises(P.PacketError):
        P.config_packet({"warp_drive": 1})


def test_no_packet_we_write_exceeds_200_bytes():
    with pytest.raises(P.PacketError):
        Packet(0x20, bytes(195)).encode()
    assert len(Packet(0x20, bytes(194)).encode()) == 200


class TestReceiver:
    good = [P.command(P.VEL, 100), P.command(P.RVEL, -5)]

    def test_garbage_is_skipped_and_counted(self):
        rx = Receiver()
        got = rx.feed(b"\x00\x13garbage\xfa\x00" + self.good[0] + b"\xff\xfb" + self.good[1], 0.0)
        assert [P.command_argument(p) for p in got] == [100, -5]
        assert rx.counts == {"garbage_bytes": 13}

    def test_a_bad_checksum_is_dropped_and_the_next_packet_kept(self):
        bad = bytearray(self.good[0])
        bad[-1] ^= 0x01
        rx = Receiver()
        got = rx.feed(bytes(bad) + self.good[1], 0.0)
        assert [P.command_argument(p) for p in got] == [-5]
        assert rx.counts == {"bad_checksum": 1, "garbage_bytes": 7}  # the rest of the bad packet

    def test_a_packet_cut_short_by_the_next_is_dropped_as_truncated(self):
        rx = Receiver()
        got = rx.feed(self.good[0][:5] + self.good[1] + self.good[0], 0.0)
        assert [P.command_argument(p) for p in got] == [-5, 100]
        assert rx.counts["truncated"] == 1

    def test_a_packet_whose_rest_never_comes_is_dropped_after_100_ms(self):
        rx = Receiver()
        assert rx.feed(self.good[0][:6], 0.0) == []
        rx.expire(0.05)
        assert rx.buf  # still waiting
        rx.expire(0.2)
        assert not rx.buf and rx.counts["truncated"] == 1
        assert [P.command_argument(p) for p in rx.feed(self.good[1], 0.3)] == [-5]

    def test_a_rest_that_comes_after_the_packet_expired_is_garbage(self):
        rx = Receiver()
        rx.feed(self.good[0][:6], 0.0)
        rx.expire(0.5)
        got = rx.feed(self.good[0][6:] + self.good[1], 0.5)
        assert [P.command_argument(p) for p in got] == [-5]
        assert rx.counts == {"truncated": 1, "garbage_bytes": 3}

    def test_bytes_read_late_are_not_taken_for_a_truncation(self):
        """Only expire() (called when the link is idle) drops a partial packet, not a late read."""
        rx = Receiver()
        rx.feed(self.good[0][:6], 0.0)
        got = rx.feed(self.good[0][6:] + self.good[1], 0.5)
        assert [P.command_argument(p) for p in got] == [100, -5] and not rx.counts

    def test_an_impossible_byte_count_resynchronises(self):
        rx = Receiver()
        got = rx.feed(b"\xfa\xfb\x01" + self.good[0], 0.0)
        assert [P.command_argument(p) for p in got] == [100]
        assert rx.counts == {"bad_length": 1, "garbage_bytes": 1}
