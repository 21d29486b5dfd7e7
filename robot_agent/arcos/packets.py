"""ARCOS packets: framing, checksum, command arguments, SIP and CONFIG (arcos-protocol.md sections 1-4).

A packet is ``0xFA 0xFB N id payload chk_hi chk_lo`` with N = len(id + payload) + 2 and the
checksum over id + payload (big-endian pairs, an odd last byte XORed in). Data fields are
little-endian. Client commands carry at most one argument: ``0x3B`` + uint16 for a value >= 0,
``0x1B`` + uint16 of its absolute value for a negative one, ``0x2B`` + length + chars for a string.
"""

from __future__ import annotations

import struct
from collections import Counter
from dataclasses import dataclass

from hil.control.patrolbot import ANGLE_CONV, DIFF_CONV  # noqa: F401  (the SIP's conversions, with the model that uses them)

SYNC = b"\xfa\xfb"
MAX_PACKET = 200  # [bytes] every packet we write stays within the smallest limit the manuals give
INTARG, NINTARG, STRARG = 0x3B, 0x1B, 0x2B
INT_MAX = 32767
STALE_PARTIAL = 0.1  # [s] a packet whose next byte does not come within this is truncated

# client -> robot command numbers (arcos-protocol.md section 3)
PULSE, OPEN, CLOSE, POLLING, ENABLE, SETA, SETV, SETO, MOVE, ROTATE = 0, 1, 2, 3, 4, 5, 6, 7, 8, 9
SETRV, VEL, HEAD, DHEAD, CONFIG, ENCODER, SETRVDIR, RVEL, DCHEAD = 10, 11, 12, 13, 18, 19, 20, 21, 22
SETRA, SONAR, STOP, VEL2 = 23, 28, 29, 32
IOREQUEST, HOSTBAUD, ESTOP, BATTERYINFO, SIM_SET_POSE, SIM_RESET = 40, 50, 55, 62, 224, 225
NAMES = {  # every command of arcos-protocol.md section 3, by number
    0: "PULSE", 1: "OPEN", 2: "CLOSE", 3: "POLLING", 4: "ENABLE", 5: "SETA", 6: "SETV", 7: "SETO", 8: "MOVE",
    9: "ROTATE", 10: "SETRV", 11: "VEL", 12: "HEAD", 13: "DHEAD", 15: "SAY", 17: "JOYINFO", 18: "CONFIG",
    19: "ENCODER", 20: "SETRVDIR", 21: "RVEL", 22: "DCHEAD", 23: "SETRA", 26: "IMUREQUEST", 28: "SONAR",
    29: "STOP", 30: "DIGOUT", 32: "VEL2", 33: "GRIPPER", 34: "ADSEL", 35: "GRIPPERVAL", 36: "GRIPPERPACREQUEST",
    40: "IOREQUEST", 41: "PTUPOS", 42: "TTY2", 43: "GETAUX", 44: "BUMPSTALL", 45: "TCM2", 47: "JOYDRIVE",
    49: "MOVINGBLINK", 50: "HOSTBAUD", 51: "AUX1BAUD", 52: "AUX2BAUD", 55: "ESTOP", 56: "ESTALL", 58: "GYRO",
    62: "BATTERYINFO", 110: "LATVEL", 113: "LATACCEL", 224: "SIM_SET_POSE", 225: "SIM_RESET", 230: "SIM_LRF_ENABLE",
    231: "SIM_LRF_SET_FOV_START", 232: "SIM_LRF_SET_FOV_END", 233: "SIM_LRF_SET_RES", 236: "SIM_CTRL",
    237: "SIM_STAT", 238: "SIM_MESSAGE", 239: "SIM_EXIT", 250: "BATTEST", 253: "POWERONLIKE_RESET"}
HOSTBAUD_CODES = {9600: 0, 19200: 1, 38400: 2, 57600: 3, 115200: 4}

