"""The twin as an ARCOS robot (robot_agent/arcos/server.py): the protocol on explicit times, then over real TCP."""

import math
import socket
import struct
import time

import pytest

from hil.control import patrolbot
from hil.control.models import VelocityRobot
from robot_agent.adapters.twin import TwinAdapter
from robot_agent.arcos import packets as P
from robot_agent.arcos.packets import Packet, Receiver, Sip
from robot_agent.arcos.server import ArcosTwin, SessionEnded


def cmd(number, arg=None):
    [packet] = Receiver().feed(P.command(number, arg), 0.0)
    return packet


def decoded(replies):
    return [p for r in replies for p in Receiver().feed(r, 0.0)]


@pytest.fixture
def twin():
    return ArcosTwin(TwinAdapter(VelocityRobot(), (0.0, 0.0, 0.0)), sip_cycle=0.02, watchdog=2.0, now=0.0)


def connect(twin, t=0.0):
    """ARIA's sequence: SYNC0, SYNC1, SYNC2, OPEN(1), ENABLE(1)."""
    assert [p.id for p in decoded(twin.handle(cmd(0), t))] == [0]
    assert [p.id for p in decoded(twin.handle(cmd(1), t))] == [1]
    [ident] = decoded(twin.handle(cmd(2), t))
    assert P.identity(ident) == ("MobileSim", "Pioneer", "patrolbot-sh")
    twin.handle(cmd(P.OPEN, 1), t)
    twin.handle(cmd(P.ENABLE, 1), t)


def sip_at(twin, t):
    twin.advance(t)
    twin.next_sip = min(twin.next_sip, t)
    [packet] = decoded(twin.due(t))
    return Sip.decode(packet)


def test_the_handshake_and_the_sip_stream(twin):
    assert twin.due(0.0) == []  # no SIP before OPEN
    connect(twin)
    assert len(twin.due(0.0)) == 1 and twin.due(0.01) == [] and len(twin.due(0.02)) == 1
    sip = sip_at(twin, 0.03)
    assert sip.flags & 1 and (sip.x, sip.y, sip.th, sip.left, sip.right) == (0, 0, 0, 0, 0) and not sip.moving


def test_config_reports_the_twin(twin):
    connect(twin)
    [packet] = decoded(twin.handle(cmd(P.CONFIG, 1), 0.0))
    config = P.decode_config(packet)
    identity = (config["serial"], config["subclass"], config["sip_cycle"], config["watchdog"])
    assert identity == ("SIM", "patrolbot-sh", 20, 2000)
    assert (config["trans_vel_max"], config["rot_vel_max"], config["auto_baud"]) == (2200, 150, 2)


def test_vel_and_rvel_drive_the_model_and_the_sip_reports_it(twin):
    connect(twin)
    twin.handle(cmd(P.VEL, 300), 0.0)
    twin.handle(cmd(P.RVEL, -20), 0.0)
    assert twin.twin.target == pytest.approx((0.3, math.radians(-20)))
    sip = sip_at(twin, 1.5)
    (x, y, th), (v, w) = twin.twin.read()
    assert sip.moving and (sip.left + sip.right) / 2 == pytest.approx(1000 * v, abs=1)
    assert sip.rotvel == round(math.degrees(patrolbot.from_wheels(sip.left, sip.right)[1]) * 10)  # from the wheels
    assert sip.rotvel == pytest.approx(math.degrees(w) * 10, abs=2) and sip.left > sip.right  # turning right
    assert (sip.x, sip.y) == (round(1000 * x), round(1000 * y) & 0x7FFF) and sip.th == round(th / P.ANGLE_CONV)


