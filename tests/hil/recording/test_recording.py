"""Recordings without a network (hil sim --record): what they hold, the report's figures from them, files
cut short, the derived channels, and garbage in any of it."""

import json
import math
import struct
from pathlib import Path

import msgpack
import pytest
from foxglove import messages as fox
from google.protobuf import descriptor_pb2, descriptor_pool, message_factory
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from hil import scenarios
from hil.errors import ConfigError
from hil.mobile import sim
from hil.protocol import messages
from hil.protocol.control import FleetRecord, RunDescribed, TraceBatch, pack, unpack
from hil.recording import channels, reader, report
from hil.recording.derive import Derivation, FleetDerivation, Record
from hil.recording.recorder import record_results

FUZZ = settings(max_examples=150, deadline=None, derandomize=True, database=None,
                suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])


def _record(path, name, overrides=(), mode=None):
    sc = scenarios.load(name, list(overrides), mode=mode)
    results = [sim.run(d, keep=True) for d in sc.runs]
    record_results(path, sim.ROBOT_ID, results, [{"name": sc.name, "thesis": t} for t in sc.thesis])
    return results


def _json(figures):
    return json.loads(json.dumps(figures).replace("NaN", "null"))


@pytest.mark.parametrize("name, overrides", [
    ("ch5-lemniscate", [("T", 4.0)]),
    ("ch4-loss", [("T", 3.0)]),  # netem's losses: drop counters and resent states
    ("ch5-predictor-circle-noisy", [("T", 3.0)]),
])
def test_the_report_of_an_in_process_recording_gives_the_simulators_figures(tmp_path, name, overrides):
    path = tmp_path / "sim.mcap"
    results = _record(path, name, overrides)
    recording = reader.read(path)
    assert recording.complete and recording.robot_id == sim.ROBOT_ID
    runs = report.runs(recording.records)
    assert [r.missing() for r in runs] == [None] * len(results)
    assert [_json(report.figures(r)) for r in runs] == [_json(r.figures) for r in results]
    for run, result in zip(runs, results):  # and the traces that the plots draw
        assert run.trace().q == result.robot.q and run.trace().sent == result.robot.sent
        assert run.controller_trace().sent == result.controller.sent


BEFORE_FOLD = Path(__file__).parents[2] / "data" / "lockstep-before-fold.mcap"


def test_a_recording_made_before_the_hand_over_was_folded_still_reports():
    """``hil demo --set T=0.4 --mode ca --zeta 0.8 --record`` on the code before the lockstep hand-over
    rode on the channel messages (every hand-over a TickMsg, no ``tick`` in any state or command)."""
    recording = reader.read(BEFORE_FOLD)
    runs = report.runs(recording.records)
    assert len(runs) == 2 and [r.missing() for r in runs] == [None, None]
    assert any(r.key.endswith("/tick/robot") for r in recording.records)
    for run in runs:
        recomputed = report.figures(run)
        assert {k: recomputed[k] for k in run.figures if k != "wall_time_s"} == {
            k: v for k, v in run.figures.items() if k != "wall_time_s"}


BEFORE_GROUPS = Path(__file__).parents[2] / "data" / "fleet-before-groups.mcap"


def test_a_fleet_recording_made_before_the_hosts_grouped_their_states_still_reports():
    """``hil fleet run ch6-consensus --mode ca --set T=0.4 --processes 2 --record`` on the code before
    issue 19's vectorised fleets (one ``hil/fleet-<agent>/state`` per agent and step): its report
    merges the printed figures (the launcher's FleetRecord) again."""
    records = reader.read(BEFORE_GROUPS).records
    assert {r.key for r in records if r.key.endswith("/state")} == {
        f"hil/fleet-{a}/state" for a in ("leader", "f1", "f2", "f3", "f4")}
    printed = [f for r in records if r.key == "hil/fleet/telemetry/fleet"
               and (f := unpack(r.payload, FleetRecord)[0]) and f.figures is not None]
    _, figures, _ = report.fleet(records, "fleet")
    assert len(printed) == 1 and len(figures) == 3 and figures == printed[0].figures


