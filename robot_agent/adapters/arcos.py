"""Drive an ARCOS robot (a PatrolBot, MobileSim, AMRISim or ``hil twin``) as ARIA does, in Python.

The link is a serial port (pyserial, 9600 baud 8N1, then ARIA's switch to 38400 when the
robot's CONFIG allows it) or TCP (``TcpLink``). ``ArcosAdapter.connect`` runs
ARIA's handshake (SYNC0/1/2 with its retries, OPEN, CONFIG, ENABLE); then a background thread
decodes the SIPs and keeps the robot's watchdog fed by re-sending the held VEL/RVEL at least
every REFRESH seconds, but only while the robot agent keeps sampling (or the held command is
zero), so a robot agent that hangs lets the robot's own watchdog stop the robot.
Reference: arcos-protocol.md sections 2, 4 and 9.
"""

from __future__ import annotations

import contextlib
import fcntl
import logging
import math
import select
import socket
import struct
import termios
import threading
import time
from collections import Counter
from collections.abc import Sequence
from dataclasses import dataclass
from typing import NamedTuple
from urllib.parse import parse_qs, urlsplit

import serial

from hil.errors import ConfigError
from robot_agent.adapters.base import RobotAdapter, Vec
from robot_agent.arcos import packets as P
from robot_agent.arcos.packets import Packet, Receiver, Sip

log = logging.getLogger("hil.arcos")
DEFAULT_PORT = 8101
BAUDS = tuple(P.HOSTBAUD_CODES)
SWITCH_BAUD = 38400  # the PatrolBot's SwitchToBaudRate
FALLBACK_LIMITS = (2200, 500)  # [mm/s], [deg/s]: patrolbot-sh.p's MaxVelocity, MaxRVelocity (no CONFIG)
READ_POLL = 0.05  # [s] longest wait for the link in one pass of the background thread
SYNC_WAIT = 1.0  # [s] for each SYNC's answer
SYNC_SETTLE = 0.1  # [s] for late answers to land before they are dropped, when the handshake is out of step
SYNC_TRIES = 6  # unanswered SYNCs before giving up (ARIA: more than 5)
REFRESH = 0.4  # [s] longest silence towards the robot (ARIA: 0.5 s), or a quarter of its watchdog
AGENT_SILENCE = 1.0  # [s] without a read() after which a non-zero command is no longer refreshed


class ArcosError(ConnectionError):
    """The robot could not be reached or connected; the message says where and why."""


class RobotLost(ConnectionError):
    """The link to the robot broke during a run."""


@dataclass(frozen=True)
class ArcosUrl:
    """``arcos+tcp://HOST[:PORT]`` or ``arcos+serial:///dev/ttyUSB0[?baud=9600]``."""

    scheme: str  # "tcp" or "serial"
    host: str = ""
    port: int = DEFAULT_PORT
    device: str = ""
    baud: int = 9600

    @classmethod
    def parse(cls, text: str) -> ArcosUrl:
        parts = urlsplit(text)
        query = parse_qs(parts.query, keep_blank_values=True)
        if parts.scheme == "arcos+tcp":
            if not parts.hostname or parts.path not in ("", "/") or query:
                raise ConfigError(f"{text!r}: expected arcos+tcp://HOST[:PORT]")
            try:
                port = parts.port or DEFAULT_PORT
            except ValueError:
                raise ConfigError(f"{text!r}: the port must be a number in 1-65535") from None
            return cls("tcp", host=parts.hostname, port=port)
        if parts.scheme == "arcos+serial":
            if parts.netloc or not parts.path or set(query) - {"baud"}:
                raise ConfigError(f"{text!r}: expected arcos+serial:///DEVICE[?baud=9600]")
            baud = query.get("baud", ["9600"])[-1]
            if not baud.isdigit() or int(baud) not in BAUDS:
                raise ConfigError(f"{text!r}: baud {baud!r} is not one of {', '.join(map(str, BAUDS))}")
            return cls("serial", device=parts.path, baud=int(baud))
        raise ConfigError(f"{text!r}: expected twin, arcos+tcp://HOST[:PORT] or arcos+serial:///DEVICE[?baud=N]")

    def __str__(self) -> str:
        if self.scheme == "tcp":
            return f"arcos+tcp://{self.host}:{self.port}"
        return f"arcos+serial://{self.device}?baud={self.baud}"

    def open(self) -> serial.SerialBase | TcpLink:
        """The open link: a serial port (raw 8N1, non-blocking reads) or a TCP connection."""
        try:
            if self.scheme == "tcp":
                return TcpLink(self.host, self.port)
            return serial.Serial(self.device, self.baud, timeout=0)
        except (serial.SerialException, OSError, ValueError) as exc:
            raise ArcosError(f"cannot open {self}: {exc}") from None


