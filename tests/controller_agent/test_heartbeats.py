"""Heartbeats go only while the control loop makes progress (controller_agent.heartbeats)."""

import zenoh

from controller_agent.heartbeats import Heartbeats
from hil.protocol.messages import HeartbeatMsg, decode
from tests.waiting import until


def test_a_heartbeat_goes_only_after_progress_and_they_are_numbered():
    beats, sent = Heartbeats(None, "hil/hb/heartbeat", 7), []
    assert not beats.beat(sent.append)  # no step begun yet
    beats.progress()
    beats.progress()
    assert beats.beat(sent.append) and not beats.beat(sent.append)  # stuck since: no more
    beats.progress()
    assert beats.beat(sent.append)
    assert [decode(b, HeartbeatMsg, 7)[0].seq for b in sent] == [0, 1] and beats.sent == 2


def test_the_heartbeat_thread_puts_them_on_its_key():
    conf = zenoh.Config()
    conf.insert_json5("listen/endpoints", "[]")
    conf.insert_json5("scouting/multicast/enabled", "false")
    with zenoh.open(conf) as session:
        got = []
        sub = session.declare_subscriber("hil/hb/heartbeat", lambda s: got.append(s.payload.to_bytes()))
        beats = Heartbeats(session, "hil/hb/heartbeat", 7)
        beats.start(0.01)
        beats.progress()
        until(lambda: got, 10, "a heartbeat")
        beats.stop()
        sub.undeclare()
    assert decode(got[0], HeartbeatMsg, 7)[0].seq == 0 and beats.sent == len(got) == 1
