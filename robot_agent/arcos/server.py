"""The twin as an ARCOS robot, served as MobileSim serves it (arcos-protocol.md sections 2-4, 9).

``ArcosTwin`` is the protocol side of one simulated robot: it answers one client session's
packets and produces its SIPs, driving the same ``TwinAdapter`` (the velocity-input model of
section 5.2) the robot agent runs in-process, with the PatrolBot's acceleration profile and the
SIP's units of ``hil.control.patrolbot`` (the in-process twin's ``arcos`` sensing).
``TwinServer`` serves it on a TCP port, one client at a time: a second client gets a REFUSAL
packet and is disconnected; a client that closes, vanishes or stays silent for
``SESSION_TIMEOUT`` ends its session and the twin waits for the next. The robot keeps its pose
between sessions.
"""

from __future__ import annotations

import logging
import math
import os
import select
import socket
import threading
import time
from collections import Counter, deque

from hil.control import patrolbot
from robot_agent.adapters.twin import TwinAdapter
from robot_agent.arcos import packets as P
from robot_agent.arcos.packets import Packet, Receiver, Sip

log = logging.getLogger("hil.twin")
SESSION_TIMEOUT = 20.0  # [s] of client silence that ends a session (ARIA pulses every 0.5 s)
NAME, CLASS, SUBCLASS = "MobileSim", "Pioneer", "patrolbot-sh"
IGNORED = {P.IOREQUEST, P.BATTERYINFO, P.HOSTBAUD, P.ENCODER, P.SONAR, P.POLLING}  # accepted, no effect


