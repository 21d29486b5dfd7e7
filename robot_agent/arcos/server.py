"""The twin as an ARCOS robot, served as MobileSim serves it (arcos-protocol.md sections 2-4, 9).

``ArcosTwin`` is the protocol side of one simulated robot: it answers one client session's
packets and produces its SIPs, driving the same ``TwinAdapter`` (the velocity-input model of
section 5.2) the robot agent runs in-process, with the PatrolBot's acceleration profile and the
SIP's units of ``hil.control.patrolbot`` (the in-process twin's ``arcos`` sensing).
``TwinServer`` serves it on a TCP port, one client at a time: a second client is answered as a
robot that is busy (``Refusal``: its SYNC2 reply names the reason, which ARIA prints before it gives
up) and disconnected; a client that closes, vanishes or stays silent for ``SESSION_TIMEOUT`` ends
its session and the twin waits for the next, even one that connects in the same millisecond. The
robot keeps its pose between sessions.
"""

from __future__ import annotations

import logging
import math
import os
import select
import socket
import struct
import threading
import time
from collections import Counter, deque
from collections.abc import Callable, Sequence
from dataclasses import dataclass

from hil.control import patrolbot
from hil.control.models import VelocityRobot
from robot_agent.adapters.twin import TwinAdapter
from robot_agent.arcos import packets as P
from robot_agent.arcos.packets import Packet, Receiver, Sip

log = logging.getLogger("hil.twin")
SESSION_TIMEOUT = 20.0  # [s] of client silence that ends a session (ARIA pulses every 0.5 s)
NAME, CLASS, SUBCLASS = "MobileSim", "Pioneer", "patrolbot-sh"
REFUSAL_TIMEOUT = 10.0  # [s] a turned-away client may take to read why (ARIA gives up within 7 s)


