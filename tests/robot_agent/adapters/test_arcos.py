"""The ARCOS adapter against the twin's ARCOS server over real TCP (and a pty for the serial path)."""

import contextlib
import math
import os
import socket
import threading
import time

import pytest

from hil.control import patrolbot
from hil.control.models import VelocityRobot
from hil.errors import ConfigError
from robot_agent.adapters.arcos import ArcosAdapter, ArcosError, ArcosUrl, Odometry, RobotLost
from robot_agent.adapters.base import check_adapter
from robot_agent.adapters.twin import TwinAdapter
from robot_agent.arcos import packets as P
from robot_agent.arcos.packets import Sip
from robot_agent.arcos.server import ArcosTwin, TwinServer
from tests.waiting import until


def url(port):
    return ArcosUrl.parse(f"arcos+tcp://127.0.0.1:{port}")


@pytest.fixture
def adapter(served):
    twin, port, _ = served
    a = ArcosAdapter.connect(url(port))
    yield a, twin
    a.close()


@pytest.mark.parametrize("text,parsed", [
    ("arcos+tcp://10.0.0.5", ArcosUrl("tcp", host="10.0.0.5", port=8101)),
    ("arcos+tcp://robot.local:9000", ArcosUrl("tcp", host="robot.local", port=9000)),
    ("arcos+serial:///dev/ttyUSB0", ArcosUrl("serial", device="/dev/ttyUSB0", baud=9600)),
    ("arcos+serial:///dev/ttyS1?baud=38400", ArcosUrl("serial", device="/dev/ttyS1", baud=38400)),
])
def test_urls(text, parsed):
    assert ArcosUrl.parse(text) == parsed


@pytest.mark.parametrize("text,named", [
    ("arcos+tcp://host:99999", "port"), ("arcos+tcp://", "HOST"), ("arcos+serial:///dev/ttyS0?baud=1234", "'1234'"),
    ("arcos+serial:///dev/ttyS0?parity=E", "DEVICE"), ("ftp://x", "twin"), ("arcos+tcp://h:1?x=1", "HOST"),
])
def test_bad_urls_are_refused_naming_the_value(text, named):
    with pytest.raises(ConfigError, match=named):
        ArcosUrl.parse(text)


def test_odometry_unwraps_the_15_bit_positions_and_the_heading():
    odo = Odometry()
    track = [(32700, 10, 4000), (32767, 0x7FF0, 4090), (50, 0x7F00, 20), (400, 0x7E00, -4090)]
    for x, y, th in track:
        odo.update(Sip(x, y, th, 0, 0))
    # x: +67, then +51 across the wrap, +350; y: down across zero; th: +90, +26 across 4096, -14 (-4090 is 6)
    assert (odo.x, odo.y, odo.th) == (32700 + 67 + 51 + 350, 10 - 26 - 240 - 256, 4000 + 90 + 26 - 14)


def test_the_adapter_connects_and_passes_the_conformance_checker(served):
    twin, port, _ = served
    a = ArcosAdapter.connect(url(port))
    assert a.identity == ("MobileSim", "Pioneer", "patrolbot-sh")
    assert a.sip_cycle == 0.02 and a.watchdog == 2.0
    assert a.limits() == pytest.approx((2.2, math.radians(150)))
    check_adapter(a)
    assert wait_for(lambda: not twin.open, 2.0)
    assert list(twin.received)[-4:] == [(P.VEL, 0), (P.RVEL, 0), (P.ENABLE, 0), (P.CLOSE, 1)]  # as ARIA closes


def test_poses_start_at_the_runs_initial_pose_and_follow_the_robot(adapter):
    a, twin = adapter
    a.reset((1.0, -2.0, math.radians(90)))
    q, nu = a.read()
    assert q == pytest.approx((1.0, -2.0, math.radians(90))) and nu == (0.0, 0.0)
    a.command((0.3, 0.0))
    assert wait_for(lambda: a.read()[1][0] > 0.29, 10.0)  # it has come up to speed
    (x, y, th), (v, _w) = a.read()
    (tx, ty, tth), (tv, _tw) = twin.twin.read()
    # the twin drives along its own x axis; the adapter places that along the run's heading (+y)
    # the SIP is up to a cycle (plus a loaded machine's delay) older than the twin's state
    assert x == pytest.approx(1.0 - ty, abs=0.03) and y == pytest.approx(-2.0 + tx, abs=0.03)
    assert v == pytest.approx(tv, abs=0.03) and th == pytest.approx(math.radians(90) + tth, abs=0.01)


def test_commands_are_rounded_clamped_counted_and_never_nan(adapter):
    a, twin = adapter
    a.command((0.2504, math.radians(10.4)))
    assert wait_for(lambda: twin.setpoint == [250, 10], 1.0)
    a.command((5.0, -100.0))
    assert wait_for(lambda: twin.setpoint == [2200, -150], 1.0) and a.counts["clamped"] == 2
    a.command((math.nan, math.inf))
    assert wait_for(lambda: twin.setpoint == [0, 0], 1.0) and a.counts["non_finite"] == 2