def test_config_reports_the_patrolbots_accelerations_and_a_stop_brakes_at_its_deceleration(twin):
    connect(twin)
    [packet] = decoded(twin.handle(cmd(P.CONFIG, 1), 0.0))
    config = P.decode_config(packet)
    accels = (config["trans_accel"], config["trans_decel"], config["rot_accel"], config["rot_decel"])
    assert accels == (300, 300, 100, 100)
    twin.handle(cmd(P.VEL, 500), 0.0)
    twin.advance(2.0)
    assert twin.twin.u[0] == pytest.approx(0.5)
    twin.handle(cmd(P.VEL, 0), 2.0)
    twin.advance(2.5)
    assert twin.twin.u[0] == pytest.approx(0.5 - 0.3 * 0.5)  # 300 mm/s^2 down
    twin.handle(cmd(P.SETA, -1000), 2.5)  # a faster deceleration
    twin.advance(2.6)
    assert twin.twin.u[0] == pytest.approx(0.35 - 0.1)


def test_motors_start_disabled_and_enable_0_stops(twin):
    for n in (0, 1, 2):
        twin.handle(cmd(n), 0.0)
    twin.handle(cmd(P.OPEN), 0.0)  # without an argument, as the manual has it
    twin.handle(cmd(P.VEL, 300), 0.0)
    assert twin.twin.target == (0.0, 0.0)
    twin.handle(cmd(P.ENABLE, 1), 0.0)
    assert twin.twin.target == (0.3, 0.0)
    twin.handle(cmd(P.ENABLE, 0), 0.1)
    assert twin.twin.target == (0.0, 0.0)


def test_the_watchdog_stops_the_robot_2_s_after_the_last_packet_and_a_packet_revives_it(twin):
    connect(twin)
    twin.handle(cmd(P.VEL, 300), 0.0)
    twin.advance(1.99)
    assert twin.twin.target == (0.3, 0.0)
    twin.advance(2.01)
    assert twin.twin.target == (0.0, 0.0) and twin.counts["watchdog_stops"] == 1
    twin.handle(cmd(P.PULSE), 3.0)
    assert twin.twin.target == (0.3, 0.0)


def test_vel2_setv_seta_stop_estop_seto(twin):
    connect(twin)
    twin.handle(cmd(P.VEL2, -1275), 0.0)  # left -5, right +5 units of 20 mm/s: turning on the spot
    assert twin.setpoint == [0, round(math.degrees(100 * P.DIFF_CONV))]
    twin.handle(cmd(P.SETV, 200), 0.0)
    twin.handle(cmd(P.VEL, 300), 0.0)
    assert twin.twin.target[0] == 0.2  # clamped to SETV
    twin.advance(1.0)
    assert twin.twin.u[0] == pytest.approx(0.2)  # reached at the PatrolBot's 0.3 m/s^2 within 0.67 s
    twin.handle(cmd(P.SETA, 100), 1.0)  # 0.1 m/s^2
    twin.handle(cmd(P.SETV, 2200), 1.0)
    twin.handle(cmd(P.VEL, 500), 1.0)
    twin.advance(2.0)
    assert twin.twin.u[0] == pytest.approx(0.3, abs=0.006)  # ramped 0.2 -> 0.3 over 1 s
    twin.handle(cmd(P.STOP), 2.0)
    assert twin.twin.target == (0.0, 0.0)
    twin.handle(cmd(P.VEL, 300), 2.0)
    twin.handle(cmd(P.ESTOP), 2.0)
    assert twin.twin.u == (0.0, 0.0)  # the deceleration is overridden
    twin.advance(4.0)
    twin.handle(cmd(P.SETO), 4.0)
    sip = sip_at(twin, 4.0)
    assert (sip.x, sip.y, sip.th) == (0, 0, 0)


def test_commands_before_open_are_ignored_and_close_ends_the_session(twin):
    twin.handle(cmd(P.VEL, 300), 0.0)
    assert twin.counts["ignored_before_open"] == 1
    connect(twin)
    twin.handle(cmd(P.VEL, 300), 0.0)
    with pytest.raises(SessionEnded):
        twin.handle(cmd(P.CLOSE, 1), 0.1)
    assert not twin.open and twin.twin.target == (0.0, 0.0)
    connect(twin, 0.2)  # ready for the next client


def drive(twin, until, t=0.0, step=0.02):
    """Advance the twin to ``until`` [s] in SIP cycles, pulsing as a client does; the time reached."""
    while t < until - 1e-9:
        t = round(t + step, 9)
        twin.advance(t)
        twin.handle(cmd(P.PULSE), t)
    return t


