"""The control plane: the queries and answers between the agents and the operator's commands, and
the figures they publish at the end of a run (DESIGN.md sections 4, 5 and 9).

Each is a msgpack map, validated on receipt like the channel messages (hil.protocol.messages):
``unpack(data, Type)`` gives (message, None) or (None, the reason), never an exception, so a
malformed request is refused with its reason and a malformed answer is dropped.

| key (hil.protocol.keys) | request | answer |
| --- | --- | --- |
| ``run`` | ``RunRequest`` | ``RunAccepted``, or a Zenoh error reply ``refused: <why>`` |
| ``channel/robot`` | none (read), ``ChangeRequest``, ``OutcomeQuery`` | ``AgentsAnswer``, ``Answer``, ``OutcomeAnswer`` |
| ``channel/controller/<zid>`` | none (read), ``Prepare``, ``Decision`` | the agent's ``AgentStatus``, ``Answer`` |
| ``estop`` | ``EStopRequest`` | ``EStopAnswer`` |
| ``telemetry/summary`` | ``RobotSummary`` or ``RunEnded`` (robot agent), ``FollowerSummary`` (fleet host) | |
| ``telemetry/figures`` | ``RunFigures`` (controller agent) | |
| ``telemetry/trace`` | ``TraceBatch`` (robot agent, during a run) | |
| ``telemetry/descriptor`` | ``RunDescribed`` (controller agent, as a run or a version starts) | |
| ``history`` (fleets) | ``HistoryQuery`` | the group's states (hil.protocol.messages.AgentStatesMsg) |
| ``telemetry/fleet`` (fleets) | ``FleetRecord`` (the launcher) | |
"""  # noqa: E501  (a table's rows)

from __future__ import annotations

from typing import Annotated, Any, Literal, TypeVar

import msgpack
from pydantic import BaseModel, ConfigDict, Field, TypeAdapter, ValidationError, model_validator

from hil.protocol.validation import Flag, Integer, Model, Number, Text, Vector2, Vector3, config_error

M = TypeVar("M")


class Message(Model):
    """A control-plane message: strict, no unknown fields."""


class RunRequest(Message):
    """Controller to robot agent: run ``descriptor`` (a RunDescriptor's plain data) as run ``run``;
    ``controller`` is the key of the asking controller's liveliness token."""

    run: Integer = Field(ge=0)
    controller: Text
    descriptor: dict


class RunAccepted(Message):
    """The robot agent is ready for the run; its safety timeout [s] paces the heartbeats."""

    safety_timeout: Number = Field(gt=0)


class ChangeRequest(Message):
    """Operator to robot agent: change the running pair's channel from version ``from_version``
    (hil.protocol.switching); ``expires`` is on the robot agent's monotonic clock [s]."""

    model_config = ConfigDict(populate_by_name=True)

    op: Literal["set"] = "set"
    from_version: Integer = Field(alias="from", ge=1)
    changes: dict
    expires: Number


class OutcomeQuery(Message):
    """Controller to robot agent: the decision on change ``attempt`` of run ``run``."""

    op: Literal["outcome"] = "outcome"
    run: Integer
    attempt: Text


class Prepare(Message):
    """Robot agent to controller: prepare ``descriptor`` (the next version) for ``step``."""

    op: Literal["prepare"] = "prepare"
    run: Integer
    step: Integer = Field(ge=0)
    attempt: Text
    descriptor: dict


class Decision(Message):
    """Robot agent to controller: commit or abort the prepared ``attempt``."""

    op: Literal["commit", "abort"]
    run: Integer
    attempt: Text


RobotChannelRequest = Annotated[ChangeRequest | OutcomeQuery, Field(discriminator="op")]
ControllerChannelRequest = Annotated[Prepare | Decision, Field(discriminator="op")]


class Answer(Message):
    """The outcome of a request: ``ok``, or why not; a committed change says its version and step."""

    ok: Flag
    error: Text | None = None
    version: Integer | None = None
    step: Integer | None = None
    t: Number | None = None


class OutcomeAnswer(Message):
    """The robot agent's decision on an attempt: True (commit), False (abort), None (not decided,
    or not known)."""

    ok: Flag = True
    outcome: Flag | None


class AgentStatus(BaseModel):
    """An agent's state for ``hil channel show`` and ``hil status``: the keys every answer has;
    the rest (the run, its version and step, the robot's input, the last run's figures) depend on
    the role and the state, and are passed through as given (docs/runtime.md)."""

    model_config = ConfigDict(extra="allow", frozen=True)

    role: Literal["robot", "controller"]
    id: Text
    state: Text
    zid: Text | None = None


class AgentsAnswer(Message):
    """The robot agent's answer to a read: itself, then the controllers it reached."""

    ok: Flag = True
    agents: list[AgentStatus]


class EStopRequest(Message):
    """Operator to robot agent: stop now and refuse runs, or ``release``."""

    by: Text = Field("hil estop", max_length=100)
    release: Flag = False


class EStopAnswer(Message):
    """Whether the robot is stopped (or released), in a sentence."""

    ok: Flag
    stopped: Flag | None = None
    message: Text