class TcpLink:
    """A TCP connection to a robot, with the part of pyserial's port interface the adapter uses.

    (pyserial's ``socket://`` port reports at most one byte waiting, and a read that meets the
    end of the stream discards the bytes it had already received.)
    """

    def __init__(self, host: str, port: int):
        self.sock = socket.create_connection((host, port), timeout=5.0)
        self.sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)

    def fileno(self) -> int:
        return self.sock.fileno()

    @property
    def in_waiting(self) -> int:
        """Bytes received and not yet read."""
        return struct.unpack("i", fcntl.ioctl(self.sock, termios.FIONREAD, b"\0\0\0\0"))[0]

    def read(self, size: int) -> bytes:
        """Up to ``size`` bytes that are waiting (call it when select says the link is readable)."""
        data = self.sock.recv(size)
        if not data:
            raise ConnectionError("the robot closed the connection")
        return data

    def write(self, data: bytes) -> None:
        self.sock.sendall(data)

    def flush(self) -> None:
        """Nothing to do: sendall has handed every byte to the kernel."""

    def close(self) -> None:
        self.sock.close()


class Odometry:
    """The robot's odometry from SIPs: 15-bit x/y counters and the heading, unwrapped by their deltas."""

    def __init__(self) -> None:
        self.x = self.y = self.th = 0  # [mm], [mm], [heading units]
        self._raw: tuple[int, int, int] | None = None

    def update(self, sip: Sip) -> None:
        if self._raw is None:
            self.x, self.y, self.th = sip.x, sip.y, sip.th
        else:
            rx, ry, rth = self._raw
            self.x += _wrap(sip.x - rx, 0x8000)
            self.y += _wrap(sip.y - ry, 0x8000)
            self.th += _wrap(sip.th - rth, P.TH_UNITS)
        self._raw = (sip.x, sip.y, sip.th)


class Reading(NamedTuple):
    """The latest SIP, decoded: odometry (x [mm], y [mm], th [units]), v [m/s], w [rad/s], arrival [s]."""

    odometry: tuple[int, int, int]
    v: float
    w: float
    arrival: float


