"""The Zenoh transport: the same seam as ``InMemoryTransport``, over a real Zenoh session.

Received payloads wait, untouched, until the agent's thread takes them at a step boundary
(``poll``, or a wait): there they are decoded and validated, counted and dropped if bad (each
reason logged once), and the valid ones are offered to the key's netem channel. They wait in one of
two places:

- the FIFO (``fifo``): the one channel key a side waits on (in lockstep the controller's states
  and the robot's commands, in real time the controller's states) has a subscriber on
  ``keys.received(key)`` with a FIFO handler, which takes the key's messages and its sender's
  hand-overs (tick keys lie under their channel key, hil.protocol.keys.tick). A wait blocks on
  that FIFO in the agent's thread: a message wakes it directly, with no callback thread in
  between (docs/performance.md). A FIFO's ``recv`` has no timeout, so a ``Waker`` thread puts a
  session-local delete on ``keys.wake(key)`` at the wait's deadline (in lockstep at most
  WAIT_SLICE ahead, where the waiting side then looks at its peer);
- the inbox (a SimpleQueue: the Zenoh callback only puts the bytes there), for every other key:
  a timed wait on it wakes the agent's own thread at the wait's end, with no waker in between,
  which is what the robot's real-time waits for its sample instants need. A side with a FIFO
  takes the inbox's payloads whenever it wakes.

In lockstep a message's arrival time is its virtual send time (the ``t`` it carries), so
netem's decisions do not depend on the wall clock; in real time it is the receiver's clock when the
sample came in: when its callback ran, or, from the FIFO, when the agent's thread took it (the
thread is waiting in ``recv`` then, unless it was busy). Callback order never decides what the
loop sees: due messages come out by sequence number. Each channel key's netem is a
``PhasedChannel``: a message goes through the impairments of the configuration version it
carries. Heartbeats are validated and counted as they are taken, and never go through netem.

In lockstep a side's hand-over rides on the last channel message of its phase when there is one
(``hand_over``: each message is held until the next publish or the hand-over, and the phase's last
is put with the step in its envelope),
and goes as a TickMsg on the tick key only when the phase sent nothing: one put per phase, and one
wake-up of the peer. The receiver takes a folded hand-over as that tick once the message is
accepted (valid, new, of a known configuration version, and on the key that carries the peer's
hand-overs; elsewhere ``tick`` is an extra field); netem then delays or loses the message as any
other, and the hand-over stands.
"""

from __future__ import annotations

import itertools
import logging
import math
import os
import queue
import threading
import time
from collections import Counter
from collections.abc import Callable, Sequence
from typing import Any

import zenoh

from hil.protocol import keys, messages
from hil.protocol.messages import HeartbeatMsg, TickMsg
from hil.transport import PhasedChannel
from netem import Channel

log = logging.getLogger(__name__)
WAIT_SLICE = 0.2  # [s] how long a lockstep wait blocks at most before it looks at its deadline and its peer
# samples a FIFO holds: a full one holds up Zenoh's receiving thread for the whole session
# (BLOCK congestion control then holds up the sender), so it is far more than the one or two a step
# brings; the agent empties it at every wait
FIFO_CAPACITY = 4096


class Waker:
    """Wakes the thread blocked on a FIFO (whose ``recv`` has no timeout) at a deadline: a
    session-local delete on ``key`` (``keys.wake``), carrying ``token``, once the monotonic clock
    reaches the earliest deadline asked for. A wake can come after the wait that asked for it has
    returned; the next wait then returns early, and its caller looks at the time and waits again.

    A failed delete is logged and tried again at the next deadline; only ``close`` ends the thread.
    """

    def __init__(self, session: zenoh.Session, key: str):
        self.key, self.token = key, os.urandom(8)
        self._session = session
        self._cond = threading.Condition()
        self._deadline = math.inf  # [s] monotonic
        self._closed = False
        self._thread = threading.Thread(target=self._run, name="hil-waker", daemon=True)
        self._thread.start()

    def at(self, deadline: float) -> None:
        """Wake at ``deadline`` (time.monotonic() [s]), or earlier if an earlier one is pending."""
        with self._cond:
            if deadline < self._deadline:
                self._deadline = deadline
                self._cond.notify()

    def close(self) -> None:
        with self._cond:
            self._closed = True
            self._cond.notify()
        self._thread.join()

    def _due(self) -> bool:
        """Wait for the deadline; False once closed."""
        with self._cond:
            while not self._closed and (left := self._deadline - time.monotonic()) > 0:
                self._cond.wait(min(left, threading.TIMEOUT_MAX))
            self._deadline = math.inf
            return not self._closed

    def _run(self) -> None:
        while self._due():  # the delete goes outside the lock: a full FIFO may hold it up
            try:
                self._session.delete(self.key, attachment=self.token, allowed_destination=zenoh.Locality.SESSION_LOCAL)
            except Exception:  # the session is closing, or Zenoh refused: a lockstep wait's own time limit
                # still holds; a real-time wait lasts until the next sample comes in
                log.exception("the waker's delete on %s failed", self.key)


