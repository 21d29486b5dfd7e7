"""Fleets over Zenoh: hosts of agents (``hil fleet host``) and the launcher (``hil fleet run``).

A host runs the agents it is given (a group: ``leader``, ``f1`` .. ``fN`` of fleet ``F``), for
every run of the scenario, in the lockstep schedule of ``hil.consensus.fleet`` over one Zenoh
session, its followers stepped together (``hil.consensus.array``). At step k it puts its agents'
states k in one msgpack ``AgentStatesMsg`` on ``hil/<group>/states``, the group named by its agents
(``F-leader+f1..f499``, hil.protocol.keys.fleet_group: under access control a host may put on its
own group's key only, so a key vouches for the agents whose states it carries). It then waits for
state k of every agent its followers listen to, passes them through their links' netem and steps.
Since state k depends only on what came before step k, any split of the agents over processes
gives the numbers of ``hil sim``. States that have not come after 0.5 s are asked for from
their groups' histories (``hil/<group>/history``; every group's before any message of theirs has
come), so that a subscription declared late loses nothing. Before each run every host waits
until every agent of the run has been in a group whose liveliness token
``hil/<group>/alive/run<N>`` was up; after it, each follower's figures go to
``hil/F-<agent>/telemetry/summary``, and the host keeps answering history queries until every
agent's group has had its ``alive/end<N>`` token up (one token per host: with one per agent, a
host of 500 agents once left with the last 197 of its end tokens never seen by the other host).
A message's ``run`` is a digest of the run's number and configuration: hosts started with
different options drop each other's states ("other run", counted and logged once) instead of
mixing them; a key that names no group of the run's agents is an "unknown sender".
"""

from __future__ import annotations

import hashlib
import logging
import subprocess
import sys
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
import zenoh

from hil.consensus.array import FollowerArray, leader_column
from hil.consensus.fleet import LEADER, FleetRun, figures, follower_id, leader_path
from hil.protocol import keys, messages
from hil.protocol.control import FleetRecord, FollowerSummary, HistoryQuery, pack, unpack
from hil.protocol.messages import AgentStatesMsg
from hil.transport.zenoh_session import close_session, matched, open_session

log = logging.getLogger("hil.fleet")
ASK_AFTER = 0.5  # s without an expected state before asking its sender's history


class FleetFailed(Exception):
    """A fleet run could not go on (an agent silent beyond the timeout)."""


def run_tag(run: FleetRun, number: int) -> int:
    """The ``run`` field of a run's messages: its number and a digest of its configuration, so
    that hosts started with different options, or a stale host, never mix their states."""
    digest = hashlib.sha256(f"{number}:{run!r}".encode()).digest()
    return int.from_bytes(digest[:6], "big")


def agent_ids(run: FleetRun) -> list[str]:
    """Every agent of a run: the leader, then the followers."""
    return [LEADER] + [follower_id(i) for i in range(run.graph.size)]


def agent_ids_order(agent: str) -> int:
    """An agent's place in ``agent_ids``."""
    return keys.follower_number(agent) or 0


class Roll:
    """Every liveliness token of a fleet that has ever been up, by tag and agent (a subscriber with
    history, so a token seen once counts even if its host has left since). A host declares one
    token per tag for its group, ``hil/<group>/alive/<tag>``, which stands for each of its agents."""

    def __init__(self, session: zenoh.Session, fleet: str):
        self.fleet = fleet
        self._seen: dict[str, set[str]] = {}  # tag -> the agents whose group's token it has had
        self._cond = threading.Condition()
        self._sub = session.liveliness().declare_subscriber(keys.alive(keys.fleet_agents(fleet), "*"), self._on_token,
                                                           history=True)

    def _on_token(self, sample: zenoh.Sample) -> None:
        parts = str(sample.key_expr).split("/")
        agents = keys.group_agents(self.fleet, parts[1]) if len(parts) == 4 else None
        if sample.kind == zenoh.SampleKind.PUT and agents:
            with self._cond:
                self._seen.setdefault(parts[3], set()).update(agents)
                self._cond.notify_all()

    def wait(self, agents: list[str], tag: str, timeout: float) -> None:
        """Until every agent's group has had its token ``alive/<tag>`` up; FleetFailed after ``timeout`` [s]."""
        wanted = set(agents)
        with self._cond:
            if not self._cond.wait_for(lambda: wanted <= self._seen.get(tag, set()), timeout=timeout):
                missing = sorted(wanted - self._seen.get(tag, set()), key=agent_ids_order)
                raise FleetFailed(f"fleet {self.fleet!r}: no {tag!r} from {', '.join(missing)} in {timeout:g} s")

    def undeclare(self) -> None:
        self._sub.undeclare()