class Counts(BaseModel):
    """Dropped messages by reason (hil.protocol.messages)."""

    model_config = ConfigDict(extra="allow", frozen=True)


class RobotFigures(BaseModel):
    """The robot agent's figures of a run (robot_agent.agent.RobotAgent.summary, plus what the
    process adds); the controller agent merges them with its own (hil.control.metrics)."""

    model_config = ConfigDict(extra="allow", frozen=True)

    tx_sensor: Integer
    sent: list[int]
    ise: Number | None
    max_err_first_half: Number | None
    max_err_second_half: Number | None
    max_heading_err_first_half: Number | None
    max_heading_err_second_half: Number | None
    l2_u: Number | None
    clamped: Integer
    dropped: dict[str, int]
    dropped_ticks: dict[str, int]
    resent: Integer
    phases: list[dict]
    netem: dict
    netem_phases: dict[str, dict]
    wall_time_s: Number
    margin_held_back: Number = 0.0


class RobotSummary(Message):
    """Robot agent, at the end of run ``run``: its figures."""

    run: Integer
    robot: RobotFigures


class RunEnded(Message):
    """Robot agent: it ended run ``run`` itself (a lost controller, an e-stop, a lost robot)."""

    run: Integer
    error: Text = Field(max_length=500)


class RunFigures(Message):
    """Controller agent, at the end of run ``run``: the run's merged figures (docs/metrics.md) and
    its own side's summary (controller_agent.agent.ControllerAgent.summary, drops included), from
    which ``hil report`` recomputes the figures."""

    run: Integer
    figures: dict
    controller: dict | None = None


class TraceBatch(Message):
    """Robot agent, during run ``run``: steps ``k0`` .. ``k0 + len(t) - 1`` of its trace
    (robot_agent.agent.RobotTrace): sample time t [s], the robot's pose q and the reference's
    q_ref (x [m], y [m], theta [rad]), the input u held over the step (as applied, clamped)."""

    run: Integer
    k0: Integer = Field(ge=0)
    t: list[Number]
    q: list[Vector3]
    q_ref: list[Vector3]
    u: list[Vector2]

    @model_validator(mode="after")
    def _same_lengths(self) -> TraceBatch:
        if not len(self.t) == len(self.q) == len(self.q_ref) == len(self.u):
            raise ValueError("t, q, q_ref and u must have the same length")
        return self


class RunDescribed(Message):
    """Controller agent: run ``run`` is under ``descriptor`` (a RunDescriptor's plain data) from
    step ``start_step`` on (version 1 from 0 as the run starts; each live change's version); the
    first also says which scenario the run is of (for the table a report prints)."""

    run: Integer
    start_step: Integer = Field(ge=0)
    descriptor: dict
    scenario: dict = Field(default_factory=dict)  # name, title, source, table and this run's thesis figures


class FollowerSummary(Message):
    """A fleet host, at the end of run ``run``: one follower's figures and its in-links'."""

    fleet: Text
    run: Integer
    agent: dict
    links: list[dict]
    dropped: dict[str, int]


class FleetRecord(Message):
    """The fleet launcher (``hil fleet run``): fleet ``fleet`` runs scenario ``scenario`` with the
    command line's changes (``overrides`` as (key, value), ``mode``, ``zetas``) on ``processes``
    hosts; ``tags`` are its runs' message tags (hil.consensus.process.run_tag), ``dt`` their sampling
    periods [s] and ``steps`` their lengths in steps. Published as the runs
    start, and again with every run's ``figures`` when they are all in (for recordings)."""

    fleet: Text
    scenario: Text
    overrides: list[Annotated[tuple[Text, Any], Field(strict=False)]] = Field(default_factory=list)
    mode: Text | None = None
    zetas: list[Number] | None = None
    processes: Integer = Field(ge=1)
    tags: list[Integer]
    dt: list[Number]
    steps: list[Integer]
    figures: list[dict] | None = None


class HistoryQuery(Message):
    """A fleet host to the others: their agents' states of step ``k`` (a late subscriber's recovery)."""

    k: Integer = Field(ge=0)


def pack(msg: BaseModel) -> bytes:
    """The msgpack wire form of a control-plane message."""
    return msgpack.packb(msg.model_dump(by_alias=True, mode="json"))


def unpack(data: bytes | None, kind: Any) -> tuple[Any, str | None]:
    """(message, None) if ``data`` is a valid ``kind`` (a model or an annotated union of them),
    else (None, why not)."""
    try:
        obj = msgpack.unpackb(data or b"", raw=False)
    except Exception:  # msgpack raises several unrelated types on garbage
        return None, "not msgpack"
    try:
        return _adapter(kind).validate_python(obj), None
    except ValidationError as exc:
        model = kind if isinstance(kind, type) else None
        return None, str(config_error(exc, model, "message"))


_ADAPTERS: dict[Any, TypeAdapter] = {}


def _adapter(kind: Any) -> TypeAdapter:
    if kind not in _ADAPTERS:
        _ADAPTERS[kind] = TypeAdapter(kind)
    return _ADAPTERS[kind]