class ArcosTwin:
    """One simulated ARCOS robot. Times are ``time.monotonic()`` seconds.

    Parameters
    ----------
    twin : the simulated robot (a velocity-input model: MOVE and HEAD need its servos)
    sip_cycle : SIP period [s] (CONFIG carries it in whole ms, 1-255)
    watchdog : the robot stops this long [s] after the last client packet, and revives at the next
    now : the time [s] the twin's clock starts at (default: now)
    accels : the accelerations every session starts with, as CONFIG reports them: (TransAccel,
        TransDecel [mm/s^2], RotAccel, RotDecel [deg/s^2]); 0: none (the input follows at once).
        Default: the PatrolBot's (hil.control.patrolbot.ACCELERATIONS)
    verbose : log each command the twin accepts without modelling it, once

    The commands it obeys are in ``_COMMANDS`` (docs/arcos.md has the table): VEL, RVEL (ROTATE),
    VEL2 and STOP set velocities; MOVE, HEAD, DHEAD and DCHEAD hand the translation or the rotation
    to a position servo profiled by the current maximum speed and deceleration, which the next VEL
    (translation) or RVEL (rotation) cancels; SETV, SETRV, SETRVDIR, SETA and SETRA set the limits
    CONFIG reports; SETO, SIM_SET_POSE and SIM_RESET move the odometry's origin or the robot. Any
    other command is accepted, counted in ``unmodelled`` and changes nothing.
    """

    def __init__(self, twin: TwinAdapter, sip_cycle: float = 0.1, watchdog: float = 2.0, now: float | None = None,
                 accels: tuple[int, int, int, int] | None = None, verbose: bool = False):
        self.twin, self.sip_cycle, self.watchdog, self.verbose = twin, sip_cycle, watchdog, verbose
        a = patrolbot.ACCELERATIONS
        self.default_accels = accels or (round(a[0] / patrolbot.MM), round(a[1] / patrolbot.MM),
                                         round(math.degrees(a[2])), round(math.degrees(a[3])))
        v_max, w_max = twin.limits()
        self.top = (round(v_max * 1000), round(math.degrees(w_max)))  # [mm/s], [deg/s]
        self.t = time.monotonic() if now is None else now
        self.counts: Counter = Counter()
        self.unmodelled: Counter = Counter()  # accepted commands without effect, by number
        self.received: deque = deque(maxlen=64)  # the latest client commands, (number, argument)
        self._start = twin.x[:3]
        self._origin = twin.x[:3]  # the true pose at the odometry's (0, 0, 0)
        self._idle()

    def _idle(self) -> None:
        """No session: motors off, setpoints zero, maxima and accelerations back to the PatrolBot's."""
        self.open = self.enabled = self.expired = self.identified = False
        self.setpoint = [0, 0]  # VEL [mm/s], RVEL [deg/s]
        self.maxima = list(self.top)
        self.rot_direction_max = [self.top[1], self.top[1]]  # SETRVDIR's (counter-clockwise, clockwise) [deg/s]
        # (accel, decel) of VEL [mm/s^2] and RVEL [deg/s^2], as CONFIG reports them and SETA/SETRA set them
        a = self.default_accels
        self.accels = [[a[0], a[1]], [a[2], a[3]]]
        for i in (0, 1):
            for decel in (False, True):
                self._ramp(i, self.accels[i][int(decel)], decel)
        self.last_heard = self.next_sip = math.inf
        self._cancel(0, 1)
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
            self._unmodelled(number)
            return []
        return handler(self, arg, packet.payload) or []

    def _unmodelled(self, number: int) -> None:
        if not self.unmodelled[number] and self.verbose:
            log.info("command %d (%s) accepted, not modelled: no effect", number, P.NAMES.get(number, "unknown"))
        self.unmodelled[number] += 1

    def _sync(self, number: int, arg, now: float) -> list[bytes]:
        """Before OPEN: echo SYNC0 and SYNC1 and answer SYNC2 (command 2 without an argument) with
        the robot's identity, in whatever order they come, as AMRISim does; SYNC0 starts over.
        After SYNC2, OPEN starts the SIPs. CLOSE (2 with an argument) ends the session."""
        if number == P.CLOSE and (arg is not None or self.identified):
            self._close_session()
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

    # -- what the robot reports ---------------------------------------------------------------
    def odometry(self, pose: Sequence[float] | None = None) -> tuple[float, float, float]:
        """The pose (x [m], y [m], theta [rad]) the odometry reads: the sensed pose (default: a read
        now) seen from the origin."""
        x, y, th = self.twin.read()[0] if pose is None else pose
        x0, y0, th0 = self._origin
        c, s = math.cos(th0), math.sin(th0)
        return c * (x - x0) + s * (y - y0), -s * (x - x0) + c * (y - y0), math.remainder(th - th0, 2 * math.pi)

    def _set_odometry(self, pose: tuple[float, float, float]) -> None:
        """Move the origin so that the odometry reads ``pose`` now."""
        x, y, th = self.twin.x[:3]
        th0 = th - pose[2]
        c, s = math.cos(th0), math.sin(th0)
        self._origin = (x - c * pose[0] + s * pose[1], y - s * pose[0] - c * pose[1], th0)

    def sip(self) -> Sip:
        """The SIP of the robot now, in ARCOS units."""
        pose, (v, w) = self.twin.read()  # one reading (with --noise, one draw) for the whole SIP
        x, y, heading = self.odometry(pose)
        left, right = patrolbot.wheel_speeds(v, w)
        rotvel = round(math.degrees(patrolbot.from_wheels(left, right)[1]) * 10)  # as the wheels give it
        servo = self.twin.servos[1]
        control = math.remainder(servo[0].target - self._origin[2], 2 * math.pi) if servo else heading
        return Sip(round(x / patrolbot.MM), round(y / patrolbot.MM), round(heading / P.ANGLE_CONV), left, right,
                   flags=int(self.enabled), rotvel=rotvel, moving=bool(left or right),
                   control=round(control / P.ANGLE_CONV))

    def config(self) -> bytes:
        return P.config_packet({
            "robot_class": CLASS, "subclass": SUBCLASS, "serial": "SIM", "name": "hil-twin",
            "rot_vel_top": self.top[1], "trans_vel_top": self.top[0], "rot_accel_top": patrolbot.ACCEL_TOPS[1],
            "trans_accel_top": patrolbot.ACCEL_TOPS[0], "rot_vel_max": self.maxima[1],
            "trans_vel_max": self.maxima[0], "rot_accel": self.accels[1][0], "rot_decel": self.accels[1][1],
            "trans_accel": self.accels[0][0], "trans_decel": self.accels[0][1],
            "sip_cycle": min(255, max(1, round(self.sip_cycle * 1000))), "watchdog": round(self.watchdog * 1000),
            "auto_baud": 2, "firmware": "hil", "has_charger": 0}).encode()

    # -- velocities ---------------------------------------------------------------------------
    def _apply(self) -> None:
        """Send the twin the velocities its state calls for (servos drive their own inputs)."""
        if not (self.enabled and not self.expired):
            self.twin.command((0.0, 0.0))
            return
        v = max(-self.maxima[0], min(self.maxima[0], self.setpoint[0]))
        ccw, cw = (min(m, self.maxima[1]) for m in self.rot_direction_max)
        w = max(-cw, min(ccw, self.setpoint[1]))
        self.twin.command((v / 1000.0, math.radians(w)))

    def _cancel(self, *inputs: int) -> None:
        for i in inputs:
            self.twin.cancel(i)

    def _enable(self, arg, _payload) -> None:
        self.enabled = arg == 1
        if not self.enabled:
            self._cancel(0, 1)
        self._apply()

    def _vel(self, arg, _payload) -> None:
        """VEL [mm/s]; it ends a MOVE."""
        if isinstance(arg, int):
            self.setpoint[0] = arg
            self._cancel(0)
            self._apply()

    def _rvel(self, arg, _payload) -> None:
        """RVEL and ROTATE [deg/s]; they end a HEAD, DHEAD or DCHEAD."""
        if isinstance(arg, int):
            self.setpoint[1] = arg
            self._cancel(1)
            self._apply()

    def _vel2(self, arg, _payload) -> None:
        """VEL2: left wheel in the high byte, right in the low, signed, in units of 20 mm/s."""
        if isinstance(arg, int):
            raw = arg & 0xFFFF
            left, right = _int8(raw >> 8) * 20, _int8(raw & 0xFF) * 20
            self.setpoint = [(left + right) // 2, round(math.degrees((right - left) / 2 * P.DIFF_CONV))]
            self._cancel(0, 1)
            self._apply()

    def _stop(self, _arg, _payload) -> None:
        self.setpoint = [0, 0]
        self._cancel(0, 1)
        self._apply()

    def _estop(self, arg, _payload) -> None:
        """Stop overriding the deceleration: the input drops to zero at once (ESTOP 0 releases,
        which needs nothing here: the setpoints stay zero until the next motion command)."""
        if arg != 0:
            self._stop(None, b"")
            self.twin.halt()

    # -- servos -------------------------------------------------------------------------------
    def _servoable(self, arg) -> bool:
        """A position command is obeyed with the motors on (MobileSim drops it otherwise)."""
        if isinstance(arg, int) and not self.enabled:
            self.counts["ignored_motors_off"] += 1
        return isinstance(arg, int) and self.enabled

    def _move(self, arg, _payload) -> None:
        """MOVE [mm]: translate that far from here, at most at SETV's speed."""
        if self._servoable(arg):
            self.twin.move(arg * patrolbot.MM, self.maxima[0] * patrolbot.MM)

    def _turn(self, heading: float) -> None:
        """Turn the shortest way to the true heading [rad], at most at SETRV's speed."""
        now = self.twin.x[2]
        self.twin.turn_to(now + math.remainder(heading - now, 2 * math.pi), math.radians(self.maxima[1]))

    def _head(self, arg, _payload) -> None:
        """HEAD [deg]: an absolute heading in the odometry's frame (the SIP's, as ARIA sends it)."""
        if self._servoable(arg):
            self._turn(self._origin[2] + math.radians(arg))

    def _dhead(self, arg, _payload) -> None:
        """DHEAD [deg]: turn that far from the heading now."""
        if self._servoable(arg):
            self._turn(self.twin.x[2] + math.radians(arg))

    def _dchead(self, arg, _payload) -> None:
        """DCHEAD [deg]: move the heading setpoint that far (from the heading now when there is none)."""
        if self._servoable(arg):
            servo = self.twin.servos[1]
            base = servo[0].target if servo else self.twin.x[2]
            self.twin.turn_to(base + math.radians(arg), math.radians(self.maxima[1]))

    # -- limits -------------------------------------------------------------------------------
    def _set_max(self, index: int, arg) -> None:
        if isinstance(arg, int) and arg > 0:
            self.maxima[index] = min(arg, self.top[index])
            self._apply()

    def _set_rot_direction_max(self, arg, _payload) -> None:
        """SETRVDIR: the counter-clockwise (positive) or clockwise (negative) maximum [deg/s]; ARIA
        sends 1 for 0."""
        if isinstance(arg, int) and arg:
            self.rot_direction_max[int(arg < 0)] = 0 if abs(arg) == 1 else min(abs(arg), self.top[1])
            self._apply()

    def _set_accel(self, index: int, arg) -> None:
        """SETA/SETRA: a positive value sets the acceleration, a negative one the deceleration,
        at most the top CONFIG reports."""
        if isinstance(arg, int) and arg:
            decel, value = arg < 0, min(abs(arg), patrolbot.ACCEL_TOPS[index])
            self.accels[index][int(decel)] = value
            self._ramp(index, value, decel)

    def _ramp(self, index: int, value: int, decel: bool) -> None:
        """The twin's ramp of VEL (index 0, value [mm/s^2]) or RVEL (1, [deg/s^2]); 0: none."""
        self.twin.set_ramp(index, value * patrolbot.MM if index == 0 else math.radians(value), decel)

    # -- poses --------------------------------------------------------------------------------
    def _seto(self, _arg, payload: bytes) -> None:
        """SETO: the odometry reads (0, 0, 0) here; MobileSim's form with three int16 after one type
        byte (x, y [mm], th [deg]) makes it read that pose instead."""
        x = y = th = 0
        if len(payload) >= 7:
            x, y, th = struct.unpack_from("<hhh", payload, 1)
        self._set_odometry((x * patrolbot.MM, y * patrolbot.MM, math.radians(th)))

    def _sim_set_pose(self, _arg, payload: bytes) -> None:
        """SIM_SET_POSE: put the robot at (x, y [mm], th [deg]), three int32 after a type byte; the
        odometry reads on from where it was, as MobileSim's does."""
        if len(payload) < 13:
            self.counts["bad_argument"] += 1
            return
        reading = self.odometry()
        x, y, th = struct.unpack_from("<iii", payload, 1)
        self.twin.place((x * patrolbot.MM, y * patrolbot.MM, math.radians(th)))
        self._set_odometry(reading)

    def _sim_reset(self, _arg, _payload) -> None:
        """SIM_RESET: the robot back at its start pose, the odometry at (0, 0, 0)."""
        self.twin.place(self._start)
        self._set_odometry((0.0, 0.0, 0.0))

    def _close_session(self, *_args) -> None:
        self.end_session("CLOSE")
        raise SessionEnded

    _COMMANDS: dict[int, Callable[[ArcosTwin, object, bytes], list[bytes] | None]] = {
        P.PULSE: lambda self, *_: None, P.OPEN: lambda self, *_: None, P.CLOSE: _close_session,
        P.ENABLE: _enable, P.VEL: _vel, P.RVEL: _rvel, P.ROTATE: _rvel, P.VEL2: _vel2, P.STOP: _stop,
        P.ESTOP: _estop, P.MOVE: _move, P.HEAD: _head, P.DHEAD: _dhead, P.DCHEAD: _dchead,
        P.SETV: lambda self, arg, _: self._set_max(0, arg), P.SETRV: lambda self, arg, _: self._set_max(1, arg),
        P.SETRVDIR: _set_rot_direction_max,
        P.SETA: lambda self, arg, _: self._set_accel(0, arg), P.SETRA: lambda self, arg, _: self._set_accel(1, arg),
        P.SETO: _seto, P.SIM_SET_POSE: _sim_set_pose, P.SIM_RESET: _sim_reset,
        P.CONFIG: lambda self, *_: [self.config()],
    }


class SessionEnded(Exception):
    """The client closed its session (it may open another on the same link)."""


def _int8(byte: int) -> int:
    return byte - 256 if byte > 127 else byte


class Refusal:
    """A client turned away while another is connected: SYNC0 and SYNC1 are echoed and SYNC2 is
    answered with the BUSY identity, which ARIA prints ("Name: hil twin is busy", "Type: one client
    at a time") before it finds no parameters for it, sends CLOSE and gives up; the link then closes
    (at CLOSE, at its end, or after REFUSAL_TIMEOUT)."""

    def __init__(self, conn: socket.socket, now: float):
        self.conn, self.deadline, self.rx = conn, now + REFUSAL_TIMEOUT, Receiver()

    def receive(self, now: float) -> bool:
        """Answer what came; False once the link is done."""
        try:
            data = self.conn.recv(4096)
        except OSError:
            data = b""
        replies = []
        for packet in self.rx.feed(data, now):
            if (packet.id == P.CLOSE and packet.payload) or packet.id > P.CLOSE:
                return False
            replies.append((P.sync2_reply(*P.BUSY) if packet.id == 2 else Packet(packet.id)).encode())
        try:
            self.conn.sendall(b"".join(replies))
        except OSError:
            return False
        return bool(data) and now < self.deadline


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
        self.refusing: list[Refusal] = []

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
            for refusal in self.refusing:
                refusal.conn.close()

    def _once(self) -> None:
        now = time.monotonic()
        timeout = max(0.0, min(self.twin.wake_at(), now + 0.1) - now)
        fds = [f for f in (self.client, self.listener) if f is not None] + [r.conn for r in self.refusing]
        ready, _, _ = select.select(fds, [], [], timeout)
        now = time.monotonic()
        if self.client is not None and self.client in ready:  # first: a client's end frees the twin
            self._receive(self.client, now)
        if self.listener is not None and self.listener in ready:
            self._accept(self.listener, now)
        self._refuse(ready, now)
        self.twin.advance(now)
        if self.client is not None:
            self._rx.expire(now)
            if now - self._heard > SESSION_TIMEOUT:
                self._end(f"client silent for {SESSION_TIMEOUT:g} s")
            else:
                self._send(self.twin.due(now))

    def _accept(self, listener: socket.socket, now: float) -> None:
        try:
            conn, addr = listener.accept()
        except OSError:  # the client gave up before we took it
            return
        conn.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
        if self.client is not None and select.select([self.client], [], [], 0)[0]:
            self._receive(self.client, now)  # the end of a client that closed just before this one came
        if self.client is not None:
            self.refused += 1
            log.warning("refused %s:%d: another client is connected", *addr[:2])
            self.refusing.append(Refusal(conn, now))
            return
        log.info("client %s:%d connected", *addr[:2])
        self.attach(conn.fileno(), conn.close)

    def _refuse(self, ready: list, now: float) -> None:
        """Answer the clients being turned away; close those that are done."""
        for refusal in list(self.refusing):
            going_on = refusal.receive(now) if refusal.conn in ready else now < refusal.deadline
            if going_on:
                continue
            refusal.conn.close()
            self.refusing.remove(refusal)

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


@dataclass(frozen=True)
class Profile:
    """What ``hil twin`` serves: SIP cycle [s], watchdog [s], time-varying parameters, the
    accelerations sessions start with (ArcosTwin's ``accels``), the top speeds (TransVelTop [mm/s],
    RotVelTop [deg/s]; None: the PatrolBot's), the SIP's noise (hil.control.patrolbot.Sensor's)
    and its seed, and whether to log unmodelled commands."""

    sip_cycle: float = 0.1
    watchdog: float = 2.0
    uncertain: bool = False
    accels: tuple[int, int, int, int] | None = None
    top: tuple[int, int] | None = None
    noise: tuple[float, ...] | None = None
    seed: int = 0
    verbose: bool = False

    def twin(self) -> ArcosTwin:
        model = VelocityRobot(uncertain=self.uncertain)
        if self.top is not None:
            model = VelocityRobot(uncertain=self.uncertain, v_max=self.top[0] * patrolbot.MM,
                                  w_max=math.radians(self.top[1]))
        sensor = patrolbot.Sensor("ideal", self.noise or (0.0,) * 5, self.seed)
        return ArcosTwin(TwinAdapter(model, (0.0, 0.0, 0.0), sensor=sensor), self.sip_cycle, self.watchdog,
                         accels=self.accels, verbose=self.verbose)


def main(listener: socket.socket, profile: Profile = Profile()) -> int:
    """``hil twin``: serve the PatrolBot twin over ARCOS on ``listener`` until stopped."""
    twin = profile.twin()
    log.info("twin listening on %s:%d (ARCOS, SIP cycle %.0f ms, watchdog %.1f s)",
             *listener.getsockname()[:2], profile.sip_cycle * 1000, profile.watchdog)
    try:
        TwinServer(twin, listener).run(threading.Event())
    finally:
        listener.close()
    return 0