@dataclass
class Host:
    """The agents ``agents`` of one fleet run, hosted over ``session``: their followers stepped
    together (hil.consensus.array), their states at each step in one message.

    Parameters
    ----------
    session : the host's Zenoh session
    fleet : the fleet's id (the prefix of its agents' keys)
    run : the run
    number : the run's number in the scenario (with a digest of its configuration, every message's ``run``)
    agents : the ids of the agents this host runs
    roll : the host's record of the fleet's liveliness tokens
    timeout : how long to wait for an agent [s] before giving up
    siblings : the ``run`` tags of the scenario's other runs: their states (a slower host's last
        ones, still on their way as this run starts) are not this run's, nor foreign
    """

    session: zenoh.Session
    fleet: str
    run: FleetRun
    number: int
    agents: list[str]
    roll: Roll
    timeout: float = 10.0
    siblings: frozenset[int] = frozenset()
    dropped: dict = field(default_factory=dict)  # malformed or foreign messages, by reason

    def __post_init__(self) -> None:
        self._tag = run_tag(self.run, self.number)
        self.group = keys.fleet_group(self.fleet, self.agents)
        self.agents = keys.group_agents(self.fleet, self.group) or []  # in the group's (the message's) order
        self._column = {a: n for n, a in enumerate(agent_ids(self.run))}  # in a step's table of states
        indices = [self._column[a] - 1 for a in self.agents if a != LEADER]
        self.followers = FollowerArray(self.run, indices) if indices else None
        self._needed = (self.followers.senders() if self.followers else set()) - set(self.agents)
        # a step's received states, one column per needed agent, in this order
        self._needed_columns = sorted(self._column[a] for a in self._needed)
        self._slot = {c: n for n, c in enumerate(self._needed_columns)}
        self._tables: dict[int, np.ndarray] = {}  # step -> the needed agents' states received for it
        self._got: dict[int, set[str]] = {}  # step -> whose states are in its table
        self._senders: dict[str, tuple[int, list[int], list[int], set[str]] | None] = {}  # by group: see _sender
        self._group_of: dict[str, str] = {}  # a needed agent's group, once a message of it has come
        self._sent: list[bytes] = []  # this group's message of every step so far (its history)
        self._taken = 0  # the steps whose tables the followers have taken
        self._cond = threading.Condition()
        # BLOCK: a state must never be lost at the Zenoh level (a leader puts a whole run at once;
        # with DROP a flood loses messages, docs/zenoh notes); only netem loses states
        self._publisher = self.session.declare_publisher(keys.states(self.group),
                                                         congestion_control=zenoh.CongestionControl.BLOCK)
        self._declared: list = [
            self._publisher,
            self.session.declare_subscriber(keys.states(keys.fleet_agents(self.fleet)),
                                            lambda s: self._on_states(str(s.key_expr), s.payload.to_bytes())),
            self.session.declare_queryable(keys.history(self.group), self._answer)]
        # the run's token stays up until the host leaves: a fast host that has passed the barrier
        # must still be seen there by the slower ones (``token``, undeclared with the session)
        self.token = self.session.liveliness().declare_token(keys.alive(self.group, f"run{self.number}"))

    def _robot(self, agent: str) -> str:
        return f"{self.fleet}-{agent}"

    def _sender(self, group: str) -> tuple[int, list[int], list[int], set[str]] | None:
        """What a group's message carries: (its number of agents, the positions in it of the agents
        this host needs, their places in a step's table of received states, their ids); None if
        ``group`` names no group of this run's agents."""
        if group in self._senders:
            return self._senders[group]
        agents = keys.group_agents(self.fleet, group)
        sender = None
        if agents is not None and set(agents) <= self._column.keys():
            wanted = [(n, a) for n, a in enumerate(agents) if a in self._needed]
            self._group_of.update((a, group) for _, a in wanted)
            sender = (len(agents), [n for n, _ in wanted], [self._slot[self._column[a]] for _, a in wanted],
                      {a for _, a in wanted})
        if len(self._senders) > 4096:  # groups from elsewhere: do not keep them all
            self._senders = {}
        self._senders[group] = sender
        return sender

    def _drop(self, reason: str, key: str) -> None:
        if reason not in self.dropped:
            log.warning("fleet %s run %d: dropping states on %s (%s); counted", self.fleet, self.number, key, reason)
        self.dropped[reason] = self.dropped.get(reason, 0) + 1

    def _on_states(self, key: str, data: bytes) -> None:
        """A group's states, on ``hil/<group>/states`` or, answering a query, ``.../history`` (this
        host's own come back too: left out)."""
        group = key.split("/")[1] if key.count("/") == 2 else ""
        if group == self.group:
            return
        sender = self._sender(group)
        if sender is None:
            return self._drop("unknown sender", key)
        size, positions, slots, names = sender
        if not positions:
            return  # no state this host's followers listen to
        msg, reason = messages.decode(data, AgentStatesMsg, self._tag)
        if msg is None and reason == "other run" and any(
                messages.decode(data, AgentStatesMsg, tag)[0] is not None for tag in self.siblings):
            return
        if msg is None:
            return self._drop(reason, key)
        carried = messages.agent_states(msg.states, size)
        if carried is None:
            return self._drop("misshapen field", key)
        if msg.seq >= self.run.steps:
            return self._drop("sequence number", key)
        states = carried[positions].T
        with self._cond:
            if msg.seq >= self._taken:  # not a step already taken
                table = self._tables.setdefault(msg.seq, np.zeros((9, len(self._slot))))
                table[:, slots] = states
                self._got.setdefault(msg.seq, set()).update(names)
                self._cond.notify_all()

    def _answer(self, query: zenoh.Query) -> None:
        request, _ = unpack(query.payload.to_bytes() if query.payload else None, HistoryQuery)
        if request is not None and request.k < len(self._sent):  # a malformed query gets no answer
            query.reply(keys.history(self.group), self._sent[request.k])

    def _publish(self, k: int, states: np.ndarray) -> None:
        """This group's states at k, ``(9, agents)`` in the group's order."""
        payload = messages.encode(AgentStatesMsg(k, states.T.astype("<f8").tobytes()), self._tag)
        self._sent.append(payload)
        self._publisher.put(payload)

    def _await(self, k: int) -> np.ndarray:
        """The table of step k with every needed agent's state, asking the other hosts' histories
        when one is late; FleetFailed after the timeout."""
        deadline = time.monotonic() + self.timeout
        while True:
            with self._cond:
                self._cond.wait_for(lambda: self._needed <= self._got.get(k, set()), timeout=ASK_AFTER)
                if self._needed <= self._got.get(k, set()):
                    self._got.pop(k, None)
                    self._taken = k + 1
                    received = self._tables.pop(k, None)
                    table = np.zeros((9, self.run.graph.size + 1))
                    if received is not None:
                        table[:, self._needed_columns] = received
                    return table
                missing = sorted(self._needed - self._got.get(k, set()))
            if time.monotonic() > deadline:
                raise FleetFailed(f"fleet {self.fleet!r} run {self.number}: no state {k} from {', '.join(missing)} "
                                  f"in {self.timeout:g} s")
            self._ask(k, missing)

    def _ask(self, k: int, missing: list[str]) -> None:
        """Ask the groups of the ``missing`` agents for their states of step k: those groups' own
        histories when this host has heard from them all, every group's otherwise."""
        known = {self._group_of[a] for a in missing if a in self._group_of}
        targets = sorted(known) if all(a in self._group_of for a in missing) else [keys.fleet_agents(self.fleet)]
        for group in targets:
            for reply in self.session.get(keys.history(group), payload=pack(HistoryQuery(k=k)), timeout=ASK_AFTER):
                if reply.ok is not None:
                    self._on_states(str(reply.ok.key_expr), reply.ok.payload.to_bytes())

    def _states(self, k: int) -> np.ndarray:
        """This group's states at k, ``(9, agents)``: the leader's (if hosted), then the followers'."""
        parts = [leader_column(self.run, k)] if self.agents[0] == LEADER else []
        if self.followers:
            parts.append(self.followers.states(k))
        return np.concatenate(parts, axis=1)

    def run_all(self) -> dict[str, dict]:
        """Run every step; each hosted follower's summary (its figures and its in-links')."""
        self.roll.wait(agent_ids(self.run), f"run{self.number}", self.timeout)
        own = [self._column[a] for a in self.agents]
        for k in range(self.run.steps):
            states = self._states(k)
            self._publish(k, states)
            if self.followers:
                table = self._await(k)
                table[:, own] = states
                self.followers.take(k, table)
                self.followers.step(k)
        out = {}
        if self.followers:
            for n, (agent, links) in enumerate(self.followers.figures(leader_path(self.run))):
                summary = FollowerSummary(fleet=self.fleet, run=self.number, agent=agent, links=links,
                                          dropped=dict(self.dropped) if n == 0 else {})  # the host's drops, once
                out[agent["id"]] = summary.model_dump()
                # BLOCK: a host of hundreds of followers puts their summaries at once (with DROP the
                # launcher once missed some of a thousand)
                self.session.put(keys.summary(self._robot(agent["id"])), pack(summary),
                                 congestion_control=zenoh.CongestionControl.BLOCK)
        # every agent's history stays answerable until every host is through the run
        end = self.session.liveliness().declare_token(keys.alive(self.group, f"end{self.number}"))
        self.roll.wait(agent_ids(self.run), f"end{self.number}", self.timeout)
        end.undeclare()
        return out

    def close(self) -> None:
        for d in self._declared:
            d.undeclare()


