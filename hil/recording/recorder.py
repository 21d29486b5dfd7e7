"""Recorders: everything a robot id's agents publish, to an MCAP file and to a live Foxglove view.

``Tap`` subscribes to each of a robot id's keys on a Zenoh session and hands each sample, with its receipt
time, to its sinks on a thread of its own (the Zenoh callback only queues it). The sinks:

- ``McapFile``: the raw payloads as sent, each key a channel of its own (hil.recording.channels),
  with the receive time as the log time and the message's own sample time (its step's place on
  the wall clock, hil.recording.derive) as the publish time, plus the derived channels. The file is
  written in zstd-compressed chunks of at most ``CHUNK`` bytes, each on disk as soon as it is full,
  and indexed when the recorder closes: a recorder killed mid-run leaves every complete chunk
  readable (hil.recording.reader).
- ``LiveView``: the derived channels over the Foxglove WebSocket protocol (foxglove-sdk).

``hil sim --record`` feeds a ``McapFile`` the same records without a network.
"""

from __future__ import annotations

import logging
import queue
import threading
import time
from collections.abc import Callable, Iterable
from pathlib import Path
from typing import Protocol

import zenoh
from mcap.writer import CompressionType, Writer

from hil.protocol import keys, messages
from hil.protocol.control import (
    FleetRecord,
    RobotFigures,
    RobotSummary,
    RunDescribed,
    RunEnded,
    RunFigures,
    TraceBatch,
    pack,
    unpack,
)
from hil.recording import channels
from hil.recording.derive import Derivation, Derived, FleetDerivation, Record

log = logging.getLogger("hil.record")
CHUNK = 64 * 1024  # [bytes] uncompressed, of a chunk: what a killed recorder can lose at most
PROFILE = "zenoh-hil"


class Sink(Protocol):
    def add(self, record: Record) -> None: ...

    def close(self) -> None: ...


def derivation(name: str, fleet: bool) -> Derivation | FleetDerivation:
    """The derived channels of robot ``name``, or of fleet ``name``."""
    return FleetDerivation(name) if fleet else Derivation(name)


class McapFile:
    """An MCAP recording of robot ``name`` (or of fleet ``name``) at ``path`` (refused if it
    exists, unless ``overwrite``)."""

    def __init__(self, path: str | Path, name: str, overwrite: bool = False, fleet: bool = False):
        self.path, self.fleet = Path(path), fleet
        self._file = open(self.path, "wb" if overwrite else "xb")  # noqa: SIM115 (closed in close)
        self._writer = Writer(self._file, chunk_size=CHUNK, compression=CompressionType.ZSTD)
        self._writer.start(profile=PROFILE, library="zenoh-hil")
        self._writer.add_metadata("zenoh-hil", {"fleet" if fleet else "robot_id": name})
        self._file.flush()  # a reader finds an MCAP file from the start
        self._derivation = derivation(name, fleet)
        self._schemas: dict[str, int] = {}
        self._channels: dict[str, int] = {}

    def add(self, record: Record) -> None:
        """Write a raw message, then what derives from it."""
        sample = self._derivation.sample_time(record)
        channel = self._channels.get(record.key) or self._channel(
            record.key, *channels.raw_schema(record.key, self.fleet), channels.ENCODING, "jsonschema")
        self._writer.add_message(channel, record.received, record.payload,
                                 sample if sample is not None else record.received)
        self.write_derived(self._derivation.feed(record))
        self._file.flush()  # a chunk the writer completed reaches the file now (cheap otherwise: it buffers chunks)

    def write_derived(self, derived: Iterable[Derived]) -> None:
        for topic, data, at in derived:
            channel = self._channels.get(topic)
            if channel is None:
                schema = channels.derived_schema(topic)
                channel = self._channel(topic, schema.name, schema.data, "protobuf", schema.encoding)
            self._writer.add_message(channel, at, data, at)

    def _channel(self, topic: str, schema: str, data: bytes, encoding: str, schema_encoding: str) -> int:
        if topic not in self._channels:
            if schema not in self._schemas:
                self._schemas[schema] = self._writer.register_schema(schema, schema_encoding, data)
            self._channels[topic] = self._writer.register_channel(topic, encoding, self._schemas[schema])
        return self._channels[topic]

    def close(self) -> None:
        """Write the last chunk and the index."""
        self._writer.finish()
        self._file.close()


class LiveView:
    """The derived channels served over the Foxglove WebSocket protocol on ``host``:``port``: a
    robot's advertised from the start (a viewer can subscribe before the first run), a fleet's
    agents' poses as each agent first appears."""

    def __init__(self, name: str, host: str = "127.0.0.1", port: int = 8765, fleet: bool = False):
        import foxglove

        self._foxglove = foxglove
        self._context = foxglove.Context()
        self._derivation = derivation(name, fleet)
        self._channels: dict[str, foxglove.Channel] = {}
        for kind in () if fleet else channels.DERIVED:  # before the server: a viewer sees them all at once
            self._channel(channels.derived_topic(name, kind))
        self.server = foxglove.start_server(name=f"zenoh-hil {name}", host=host, port=port, context=self._context)

    def _channel(self, topic: str):
        if topic not in self._channels:
            self._channels[topic] = self._foxglove.Channel(topic, schema=channels.derived_schema(topic),
                                                           message_encoding="protobuf",
                                                           context=self._context)
        return self._channels[topic]

    @property
    def port(self) -> int:
        return self.server.port

    def add(self, record: Record) -> None:
        for topic, data, _ in self._derivation.feed(record):
            self._channel(topic).log(data, log_time=time.time_ns())

    def close(self) -> None:
        self.server.stop()


