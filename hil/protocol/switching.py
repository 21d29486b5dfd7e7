"""Live channel switching at one agent (DESIGN.md section 5).

A run starts under version 1 of its descriptor. A change is version v + 1, and takes effect at a
step boundary K on both agents or on neither:

1. the robot agent, the authority on the step, picks K ahead of its current step and prepares the
   change here (``prepare``);
2. it asks the controller agent to prepare the same change for the same K, which the controller
   refuses if it has already begun step K;
3. it decides: commit if the controller acknowledged in time, abort otherwise, and tells the
   controller (``decide`` on both sides); a controller that reaches K undecided asks it.

Each agent calls ``boundary(k)`` before step k. A change prepared for k is applied there if it is
committed and dropped if it is aborted; while it is undecided the agent waits, so neither side can
begin step K under a version the other does not use. The version in force is stamped in every
channel message.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable
from dataclasses import dataclass

from hil.protocol.descriptor import RunDescriptor

WAIT_SLICE = 0.1  # [s] how often an undecided wait looks at the peer's liveliness


class SwitchStalled(Exception):
    """A change prepared for this step stayed undecided (the deciding agent is gone)."""


@dataclass
class Phase:
    """A configuration version in force from step ``start`` on."""

    version: int
    start: int
    desc: RunDescriptor


@dataclass
class Pending:
    """A prepared change: version ``desc.version`` from step ``step``, one attempt (its id);
    decided is None until known."""

    desc: RunDescriptor
    step: int
    attempt: str
    decided: bool | None = None
    hold: bool = False  # no step begins here until it is decided (the robot in lockstep)


class ChannelSwitch:
    """One run's configuration versions at one agent: the phases so far and a prepared change.

    Each attempt at a change has its own id, so a failed attempt at version v leaves v free for
    the next one, and a decision only ever applies to the attempt it names.
    """

    def __init__(self, desc: RunDescriptor):
        self.phases = [Phase(desc.version, 0, desc)]
        self.step = 0  # the step begun last
        self.pending: Pending | None = None
        self._outcomes: dict[str, bool] = {}  # attempt id -> committed
        self._cond = threading.Condition()

    @property
    def desc(self) -> RunDescriptor:
        """The version in force."""
        return self.phases[-1].desc

    def place(self, new: RunDescriptor, lead: int, floor: int, attempt: str,
              hold: bool = False) -> tuple[int, str | None]:
        """The robot agent's side: prepare ``new`` for step K = max(floor, the step begun) + lead,
        chosen under the lock so that the loop cannot move meanwhile; (K, None or why not).

        With ``hold`` no step begins here until it is decided: in lockstep the robot agent holds
        still, so that the controller, at most one step ahead of it, cannot begin K meanwhile."""
        with self._cond:
            step = max(floor, self.step) + lead
            return step, self._prepare(new, step, attempt, hold)

    def prepare(self, new: RunDescriptor, step: int, attempt: str) -> str | None:
        """The controller agent's side: hold ``new`` for step ``step`` until decided; None, or why not."""
        with self._cond:
            return self._prepare(new, step, attempt, False)

    def _prepare(self, new: RunDescriptor, step: int, attempt: str, hold: bool) -> str | None:
        current = self.desc.version
        if new.version != current + 1:
            return f"version {new.version} does not follow version {current}, in force here"
        if attempt in self._outcomes:
            return f"attempt {attempt} was already {'committed' if self._outcomes[attempt] else 'aborted'}"
        if self.pending:
            return f"version {self.pending.desc.version} is being switched to"
        if step <= self.step:
            return f"step {step} has begun here (at step {self.step})"
        self.pending = Pending(new, step, attempt, hold=hold)
        return None

    def decide(self, attempt: str, commit: bool) -> bool:
        """Commit or abort ``attempt``; True if it was the change prepared here and undecided.
        An abort that comes before its prepare is remembered, and the prepare then refused."""
        with self._cond:
            self._outcomes.setdefault(attempt, commit)
            p = self.pending
            if p is None or p.attempt != attempt or p.decided is not None:
                return False
            p.decided = commit
            if not commit:
                self.pending = None
            self._cond.notify_all()
            return True

    def outcome(self, attempt: str) -> bool | None:
        """True (committed), False (aborted) or None (undecided or unknown here)."""
        with self._cond:
            return self._outcomes.get(attempt)

    def boundary(self, k: int, alive: Callable[[], bool] = lambda: True, timeout: float = 10.0,
                 ask: Callable[[str], bool | None] | None = None) -> RunDescriptor | None:
        """Begin step k: the new descriptor if a change takes effect at k, else None.

        Waits while a change prepared for k is undecided, asking ``ask(attempt)`` (the deciding
        agent) every WAIT_SLICE; SwitchStalled if the peer goes or ``timeout`` [s] passes."""
        deadline = time.monotonic() + timeout
        while True:
            with self._cond:
                self.step = k
                p = self.pending
                if not (p and (p.step <= k or p.hold) and p.decided is None):
                    if p and p.decided and p.step <= k:
                        self.pending = None
                        self.phases.append(Phase(p.desc.version, k, p.desc))
                        return p.desc
                    return None
                if not alive() or time.monotonic() > deadline:
                    raise SwitchStalled(f"version {p.desc.version}, prepared for step {p.step}, was never decided")
                self._cond.wait(WAIT_SLICE)
                undecided = self.pending is p and p.decided is None
            if undecided and ask and (answer := ask(p.attempt)) is not None:
                self.decide(p.attempt, answer)

    def info(self) -> dict:
        """The version in force (and its descriptor), since when, the step, and any prepared change,
        as plain data."""
        with self._cond:
            p = self.pending
            return {"version": self.desc.version, "since_step": self.phases[-1].start, "step": self.step,
                    "config": self.desc.channel_config(), "descriptor": self.desc.to_dict(),
                    "pending": None if p is None else {"version": p.desc.version, "step": p.step}}