def host(conf: zenoh.Config, fleet: str, runs: list[FleetRun], agents: list[str], timeout: float) -> list[dict]:
    """``hil fleet host``: run ``agents`` through every run; each run's summaries of the hosted
    followers (by id, in follower order). Raises FleetFailed, or SessionUnavailable if the session
    cannot be opened."""
    session = open_session(conf, timeout)
    roll = Roll(session, fleet)
    out = []
    tags = [run_tag(run, number) for number, run in enumerate(runs)]
    try:
        for number, run in enumerate(runs):
            h = Host(session, fleet, run, number, agents, roll, timeout, frozenset(tags) - {tags[number]})
            try:
                out.append(h.run_all())
            finally:
                h.close()
    finally:
        roll.undeclare()
        close_session(session)
    return out


def split(ids: list[str], processes: int | None) -> list[list[str]]:
    """The agents per process: one each (``processes`` None), or that many runs of consecutive
    agents, as equal as they can be (a host's group is then named by a range, keys.fleet_group)."""
    if processes is None:
        return [[a] for a in ids]
    n = max(1, min(processes, len(ids)))
    return [ids[len(ids) * i // n:len(ids) * (i + 1) // n] for i in range(n)]


def launch(conf: zenoh.Config, endpoint: str, fleet: str, runs: list[FleetRun], host_args: list[str],
           processes: int | None, timeout: float, done: Callable[[int], object] | None = None,
           about: dict | None = None, started: Callable[[], object] | None = None) -> list[dict]:
    """``hil fleet run``: a router session on ``endpoint``, one ``hil fleet host`` process per group
    of agents (connected to it as clients), every run's figures assembled from the summaries.
    ``done`` is called with the number of runs whose summaries are all in, at every wake-up.
    ``started`` is called once the router is up, before the hosts start (a recorder connects);
    ``about`` (scenario, overrides, mode, zetas) goes out in a ``FleetRecord`` (keys.fleet_record)
    as the runs start, and again with their figures."""
    conf.insert_json5("mode", '"router"')
    conf.insert_json5("listen/endpoints", f'["{endpoint}"]')
    conf.insert_json5("connect/endpoints", "[]")
    session = open_session(conf, 0.0)
    publisher = session.declare_publisher(keys.fleet_record(fleet), congestion_control=zenoh.CongestionControl.BLOCK)
    groups = split(agent_ids(runs[0]), processes)
    record = FleetRecord(fleet=fleet, processes=len(groups), tags=[run_tag(r, n) for n, r in enumerate(runs)],
                         dt=[r.dt for r in runs], steps=[r.steps for r in runs], **(about or {"scenario": ""}))
    got: dict[tuple[int, str], dict] = {}
    cond = threading.Condition()

    def on_summary(sample: zenoh.Sample) -> None:
        summary = own_summary(fleet, str(sample.key_expr), sample.payload.to_bytes())
        if summary is None:
            return
        with cond:
            got[(summary.run, summary.agent["id"])] = summary.model_dump()
            cond.notify_all()

    sub = session.declare_subscriber(keys.summary(keys.fleet_agents(fleet)), on_summary)
    procs = []
    try:
        if started:
            started()
            if not matched(publisher, timeout):  # the recorder hears the runs from their start
                raise FleetFailed(f"the recorder did not listen within {timeout:g} s")
        publisher.put(pack(record))
        for group in groups:
            cmd = [sys.executable, "-m", "hil.cli", "fleet", "host", *host_args, "--fleet", fleet, "--agents",
                   ",".join(group), "--timeout", str(timeout), "--zenoh-mode", "client", "--connect", endpoint]
            procs.append(subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True))
        per_run = [{(n, follower_id(i)) for i in range(run.graph.size)} for n, run in enumerate(runs)]
        wanted = set().union(*per_run)
        with cond:
            while True:
                if done:
                    done(sum(1 for w in per_run if w <= got.keys()))
                if wanted <= got.keys() or any(p.poll() not in (None, 0) for p in procs):
                    break
                if all(p.poll() is not None for p in procs):  # the last summaries may still be on their way
                    cond.wait_for(lambda: wanted <= got.keys(), timeout=timeout)
                    break
                cond.wait(timeout=0.2)
        errors = [p.communicate()[1].strip() for p in procs if p.wait() != 0]
        if errors or not wanted <= set(got):
            raise FleetFailed("; ".join(e for e in errors if e) or "a host ended without its summaries")
        out = []
        for n, run in enumerate(runs):
            out.append(merged(run, [got[(n, follower_id(i))] for i in range(run.graph.size)], len(procs)))
        publisher.put(pack(record.model_copy(update={"figures": out})))
        return out
    finally:
        for p in procs:
            if p.poll() is None:
                p.kill()
        sub.undeclare()
        publisher.undeclare()
        close_session(session)


def own_summary(fleet: str, key: str, payload: bytes) -> FollowerSummary | None:
    """A follower's summary of fleet ``fleet`` put on its own agent's key; None if malformed, of a
    fleet whose id starts with this one's, or in another agent's name (access control lets a host
    put only its own agents' summary keys, and the key, not the body, says whose it is)."""
    summary, _ = unpack(payload, FollowerSummary)
    if summary is None or summary.fleet != fleet or not isinstance(agent := summary.agent.get("id"), str):
        return None
    return summary if key == keys.summary(f"{fleet}-{agent}") else None


def merged(run: FleetRun, summaries: list[dict], processes: int) -> dict:
    """A run's figures from its followers' summaries (``FollowerSummary`` as plain data, in follower
    order), as ``hil fleet run`` prints them: ``hil.consensus.fleet.figures`` with the hosts' drops
    added up and the number of hosts."""
    fig = figures(run, [p["agent"] for p in summaries], [x for p in summaries for x in p["links"]])
    fig["dropped_messages"] = summed(p["dropped"] for p in summaries)
    fig["processes"] = processes
    return fig


def summed(counts) -> dict:
    """Counters by reason, added up."""
    out: dict = {}
    for c in counts:
        for reason, n in c.items():
            out[reason] = out.get(reason, 0) + n
    return out
