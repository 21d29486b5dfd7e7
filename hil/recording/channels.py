"""What a recording holds, channel by channel (docs/recording.md).

Raw channels: each key a robot id's agents publish on (``hil/<id>/state``, ``.../cmd``, ...) is a
channel of its own, named by the key, its payloads as sent (message encoding ``msgpack``), with a
JSON Schema of the message named ``hil.<Type>``. Derived channels carry Foxglove's well-known
messages (protobuf), so that Foxglove shows a run without custom code:

| topic | schema | what |
| --- | --- | --- |
| ``/<id>/pose`` | ``foxglove.PoseInFrame`` | the robot's pose (frame ``world``), every step |
| ``/<id>/reference`` | ``foxglove.PoseInFrame`` | the reference pose, every step |
| ``/<id>/tracking_error`` | ``foxglove.Vector3`` | x: e_x [m], y: e_y [m], z: e_theta [rad], every step |
| ``/<id>/input`` | ``foxglove.Vector2`` | the input applied over the step (v [m/s], w [rad/s]; or torques [N m]) |
| ``/<id>/usage`` | ``foxglove.Vector2`` | x: sensor, y: actuator channel usage so far [%] (5.38) |
| ``/<id>/events`` | ``foxglove.Log`` | one line per state and command sent (the triggers' events) |

A fleet's recording has the raw channels of its agents' states and summaries and its launcher's
``FleetRecord``, and one derived ``/<fleet>-<agent>/pose`` (``foxglove.PoseInFrame``) per agent.
"""

from __future__ import annotations

import json
from dataclasses import fields
from typing import Any

from foxglove import messages as fox
from pydantic import TypeAdapter

from hil.protocol import messages
from hil.protocol.control import (
    FleetRecord,
    FollowerSummary,
    RobotSummary,
    RunDescribed,
    RunEnded,
    RunFigures,
    TraceBatch,
)

ENCODING = "msgpack"
# a raw key's part after ``hil/<id>/`` -> (schema name, the type it carries)
RAW: dict[str, tuple[str, Any]] = {
    "state": ("hil.StateMsg", messages.StateMsg),
    "cmd": ("hil.CommandMsg", messages.CommandMsg),
    "state/tick": ("hil.TickMsg", messages.TickMsg),
    "cmd/tick": ("hil.TickMsg", messages.TickMsg),
    "heartbeat": ("hil.HeartbeatMsg", messages.HeartbeatMsg),
    "telemetry/summary": ("hil.RobotSummary", RobotSummary | RunEnded),
    "telemetry/figures": ("hil.RunFigures", RunFigures),
    "telemetry/trace": ("hil.TraceBatch", TraceBatch),
    "telemetry/descriptor": ("hil.RunDescribed", RunDescribed),
}
# a fleet's keys (``hil/<fleet>-<agent>/...`` and ``hil/<fleet>/telemetry/fleet``)
FLEET: dict[str, tuple[str, Any]] = {
    "states": ("hil.AgentStatesMsg", messages.AgentStatesMsg),
    "telemetry/summary": ("hil.FollowerSummary", FollowerSummary),
    "telemetry/fleet": ("hil.FleetRecord", FleetRecord),
}
# derived topic's last part -> its Foxglove message type
DERIVED: dict[str, Any] = {
    "pose": fox.PoseInFrame, "reference": fox.PoseInFrame, "tracking_error": fox.Vector3,
    "input": fox.Vector2, "usage": fox.Vector2, "events": fox.Log,
}


def kind(key: str) -> str:
    """A raw key's part after ``hil/<id>/`` (``state``, ``telemetry/trace``, ...)."""
    return key.split("/", 2)[2] if key.count("/") >= 2 else key


def raw_schema(key: str, fleet: bool = False) -> tuple[str, bytes]:
    """(schema name, JSON Schema) of what key ``key`` carries (of a fleet: ``fleet``); an unknown key
    gets ``hil.Unknown``, which allows anything."""
    name, carried = (FLEET if fleet else RAW).get(kind(key), ("hil.Unknown", None))
    if carried is None:
        schema: dict = {"title": name}
    elif carried in messages.WIRE_TYPES:
        schema = _wire_schema(carried)
    else:
        schema = TypeAdapter(carried).json_schema()
    return name, json.dumps(schema, sort_keys=True).encode()


def _wire_schema(carried: type) -> dict:
    """The JSON Schema of a channel message's wire form (hil.protocol.messages.encode)."""
    body = TypeAdapter(carried).json_schema()
    props = {k: v for k, v in body["properties"].items() if k != "version"}
    names = [f.name for f in fields(carried) if f.name != "version"]
    if carried in messages.FOLDS_TICK:  # optional: the lockstep hand-over folded into the message
        props["tick"] = {"type": "integer", "minimum": 0}
    return {"title": carried.__name__, "type": "object",
            "properties": {"v": {"const": messages.SCHEMA_VERSION}, "type": {"const": messages.WIRE_TYPES[carried]},
                           "run": {"type": "integer"}, **props},
            "required": ["v", "type", "run", *names], "additionalProperties": False}


def derived_topic(robot_id: str, name: str) -> str:
    return f"/{robot_id}/{name}"


def derived_schema(topic: str):
    """The Foxglove schema (protobuf) of a derived topic, by its last part."""
    return DERIVED[topic.rsplit("/", 1)[-1]].get_schema()
