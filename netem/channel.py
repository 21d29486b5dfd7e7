"""One emulated channel direction, at its receiving side.

A message offered at its arrival time a (its virtual send time in lockstep, the receiver's clock in
real time) goes through netem's steps in netem's order: duplicate (a copy goes through the rest on
its own), loss, queue limit, reorder/gap (a reordered message is sent at once), delay with jitter,
rate (serialisation behind the message ahead of it), in-order. It is delivered at its time to send;
the control loop sees it at the first step boundary at or after that time, where the due messages
come out ordered by sequence number, never in the order callbacks ran. It is message-level: a
message is one packet, whatever its size (docs/netem.md).
"""

from __future__ import annotations

import bisect
import heapq
import math
from collections import Counter
from typing import Any

from netem import impairments as imp
from netem.spec import Spec, parse

TIME_EPS = 1e-9  # [s] a message due within this of a step boundary is due at it


def percentiles(values: list[float], qs: tuple[float, ...] = (0.5, 0.99)) -> list[float | None]:
    """Empirical quantiles (nearest rank below) of ``values``; None where there are none."""
    s = sorted(values)
    return [s[min(len(s) - 1, int(q * len(s)))] if s else None for q in qs]


class Channel:
    """The emulation of one direction.

    Parameters
    ----------
    spec : a parsed Spec or netem words, e.g. ``"delay 100ms 10ms loss 1%"``
    seed : seed of the channel's random streams, unless the spec has its own ``seed``
    name : the direction's name, mixed into every stream (two directions never share decisions)
    """

    def __init__(self, spec: Spec | str = "", seed: int = 0, name: str = ""):
        self.seed, self.name = seed, name
        self.offered = self.delivered = self.duplicated = self.reordered = self.sent_at_once = 0
        self.dropped: Counter = Counter()
        self.delays: list[float] = []
        self._queue: list = []  # heap of (time to send, arrival order, message)
        self._times: list[float] = []  # sorted times to send of the queued messages
        self._order = 0
        self._max_seq = -1  # highest sequence number delivered by an earlier due()
        self._tail = -math.inf  # time to send of the last message enqueued
        self._changes = 0
        self.set_spec(spec)

    def set_spec(self, spec: Spec | str) -> None:
        """Replace the impairments (live change): messages in flight keep their times."""
        spec = parse(spec) if isinstance(spec, str) else spec
        self.spec = spec
        seed = spec.seed if spec.seed is not None else self.seed
        # a live change draws new streams (unless the spec brings its own seed, as tc's reseed does);
        # like the kernel's, it restarts the gap counter and the loss model's state
        tag = f"{self.name}:" + (f"{self._changes}:" if self._changes and spec.seed is None else "")
        self._changes += 1
        self._delay = imp.Delay(spec.delay, spec.jitter, spec.delay_corr, spec.distribution,
                                imp.stream(seed, tag + "delay"))
        self._loss = imp.make_loss(spec.loss, imp.stream(seed, tag + "loss"))
        self._duplicate = imp.Bernoulli(spec.duplicate, spec.duplicate_corr, imp.stream(seed, tag + "duplicate"))
        self._reorder = imp.Bernoulli(spec.reorder, spec.reorder_corr, imp.stream(seed, tag + "reorder"))
        self._gap_counter = 0

    @property
    def delay(self) -> float:
        """The nominal one-way delay [s] (netem's ``delay`` without jitter)."""
        return self.spec.delay

    def offer(self, msg: Any, arrival: float, size: int = 0) -> None:
        """Accept a message (with a ``seq``) that arrived at ``arrival`` [s]; ``size`` in bytes."""
        self.offered += 1
        copies = 1 + (1 if self._duplicate() else 0) - (1 if self._lost() else 0)
        if copies == 0:
            self.dropped["loss"] += 1
            return
        self._enqueue(msg, arrival, size)
        if copies == 2:  # as in netem, the copy goes through the qdisc again, without duplication
            self.duplicated += 1
            if self._lost():
                self.dropped["loss"] += 1
            else:
                self._enqueue(msg, arrival, size)

    def _lost(self) -> bool:
        return self._loss is not None and self._loss()

    def _enqueue(self, msg: Any, arrival: float, size: int) -> None:
        spec = self.spec
        if len(self._times) - bisect.bisect_right(self._times, arrival) >= spec.limit:
            self.dropped["limit"] += 1
            return
        if spec.gap and self._gap_counter >= spec.gap - 1 and self._reorder():
            send, self._gap_counter = arrival, 0  # reordered: sent at once, ahead of the queue
            self.sent_at_once += 1
        else:
            self._gap_counter += 1
            delay, start = self._delay.sample(), arrival
            if spec.rate:
                if self._tail > arrival:  # serialised behind the message ahead of it
                    delay, start = max(0.0, delay - (self._tail - arrival)), self._tail
                delay += self._wire_bytes(size) * 8.0 / spec.rate
            send = start + delay
            if spec.inorder:
                send = max(send, self._tail)
        self._tail = max(self._tail, send)
        self._order += 1
        heapq.heappush(self._queue, (send, self._order, msg, arrival))
        bisect.insort(self._times, send)

    def _wire_bytes(self, size: int) -> int:
        spec = self.spec
        n = size + spec.packet_overhead
        if spec.cell_size:
            n = math.ceil(n / spec.cell_size) * (spec.cell_size + spec.cell_overhead)
        return max(0, n)

    def due(self, now: float) -> list:
        """Messages whose time to send is at or before ``now`` [s], by sequence number."""
        if not self._queue or self._queue[0][0] > now + TIME_EPS:
            return []  # nothing due: most steps of a run
        out = []
        while self._queue and self._queue[0][0] <= now + TIME_EPS:
            send, _order, msg, arrival = heapq.heappop(self._queue)
            self.delays.append(send - arrival)
            out.append(msg)
        del self._times[:len(out)]
        self.delivered += len(out)
        if len(out) > 1:
            out.sort(key=lambda m: m.seq)
        # reordered as the loop sees it: behind a higher sequence number delivered at an earlier step
        for m in out:
            if m.seq < self._max_seq:
                self.reordered += 1
        self._max_seq = max(self._max_seq, out[-1].seq)
        return out

    def next_delivery(self) -> float | None:
        """The earliest pending time to send [s], or None."""
        return self._queue[0][0] if self._queue else None

    def peek(self) -> tuple | None:
        """(time to send [s], message, arrival [s]) of the earliest pending message, or None."""
        if not self._queue:
            return None
        send, _, msg, arrival = self._queue[0]
        return send, msg, arrival

    @property
    def in_flight(self) -> int:
        """Messages offered and not yet delivered."""
        return len(self._queue)

    def stats(self) -> dict:
        """What the emulation did, for the run's figures (delays in ms)."""
        return combined_stats([self])


def combined_stats(channels: list[Channel]) -> dict:
    """What a run's channels of one direction did together (one per configuration version;
    ``spec`` lists their specs in order, ``|``-separated)."""
    d = [x for c in channels for x in c.delays]
    mean = sum(d, 0.0) / len(d) if d else None
    std = math.sqrt(sum(((x - mean) ** 2 for x in d), 0.0) / len(d)) if mean is not None else None
    p50, p99 = percentiles(d)

    def ms(x: float | None) -> float | None:
        return None if x is None else 1e3 * x

    def total(name: str) -> int:
        return sum(getattr(c, name) for c in channels)

    return {"spec": " | ".join(c.spec.text() for c in channels), "offered": total("offered"),
            "delivered": total("delivered"), "dropped": dict(sum((c.dropped for c in channels), Counter())),
            "duplicated": total("duplicated"), "reordered": total("reordered"),
            "sent_at_once": total("sent_at_once"), "in_flight": sum(c.in_flight for c in channels),
            "delay_ms": {"mean": ms(mean), "std": ms(std), "min": ms(min(d) if d else None),
                         "p50": ms(p50), "p99": ms(p99), "max": ms(max(d) if d else None)}}
