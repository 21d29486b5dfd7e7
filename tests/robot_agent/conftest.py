"""Fixtures of the robot agent's tests: the twin served over ARCOS on loopback TCP."""

import socket
import threading

import pytest

from hil.control.models import VelocityRobot
from robot_agent.adapters.twin import TwinAdapter
from robot_agent.arcos.server import ArcosTwin, TwinServer


@pytest.fixture
def served():
    """A twin served on a free loopback port, on its own thread: (ArcosTwin, port, server)."""
    twin = ArcosTwin(TwinAdapter(VelocityRobot(), (0.0, 0.0, 0.0)), sip_cycle=0.02, watchdog=2.0)
    listener = socket.create_server(("127.0.0.1", 0))
    server = TwinServer(twin, listener)
    stop = threading.Event()
    thread = threading.Thread(target=server.run, args=(stop,), daemon=True)
    thread.start()
    yield twin, listener.getsockname()[1], server
    stop.set()
    thread.join(5)
    listener.close()