def test_the_refresh_keeps_the_robot_moving_through_a_5_s_gap(adapter):
    a, twin = adapter
    a.command((0.3, 0.0))
    end = time.monotonic() + 5.0
    while time.monotonic() < end:  # the robot agent samples; no command for 5 s
        a.read()
        time.sleep(0.02)
    assert twin.twin.target == (0.3, 0.0) and twin.counts["watchdog_stops"] == 0
    assert a.counts["refreshes"] >= 10


@pytest.mark.serial
def test_a_robot_agent_that_stops_sampling_lets_the_watchdog_stop_the_robot(adapter):
    a, twin = adapter
    a.command((0.3, 0.0))
    a.read()
    assert wait_for(lambda: twin.counts["watchdog_stops"] == 1, 4.0)
    assert twin.twin.target == (0.0, 0.0)


def test_a_silent_port_fails_the_handshake_within_about_7_s():
    with socket.create_server(("127.0.0.1", 0)) as listener:  # accepts (backlog) and never answers
        started = time.monotonic()
        with pytest.raises(ArcosError, match="no robot responding.*6 SYNCs unanswered"):
            ArcosAdapter.connect(url(listener.getsockname()[1]))
        assert 5.5 < time.monotonic() - started < 8.5


def test_nothing_listening_fails_at_once_with_a_clear_message():
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    with pytest.raises(ArcosError, match="cannot open"):
        ArcosAdapter.connect(url(port))


def test_a_busy_twin_refuses_the_second_client_clearly(adapter, served):
    with pytest.raises(ArcosError, match="refused the connection.*one client at a time"):
        ArcosAdapter.connect(url(served[1]))


def test_a_twin_that_stops_serving_makes_read_raise_robot_lost():
    twin = ArcosTwin(TwinAdapter(VelocityRobot(), (0.0, 0.0, 0.0)), sip_cycle=0.02)
    with serving(twin) as port:
        a = ArcosAdapter.connect(url(port))
        a.read()
    # the server closed the client's socket on its way out

    def lost():
        try:
            a.read()
        except RobotLost as exc:
            return exc
        return None

    assert "link failed" in str(until(lost, 10.0, "the link's failure"))
    assert a.fault()
    with pytest.raises(RobotLost):
        a.command((0.1, 0.0))
    a.close()


def test_the_robot_declines_runs_it_cannot_serve(adapter):
    from hil import scenarios

    a, _ = adapter
    lockstep = scenarios.load("ch5-lemniscate").runs[0]
    with pytest.raises(ConfigError, match="--clock realtime"):
        a.for_run(lockstep)
    torque = scenarios.load("ch4-circle", [("clock", "realtime")]).runs[0]
    with pytest.raises(ConfigError, match="velocity commands"):
        a.for_run(torque)
    realtime = scenarios.load("ch5-lemniscate", [("clock", "realtime")]).runs[0]
    assert a.for_run(realtime) is a


def test_a_sip_cycle_longer_than_dt_is_reported_at_the_start_of_a_run(caplog):
    from hil import scenarios

    twin = ArcosTwin(TwinAdapter(VelocityRobot(), (0.0, 0.0, 0.0)), sip_cycle=0.1)
    with serving(twin) as port:
        a = ArcosAdapter.connect(url(port))
        try:
            a.for_run(scenarios.load("ch5-lemniscate", [("clock", "realtime")]).runs[0])
        finally:
            a.close()
    assert "SIP cycle (100 ms) is longer than the run's dt (20 ms)" in caplog.text


@contextlib.contextmanager
def serving(twin, line=None):
    """Serve ``twin`` on a loopback port (yields the port), or on the near end ``line`` of a pty."""
    listener = None if line is not None else socket.create_server(("127.0.0.1", 0))
    server = TwinServer(twin, listener)
    if line is not None:
        server.attach(line)
    stop = threading.Event()
    thread = threading.Thread(target=server.run, args=(stop,), daemon=True)
    thread.start()
    try:
        yield listener.getsockname()[1] if listener else None
    finally:
        stop.set()
        thread.join(5)
        if listener:
            listener.close()


@pytest.fixture
def pty_twin():
    """The twin on a pty's near end: (ArcosTwin, the far end's path)."""
    near, far = os.openpty()
    twin = ArcosTwin(TwinAdapter(VelocityRobot(), (0.0, 0.0, 0.0)), sip_cycle=0.05)
    with serving(twin, near):
        yield twin, os.ttyname(far)
    os.close(near)
    os.close(far)


