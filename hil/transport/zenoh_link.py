"""The Zenoh transport: the same seam as ``InMemoryTransport``, over a real Zenoh session.

Received payloads wait in an inbox, untouched, until the agent's thread takes them at a step
boundary (``poll``, or a lockstep ``wait_*``): there they are decoded and validated, counted and
dropped if bad (each reason logged once), and the valid ones are offered to the key's netem
channel. In lockstep a message's arrival time is its virtual send time (the ``t`` it carries), so
netem's decisions do not depend on the wall clock; in real time it is the receiver's clock when the
sample came in. Callback order never decides what the loop sees: due messages come out by
sequence number. Each channel key's netem is a ``PhasedChannel``: a message goes through the
impairments of the configuration version it carries. Heartbeats are validated and counted, never
queued, and never go through netem.
"""

from __future__ import annotations

import itertools
import logging
import threading
import time
from collections import Counter, deque
from collections.abc import Callable, Sequence
from typing import Any

import zenoh

from hil.protocol import messages
from hil.protocol.messages import HeartbeatMsg, TickMsg
from hil.transport import PhasedChannel
from netem import Channel

log = logging.getLogger(__name__)
WAIT_SLICE = 0.2  # [s] how long a lockstep wait blocks before it looks at the peer's liveliness


class ZenohTransport:
    """One side's view of one run.

    Parameters
    ----------
    session : an open Zenoh session
    run : the run id every message of this run carries
    publish : keys this side puts to
    channels : per received channel key, (message type, its receiving-side netem channel)
    ticks : received tick keys (lockstep)
    clock : the receiver's clock [s] in real time; None in lockstep
    timed : channel keys whose arrival ages (arrival on ``clock`` minus the t carried) are kept
    beats : received heartbeat keys (real time)
    """

    def __init__(self, session: zenoh.Session, run: int, publish: list[str],
                 channels: dict[str, tuple[type[messages.Message], Channel]], ticks: Sequence[str] = (),
                 clock: Callable[[], float] | None = None, timed: Sequence[str] = (), beats: Sequence[str] = ()):
        self.run = run
        self.clock = clock
        self.channels = {key: PhasedChannel(channel) for key, (_, channel) in channels.items()}
        self._kinds = {key: kind for key, (kind, _) in channels.items()}
        self.beats: Counter = Counter()  # valid heartbeats received, per key
        self.last_valid: dict[str, float] = {}  # per key: arrival [s] of the last valid message (real time)
        self._beat_keys = set(beats)
        self.dropped: dict[str, Counter] = {key: Counter() for key in [*channels, *ticks, *beats]}
        self.ages: dict[str, list] = {key: [] for key in timed}  # [s]
        self._seqs: dict[str, set] = {key: set() for key in channels}
        self._contiguous: Counter = Counter()  # per key: sequence numbers 0 .. n-1 have all come in
        self._ticks: dict[str, dict] = {key: {} for key in ticks}
        self._tick_floor: dict[str, int] = {key: -1 for key in ticks}
        self._inbox: dict[str, deque] = {key: deque() for key in self.dropped}
        self._cond = threading.Condition()
        self._logged: set[tuple[str, str]] = set()
        self._marks: list[dict[str, Counter]] = [{key: Counter() for key in self.dropped}]
        self._publishers = {key: session.declare_publisher(key, congestion_control=zenoh.CongestionControl.BLOCK)
                            for key in publish}
        self._subscribers = [session.declare_subscriber(key, self._callback(key)) for key in self.dropped]

    def _callback(self, key: str):
        inbox, clock, cond = self._inbox[key], self.clock, self._cond

        def arrive(sample: zenoh.Sample) -> None:
            item = (clock() if clock else None, sample.payload.to_bytes())
            with cond:
                inbox.append(item)
                cond.notify_all()

        return arrive

    def publish(self, key: str, msg: Any, t: float) -> None:
        """Put ``msg`` under ``key`` (t is carried by the message itself)."""
        self._publishers[key].put(messages.encode(msg, self.run))

    def poll(self, key: str, now: float) -> list:
        """Messages under ``key`` due at or before ``now`` [s], by sequence number."""
        self._take(key)
        return self.channels[key].due(now)

    def next_delivery(self, key: str) -> float | None:
        """The earliest pending delivery time [s] of ``key``'s valid messages."""
        self._take(key)
        return self.channels[key].next_delivery()

    def peek(self, key: str) -> tuple | None:
        """(time to send, message, arrival) of ``key``'s earliest pending valid message, or None."""
        self._take(key)
        return self.channels[key].peek()

    def wait(self, timeout: float) -> None:
        """Take what has arrived; if nothing had, block until a payload arrives or ``timeout`` [s]."""
        self.take_all()
        with self._cond:
            if not any(self._inbox.values()):
                self._cond.wait(max(0.0, timeout))

    def take_all(self) -> None:
        """Decode, validate and route everything that has arrived."""
        for key in self._inbox:
            self._take(key)

    def wait_received(self, key: str, count: int, timeout: float) -> bool:
        """Wait until messages 0 .. count - 1 of ``key`` have all come in (lockstep); False on timeout."""
        return self._wait_until(lambda: self._contiguous[key] >= count, timeout)

    def wait_tick(self, key: str, k: int, timeout: float) -> TickMsg | None:
        """Wait for the tick of step ``k`` on ``key``; None on timeout."""
        ticks = self._ticks[key]
        if not self._wait_until(lambda: k in ticks, timeout):
            return None
        self._tick_floor[key] = k
        for old in [j for j in ticks if j <= k]:
            tick = ticks.pop(old)
        return tick

    def wait_while(self, wait: Callable, *args, alive: Callable[[], bool], timeout: float,
                   lost: Callable[[str], Exception]):
        """Call a lockstep wait in slices while the peer is ``alive``, for at most ``timeout`` [s];
        raise ``lost(why)`` when the peer goes or the time is up."""
        deadline = time.monotonic() + timeout
        while True:
            result = wait(*args, WAIT_SLICE)
            if result:
                return result
            if not alive():
                raise lost("vanished")
            if time.monotonic() > deadline:
                raise lost(f"stopped answering for {timeout:g} s")

    def drops(self) -> dict[str, dict]:
        """Dropped payloads per key, by reason."""
        return {key: dict(c) for key, c in self.dropped.items()}

    def mark_phase(self) -> None:
        """A new configuration version is in force from now: count later drops in its phase."""
        self._marks.append({key: Counter(c) for key, c in self.dropped.items()})

    def phase_drops(self, key: str) -> list[Counter]:
        """Dropped payloads of ``key`` in each phase (between marks), by reason."""
        marks = [m[key] for m in self._marks] + [Counter(self.dropped[key])]
        return [later - earlier for earlier, later in itertools.pairwise(marks)]

    def close(self) -> None:
        for sub in self._subscribers:
            sub.undeclare()
        for pub in self._publishers.values():
            pub.undeclare()

    def _wait_until(self, ready: Callable[[], bool], timeout: float) -> bool:
        deadline = time.monotonic() + timeout
        while True:
            self.take_all()
            if ready():
                return True
            remaining = deadline - time.monotonic()
            if remaining <= 0:
                return False
            self.wait(min(remaining, 0.05))

    def _take(self, key: str) -> None:
        """Decode, validate and route what arrived under ``key``."""
        inbox = self._inbox[key]
        while True:
            with self._cond:
                if not inbox:
                    return
                arrival, data = inbox.popleft()
            if key in self._beat_keys:
                self._beat(key, data, arrival)
                continue
            kind, channel = self._kinds.get(key, TickMsg), self.channels.get(key)
            msg, reason = messages.decode(data, kind, self.run)
            if reason is None and self._seen(key, channel, msg.seq):
                reason = "duplicate sequence number"
            if reason:
                self._drop(key, reason)
            elif channel is None:
                self._ticks[key][msg.seq] = msg
            elif not channel.offer(msg, msg.t if arrival is None else arrival):
                self._drop(key, "unknown configuration version")
            else:
                self._accept(key, msg, arrival)

    def _beat(self, key: str, data: bytes, arrival: float | None) -> None:
        _, reason = messages.decode(data, HeartbeatMsg, self.run)
        if reason:
            self._drop(key, reason)
        else:
            self.beats[key] += 1
            if arrival is not None:
                self.last_valid[key] = arrival

    def _seen(self, key: str, channel: PhasedChannel | None, seq: int) -> bool:
        if channel is None:
            return seq in self._ticks[key] or seq <= self._tick_floor[key]
        return seq < self._contiguous[key] or seq in self._seqs[key]

    def _accept(self, key: str, msg, arrival: float | None) -> None:
        seqs = self._seqs[key]
        seqs.add(msg.seq)
        while self._contiguous[key] in seqs:  # keep only what is above the contiguous run
            seqs.remove(self._contiguous[key])
            self._contiguous[key] += 1
        if key in self.ages:
            self.ages[key].append(arrival - msg.t)
        if arrival is not None:
            self.last_valid[key] = arrival

    def _drop(self, key: str, reason: str) -> None:
        self.dropped[key][reason] += 1
        if (key, reason) not in self._logged:
            self._logged.add((key, reason))
            log.warning("dropped a payload on %s: %s (counted; logged once per reason)", key, reason)