# the PatrolBot's SIP conversion factors (patrolbot-sh.p, arcos-protocol.md section 5)
DIST_CONV = 0.001  # [m per mm]
VEL_CONV = 0.001  # [m/s per mm/s]
TH_UNITS = 4096  # heading units per turn

# robot -> client packet types
SIP_STOPPED, SIP_MOVING, CONFIG_PACKET = 0x32, 0x33, 0x20
# the identity a busy twin answers SYNC2 with: ARIA prints it, finds no parameters for it and gives up
BUSY = ("hil twin is busy", "one client at a time", "refused")


class PacketError(ValueError):
    """A packet or field that cannot be encoded or decoded."""


@dataclass(frozen=True)
class Packet:
    """One packet: its id (command number or packet type) and its payload."""

    id: int
    payload: bytes = b""

    def encode(self) -> bytes:
        body = bytes([self.id]) + self.payload
        if len(body) + 5 > MAX_PACKET:
            raise PacketError(f"packet {self.id:#04x} would be {len(body) + 5} bytes (at most {MAX_PACKET})")
        c = checksum(body)
        return SYNC + bytes([len(body) + 2]) + body + bytes([c >> 8, c & 0xFF])


def checksum(body: bytes) -> int:
    """The ARCOS checksum of id + payload (arcos-protocol.md section 1)."""
    c = 0
    for i in range(0, len(body) - 1, 2):
        c = (c + ((body[i] << 8) | body[i + 1])) & 0xFFFF
    if len(body) % 2:
        c ^= body[-1]
    return c


def command(number: int, arg: int | str | None = None) -> bytes:
    """The bytes of client command ``number`` with no argument, an int (|arg| <= 32767) or a string."""
    if arg is None:
        return Packet(number).encode()
    if isinstance(arg, str):
        data = arg.encode("ascii")
        return Packet(number, bytes([STRARG, len(data)]) + data + b"\0").encode()
    if not isinstance(arg, int) or abs(arg) > INT_MAX:
        raise PacketError(f"command {number}: argument {arg!r} is not an int within +-{INT_MAX}")
    return Packet(number, struct.pack("<BH", INTARG if arg >= 0 else NINTARG, abs(arg))).encode()


def command_argument(packet: Packet) -> int | str | bytes | None:
    """The argument of a client command: None, an int, a str, or the raw payload of another form."""
    p = packet.payload
    if not p:
        return None
    if p[0] in (INTARG, NINTARG) and len(p) >= 3:
        value = p[1] | (p[2] << 8)
        return value if p[0] == INTARG else -value
    if p[0] == STRARG and len(p) >= 2:
        return p[2:2 + p[1]].decode("ascii", errors="replace")
    return p


class Receiver:
    """Packets out of a byte stream, resynchronising after garbage, bad checksums and truncation.

    ``counts`` tallies ``garbage_bytes`` (skipped while looking for a packet start),
    ``bad_length`` (a byte count below 3), ``bad_checksum`` and ``truncated`` packets (cut short:
    a packet start inside it, or its next byte did not come within STALE_PARTIAL seconds). After
    a bad packet the scan resumes right after its sync bytes, so a packet inside it is kept.
    """

    def __init__(self) -> None:
        self.buf = bytearray()
        self.counts: Counter = Counter()
        self._last_byte = 0.0

    def feed(self, data: bytes, now: float) -> list[Packet]:
        """Add the bytes received at ``now`` [s]; the complete, valid packets they finish."""
        if data:
            self._last_byte = now
        self.buf += data
        out = []
        while (packet := self._next()) is not None:
            out.append(packet)
        return out

    def expire(self, now: float) -> None:
        """Drop a partial packet whose next byte is overdue. Call it when the link has nothing
        waiting: bytes that were merely read late must not count as late."""
        if not self.buf or now - self._last_byte <= STALE_PARTIAL:
            return
        start = self.buf.find(SYNC)
        if start:
            self.counts["garbage_bytes"] += len(self.buf) if start < 0 else start
        if start >= 0:
            self.counts["truncated"] += 1
        self.buf.clear()

    def _next(self) -> Packet | None:
        buf = self.buf
        while True:
            start = buf.find(SYNC)
            if start < 0:
                keep = 1 if buf[-1:] == SYNC[:1] else 0  # a trailing 0xFA may start the next packet
                if len(buf) > keep:
                    self.counts["garbage_bytes"] += len(buf) - keep
                    del buf[:len(buf) - keep]
                return None
            if start:
                self.counts["garbage_bytes"] += start
                del buf[:start]
            if len(buf) < 3:
                return None
            n = buf[2]
            if n < 3:
                self.counts["bad_length"] += 1
                del buf[:2]
                continue
            if len(buf) < 3 + n:
                return None
            body = bytes(buf[3:1 + n])
            if checksum(body) == (buf[1 + n] << 8) | buf[2 + n]:
                del buf[:3 + n]
                return Packet(body[0], body[1:])
            # a packet start inside it means it was cut short; either way rescan after its sync
            self.counts["truncated" if SYNC in buf[2:3 + n] else "bad_checksum"] += 1
            del buf[:2]