class ArcosTwin:
    """One simulated ARCOS robot. Times are ``time.monotonic()`` seconds.

    Parameters
    ----------
    twin : the simulated robot
    sip_cycle : SIP period [s] (CONFIG carries it in whole ms, 1-255)
    watchdog : the robot stops this long [s] after the last client packet, and revives at the next
    now : the time [s] the twin's clock starts at (default: now)
    accels : the accelerations every session starts with, as CONFIG reports them: (TransAccel,
        TransDecel [mm/s^2], RotAccel, RotDecel [deg/s^2]); 0: none (the input follows at once).
        Default: the PatrolBot's (hil.control.patrolbot.ACCELERATIONS)
    """

    def __init__(self, twin: TwinAdapter, sip_cycle: float = 0.1, watchdog: float = 2.0, now: float | None = None,
                 accels: tuple[int, int, int, int] | None = None):
        self.twin, self.sip_cycle, self.watchdog = twin, sip_cycle, watchdog
        a = patrolbot.ACCELERATIONS
        self.default_accels = accels or (round(a[0] / patrolbot.MM), round(a[1] / patrolbot.MM),
                                         round(math.degrees(a[2])), round(math.degrees(a[3])))
        v_max, w_max = twin.limits()
        self.top = (round(v_max * 1000), round(math.degrees(w_max)))  # [mm/s], [deg/s]
        self.t = time.monotonic() if now is None else now
        self.counts: Counter = Counter()
        self.received: deque = deque(maxlen=64)  # the latest client commands, (number, argument)
        self._odometry_origin = twin.x[:3]
        self._idle()

    def _idle(self) -> None:
        """No session: motors off, setpoints zero, maxima and accelerations back to the PatrolBot's."""
        self.open = self.enabled = self.expired = self.identified = False
        self.setpoint = [0, 0]  # VEL [mm/s], RVEL [deg/s]
        self.maxima = list(self.top)
        # (accel, decel) of VEL [mm/s^2] and RVEL [deg/s^2], as CONFIG reports them and SETA/SETRA set them
        a = self.default_accels
        self.accels = [[a[0], a[1]], [a[2], a[3]]]
        for i in (0, 1):
            for decel in (False, True):
                self._ramp(i, self.accels[i][int(decel)], decel)
        self.last_heard = self.next_sip = math.inf
        self._apply()

    # -- time ---------------------------------------------------------------------------------
    def advance(self, now: float) -> None:
        """Let the twin's time run up to ``now``; stop the robot if its watchdog expired."""
        if now > self.t:
            self.twin.advance(now - self.t)
            self.t = now
        if self.open and not self.expired and now - self.last_heard > self.watchdog:
            self.expired = True
            self.counts["watchdog_stops"] += 1
            log.warning("watchdog: no client packet for %.1f s, robot stopped", self.watchdog)
            self._apply()

    def due(self, now: float) -> list[bytes]:
        """The SIPs due by ``now`` (at most one: a late loop skips, it does not burst)."""
        if not self.open or now < self.next_sip:
            return []
        self.next_sip += self.sip_cycle
        if self.next_sip <= now:
            self.next_sip = now + self.sip_cycle
        return [self.sip().packet().encode()]

    def wake_at(self) -> float:
        """When the serving loop must next call ``advance`` and ``due``."""
        return min(self.next_sip, self.last_heard + self.watchdog if self.open and not self.expired else math.inf)

    # -- sessions -----------------------------------------------------------------------------
    def end_session(self, why: str) -> None:
        if self.open or self.identified:
            log.info("session ended (%s); robot stopped, ready for the next client", why)
        self._idle()

    def handle(self, packet: Packet, now: float) -> list[bytes]:
        """The replies to one client packet received at ``now``."""
        self.advance(now)
        self.last_heard = now
        if self.expired:
            self.expired = False  # "revives upon receipt of a client command"
            self._apply()
        number, arg = packet.id, P.command_argument(packet)
        self.received.append((number, arg))
        if number in (P.PULSE, P.OPEN, P.CLOSE) and not self.open:
            return self._sync(number, arg, now)
        if not self.open:
            self.counts["ignored_before_open"] += 1
            return []
        handler = self._COMMANDS.get(number)
        if handler is None:
            self.counts["ignored" if number in IGNORED else "unknown"] += 1
            return []
        return handler(self, arg) or []

    def _sync(self, number: int, arg, now: float) -> list[bytes]:
        """Before OPEN: echo SYNC0 and SYNC1 and answer SYNC2 (command 2 without an argument) with
        the robot's identity, in whatever order they come, as AMRISim does; SYNC0 starts over.
        After SYNC2, OPEN starts the SIPs. CLOSE (2 with an argument) ends the session."""
        if number == P.CLOSE and (arg is not None or self.identified):
            self._close_session(None)
        if number == P.PULSE:
            self.identified = False
        if not self.identified:
            if number == 2:
                self.identified = True
                return [P.sync2_reply(NAME, CLASS, SUBCLASS).encode()]
            return [Packet(number).encode()]
        if number == P.OPEN:
            self.open, self.next_sip = True, now
            log.info("session open")
        return []

    # -- commands -----------------------------------------------------------------------------
    def _apply(self) -> None:
        """Send the twin the input its state calls for."""
        if not (self.enabled and not self.expired):
            self.twin.command((0.0, 0.0))
            return
        v = max(-self.maxima[0], min(self.maxima[0], self.setpoint[0]))
        w = max(-self.maxima[1], min(self.maxima[1], self.setpoint[1]))
        self.twin.command((v / 1000.0, math.radians(w)))

    def sip(self) -> Sip:
        """The SIP of the robot now: odometry relative to the origin SETO last set, in ARCOS units."""
        (x, y, th), (v, w) = self.twin.read()
        x0, y0, th0 = self._odometry_origin
        c, s = math.cos(th0), math.sin(th0)
        dx, dy = x - x0, y - y0
        heading = math.remainder(th - th0, 2 * math.pi)
        left, right = patrolbot.wheel_speeds(v, w)
        rotvel = round(math.degrees(patrolbot.from_wheels(left, right)[1]) * 10)  # as the wheels give it
        return Sip(round((c * dx + s * dy) / patrolbot.MM), round((-s * dx + c * dy) / patrolbot.MM),
                   round(heading / P.ANGLE_CONV), left, right, flags=int(self.enabled),
                   rotvel=rotvel, moving=bool(left or right))

    def config(self) -> bytes:
        return P.config_packet({
            "robot_class": CLASS, "subclass": SUBCLASS, "serial": "SIM", "name": "hil-twin",
            "rot_vel_top": self.top[1], "trans_vel_top": self.top[0], "rot_vel_max": self.maxima[1],
            "trans_vel_max": self.maxima[0], "rot_accel": self.accels[1][0], "rot_decel": self.accels[1][1],
            "trans_accel": self.accels[0][0], "trans_decel": self.accels[0][1],
            "sip_cycle": min(255, max(1, round(self.sip_cycle * 1000))), "watchdog": round(self.watchdog * 1000),
            "auto_baud": 2, "firmware": "hil", "has_charger": 0}).encode()

    def _enable(self, arg) -> None:
        self.enabled = arg == 1
        self._apply()

    def _vel(self, arg) -> None:
        if isinstance(arg, int):
            self.setpoint[0] = arg
            self._apply()

    def _rvel(self, arg) -> None:
        if isinstance(arg, int):
            self.setpoint[1] = arg
            self._apply()

    def _vel2(self, arg) -> None:
        """VEL2: left wheel in the high byte, right in the low, signed, in units of 20 mm/s."""
        if isinstance(arg, int):
            raw = arg & 0xFFFF
            left, right = _int8(raw >> 8) * 20, _int8(raw & 0xFF) * 20
            self.setpoint = [(left + right) // 2, round(math.degrees((right - left) / 2 * P.DIFF_CONV))]
            self._apply()

    def _set_max(self, index: int, arg) -> None:
        if isinstance(arg, int) and arg > 0:
            self.maxima[index] = min(arg, self.top[index])
            self._apply()

    def _set_accel(self, index: int, arg) -> None:
        """SETA/SETRA: a positive value sets the acceleration, a negative one the deceleration."""
        if isinstance(arg, int) and arg:
            decel = arg < 0
            self.accels[index][int(decel)] = abs(arg)
            self._ramp(index, abs(arg), decel)

    def _ramp(self, index: int, value: int, decel: bool) -> None:
        """The twin's ramp of VEL (index 0, value [mm/s^2]) or RVEL (1, [deg/s^2]); 0: none."""
        self.twin.set_ramp(index, value * patrolbot.MM if index == 0 else math.radians(value), decel)

    def _stop(self, _arg) -> None:
        self.setpoint = [0, 0]
        self._apply()

    def _estop(self, arg) -> None:
        """Stop overriding the deceleration: the input drops to zero at once (ESTOP 0 releases,
        which needs nothing here: the setpoints stay zero until the next VEL/RVEL)."""
        if arg != 0:
            self.setpoint = [0, 0]
            self._apply()
            self.twin.halt()

    def _seto(self, _arg) -> None:
        self._odometry_origin = self.twin.x[:3]

    def _close_session(self, _arg) -> None:
        self.end_session("CLOSE")
        raise SessionEnded

    _COMMANDS = {
        P.ENABLE: _enable, P.VEL: _vel, P.RVEL: _rvel, P.VEL2: _vel2, P.STOP: _stop, P.ESTOP: _estop,
        P.SETO: _seto, P.CLOSE: _close_session, P.PULSE: lambda self, arg: None,
        P.OPEN: lambda self, arg: None,
        P.CONFIG: lambda self, arg: [self.config()],
        P.SETV: lambda self, arg: self._set_max(0, arg), P.SETRV: lambda self, arg: self._set_max(1, arg),
        P.SETA: lambda self, arg: self._set_accel(0, arg), P.SETRA: lambda self, arg: self._set_accel(1, arg),
    }


class SessionEnded(Exception):
    """The client closed its session (it may open another on the same link)."""


def _int8(byte: int) -> int:
    return byte - 256 if byte > 127 else byte


class TwinServer:
    """Serves an ArcosTwin to one client at a time: TCP clients from ``listener``, or a link
    (a serial line, a pty) given to ``attach``. Everything runs on the thread that calls ``run``.
    """

    def __init__(self, twin: ArcosTwin, listener: socket.socket | None = None):
        self.twin, self.listener = twin, listener
        self.client: int | None = None  # the client's file descriptor
        self._close = None  # closes the client's link, or None for a line that stays attached
        self._rx = Receiver()
        self._heard = 0.0
        self.refused = 0

    def attach(self, fd: int, close=None) -> None:
        """Serve the client on ``fd`` until it leaves; ``close`` then ends the link (None: a line
        such as a serial port, which stays attached unless it fails)."""
        self.client, self._close, self._rx, self._heard = fd, close, Receiver(), time.monotonic()

    def run(self, stop: threading.Event) -> None:
        """Serve until ``stop`` is set; the robot is stopped when it returns."""
        try:
            while not stop.is_set():
                self._once()
        finally:
            if self.client is not None:
                self._end("server stopping")

    def _once(self) -> None:
        now = time.monotonic()
        timeout = max(0.0, min(self.twin.wake_at(), now + 0.1) - now)
        fds = [f for f in (self.listener, self.client) if f is not None]
        ready, _, _ = select.select(fds, [], [], timeout)
        now = time.monotonic()
        if self.listener is not None and self.listener in ready:
            self._accept(self.listener)
        if self.client is not None and self.client in ready:
            self._receive(self.client, now)
        self.twin.advance(now)
        if self.client is not None:
            self._rx.expire(now)
            if now - self._heard > SESSION_TIMEOUT:
                self._end(f"client silent for {SESSION_TIMEOUT:g} s")
            else:
                self._send(self.twin.due(now))

    def _accept(self, listener: socket.socket) -> None:
        try:
            conn, addr = listener.accept()
        except OSError:  # the client gave up before we took it
            return
        if self.client is not None:
            self.refused += 1
            log.warning("refused %s:%d: another client is connected", *addr[:2])
            try:
                conn.sendall(Packet(P.REFUSAL, b"hil twin: busy, one client at a time\0").encode())
            except OSError:
                pass
            finally:
                conn.close()
            return
        conn.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
        log.info("client %s:%d connected", *addr[:2])
        self.attach(conn.fileno(), conn.close)

    def _receive(self, client: int, now: float) -> None:
        try:
            data = os.read(client, 4096)
        except OSError:
            data = b""
        if not data:
            self._end("client vanished", detach=True)
            return
        self._heard = now
        for packet in self._rx.feed(data, now):
            try:
                replies = self.twin.handle(packet, now)
            except SessionEnded:  # the twin is idle again; the link stays until the client leaves
                self._rx.buf.clear()
                return
            self._send(replies)

    def _send(self, chunks: list[bytes]) -> None:
        client = self.client
        if client is None:
            return
        try:
            for chunk in chunks:
                os.write(client, chunk)
        except OSError:
            self._end("client vanished", detach=True)

    def _end(self, why: str, detach: bool = False) -> None:
        """The client left (or must): stop the robot; close its link, or keep a line attached
        unless it failed (``detach``)."""
        for reason, n in self._rx.counts.items():
            self.twin.counts[reason] += n
        self._rx = Receiver()
        self.twin.end_session(why)
        if self._close is not None:
            self._close()
        if self._close is not None or detach:
            self.client = None


def listen(address: tuple[str, int]) -> socket.socket:
    """A TCP listener on (host, port); OSError if the address cannot be had."""
    return socket.create_server(address)


def main(listener: socket.socket, sip_cycle: float = 0.1, watchdog: float = 2.0, uncertain: bool = False,
         accels: tuple[int, int, int, int] | None = None) -> int:
    """``hil twin``: serve the PatrolBot twin over ARCOS on ``listener`` until stopped."""
    from hil.control.models import VelocityRobot

    twin = ArcosTwin(TwinAdapter(VelocityRobot(uncertain=uncertain), (0.0, 0.0, 0.0)), sip_cycle, watchdog,
                     accels=accels)
    log.info("twin listening on %s:%d (ARCOS, SIP cycle %.0f ms, watchdog %.1f s)",
             *listener.getsockname()[:2], sip_cycle * 1000, watchdog)
    try:
        TwinServer(twin, listener).run(threading.Event())
    finally:
        listener.close()
    return 0