class ArcosAdapter(RobotAdapter):
    """An ARCOS robot behind the adapter interface; build it with ``connect``.

    Poses come from the SIP odometry, placed so that the pose at ``reset`` is the run's initial
    pose; velocities from the wheel speeds (v = (L + R) / 2) and ROTVEL (w). Commands go out as
    VEL [mm/s] and RVEL [deg/s], rounded, clamped to the limits of the robot's CONFIG (and counted).
    """

    realtime = True

    def __init__(self, link: serial.SerialBase | TcpLink, url: ArcosUrl):
        self.link, self.url = link, url
        self.rx = Receiver()
        self.counts: Counter = Counter()
        self.identity = ("", "", "")
        self.config: dict | None = None
        self._accelerations: tuple[float, ...] | None = None  # what the robot has (None: unknown)
        self.sip_cycle = 0.1  # [s] until CONFIG says otherwise
        self.watchdog = 2.0  # [s]
        self._limits: tuple[int, ...] = FALLBACK_LIMITS  # [mm/s], [deg/s]
        self._pending: list[Packet] = []
        self._write_lock = threading.Lock()
        self._odometry = Odometry()
        self._reading: Reading | None = None
        self._origin: tuple = ((0.0, 0.0, 0.0), (0, 0, 0))  # (the run's initial pose, odometry then)
        self._held = (0, 0)  # VEL [mm/s], RVEL [deg/s]
        self._last_sent = self._last_read = time.monotonic()
        self._lost: str | None = None
        self._battery: float | None = None
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name="arcos", daemon=True)

    @classmethod
    def connect(cls, url: ArcosUrl) -> ArcosAdapter:
        """Open the link, connect as ARIA does, enable the motors; raises ArcosError."""
        adapter = cls(url.open(), url)
        try:
            adapter._handshake()
            adapter._configure()
            if url.scheme == "serial":
                adapter._switch_baud()
            adapter._send(P.command(P.ENABLE, 1))
            adapter._await_sip()
        except (RobotLost, serial.SerialException, OSError, ValueError) as exc:
            adapter._abandon()
            raise ArcosError(f"{url}: {exc}") from None
        except BaseException:
            adapter._abandon()
            raise
        adapter._thread.start()
        name, cls_, sub = adapter.identity
        log.info("connected to %s (%s %s) on %s: SIP cycle %.0f ms, watchdog %.1f s, limits %d mm/s %d deg/s",
                 name, cls_, sub, url, 1e3 * adapter.sip_cycle, adapter.watchdog, *adapter._limits)
        return adapter

    # -- connecting ---------------------------------------------------------------------------
    def _handshake(self) -> None:
        """SYNC0, SYNC1, SYNC2, each after the previous one's echo, with ARIA's retries (section 2.2)."""
        self._flush()
        started, expected, unanswered = time.monotonic(), 0, 0
        for _ in range(50):
            self._send(P.command(expected))
            reply = self._receive(SYNC_WAIT)
            if reply is None:
                unanswered += 1
                if unanswered >= SYNC_TRIES:
                    raise ArcosError(f"no robot responding on {self.url}: {unanswered} SYNCs unanswered "
                                     f"in {time.monotonic() - started:.1f} s")
                if unanswered == 2 and self.url.scheme == "serial":
                    self._close_at_every_baud()
                if unanswered > 3:
                    self._send(P.command(P.OPEN))  # "to dislodge"
                expected = 0
            elif reply.id == expected == 2:
                self.identity = P.identity(reply)
                if self.identity == P.BUSY:
                    raise ArcosError(f"{self.url} refused the connection: {', '.join(P.BUSY[:2])}")
                return
            elif reply.id == expected:
                expected += 1
            elif reply.id in (P.SIP_STOPPED, P.SIP_MOVING):  # still open from an earlier client
                for _ in range(2):
                    self._send(P.command(P.CLOSE, 1))
                    time.sleep(self.sip_cycle)
                self._flush()
                expected = 0
            else:  # out of step (a late echo of an earlier SYNC): let what is in flight land, drop it, start
                time.sleep(SYNC_SETTLE)  # over; else every later answer would again be one behind
                self._flush()
                expected = 0
            time.sleep(0.08)
        raise ArcosError(f"no handshake with {self.url} after 50 tries")

    def _flush(self) -> None:
        """Discard what the robot sent so far."""
        self._pending.clear()
        while self._read_chunk(0.0) or self.link.in_waiting:
            pass
        self.rx.buf.clear()

    def _close_at_every_baud(self) -> None:
        """A robot left at another baud rate is closed at each (ARIA does this on serial links)."""
        port = self._serial_port()
        baud = port.baudrate
        for other in (9600, 38400, 115200, 19200, 57600):
            port.baudrate = other
            self._send(P.command(P.CLOSE, 1))
            port.flush()
        port.baudrate = baud

    def _configure(self) -> None:
        """OPEN, then CONFIG (re-asked every 0.2 s, for at most 1 s): limits, SIP cycle, watchdog."""
        time.sleep(0.1)
        self._send(P.command(P.OPEN, 1))
        deadline = time.monotonic() + 1.0
        while self.config is None and time.monotonic() < deadline:
            self._send(P.command(P.CONFIG, 1))
            asked = time.monotonic()
            while self.config is None and time.monotonic() - asked < 0.2:
                packet = self._receive(0.2)
                if packet is not None:
                    self._on_packet(packet, time.monotonic())
        if self.config is None:
            log.warning("%s sent no CONFIG: limits %d mm/s, %d deg/s (PatrolBot maxima)", self.url, *FALLBACK_LIMITS)

    def _switch_baud(self) -> None:
        """ARIA's switch to 38400 baud: only if CONFIG's AutoBaud is 2 (section 2.2, step 5). Only a
        packet that arrives after the switch counts as the robot's answer."""
        port = self._serial_port()
        old = port.baudrate
        if not (self.config and self.config["auto_baud"] == 2 and old < SWITCH_BAUD):
            return
        self._flush()
        self._send(P.command(P.HOSTBAUD, P.HOSTBAUD_CODES[SWITCH_BAUD]))
        port.flush()
        time.sleep(0.01)
        port.baudrate = SWITCH_BAUD
        time.sleep(0.01)
        self._flush()
        deadline = time.monotonic() + 0.9
        while time.monotonic() < deadline:
            self._send(P.command(P.PULSE))
            packet = self._receive(0.1)
            if packet is not None:
                self._on_packet(packet, time.monotonic())
                log.info("%s: switched to %d baud", self.url, SWITCH_BAUD)
                return
        log.warning("%s: no answer at %d baud, back to %d", self.url, SWITCH_BAUD, old)
        port.baudrate = old
        self._flush()

    def _serial_port(self) -> serial.SerialBase:
        """The link as the serial port it is where baud rates are set (never a TCP link)."""
        assert not isinstance(self.link, TcpLink), "a TCP link has no baud rate"
        return self.link

    def _await_sip(self) -> None:
        deadline = time.monotonic() + max(2.0, 5 * self.sip_cycle)
        while self._reading is None:
            if time.monotonic() > deadline:
                raise ArcosError(f"{self.url} sent no SIP after OPEN")
            packet = self._receive(0.1)
            if packet is not None:
                self._on_packet(packet, time.monotonic())

    def _abandon(self) -> None:
        """A connection attempt failed: leave the robot closed, motors off, if it can still hear."""
        with contextlib.suppress(RobotLost):
            self._send(P.command(P.ENABLE, 0) + P.command(P.CLOSE, 1))
        self.link.close()

    # -- the link -----------------------------------------------------------------------------
    def _send(self, data: bytes) -> None:
        with self._write_lock:
            self._write(data)

    def _write(self, data: bytes) -> None:
        try:
            self.link.write(data)
        except (serial.SerialException, OSError) as exc:
            self._lost = self._lost or f"write failed: {exc}"
            raise RobotLost(f"{self.url}: {self._lost}") from None
        self._last_sent = time.monotonic()

    def _read_chunk(self, wait: float) -> list[Packet]:
        """The packets completed by what arrives within ``wait`` [s]; a partial packet left
        waiting while the link is idle is dropped as truncated."""
        ready, _, _ = select.select([self.link.fileno()], [], [], wait)
        now = time.monotonic()
        if not ready:
            self.rx.expire(now)
            return []
        return self.rx.feed(self.link.read(max(1, self.link.in_waiting)), now)

    def _receive(self, timeout: float) -> Packet | None:
        """The next packet within ``timeout`` [s] (before the background thread runs)."""
        deadline = time.monotonic() + timeout
        while not self._pending:
            remaining = deadline - time.monotonic()
            if remaining <= 0:
                return None
            try:
                self._pending += self._read_chunk(min(remaining, READ_POLL))
            except (serial.SerialException, OSError) as exc:
                raise ArcosError(f"{self.url}: {exc}") from None
        return self._pending.pop(0)

    def _run(self) -> None:
        """The background thread: decode packets, feed the watchdog, notice a silent robot."""
        pending, self._pending = self._pending, []
        for packet in pending:
            self._on_packet(packet, time.monotonic())
        refresh = min(REFRESH, self.watchdog / 4)
        warned = False
        try:
            while not self._stop.is_set() and not self._lost:
                for packet in self._read_chunk(READ_POLL):
                    self._on_packet(packet, time.monotonic())
                now = time.monotonic()
                self._lost = self._lost or self._silence(now)
                if now - self._last_sent >= refresh and not self._lost:
                    if self._held == (0, 0) or now - self._last_read < AGENT_SILENCE:
                        self._send_held()
                        self.counts["refreshes"] += 1
                        warned = False
                    elif not warned:
                        warned = True
                        log.warning("the robot agent stopped sampling: no keep-alive, the robot's watchdog "
                                    "will stop it")
        except Exception as exc:  # the link failed, or anything else: the adapter must not go on blind
            self._lost = self._lost or f"link failed: {exc}"

    def _silence(self, now: float) -> str | None:
        assert self._reading is not None, "the reader starts after the first SIP"
        age = now - self._reading.arrival
        return f"no SIP for {age:.1f} s" if age > max(1.0, 10 * self.sip_cycle) else None

    def _on_packet(self, packet: Packet, now: float) -> None:
        if packet.id in (P.SIP_STOPPED, P.SIP_MOVING):
            try:
                self._on_sip(Sip.decode(packet), now)
            except P.PacketError:
                self.counts["bad_sips"] += 1
        elif packet.id == P.CONFIG_PACKET:
            self._on_config(P.decode_config(packet))
        else:
            self.counts["other_packets"] += 1

    def _on_config(self, config: dict) -> None:
        self.config = config
        self._accelerations = self._config_accelerations()
        if config["sip_cycle"]:
            self.sip_cycle = config["sip_cycle"] / 1000.0
        if config["watchdog"]:
            self.watchdog = config["watchdog"] / 1000.0
        self._limits = tuple(min(P.INT_MAX, m if m > 0 else top if top > 0 else fallback) for m, top, fallback in (
            (config["trans_vel_max"], config["trans_vel_top"], FALLBACK_LIMITS[0]),
            (config["rot_vel_max"], config["rot_vel_top"], FALLBACK_LIMITS[1])))

    def _on_sip(self, sip: Sip, now: float) -> None:
        self.counts["sips"] += 1
        if sip.stall_bumpers & 0x0101:
            self.counts["stalled_sips"] += 1
        if sip.flags & 0x20:
            self.counts["estop_sips"] += 1
        self._battery = sip.battery / 10.0
        odo = self._odometry
        odo.update(sip)
        v = 0.5 * (sip.left + sip.right) * P.VEL_CONV
        w = math.radians(sip.rotvel / 10.0) if sip.rotvel is not None else 0.5 * (sip.right - sip.left) * P.DIFF_CONV
        self._reading = Reading((odo.x, odo.y, odo.th), v, w, now)

    # -- the adapter interface ----------------------------------------------------------------
    def for_run(self, desc) -> ArcosAdapter:
        """This robot, placed at the run's initial pose, with the run's accelerations if it names
        them (``sensing = "arcos"``); ConfigError if it cannot run ``desc``."""
        kind = desc.model().kind
        if kind != "velocity":
            raise ConfigError(f"an ARCOS robot takes velocity commands; this run's plant is {kind!r}")
        if desc.clock != "realtime":
            raise ConfigError("an ARCOS robot keeps its own time: run it with --clock realtime")
        if self.sip_cycle > desc.dt + 1e-9:
            log.warning("the robot's SIP cycle (%.0f ms) is longer than the run's dt (%.0f ms): each sample "
                        "takes the latest SIP", 1e3 * self.sip_cycle, 1e3 * desc.dt)
        self.reset(desc.initial_pose)
        # a run with arcos sensing names the robot's acceleration profile; any other run has the
        # robot's own, as its CONFIG reported them at connect
        wanted = tuple(desc.accel) if desc.sensing == "arcos" else self._config_accelerations()
        if wanted is not None and wanted != self._accelerations:
            self.set_accelerations(wanted)
        self.counts.clear()  # status() reports each run's figures
        self.rx.counts.clear()
        return self

    def reset(self, pose: Sequence[float]) -> None:
        """Take the robot's present pose as ``pose`` (x [m], y [m], theta [rad]); the robot does not move."""
        self._check()
        assert self._reading is not None, "_check: a SIP has come"
        self._origin = (tuple(float(p) for p in pose), self._reading.odometry)

    def read(self) -> tuple[Vec, Vec]:
        q, nu, _ = self.stamped_read()
        return q, nu

    def stamped_read(self) -> tuple[Vec, Vec, float]:
        """(q, nu) as ``read`` gives them, and when their SIP arrived [s, time.monotonic()]."""
        self._check()
        self._last_read = time.monotonic()
        reading = self._reading
        assert reading is not None, "_check: a SIP has come"
        (x, y, th), ((px, py, pth), (ox, oy, oth)) = reading.odometry, self._origin
        rot = pth - oth * P.ANGLE_CONV
        dx, dy = (x - ox) * P.DIST_CONV, (y - oy) * P.DIST_CONV
        c, s = math.cos(rot), math.sin(rot)
        q = (px + c * dx - s * dy, py + s * dx + c * dy, pth + (th - oth) * P.ANGLE_CONV)
        return q, (reading.v, reading.w), reading.arrival

    def command(self, u: Sequence[float]) -> None:
        self._check()
        held = []
        for value, limit, scale in zip(u, self._limits, (1000.0, math.degrees(1.0))):
            value = float(value)
            if not math.isfinite(value):
                self.counts["non_finite"] += 1
                value = 0.0
            if abs(value * scale) > limit:
                self.counts["clamped"] += 1
                value = math.copysign(limit / scale, value)
            held.append(round(value * scale))
        with self._write_lock:
            self._held = (held[0], held[1])
            self._write(self._held_packets())

    def _send_held(self) -> None:
        with self._write_lock:
            self._write(self._held_packets())

    def _held_packets(self) -> bytes:
        v, w = self._held
        return P.command(P.VEL, v) + P.command(P.RVEL, w)

    def limits(self) -> tuple[float, float]:
        return self._limits[0] / 1000.0, math.radians(self._limits[1])

    def set_accelerations(self, accel: Sequence[float]) -> None:
        """Set the robot's acceleration profile with SETA/SETRA, as ARIA does: accel = (v up, v down
        [m/s^2], w up, w down [rad/s^2]), sent in mm/s^2 and deg/s^2 (a deceleration as a negative
        argument), each at most the top CONFIG reports (ARIA's absolute maximum), or 32767."""
        self._check()
        scales = (1000.0, 1000.0, *(math.degrees(1.0),) * 2)
        c = self.config or {}
        tops = [c.get("trans_accel_top") or P.INT_MAX] * 2 + [c.get("rot_accel_top") or P.INT_MAX] * 2
        values = [min(top, P.INT_MAX, round(a * scale)) for a, scale, top in zip(accel, scales, tops)]
        with self._write_lock:
            self._write(P.command(P.SETA, values[0]) + P.command(P.SETA, -values[1])
                        + P.command(P.SETRA, values[2]) + P.command(P.SETRA, -values[3]))
        self._accelerations = tuple(accel)

    def _config_accelerations(self) -> tuple[float, ...] | None:
        """The accelerations CONFIG reported (as ``set_accelerations`` takes them), None if any is 0."""
        c = self.config or {}
        raw = [c.get(k, 0) for k in ("trans_accel", "trans_decel", "rot_accel", "rot_decel")]
        if not all(raw):
            return None
        return raw[0] / 1000.0, raw[1] / 1000.0, math.radians(raw[2]), math.radians(raw[3])

    def fault(self) -> str | None:
        """Why the robot is out of reach (a broken link, no SIP lately, a dead reader), or None."""
        if self._lost:
            return self._lost
        if self._reading is None:
            return "no SIP yet"
        if self._thread.ident is not None and not self._thread.is_alive():
            return "the link's reader stopped"
        return self._silence(time.monotonic())

    def status(self) -> dict:
        """The link's figures since the run started: packets by kind, drops by reason, clamps, battery [V]."""
        return {"robot": " ".join(self.identity), "link": str(self.url), "sip_cycle_ms": 1e3 * self.sip_cycle,
                "battery_v": self._battery, **self.counts, "dropped": dict(self.rx.counts)}

    def _check(self) -> None:
        fault = self.fault()
        if fault:
            raise RobotLost(f"{self.url}: {fault}")

    def close(self) -> None:
        """VEL 0, RVEL 0, ENABLE 0, CLOSE, as ARIA disconnects (tried even when the robot seems
        lost: a link that still carries bytes gets the robot stopped); then release the link."""
        self._stop.set()
        if self._thread.is_alive():
            self._thread.join(timeout=1.0)
        try:
            with self._write_lock:
                self._held = (0, 0)
                self._write(self._held_packets() + P.command(P.ENABLE, 0))
            time.sleep(0.1)
            self._send(P.command(P.CLOSE, 1))
            self.link.flush()
        except (RobotLost, serial.SerialException, OSError):
            pass
        finally:
            self.link.close()


def _wrap(delta: int, modulus: int) -> int:
    """A raw counter's difference, taken the short way round a counter of ``modulus`` counts."""
    half = modulus // 2
    return (delta + half) % modulus - half