class FieldReader:
    """Little-endian fields off a payload; past its end every field reads as 0 (or ""), as ARIA's do."""

    def __init__(self, payload: bytes):
        self.p, self.i = payload, 0

    def remaining(self) -> int:
        return len(self.p) - self.i

    def read(self, fmt: str) -> int:
        size = struct.calcsize(fmt)
        if self.i + size > len(self.p):
            self.i = len(self.p)
            return 0
        (value,) = struct.unpack_from("<" + fmt, self.p, self.i)
        self.i += size
        return value

    def string(self) -> str:
        end = self.p.find(b"\0", self.i)
        end = len(self.p) if end < 0 else end
        text = self.p[self.i:end].decode("ascii", errors="replace")
        self.i = min(len(self.p), end + 1)
        return text


def sync2_reply(name: str, robot_class: str, subclass: str) -> Packet:
    """The robot's answer to SYNC2: three C strings (each cut to 20 chars, as AMRISim does)."""
    return Packet(2, b"".join(s[:20].encode("ascii") + b"\0" for s in (name, robot_class, subclass)))


def identity(packet: Packet) -> tuple[str, str, str]:
    """(name, class, subclass) of a SYNC2 reply."""
    r = FieldReader(packet.payload)
    return r.string(), r.string(), r.string()


@dataclass(frozen=True)
class Sip:
    """A standard SIP (arcos-protocol.md section 4.1), in the robot's integer units.

    x, y [mm] (15 bits on the wire), th [4096ths of a turn], left, right [mm/s], battery [0.1 V],
    stall_bumpers (bit 0 left stall, bit 8 right stall), flags (bit 0 motors enabled, bit 5
    e-stop), rotvel [0.1 deg/s] or None when the SIP stops before field 19, control: the heading
    servo's setpoint [4096ths of a turn] (ARIA's getControl).
    """

    x: int
    y: int
    th: int
    left: int
    right: int
    battery: int = 130
    stall_bumpers: int = 0
    flags: int = 0
    rotvel: int | None = None
    moving: bool = False
    control: int = 0  # the heading servo's setpoint [4096ths of a turn]

    def packet(self) -> Packet:
        """Fields 1-11 (no sonar), then 12-20 with the optional ones we know."""
        head = struct.pack("<HHhhhBHhHBB", self.x & 0x7FFF, self.y & 0x7FFF, _int16(self.th), _int16(self.left),
                           _int16(self.right), self.battery & 0xFF, self.stall_bumpers & 0xFFFF, _int16(self.control),
                           self.flags & 0xFFFF, 0, 0)
        tail = b"" if self.rotvel is None else struct.pack("<HBBBHBhH", 0, 0, 0, 0, self.battery, 0,
                                                          _int16(self.rotvel), 0)
        return Packet(SIP_MOVING if self.moving else SIP_STOPPED, head + tail)

    @classmethod
    def decode(cls, packet: Packet) -> Sip:
        if packet.id not in (SIP_STOPPED, SIP_MOVING):
            raise PacketError(f"packet {packet.id:#04x} is not a SIP")
        r = FieldReader(packet.payload)
        if r.remaining() < 19:
            raise PacketError(f"SIP of {r.remaining()} bytes (at least 19)")
        x, y, th, left, right = r.read("H") & 0x7FFF, r.read("H") & 0x7FFF, r.read("h"), r.read("h"), r.read("h")
        battery, stall, control, flags, _compass = r.read("B"), r.read("H"), r.read("h"), r.read("H"), r.read("B")
        for _ in range(r.read("B")):  # sonar (index, range) pairs
            r.read("B"), r.read("H")
        rotvel = None
        if r.remaining() >= 10:  # fields 12-19: grip/anport, analog, digin, digout, battery x10, charge, rotvel
            r.read("H"), r.read("B"), r.read("B"), r.read("B"), r.read("H"), r.read("B")
            rotvel = r.read("h")
        return cls(x, y, th, left, right, battery, stall, flags, rotvel, packet.id == SIP_MOVING, control)