def test_over_a_serial_line_the_adapter_asks_for_38400_baud_and_switches(pty_twin):
    """The serial path through pyserial: a pty has no real baud rate, so this checks the sequence
    (HOSTBAUD 2 reaches the robot, the port is set to 38400, a packet read after the switch)."""
    twin, path = pty_twin
    a = ArcosAdapter.connect(ArcosUrl.parse(f"arcos+serial://{path}"))
    try:
        assert (P.HOSTBAUD, 2) in twin.received and a.link.baudrate == 38400
        a.command((0.2, 0.0))
        assert wait_for(lambda: twin.twin.target == (0.2, 0.0), 1.0)
    finally:
        a.close()
    assert wait_for(lambda: not twin.open, 1.0)


def test_a_robot_left_open_by_a_vanished_client_is_closed_and_reconnected(pty_twin):
    """ARIA's path: the first answer to SYNC0 is a SIP, so the client sends CLOSE and starts over."""
    twin, path = pty_twin
    keep = os.open(path, os.O_RDWR | os.O_NOCTTY)  # holds the line open, as a serial cable does
    try:
        first = ArcosAdapter.connect(ArcosUrl.parse(f"arcos+serial://{path}"))
        first._stop.set()  # the client dies: no CLOSE, its port just goes
        first._thread.join(2)
        first.link.close()
        assert twin.open
        second = ArcosAdapter.connect(ArcosUrl.parse(f"arcos+serial://{path}"))
        try:
            assert twin.open and (P.CLOSE, 1) in twin.received
            assert twin.counts["watchdog_stops"] == 0
        finally:
            second.close()
    finally:
        os.close(keep)


def wait_for(predicate, timeout):
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        if predicate():
            return True
        time.sleep(0.005)
    return False


def test_set_accelerations_sends_seta_and_setra_in_arcos_units(adapter):
    a, twin = adapter
    assert twin.accels == [[300, 300], [100, 100]]  # the PatrolBot's, from the start of the session
    a.set_accelerations((0.1, 0.2, math.radians(30), math.radians(40)))
    assert wait_for(lambda: twin.accels == [[100, 200], [30, 40]], 5)
    a.set_accelerations((1e3,) * 4)  # capped at CONFIG's tops, as ARIA caps them
    assert wait_for(lambda: twin.accels == [[patrolbot.ACCEL_TOPS[0]] * 2, [patrolbot.ACCEL_TOPS[1]] * 2], 5)


def test_a_run_with_arcos_sensing_gives_the_robot_its_accelerations(adapter):
    from hil.protocol.descriptor import RunDescriptor

    a, twin = adapter
    a.for_run(RunDescriptor.from_dict({"clock": "realtime", "sensing": "arcos", "accel": [0.5, 0.6, 1.0, 2.0]}))
    assert wait_for(lambda: twin.accels == [[500, 600], [round(math.degrees(1.0)), round(math.degrees(2.0))]], 5)
    a.for_run(RunDescriptor.from_dict({"clock": "realtime"}))  # an ideal run: the robot's own, from CONFIG
    assert wait_for(lambda: twin.accels == [[300, 300], [100, 100]], 5)


@contextlib.contextmanager
def late_first_answer(port: int, delay: float):
    """A TCP proxy to ``port`` that holds the robot's first answer back ``delay`` seconds (a loaded
    machine's late echo), then forwards everything at once; yields its own port."""
    listener = socket.create_server(("127.0.0.1", 0))
    stop = threading.Event()

    def pipe(src, dst, hold):
        first = True
        while not stop.is_set():
            try:
                data = src.recv(4096)
            except OSError:
                return
            if not data:
                return
            if first and hold:
                time.sleep(delay)
                first = False
            dst.sendall(data)

    def serve():
        client, _ = listener.accept()
        robot = socket.create_connection(("127.0.0.1", port))
        for src, dst, hold in ((client, robot, False), (robot, client, True)):
            threading.Thread(target=pipe, args=(src, dst, hold), daemon=True).start()

    threading.Thread(target=serve, daemon=True).start()
    try:
        yield listener.getsockname()[1]
    finally:
        stop.set()
        listener.close()


def test_a_late_first_echo_does_not_leave_the_handshake_one_answer_behind():
    """The first SYNC0's echo comes after SYNC_WAIT, so a second SYNC0 has gone out: two echoes then
    come for one expected. Taking them as answers to later SYNCs would keep the handshake one behind
    for its 50 tries (seen once on a loaded machine over a pty); it starts over on a clean line."""
    twin = ArcosTwin(TwinAdapter(VelocityRobot(), (0.0, 0.0, 0.0)), sip_cycle=0.05)
    with serving(twin) as port, late_first_answer(port, 1.3) as proxy:
        a = ArcosAdapter.connect(url(proxy))
        try:
            assert a.identity[0] == "MobileSim"
            a.command((0.2, 0.0))
            assert wait_for(lambda: twin.twin.target == (0.2, 0.0), 2.0)
        finally:
            a.close()
