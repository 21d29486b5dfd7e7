"""A recording's runs and their figures, recomputed from the recorded messages (``hil report``).

For each run the recording holds its descriptors (``RunDescribed``), the state and command
messages, the robot's trace (``TraceBatch``), the robot agent's summary and the controller's
``RunFigures``. The report recomputes, with the agents' own code (RobotTrace.figures,
hil.control.metrics.run_figures), every figure those messages determine: transmissions and
usage per channel from the states and commands recorded, the events, their inter-event times and
the consecutive ones, the savings, the ISE, the maximum position and heading errors of each half
and L2(u) from the trace, for the run and for each phase. What only a receiving agent knows is
taken from its summary: the counters (messages dropped and why, netem's statistics, clamped
commands, resent states, J0 > 0 and projection steps), the controller's update count and its
estimates, and what the processes add (wall time, ages, lateness, heartbeats, the robot's link).
A run without its figures (still running, or the recording was cut) is listed as incomplete.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from itertools import groupby

from controller_agent.agent import ControllerTrace
from hil.control import metrics
from hil.errors import ConfigError
from hil.mobile.sim import RunResult
from hil.protocol import messages
from hil.protocol.control import (
    FleetRecord,
    RobotSummary,
    RunDescribed,
    RunEnded,
    RunFigures,
    TraceBatch,
    unpack,
)
from hil.protocol.descriptor import RunDescriptor
from hil.recording.channels import kind
from hil.recording.derive import Record, unpacked_map
from hil.scenarios import Scenario
from robot_agent.agent import RobotTrace


@dataclass
class RecordedRun:
    """What a recording holds of one run."""

    run: int
    versions: list[tuple[int, RunDescriptor]] = field(default_factory=list)  # (start step, descriptor)
    scenario: dict = field(default_factory=dict)
    states: dict[int, messages.StateMsg] = field(default_factory=dict)  # by sequence number
    commands: dict[int, messages.CommandMsg] = field(default_factory=dict)
    batches: list[TraceBatch] = field(default_factory=list)
    robot: dict | None = None  # the robot agent's summary (RobotFigures)
    figures: dict | None = None  # as the controller reported them
    controller: dict | None = None  # the controller side's summary
    ended: str | None = None  # why the robot agent ended it, if it did
    recomputed: dict | None = field(default=None, init=False, repr=False)  # ``figures``, once computed

    @property
    def descriptor(self) -> RunDescriptor:
        return self.versions[0][1]

    def missing(self) -> str | None:
        """What the recording lacks for the run's figures, or None."""
        if not self.versions:
            return "no descriptor (the recording started during the run)"
        if self.ended:
            return f"the robot agent ended it: {self.ended}"
        if self.figures is None or self.robot is None or self.controller is None:
            return "no figures (the run did not end while recorded)"
        steps = sum(len(b.t) for b in self.batches)
        if steps != self.descriptor.steps or any(b.k0 != a for a, b in zip(self._starts(), self.batches)):
            return f"trace of {steps} of its {self.descriptor.steps} steps"
        for what, got, key in (("states", self.states, "tx_sensor"), ("commands", self.commands, "tx_actuator")):
            if len(got) != self.figures.get(key):
                return f"{len(got)} of its {self.figures.get(key)} {what} recorded"
        try:
            figures(self)
        except (KeyError, TypeError, ValueError) as exc:  # summaries of the right types but not of this run
            return f"its summaries do not fit together ({type(exc).__name__}: {exc})"
        return None

    def _starts(self) -> list[int]:
        starts, k = [], 0
        for b in self.batches:
            starts.append(k)
            k += len(b.t)
        return starts

    def trace(self) -> RobotTrace:
        """The robot's trace, its ``sent`` the steps of the states recorded."""
        out = RobotTrace()
        for b in self.batches:
            out.t += b.t
            out.q += [tuple(q) for q in b.q]
            out.q_ref += [tuple(q) for q in b.q_ref]
            out.u += [tuple(u) for u in b.u]
        out.sent = [self._step(s.t) for _, s in sorted(self.states.items())]
        return out

    def controller_trace(self) -> ControllerTrace:
        """The controller's transmissions: the step of every command, and the steps with one."""
        out = ControllerTrace()
        out.commands = [self._step(c.t) for _, c in sorted(self.commands.items())]
        out.sent = [k for k, _ in groupby(out.commands)]
        return out

    def _step(self, t: float) -> int:
        return round(t / self.descriptor.dt)