def _int16(value: int) -> int:
    return max(-32768, min(32767, int(value)))


# CONFIG (0x20) in ARIA's reading order (arcos-protocol.md section 4.3): (name, struct code or "s")
CONFIG_FIELDS = [
    ("robot_class", "s"), ("subclass", "s"), ("serial", "s"), ("p2os_at", "B"), ("rot_vel_top", "H"),
    ("trans_vel_top", "H"), ("rot_accel_top", "H"), ("trans_accel_top", "H"), ("pwm_max", "H"), ("name", "s"),
    ("sip_cycle", "B"), ("host_baud", "B"), ("aux1_baud", "B"), ("has_gripper", "H"), ("front_sonar", "H"),
    ("rear_sonar", "B"), ("low_battery", "H"), ("rev_count", "H"), ("watchdog", "H"), ("normal_mpacs", "B"),
    ("stall_val", "H"), ("stall_count", "H"), ("joy_vel", "H"), ("joy_rot_vel", "H"), ("rot_vel_max", "H"),
    ("trans_vel_max", "H"), ("rot_accel", "H"), ("rot_decel", "H"), ("rot_kp", "H"), ("rot_kv", "H"),
    ("rot_ki", "H"), ("trans_accel", "H"), ("trans_decel", "H"), ("trans_kp", "H"), ("trans_kv", "H"),
    ("trans_ki", "H"), ("front_bumps", "B"), ("rear_bumps", "B"), ("has_charger", "B"), ("sonar_cycle", "B"),
    ("auto_baud", "B"), ("gyro_type", "B"), ("drift_factor", "h"), ("aux2_baud", "B"), ("aux3_baud", "B"),
    ("ticks_mm", "H"), ("shutdown_voltage", "H"), ("firmware", "s"),
]


def config_packet(values: dict) -> Packet:
    """A CONFIG packet with ``values`` by field name; fields not given are 0 or ""."""
    unknown = set(values) - {name for name, _ in CONFIG_FIELDS}
    if unknown:
        raise PacketError(f"unknown CONFIG fields {sorted(unknown)}")
    out = bytearray()
    for name, code in CONFIG_FIELDS:
        value = values.get(name, "" if code == "s" else 0)
        out += value.encode("ascii") + b"\0" if code == "s" else struct.pack("<" + code, value)
    return Packet(CONFIG_PACKET, bytes(out))


def decode_config(packet: Packet) -> dict:
    """The fields of a CONFIG packet by name; a short packet leaves the rest 0 or ""."""
    r = FieldReader(packet.payload)
    return {name: r.string() if code == "s" else r.read(code) for name, code in CONFIG_FIELDS}
