"""Heartbeats go only while the control loop makes progress (a Zenoh session in this process)."""

import json
import time

import zenoh

from controller_agent.process import Heartbeats
from hil.protocol.messages import HeartbeatMsg, decode


def test_heartbeats_stop_when_the_loop_stops_making_progress():
    conf = zenoh.Config()
    conf.insert_json5("listen/endpoints", json.dumps([]))
    conf.insert_json5("scouting/multicast/enabled", "false")
    with zenoh.open(conf) as session:
        got = []
        sub = session.declare_subscriber("hil/hb/heartbeat", lambda s: got.append(s.payload.to_bytes()))
        beats = Heartbeats(session, "hil/hb/heartbeat", 7)
        beats.start(0.02)
        end = time.monotonic() + 0.3
        while time.monotonic() < end:  # a loop that steps every 5 ms
            beats.progress()
            time.sleep(0.005)
        time.sleep(0.05)
        while_going = len(got)
        time.sleep(0.3)  # stuck: no progress
        after = len(got)
        beats.stop()
        sub.undeclare()
    assert while_going >= 5 and after == while_going, (while_going, after)
    assert [decode(b, HeartbeatMsg, 7)[0].seq for b in got] == list(range(len(got)))