class Tap:
    """Everything robot ``name``'s agents publish on the keys of hil.recording.channels.RAW (or
    fleet ``name``'s agents and launcher, on those of FLEET), seen on ``session``, handed to
    ``sinks`` in order of receipt on a thread of its own; ``on_figures`` is called after each run's
    figures (a fleet's: after all its runs'). One subscriber per key, not one on ``hil/<id>/**``:
    under access control a controller may subscribe to its robot's keys only."""

    def __init__(self, session: zenoh.Session, name: str, sinks: list[Sink],
                 on_figures: Callable[[], object] = lambda: None, fleet: bool = False):
        self.sinks, self.on_figures = sinks, on_figures
        self.ends = RunEnds(name, fleet)
        self.last_arrival = time.monotonic()
        self._queue: queue.SimpleQueue = queue.SimpleQueue()
        self._thread = threading.Thread(target=self._drain, name="hil-record", daemon=True)
        self._thread.start()
        agents = keys.fleet_agents(name)
        wanted = ([keys.states(agents), keys.summary(agents), keys.fleet_record(name)] if fleet
                  else [f"hil/{name}/{kind}" for kind in channels.RAW])
        self._subscribers = [session.declare_subscriber(key, self._arrive) for key in wanted]

    def _arrive(self, sample: zenoh.Sample) -> None:
        self.last_arrival = time.monotonic()
        self._queue.put(Record(str(sample.key_expr), sample.payload.to_bytes(), time.time_ns()))

    def settle(self, quiet: float = 0.5, most: float = 5.0) -> None:
        """Go on listening until nothing has arrived for ``quiet`` [s] (at most ``most`` [s]): each key
        has its own subscriber, and what a run sent last on one key (its last trace batch) may come
        in after what ends it on another (its summary)."""
        deadline = time.monotonic() + most
        while (wait := self.last_arrival + quiet - time.monotonic()) > 0 and time.monotonic() < deadline:
            time.sleep(min(wait, max(0.0, deadline - time.monotonic())))

    def _drain(self) -> None:
        while (record := self._queue.get()) is not None:
            for sink in self.sinks:
                try:
                    sink.add(record)
                except Exception:  # a sink's failure must not stop the others, nor the run
                    log.exception("recording %s failed", record.key)
            if self.ends.ended(record):
                self.on_figures()

    def close(self) -> None:
        """Stop listening and hand over what is queued (the sinks' owner closes them)."""
        for subscriber in self._subscribers:
            subscriber.undeclare()
        self._queue.put(None)
        self._thread.join()


class RunEnds:
    """Which records end a run: a robot's run once the recorder has both the controller's figures
    and the robot agent's summary (they come over different links); a fleet's runs all at once,
    with the launcher's record of their figures."""

    def __init__(self, name: str, fleet: bool):
        self.fleet = fleet
        self.figures_key = keys.fleet_record(name) if fleet else keys.figures(name)
        self.summary_key = keys.summary(name)
        self.halves: dict[int, set[str]] = {}

    def ended(self, record: Record) -> bool:
        if self.fleet:
            described, _ = unpack(record.payload, FleetRecord) if record.key == self.figures_key else (None, None)
            return described is not None and described.figures is not None
        if record.key == self.figures_key:
            msg, _ = unpack(record.payload, RunFigures)
        elif record.key == self.summary_key:
            msg, _ = unpack(record.payload, RobotSummary | RunEnded)
        else:
            return False
        if msg is None:
            return False
        halves = self.halves.setdefault(msg.run, set())
        before = len(halves)
        halves.add(record.key)
        return before == 1 and len(halves) == 2  # the second of the two, the first time


def record_results(path: str | Path, robot_id: str, results: list, scenarios: list[dict]) -> None:
    """Write in-process runs (hil.mobile.sim.RunResult, with their messages kept) as the recorder
    would have recorded them over the network: run i's descriptor (with ``scenarios[i]``), its
    states and commands as sent, its trace, both sides' summaries and its figures."""
    recording = McapFile(path, robot_id)
    try:
        for run, (result, scenario) in enumerate(zip(results, scenarios)):
            for key, payload in _run_messages(run, robot_id, result, scenario):
                recording.add(Record(key, payload, time.time_ns()))
    finally:
        recording.close()


def _run_messages(run: int, robot_id: str, result, scenario: dict) -> Iterable[tuple[str, bytes]]:
    desc, figures = result.descriptor, result.figures
    robot, controller = result.summaries
    yield keys.descriptor(robot_id), pack(RunDescribed(run=run, start_step=0, descriptor=desc.to_dict(),
                                                       scenario=scenario))
    for key, msg in result.published:
        yield key, messages.encode(msg, run)
    trace = result.robot
    yield keys.trace(robot_id), pack(TraceBatch(run=run, k0=0, t=trace.t, q=trace.q, q_ref=trace.q_ref, u=trace.u))
    netem = {str(p["version"]): p["netem"]["ca"] for p in figures["phases"]}
    summary = RobotFigures.model_validate({**robot, "dropped_ticks": {}, "netem": figures["netem"]["ca"],
                                           "netem_phases": netem, "wall_time_s": 0.0})
    yield keys.summary(robot_id), pack(RobotSummary(run=run, robot=summary))
    yield keys.figures(robot_id), pack(RunFigures(run=run, figures=figures, controller=controller))