def runs(records: list[Record]) -> list[RecordedRun]:
    """The runs of a recording's records, in the order they started (undecodable messages skipped)."""
    by_run: dict[int, RecordedRun] = {}

    def of(run: int) -> RecordedRun:
        return by_run.setdefault(run, RecordedRun(run))

    for r in records:
        what, run = kind(r.key), _run_of(r.payload)
        if run is None:
            continue
        if what in ("state", "cmd"):
            msg, _ = messages.decode(r.payload, messages.StateMsg if what == "state" else messages.CommandMsg, run)
            if msg is not None:
                (of(run).states if what == "state" else of(run).commands)[msg.seq] = msg
        elif what == "telemetry/descriptor" and (d := unpack(r.payload, RunDescribed)[0]):
            of(run).versions.append((d.start_step, RunDescriptor.from_dict(d.descriptor)))
            of(run).scenario = of(run).scenario or d.scenario
        elif what == "telemetry/trace" and (b := unpack(r.payload, TraceBatch)[0]):
            of(run).batches.append(b)
        elif what == "telemetry/summary":
            summary, _ = unpack(r.payload, RobotSummary)
            ended, _ = unpack(r.payload, RunEnded)
            if summary:
                of(run).robot = summary.robot.model_dump()
            elif ended:
                of(run).ended = ended.error
        elif what == "telemetry/figures" and (f := unpack(r.payload, RunFigures)[0]):
            of(run).figures, of(run).controller = f.figures, f.controller
    for recorded in by_run.values():
        recorded.batches.sort(key=lambda b: b.k0)
    return list(by_run.values())


def _run_of(payload: bytes) -> int | None:
    run = (unpacked_map(payload) or {}).get("run")
    return run if isinstance(run, int) and not isinstance(run, bool) else None


def figures(run: RecordedRun) -> dict:
    """The run's figures, recomputed (module docstring) once; the run must be complete (``missing``,
    which computes them first: the table and the plots take them from there)."""
    if run.recomputed is None:
        run.recomputed = _recompute(run)
    return run.recomputed


def _recompute(run: RecordedRun) -> dict:
    assert run.robot is not None and run.controller is not None and run.figures is not None
    desc, trace, sent = run.descriptor, run.trace(), run.controller_trace()
    errors = trace.errors()
    robot = {**run.robot, **trace.figures(desc.dt, 0, desc.steps, errors)}
    robot["phases"] = [{**p, **trace.figures(desc.dt, p["start_step"], p["end_step"], errors)}
                       for p in run.robot["phases"]]
    controller = {**run.controller, **_commands(sent, 0, desc.steps)}
    controller["phases"] = [{**p, **_commands(sent, p["start_step"], p["end_step"])}
                            for p in run.controller["phases"]]
    by_version = {d.version: d for _, d in run.versions}
    phases = {p["version"]: (by_version[p["version"]], p["netem"]) for p in run.figures["phases"]}
    recomputed = metrics.run_figures(desc, robot, controller, run.figures["netem"], phases)
    return {**run.figures, **recomputed}


def _commands(trace: ControllerTrace, a: int, b: int) -> dict:
    return {"tx_actuator": sum(1 for k in trace.commands if a <= k < b), "sent": [k for k in trace.sent if a <= k < b]}


def result(run: RecordedRun) -> RunResult:
    """The run as ``hil sim`` gives it, for its plots (hil.mobile.plots)."""
    return RunResult(run.descriptor, figures(run), run.trace(), run.controller_trace())


def scenario(recorded: list[RecordedRun]) -> Scenario:
    """The scenario the runs are of, as far as the table needs it (name, title, source, table, the
    thesis's figures of each run)."""
    about = recorded[0].scenario if recorded else {}
    name = about.get("name") or (recorded[0].descriptor.scenario if recorded else "recording")
    return Scenario(name, about.get("title", ""), about.get("source", ""), about.get("table", ""), "robot",
                    [r.descriptor for r in recorded], [r.scenario.get("thesis") or {} for r in recorded])


def fleet(records: list[Record], name: str) -> tuple[Scenario, list[dict], list[str]]:
    """A fleet recording's scenario (reloaded as its launcher ran it), each run's figures merged
    again from its followers' recorded summaries (as ``hil fleet run`` merges them), and what is
    missing for the runs left out."""
    from hil.consensus.fleet import follower_id
    from hil.consensus.process import merged, own_summary
    from hil.scenarios import FLEET, load

    described = [f for r in records if kind(r.key) == "telemetry/fleet" and (f := unpack(r.payload, FleetRecord)[0])]
    if not described:
        raise ConfigError(f"the recording of fleet {name!r} holds no launcher's record (FleetRecord): it started late")
    about = described[0]
    scenario = load(about.scenario, about.overrides, mode=about.mode, zetas=about.zetas, kinds=[FLEET])
    parts: dict[tuple[int, str], dict] = {}
    for r in records:
        if kind(r.key) == "telemetry/summary" and (s := own_summary(name, r.key, r.payload)):
            parts[(s.run, s.agent["id"])] = s.model_dump()
    out, missing, complete = [], [], []
    for n, run in enumerate(scenario.runs):
        ids = [follower_id(i) for i in range(run.graph.size)]
        if not all((n, a) in parts for a in ids):
            missing.append(f"run {n} ({run.label or run.mode}): {sum((n, a) in parts for a in ids)} of its "
                           f"{len(ids)} followers' summaries")
            continue
        out.append(merged(run, [parts[(n, a)] for a in ids], about.processes))
        complete.append(n)
    return _subset(scenario, complete), out, missing


def _subset(scenario: Scenario, indices: list[int]) -> Scenario:
    return Scenario(scenario.name, scenario.title, scenario.source, scenario.table, scenario.kind,
                    [scenario.runs[i] for i in indices],
                    [scenario.thesis[i] if i < len(scenario.thesis) else {} for i in indices])