def test_the_served_twin_moves_as_the_in_process_twin_to_within_arcos_quantisation():
    """The same VEL/RVEL sequence at the same times: the robot agent's in-process twin with ARCOS's
    sensing and actuation against the ARCOS-served one (arcos-protocol.md section 4.1's units). No
    input reverses: a reversal's dwell at zero hangs on the sign of a rounding error (docs/arcos.md)."""
    sequence = [(0.0, 300, 0), (1.0, 250, 20), (2.5, 400, 35), (4.0, 100, 45), (5.0, 150, 0), (6.0, 0, 0)]
    local = TwinAdapter(VelocityRobot(), (0.0, 0.0, 0.0), sensor=patrolbot.Sensor("arcos", sip_period=0.02),
                        arcos_commands=True)
    a = patrolbot.ACCELERATIONS
    for i, (up, down) in enumerate((a[:2], a[2:])):
        local.set_ramp(i, up)
        local.set_ramp(i, down, decel=True)
    served = ArcosTwin(TwinAdapter(VelocityRobot(), (0.0, 0.0, 0.0)), sip_cycle=0.02, now=0.0)
    connect(served)
    t, worst = 0.0, [0.0, 0.0]
    for at, vel, rvel in [*sequence, (7.0, 0, 0)]:
        while t < at - 1e-9:
            t = round(t + 0.02, 9)
            local.advance(0.02)
            served.advance(t)
            served.handle(cmd(P.PULSE), t)
            (x, y, th), _ = local.read()
            sip = served.sip()
            worst[0] = max(worst[0], abs(sip.x - x / patrolbot.MM), abs(sip.y - y / patrolbot.MM))
            worst[1] = max(worst[1], abs(sip.th - th / P.ANGLE_CONV))
        local.command((vel * patrolbot.MM, math.radians(rvel)))
        served.handle(cmd(P.VEL, vel), t)
        served.handle(cmd(P.RVEL, rvel), t)
    assert worst[0] <= 1.0 and worst[1] <= 1.0, worst  # [mm], [4096ths of a turn]


def test_vel_ends_a_move_and_rvel_a_heading_servo_each_on_its_own_input(twin):
    connect(twin)
    twin.handle(cmd(P.MOVE, 1000), 0.0)
    twin.handle(cmd(P.HEAD, 90), 0.0)
    t = drive(twin, 0.5)
    twin.handle(cmd(P.VEL, 0), t)  # the MOVE ends; the heading servo goes on
    assert twin.twin.servos[0] is None and twin.twin.servos[1] is not None
    t = drive(twin, 4.0, t)
    assert math.degrees(twin.odometry()[2]) == pytest.approx(90, abs=0.5)
    twin.handle(cmd(P.ROTATE, 10), t)  # ROTATE is RVEL: the heading servo ends
    assert twin.twin.servos[1] is None and twin.twin.target[1] == pytest.approx(math.radians(10))


def test_position_commands_with_the_motors_off_are_dropped_and_enable_0_ends_the_servos(twin):
    for n in (0, 1, 2):
        twin.handle(cmd(n), 0.0)
    twin.handle(cmd(P.OPEN, 1), 0.0)
    for number in (P.MOVE, P.HEAD, P.DHEAD, P.DCHEAD):
        twin.handle(cmd(number, 100), 0.0)
    assert twin.counts["ignored_motors_off"] == 4 and twin.twin.servos == [None, None]
    twin.handle(cmd(P.ENABLE, 1), 0.0)
    twin.handle(cmd(P.MOVE, 100), 0.0)
    twin.handle(cmd(P.ENABLE, 0), 0.1)
    assert twin.twin.servos == [None, None]