class ZenohTransport:
    """One side's view of one run.

    Parameters
    ----------
    session : an open Zenoh session
    run : the run id every message of this run carries
    publish : keys this side puts to
    channels : per received channel key, (message type, its receiving-side netem channel)
    ticks : per received tick key (lockstep), the channel key whose messages may carry its ticks folded in
    clock : the receiver's clock [s] in real time; None in lockstep
    timed : channel keys whose arrival ages (arrival on ``clock`` minus the t carried) are kept
    beats : received heartbeat keys (real time)
    fifo : the received channel key whose samples, and its tick keys' (which lie under it), this
        side's waits block on in its own thread (a FIFO handler); every other key's payloads are
        taken at each wake. None: the waits block on the inbox, which every key feeds.
    """

    def __init__(self, session: zenoh.Session, run: int, publish: list[str],
                 channels: dict[str, tuple[type[messages.Message], Channel]], ticks: dict[str, str] | None = None,
                 clock: Callable[[], float] | None = None, timed: Sequence[str] = (), beats: Sequence[str] = (),
                 fifo: str | None = None):
        ticks = ticks or {}
        if fifo is not None:
            _check_fifo(fifo, channels, ticks, beats)
        self.run = run
        self.clock = clock
        self._folded = {channel: tick for tick, channel in ticks.items()}  # channel key -> tick key
        self._channel_of = dict(ticks)  # tick key -> channel key
        self._held: tuple[str, Any] | None = None  # lockstep: the phase's last channel message, not yet put
        self.channels = {key: PhasedChannel(channel) for key, (_, channel) in channels.items()}
        self._kinds = {key: kind for key, (kind, _) in channels.items()}
        self.beats: Counter = Counter()  # valid heartbeats received, per key
        self.last_valid: dict[str, float] = {}  # per key: arrival [s] of the last valid message (real time)
        self._beat_keys = set(beats)
        self.dropped: dict[str, Counter] = {key: Counter() for key in [*channels, *ticks, *beats]}
        self.ages: dict[str, list] = {key: [] for key in timed}  # [s]
        self._seqs: dict[str, set] = {key: set() for key in channels}
        self._contiguous: Counter = Counter()  # per key: sequence numbers 0 .. n-1 have all come in
        self._ticks: dict[str, dict[int, int]] = {key: {} for key in ticks}  # per tick key: step -> sent
        self._tick_floor: dict[str, int] = {key: -1 for key in ticks}
        self._inbox: queue.SimpleQueue = queue.SimpleQueue()  # (key, arrival or None, payload)
        self._logged: set[tuple[str, str]] = set()
        self._marks: list[dict[str, Counter]] = [{key: Counter() for key in self.dropped}]
        self._publishers = {key: session.declare_publisher(key, congestion_control=zenoh.CongestionControl.BLOCK)
                            for key in publish}
        # (channel key, the FIFO of its subscriber on keys.received(key), its waker)
        self._fifo: tuple[str, Any, Waker] | None = None
        if fifo is not None:
            handler = session.declare_subscriber(keys.received(fifo), zenoh.handlers.FifoChannel(FIFO_CAPACITY))
            self._fifo = (fifo, handler, Waker(session, keys.wake(fifo)))
        inbox = [key for key in self.dropped if fifo is None or fifo not in (key, self._channel_of.get(key))]
        self._subscribers: list[Any] = [*([self._fifo[1]] if self._fifo else []),
                                        *(session.declare_subscriber(key, self._callback(key)) for key in inbox)]

    def _callback(self, key: str):
        put, clock = self._inbox.put, self.clock

        def arrive(sample: zenoh.Sample) -> None:
            put((key, clock() if clock else None, sample.payload.to_bytes()))

        return arrive

    def publish(self, key: str, msg: Any, t: float) -> None:
        """Put ``msg`` under ``key`` (t is carried by the message itself); in lockstep, hold it until
        the next publish or the phase's hand-over."""
        self._release()
        if self.clock is None:
            self._held = (key, msg)
        else:
            self._publishers[key].put(messages.encode(msg, self.run))

    def hand_over(self, key: str, k: int, sent: int) -> None:
        """This side's lockstep phase of step ``k`` is done after channel messages 0 .. ``sent`` - 1:
        folded into the held message if it is the last of those, else a TickMsg on tick key ``key``."""
        held = self._held
        if held is not None and held[1].seq == sent - 1:
            self._held = None
            self._publishers[held[0]].put(messages.encode(held[1], self.run, tick=k))
            return
        self._release()
        self._publishers[key].put(messages.encode(TickMsg(k, sent), self.run))

    def _release(self) -> None:
        if self._held is not None:
            key, msg = self._held
            self._held = None
            self._publishers[key].put(messages.encode(msg, self.run))

    def poll(self, key: str, now: float) -> list:
        """Messages under ``key`` due at or before ``now`` [s], by sequence number."""
        self.take_all()
        return self.channels[key].due(now)

    def next_delivery(self, key: str) -> float | None:
        """The earliest pending delivery time [s] of ``key``'s valid messages."""
        self.take_all()
        return self.channels[key].next_delivery()

    def peek(self, key: str) -> tuple | None:
        """(time to send, message, arrival) of ``key``'s earliest pending valid message, or None."""
        self.take_all()
        return self.channels[key].peek()

    def wait(self, timeout: float) -> None:
        """Take what has arrived; if nothing had, block until a payload arrives (with a FIFO: on its
        keys) or ``timeout`` [s] has passed. With a FIFO it may also return early, on a wake asked
        for by an earlier wait: the callers look at the time and wait again."""
        if self._drain():
            return
        if self._fifo is not None:
            key, handler, waker = self._fifo
            waker.at(time.monotonic() + timeout)
            self._sample(key, handler.recv())
        else:
            try:
                self._handle(*self._inbox.get(timeout=min(max(0.0, timeout), threading.TIMEOUT_MAX)))
            except queue.Empty:
                return
        self.take_all()

    def take_all(self) -> None:
        """Decode, validate and route everything that has arrived."""
        self._drain()

    def _drain(self) -> int:
        """take_all; how many samples there were (the FIFO's wakes among them)."""
        n = 0
        if self._fifo is not None:
            key, handler, _ = self._fifo
            while (sample := handler.try_recv()) is not None:
                self._sample(key, sample)
                n += 1
        while not self._inbox.empty():
            self._handle(*self._inbox.get_nowait())
            n += 1
        return n

    def wait_received(self, key: str, count: int, timeout: float) -> bool:
        """Wait until messages 0 .. count - 1 of ``key`` have all come in (lockstep); False on timeout."""
        return self._wait_until(lambda: self._contiguous[key] >= count, timeout)

    def wait_hand_over(self, key: str, k: int, timeout: float) -> bool:
        """Wait until the peer's hand-over of step ``k`` on tick key ``key`` (lockstep) and the channel
        messages it counts have all come in; False on timeout. Hand-overs up to k are then taken."""
        ticks, channel = self._ticks[key], self._channel_of[key]

        def ready() -> bool:
            sent = ticks.get(k)
            return sent is not None and self._contiguous[channel] >= sent

        if not self._wait_until(ready, timeout):
            return False
        self._tick_floor[key] = k
        for old in [j for j in ticks if j <= k]:
            del ticks[old]
        return True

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
        """Put the held message, undeclare everything, then stop the waker (whatever fails: the FIFO
        goes first, so that a delete of the waker's held up by a full FIFO ends)."""
        try:
            self._release()
        finally:
            for entity in [*self._subscribers, *self._publishers.values()]:
                entity.undeclare()
            if self._fifo is not None:
                self._fifo[2].close()

    def _wait_until(self, ready: Callable[[], bool], timeout: float) -> bool:
        deadline = time.monotonic() + timeout
        self.take_all()
        while not ready():
            remaining = deadline - time.monotonic()
            if remaining <= 0:
                return False
            self.wait(remaining)
        return True

    def _sample(self, key: str, sample: zenoh.Sample) -> None:
        """One sample of the FIFO of channel key ``key``: a payload of the key itself or of
        its tick key, or its waker's delete (which carries the waker's token); anything else under
        the key is dropped and counted on it."""
        where = str(sample.key_expr)
        if where == key or where == self._folded.get(key):
            self._handle(where, self.clock() if self.clock else None, sample.payload.to_bytes())
        elif not self._woken(where, sample):
            self._drop(key, "unexpected key")

    def _woken(self, where: str, sample: zenoh.Sample) -> bool:
        """``sample`` (under key ``where``) is this transport's waker's delete."""
        assert self._fifo is not None
        waker = self._fifo[2]
        return (where == waker.key and sample.kind == zenoh.SampleKind.DELETE
                and sample.attachment is not None and sample.attachment.to_bytes() == waker.token)

    def _handle(self, key: str, arrival: float | None, data: bytes) -> None:
        """Decode, validate and route one payload that arrived under ``key``."""
        if key in self._beat_keys:
            self._beat(key, data, arrival)
            return
        kind, channel = self._kinds.get(key, TickMsg), self.channels.get(key)
        msg, reason, folded = messages.decode_folded(data, kind, self.run)
        if reason is None and folded is not None and key not in self._folded:
            reason = "missing or extra field"  # a hand-over on a key that carries none
        elif reason is None and self._seen(key, channel, msg.seq):
            reason = "duplicate sequence number"
        if reason:
            self._drop(key, reason)
        elif channel is None:
            self._ticks[key][msg.seq] = msg.sent
        elif not channel.offer(msg, msg.t if arrival is None else arrival):
            self._drop(key, "unknown configuration version")
        else:
            self._accept(key, msg, arrival)
            if folded is not None:
                self._folded_tick(key, folded, msg.seq + 1)

    def _beat(self, key: str, data: bytes, arrival: float | None) -> None:
        _, reason = messages.decode(data, HeartbeatMsg, self.run)
        if reason:
            self._drop(key, reason)
        else:
            self.beats[key] += 1
            if arrival is not None:
                self.last_valid[key] = arrival

    def _folded_tick(self, key: str, k: int, sent: int) -> None:
        """A hand-over folded into an accepted message of ``key`` (one that carries them), taken as
        its tick key's tick k."""
        tick_key = self._folded[key]
        if self._seen(tick_key, None, k):
            self._drop(tick_key, "duplicate sequence number")
        else:
            self._ticks[tick_key][k] = sent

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


def _check_fifo(fifo: str, channels: dict, ticks: dict[str, str], beats: Sequence[str]) -> None:
    """ValueError unless ``fifo`` can be a FIFO: a received channel key, its tick keys under it, and
    no other received key under it (its payloads would come twice)."""
    if fifo not in channels:
        raise ValueError(f"fifo {fifo!r} is not a received channel key")
    misplaced = [tick for tick, channel in ticks.items() if channel == fifo and not tick.startswith(f"{fifo}/")]
    if misplaced:
        raise ValueError(f"tick key {misplaced[0]!r} is not under its channel key {fifo!r}, whose FIFO takes it")
    inside = [key for key in [*channels, *ticks, *beats] if key.startswith(f"{fifo}/") and ticks.get(key) != fifo]
    if inside:
        raise ValueError(f"key {inside[0]!r} lies under the FIFO's key {fifo!r} but is not its tick key")
