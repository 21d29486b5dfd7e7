"""The control-plane messages (hil.protocol.control): their wire form, and the reason a malformed
one is refused."""

import msgpack
import pytest

from hil.protocol import control
from hil.protocol.control import (
    AgentsAnswer,
    Answer,
    ChangeRequest,
    ControllerChannelRequest,
    Decision,
    EStopRequest,
    OutcomeQuery,
    Prepare,
    RobotChannelRequest,
    RobotSummary,
    RunRequest,
)


def test_a_message_comes_back_from_its_wire_form_equal():
    for msg, kind in ((RunRequest(run=3, controller="hil/r/alive/controller/z", descriptor={"T": 2.0}), RunRequest),
                      (ChangeRequest(from_version=2, changes={"zeta": 0.5}, expires=12.5), RobotChannelRequest),
                      (OutcomeQuery(run=3, attempt="ab"), RobotChannelRequest),
                      (Prepare(run=3, step=10, attempt="ab", descriptor={}), ControllerChannelRequest),
                      (Decision(op="abort", run=3, attempt="ab"), ControllerChannelRequest),
                      (EStopRequest(by="me"), EStopRequest)):
        assert control.unpack(control.pack(msg), kind) == (msg, None)


def test_the_change_request_s_version_is_from_on_the_wire():
    wire = msgpack.unpackb(control.pack(ChangeRequest(from_version=4, changes={}, expires=1.0)))
    assert wire == {"op": "set", "from": 4, "changes": {}, "expires": 1.0}


@pytest.mark.parametrize("data, kind, reason", [
    (b"\xc1", RunRequest, "not msgpack"),
    (msgpack.packb([1, 2]), RunRequest, "must be a table"),
    (msgpack.packb({"run": 1, "controller": "c"}), RunRequest, "descriptor is required"),
    (msgpack.packb({"run": -1, "controller": "c", "descriptor": {}}), RunRequest, "run=-1 must be >= 0"),
    (msgpack.packb({"run": 1, "controller": "c", "descriptor": {}, "extra": 1}), RunRequest,
     "unknown message key 'extra'"),
    (msgpack.packb({"op": "drop", "run": 1}), RobotChannelRequest, "op"),
    (msgpack.packb({"op": "set", "from": 1, "changes": {}, "expires": "soon"}), RobotChannelRequest,
     "expires must be a finite number, got 'soon'"),
    (msgpack.packb({"op": "commit", "run": 1, "attempt": 5}), ControllerChannelRequest, "attempt must be a string"),
    (msgpack.packb({"by": "x" * 101}), EStopRequest, "by="),
])
def test_a_malformed_message_is_refused_with_its_reason(data, kind, reason):
    msg, why = control.unpack(data, kind)
    assert msg is None and reason in why


def test_a_robot_summary_needs_every_figure_the_controller_merges():
    figures = {"tx_sensor": 3, "sent": [0, 1, 2], "ise": 0.1, "max_err_first_half": 0.2, "max_err_second_half": 0.1,
               "max_heading_err_first_half": 0.1, "max_heading_err_second_half": 0.1, "l2_u": 1.0, "clamped": 0,
               "dropped": {}, "dropped_ticks": {}, "resent": 0, "phases": [], "netem": {}, "netem_phases": {},
               "wall_time_s": 1.0, "robot_link": {"packets": 3}}
    msg, why = control.unpack(msgpack.packb({"run": 1, "robot": figures}), RobotSummary)
    assert why is None and msg.robot.model_extra == {"robot_link": {"packets": 3}}
    del figures["netem_phases"]
    assert "robot.netem_phases is required" in control.unpack(msgpack.packb({"run": 1, "robot": figures}),
                                                              RobotSummary)[1]


def test_an_agents_answer_keeps_what_each_agent_says_of_itself():
    answer = AgentsAnswer(agents=[{"role": "robot", "id": "r1", "state": "running", "version": 2}])
    back, _ = control.unpack(control.pack(answer), AgentsAnswer)
    assert back.agents[0].model_dump()["version"] == 2
    assert control.unpack(control.pack(Answer(ok=False, error="no")), Answer)[0].error == "no"