def test_dhead_turns_from_the_heading_now_and_dchead_from_the_setpoint(twin):
    connect(twin)
    twin.handle(cmd(P.DHEAD, 30), 0.0)
    twin.handle(cmd(P.DCHEAD, 30), 0.0)  # the setpoint 30 moves to 60
    t = drive(twin, 5.0)
    assert math.degrees(twin.odometry()[2]) == pytest.approx(60, abs=0.5)
    assert twin.sip().control == round(math.radians(60) / P.ANGLE_CONV)
    twin.handle(cmd(P.HEAD, -170), t)  # the short way round, through 180
    drive(twin, 10.0, t)
    assert math.degrees(twin.odometry()[2]) == pytest.approx(-170, abs=0.5)


def test_setrvdir_limits_each_direction(twin):
    connect(twin)
    twin.handle(cmd(P.SETRVDIR, 20), 0.0)  # counter-clockwise at most 20 deg/s
    twin.handle(cmd(P.SETRVDIR, -1), 0.0)  # clockwise: 1 stands for 0
    twin.handle(cmd(P.RVEL, 50), 0.0)
    assert twin.twin.target[1] == pytest.approx(math.radians(20))
    twin.handle(cmd(P.RVEL, -50), 0.0)
    assert twin.twin.target[1] == 0.0


def test_seto_sim_set_pose_and_sim_reset(twin):
    connect(twin)
    twin.handle(Packet(P.SETO, struct.pack("<Bhhh", P.INTARG, 1000, -200, 90)), 0.0)  # MobileSim's form
    sip = sip_at(twin, 0.0)
    assert (sip.x, sip.y, sip.th) == (1000, -200 & 0x7FFF, 1024)  # y in 15 bits
    twin.handle(Packet(P.SIM_SET_POSE, struct.pack("<Biii", 0, 5000, 3000, 45)), 0.0)
    assert twin.twin.x[:3] == pytest.approx((5.0, 3.0, math.radians(45)))
    sip = sip_at(twin, 0.0)
    assert (sip.x, sip.y, sip.th) == (1000, -200 & 0x7FFF, 1024)  # the odometry does not see the jump
    twin.handle(cmd(P.SIM_RESET), 0.0)
    sip = sip_at(twin, 0.0)
    assert twin.twin.x[:3] == (0.0, 0.0, 0.0) and (sip.x, sip.y, sip.th) == (0, 0, 0)


def test_unmodelled_commands_are_counted_by_number_and_change_nothing(twin):
    connect(twin)
    twin.handle(cmd(P.VEL, 200), 0.0)
    for number in (P.SONAR, P.SONAR, 33, P.IOREQUEST):
        assert twin.handle(cmd(number, 1), 0.0) == []
    assert twin.unmodelled == {P.SONAR: 2, 33: 1, P.IOREQUEST: 1} and twin.twin.target == (0.2, 0.0)


# -- over TCP ---------------------------------------------------------------------------------

class Client:
    """A bare ARCOS client on a socket."""

    def __init__(self, port):
        self.sock = socket.create_connection(("127.0.0.1", port), timeout=2)
        self.rx = Receiver()

    def send(self, number, arg=None):
        self.sock.sendall(P.command(number, arg))

    def packets(self, duration):
        out, end = [], time.monotonic() + duration
        while time.monotonic() < end:
            self.sock.settimeout(max(0.01, end - time.monotonic()))
            try:
                data = self.sock.recv(4096)
            except TimeoutError:
                break
            if not data:
                break
            out += self.rx.feed(data, time.monotonic())
        return out

    def connect(self):
        for n in (0, 1, 2):
            self.send(n)
            assert self.packets(0.3)[0].id == n
        self.send(P.OPEN, 1)
        self.send(P.ENABLE, 1)


def wait_for(predicate, timeout):
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        if predicate():
            return time.monotonic()
        time.sleep(0.005)
    return None


@pytest.mark.serial
def test_over_tcp_sips_come_every_cycle(served):
    _twin, port, _ = served
    client = Client(port)
    client.connect()
    sips = [p for p in client.packets(1.0) if p.id in (P.SIP_STOPPED, P.SIP_MOVING)]
    assert 35 <= len(sips) <= 51  # 20 ms cycle, never a burst
    client.sock.close()
