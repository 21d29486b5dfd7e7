"""The robot agent's channel queryable, ``hil/<id>/channel/robot``: the pair's point of contact
for ``hil channel`` and ``hil status``, and the coordinator of a live channel change
(hil.protocol.switching, DESIGN.md section 5).

- A read (no payload) is answered with this agent's status and its controllers' (relayed: the
  operator may reach only the robot's host).
- A ``ChangeRequest`` is placed at a step, prepared here and at the controller (``Prepare``), and
  committed if the controller agreed in time, else aborted (``Decision``); the answer says which.
- An ``OutcomeQuery`` (a controller that reached the change's step undecided) is answered at once.

Reads and changes are answered one at a time on a worker thread, so a change in progress holds
the next read; a malformed request gets an answer with its reason.
"""

from __future__ import annotations

import logging
import os
import queue
import threading
import time
from collections.abc import Callable

import zenoh

from hil.errors import ConfigError
from hil.protocol import keys
from hil.protocol.control import (
    AgentsAnswer,
    AgentStatus,
    Answer,
    ChangeRequest,
    Decision,
    OutcomeAnswer,
    OutcomeQuery,
    Prepare,
    RobotChannelRequest,
    pack,
    unpack,
)
from hil.transport.zenoh_session import answers
from robot_agent.runs import PREPARE_TIMEOUT, ActiveRun

log = logging.getLogger("hil.robot")
POLL = 0.2  # [s] how often the worker looks for its end
RELAY_TIMEOUT = 0.5  # [s] how long a read waits for the controllers' answers
Ask = Callable[[str, Prepare | Decision, float], str | None]  # (key, request, timeout) -> None if agreed, else why


def change(active: ActiveRun | None, request: ChangeRequest, now: float, ask: Ask) -> Answer:
    """Coordinate one live change of ``active``'s channel at monotonic time ``now`` [s]: place it,
    prepare it here and (``ask``) at the controller, decide, and tell the controller."""
    if active is None:
        return Answer(ok=False, error="no run in progress")
    if now > request.expires:
        return Answer(ok=False, error="the request expired before the robot agent read it")
    switch = active.switch
    old = switch.desc
    if request.from_version != old.version:
        return Answer(ok=False, error=f"version {old.version} is in force, not {request.from_version}")
    try:
        new = old.changed(request.changes)
    except ConfigError as exc:
        return Answer(ok=False, error=str(exc))
    attempt = os.urandom(6).hex()
    floor, lead = active.schedule()
    step, problem = switch.place(new, lead, floor, attempt, hold=active.clock is None)
    if problem:
        return Answer(ok=False, error=problem)
    if step >= old.steps:
        switch.decide(attempt, False)
        return Answer(ok=False, error=f"the run ends before step {step}, where the change would start")
    deadline = min(active.deadline(step), request.expires - 0.1)
    commands = active.transport.channels[active.agent.cmd_key]
    commands.add(new.version, new.channel("ca"))
    try:
        why = ask(active.controller_channel, Prepare(run=active.run, step=step, attempt=attempt,
                                                     descriptor=new.to_dict()), deadline - time.monotonic())
        if why is None and time.monotonic() >= deadline:
            why = "agreed too late"
    except Exception as exc:  # whatever happens, the attempt is decided here and now
        why = f"could not be asked ({exc})"
    switch.decide(attempt, why is None)
    commit = switch.outcome(attempt) is True
    if not commit:
        commands.discard(new.version)
    try:  # the controller asks for the decision if this does not reach it before step K
        told = ask(active.controller_channel,
                   Decision(op="commit" if commit else "abort", run=active.run, attempt=attempt), 1.0)
    except Exception as exc:
        told = f"could not be told ({exc})"
    if not commit:
        log.warning("channel change to version %d aborted: the controller agent %s", new.version, why)
        return Answer(ok=False, error=f"the controller agent {why}; nothing changed (version {old.version} "
                                      "is in force on both agents)")
    if told:
        log.warning("the controller agent %s the commit of version %d (it will ask at step %d)",
                    told, new.version, step)
    log.info("channel version %d from step %d (t = %.3f s): %s", new.version, step, step * old.dt, request.changes)
    return Answer(ok=True, version=new.version, step=step, t=step * old.dt)


