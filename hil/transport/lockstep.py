"""The lockstep schedule, written once: what each agent does in step k, and where it waits for the
other (DESIGN.md section 6).

Step k (t = k dt) of a run:

1. each side begins the step (``begin(k)``: a committed channel change starts here; the runtime
   also checks its peer and the e-stop);
2. the robot samples and maybe sends a state (``sense(k)``), then hands over: ``HandOver(k, n)``
   says its phase of step k is done after it sent channel messages 0 .. n - 1; then it writes the
   sample to its trace (``record(k)``), which sends nothing, while the controller goes on;
3. the controller waits for that hand-over and those messages (``Await(k)``), takes the states
   due, updates and maybe sends a command (``receive(k)``), and hands over in turn; then it advances
   its compensator or predictor over dt and samples its next update's reference (``advance(k)``),
   which sends nothing, while the robot goes on;
4. the robot waits for the controller's hand-over and its messages, applies the commands due and
   lets dt pass (``actuate(k)``).

``robot_side`` and ``controller_side`` are that schedule as generators that yield at their
hand-overs and waits; ``in_process`` runs both in one thread (``hil sim``), ``over`` runs one
against a peer over the network (the agents; ``TickPeer`` over Zenoh ticks). A message's arrival
time in lockstep is its virtual send time, so both give the same numbers.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator
from typing import Protocol


# The two events are plain classes, not dataclasses: a step makes four, and compiled code builds a
# plain class in C, where a dataclass's generated __init__ runs as Python.
class HandOver:
    """This side's phase of step ``k`` is done; it has sent channel messages 0 .. ``sent`` - 1."""

    __slots__ = ("k", "sent")

    def __init__(self, k: int, sent: int) -> None:
        self.k, self.sent = k, sent

    def __eq__(self, other: object) -> bool:
        return isinstance(other, HandOver) and (self.k, self.sent) == (other.k, other.sent)

    def __repr__(self) -> str:
        return f"HandOver(k={self.k}, sent={self.sent})"


class Await:
    """This side goes on once the peer's phase of step ``k``, and its messages, are in."""

    __slots__ = ("k",)

    def __init__(self, k: int) -> None:
        self.k = k

    def __eq__(self, other: object) -> bool:
        return isinstance(other, Await) and self.k == other.k

    def __repr__(self) -> str:
        return f"Await(k={self.k})"


Event = HandOver | Await


class RobotSteps(Protocol):
    """The robot agent's phases (robot_agent.agent.RobotAgent)."""

    seq: int

    def sense(self, k: int) -> None: ...

    def record(self, k: int) -> None: ...

    def actuate(self, k: int) -> None: ...


class ControllerSteps(Protocol):
    """The controller agent's phases (controller_agent.agent.ControllerAgent)."""

    seq: int

    def receive(self, k: int) -> None: ...

    def advance(self, k: int) -> None: ...


def robot_side(agent: RobotSteps, steps: int, begin: Callable[[int], None] | None) -> Iterator[Event]:
    """The robot's part of ``steps`` lockstep steps (``begin``: None if a step begins with nothing)."""
    for k in range(steps):
        if begin is not None:
            begin(k)
        agent.sense(k)
        sent = agent.seq
        yield HandOver(k, sent)
        agent.record(k)
        _sent_nothing_since(agent.seq, sent, "robot", k)
        yield Await(k)
        agent.actuate(k)


def controller_side(agent: ControllerSteps, steps: int, begin: Callable[[int], None] | None) -> Iterator[Event]:
    """The controller's part of ``steps`` lockstep steps (``begin`` as in ``robot_side``)."""
    for k in range(steps):
        if begin is not None:
            begin(k)
        yield Await(k)
        agent.receive(k)
        sent = agent.seq
        yield HandOver(k, sent)
        agent.advance(k)
        _sent_nothing_since(agent.seq, sent, "controller", k)


def _sent_nothing_since(seq: int, sent: int, side: str, k: int) -> None:
    """RuntimeError if ``side`` (now at sequence number ``seq``) sent after its hand-over of step k,
    which counted ``sent`` messages: what runs after a hand-over must send nothing."""
    if seq != sent:
        raise RuntimeError(f"lockstep: the {side} sent after its hand-over of step {k}")


def in_process(robot: Iterator[Event], controller: Iterator[Event]) -> None:
    """Both sides in one thread: each runs until it waits for a hand-over the other has not made."""
    sides, handed = (robot, controller), [-1, -1]
    blocked: list[Await | None] = [None, None]
    live, current = [True, True], 0
    while any(live):
        other = 1 - current
        event = blocked[current] or next(sides[current], None)
        blocked[current] = None
        if event is None:
            live[current], current = False, other
        elif isinstance(event, HandOver):
            handed[current] = event.k
        elif handed[other] < event.k:
            waiting = blocked[other]
            stuck = waiting is not None and handed[current] < waiting.k
            if stuck or not live[other]:
                raise RuntimeError(f"lockstep: step {event.k} waits for a side that cannot hand over")
            blocked[current], current = event, other


class Peer(Protocol):
    """The other side of a distributed lockstep run."""

    def hand_over(self, event: HandOver) -> None:
        """Tell the peer this side's phase of step k is done."""

    def wait(self, event: Await) -> None:
        """Return once the peer's phase of step k and its messages are in; raise if it is lost."""


def over(side: Iterator[Event], peer: Peer) -> None:
    """Run one side against its peer over the network."""
    for event in side:
        if isinstance(event, HandOver):
            peer.hand_over(event)
        else:
            peer.wait(event)