def test_a_file_cut_anywhere_reads_as_a_prefix_of_its_messages(tmp_path):
    path = tmp_path / "sim.mcap"
    _record(path, "ch4-circle", [("T", 2.0)], mode="ca")
    whole = reader.read(path).records
    data = path.read_bytes()
    cut = tmp_path / "cut.mcap"
    for size in sorted({8, 9, 100, *range(8, len(data), len(data) // 23), len(data) - 1}):
        cut.write_bytes(data[:size])
        part = reader.read(cut)
        assert not part.complete and part.records == whole[:len(part.records)]
        report.runs(part.records)  # whatever is missing, the runs are listed, never a crash
    assert len(reader.read(path).records) == len(whole)


def test_a_file_that_is_not_a_recording_is_refused_with_its_name(tmp_path):
    bad = tmp_path / "notes.txt"
    for text in ("not an mcap file at all", "", "\x89MC"):
        bad.write_text(text)
        with pytest.raises(ConfigError, match="notes.txt"):
            reader.read(bad)
    with pytest.raises(ConfigError, match="missing.mcap"):
        reader.read(tmp_path / "missing.mcap")


def test_raw_channels_name_their_wire_fields_in_their_schema():
    wire = msgpack.unpackb(messages.encode(messages.StateMsg(0, 0.0, (0, 0, 0), (0, 0)), 7))
    folded = msgpack.unpackb(messages.encode(messages.StateMsg(0, 0.0, (0, 0, 0), (0, 0)), 7, tick=0))
    name, data = channels.raw_schema("hil/r1/state")
    schema = json.loads(data)
    assert name == "hil.StateMsg" and set(schema["required"]) == set(wire)
    assert set(schema["properties"]) == set(folded) == set(wire) | {"tick"}  # the hand-over is optional
    assert "tick" not in json.loads(channels.raw_schema("hil/r1/state/tick")[1])["properties"]
    assert channels.raw_schema("hil/r1/cmd/tick")[0] == "hil.TickMsg"
    assert json.loads(channels.raw_schema("hil/r1/telemetry/trace")[1])["title"] == "TraceBatch"
    assert channels.raw_schema("hil/r1/something/else")[0] == "hil.Unknown"


def test_the_derived_pose_is_the_robots_planar_pose_at_its_steps_time():
    d = Derivation("r1")
    desc = scenarios.load("ch4-circle").runs[0]
    d.feed(Record("hil/r1/telemetry/descriptor", pack(RunDescribed(run=3, start_step=0, descriptor=desc.to_dict())),
                  10**18))
    batch = TraceBatch(run=3, k0=0, t=[0.0, 0.5], q=[(1.0, 2.0, 0.0), (1.5, 2.5, math.pi / 2)],
                       q_ref=[(1.0, 2.0, 0.0), (1.0, 2.0, 0.0)], u=[(0.1, 0.2), (0.3, 0.4)])
    out = d.feed(Record("hil/r1/telemetry/trace", pack(batch), 10**18 + 5))
    poses = [_decoded(fox.PoseInFrame, data) for topic, data, _ in out if topic == "/r1/pose"]
    assert [at for topic, _, at in out if topic == "/r1/pose"] == [10**18, 10**18 + 500_000_000]
    last = poses[1].pose
    assert (last.position.x, last.position.y) == (1.5, 2.5) and poses[1].frame_id == "world"
    assert math.isclose(last.orientation.z, math.sqrt(0.5)) and math.isclose(last.orientation.w, math.sqrt(0.5))
    errors = [_decoded(fox.Vector3, data) for topic, data, _ in out if topic == "/r1/tracking_error"]
    assert (errors[1].x, errors[1].y) == (0.5, 0.5)


def _decoded(kind, data: bytes):
    """A Foxglove message decoded with the protobuf schema the recording attaches to its channel."""
    schema = kind.get_schema()
    pool = descriptor_pool.DescriptorPool()
    for f in descriptor_pb2.FileDescriptorSet.FromString(schema.data).file:
        pool.Add(f)
    return message_factory.GetMessageClass(pool.FindMessageTypeByName(schema.name)).FromString(data)


_KEYS = st.sampled_from(["hil/r1/state", "hil/r1/cmd", "hil/r1/telemetry/trace", "hil/r1/telemetry/descriptor",
                         "hil/r1/telemetry/summary", "hil/r1/telemetry/figures", "hil/r1/state/tick", "hil/r1/x",
                         "hil/r1/telemetry/fleet", "hil/r1-f1/states", "hil/r1-leader+f1..f2/states"])
_VALUES = st.one_of(st.none(), st.booleans(), st.integers(-(2**63), 2**63 - 1), st.floats(), st.text(max_size=5),
                    st.lists(st.floats(), max_size=3), st.binary(max_size=3 * 72))
_BODIES = st.dictionaries(st.sampled_from(["v", "type", "run", "seq", "t", "k0", "q", "q_ref", "u", "start_step",
                                           "states", "descriptor", "robot", "figures", "fleet", "tags", "dt", "steps"]),
                          _VALUES, max_size=8)
_TRACES = st.builds(lambda run, t: pack(TraceBatch(run=run, k0=0, t=t, q=[(0.0, 0.0, 0.0)] * len(t),
                                                   q_ref=[(0.0, 0.0, 0.0)] * len(t), u=[(0.0, 0.0)] * len(t))),
                    st.integers(0, 3), st.lists(st.floats(allow_nan=False, allow_infinity=False), max_size=3))
_PAYLOADS = st.one_of(st.binary(max_size=64), _BODIES.map(msgpack.packb), _TRACES)


@FUZZ
@given(st.lists(st.tuples(_KEYS, _PAYLOADS), max_size=12))
def test_garbage_derives_nothing_that_breaks_and_reports_nothing_complete(items):
    records = [Record(key, payload, 10**18 + i) for i, (key, payload) in enumerate(items)]
    for d in (Derivation("r1"), FleetDerivation("r1")):
        for r in records:
            for _topic, data, at in d.feed(r):
                assert isinstance(data, bytes) and at >= 0
            d.sample_time(r)
    assert all(run.missing() for run in report.runs(records))


def test_a_fleet_agents_pose_is_placed_at_its_step_and_a_bad_state_derives_nothing():
    d = FleetDerivation("fl")
    record = FleetRecord(fleet="fl", scenario="ch6-consensus", processes=1, tags=[11, 12], dt=[0.05, 0.05],
                         steps=[10, 10])
    assert d.feed(Record("hil/fl/telemetry/fleet", pack(record), 10**18)) == []

    def state(run, k, q, key="hil/fl-f2/states"):
        states = struct.pack("<9d", *q, *[0.0] * 6) if len(q) == 3 else struct.pack(f"<{len(q)}d", *q)
        return Record(key, msgpack.packb({"v": 1, "type": "agent-states", "run": run, "seq": k, "states": states}),
                      10**18 + 7)

    (topic, data, at), = d.feed(state(12, 4, [1.0, 2.0, 0.0]))
    assert topic == "/fl-f2/pose" and at == 10**18 + 10 * 50_000_000 + 4 * 50_000_000  # run 2 after run 1's 0.5 s
    assert _decoded(fox.PoseInFrame, data).pose.position.y == 2.0
    two = d.feed(state(12, 4, [1.0, 2.0, 0.0, *[0.0] * 6, 3.0, 4.0, 0.0, *[0.0] * 6], "hil/fl-leader+f1/states"))
    assert [topic for topic, _, _ in two] == ["/fl-leader/pose", "/fl-f1/pose"]
    assert _decoded(fox.PoseInFrame, two[1][1]).pose.position.x == 3.0
    for bad in (state(12, 4, [math.nan, 0.0, 0.0]), state(12, 4, [1.0]), state(99, 4, [0.0, 0.0, 0.0]),
                state(12, -1, [0.0, 0.0, 0.0]), state(12, 2**63 - 1, [0.0, 0.0, 0.0]),
                state(12, 4, [0.0, 0.0, 0.0], "hil/fl-f1..f2/states"),  # one state for two agents
                state(12, 4, [0.0, 0.0, 0.0], "hil/fl-x/states")):
        assert d.feed(bad) == []