class ChannelService:
    """The channel queryable of one robot agent.

    Parameters
    ----------
    session, robot_id : the agent's session and id
    info : this agent's status
    runs : the run in progress and the last one ended (whose decisions its controller may still ask)
    """

    def __init__(self, session: zenoh.Session, robot_id: str, info: Callable[[], AgentStatus],
                 runs: Callable[[], tuple[ActiveRun | None, ActiveRun | None]]):
        self.session, self.id, self.info, self.runs = session, robot_id, info, runs
        self.key = keys.channel(robot_id, "robot")
        self._requests: queue.Queue = queue.Queue()
        self._closing = threading.Event()
        self._queryable = session.declare_queryable(self.key, self._on_query)
        self._worker = threading.Thread(target=self._serve, name="hil-channel", daemon=True)
        self._worker.start()

    def _on_query(self, query: zenoh.Query) -> None:
        """Answer a controller's question about a decision at once; queue the rest for the worker."""
        if not query.payload:
            self._requests.put((query, None))
            return
        request, why = unpack(query.payload.to_bytes(), RobotChannelRequest)
        if isinstance(request, OutcomeQuery):
            run = next((r for r in self.runs() if r and r.run == request.run), None)
            query.reply(self.key, pack(OutcomeAnswer(outcome=run.switch.outcome(request.attempt) if run else None)))
            return
        self._requests.put((query, request or Answer(ok=False, error=f"not a channel request: {why}")))

    def _serve(self) -> None:
        while not self._closing.is_set():
            try:
                query, request = self._requests.get(timeout=POLL)
            except queue.Empty:
                continue
            try:
                answer = self._answer(request)
            except Exception as exc:  # never let a request kill the worker
                log.exception("channel request failed")
                answer = Answer(ok=False, error=f"internal error: {exc}")
            try:
                query.reply(self.key, pack(answer))
            except Exception as exc:  # the asker has gone
                log.debug("channel reply not sent: %s", exc)
            del query

    def _answer(self, request: ChangeRequest | Answer | None) -> AgentsAnswer | Answer:
        if request is None:
            return AgentsAnswer(agents=[self.info(), *self._controllers()])
        if isinstance(request, Answer):  # the refusal of a malformed request
            return request
        return change(self.runs()[0], request, time.monotonic(), self._ask)

    def _controllers(self) -> list[AgentStatus]:
        """The answers of this robot's controller agents (the asker may not reach them itself)."""
        found = answers(self.session, keys.channel(self.id, "controller/**"), timeout=RELAY_TIMEOUT)
        return [status for answer in found if (status := _status(answer)) is not None]

    def _ask(self, key: str, request: Prepare | Decision, timeout: float) -> str | None:
        """Send a request to the controller; None if it agreed, else why not."""
        if timeout <= 0:
            return "no time was left to ask it"
        for reply in self.session.get(key, payload=pack(request), timeout=timeout):
            if reply.ok is None:  # Zenoh's own error reply, e.g. a timeout
                assert reply.err is not None, "a reply is an answer or an error"
                why = reply.err.payload.to_bytes().decode(errors="replace")
                return f"did not answer within {timeout:.2f} s ({why})"
            answer, _ = unpack(reply.ok.payload.to_bytes(), Answer)
            if answer is None:
                return "gave a malformed answer"
            return None if answer.ok else f"refused: {answer.error}"
        return f"did not answer within {timeout:.2f} s"

    def close(self) -> None:
        self._closing.set()
        self._worker.join(timeout=2 * POLL + RELAY_TIMEOUT + PREPARE_TIMEOUT)
        self._queryable.undeclare()


def _status(answer: dict) -> AgentStatus | None:
    try:
        return AgentStatus.model_validate(answer)
    except ValueError:
        return None

