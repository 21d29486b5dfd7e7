"""``hil record``, ``hil report``, ``hil replay``, and the ``--record``/``--foxglove``/``--plots``
options of the commands that run (docs/recording.md)."""

from __future__ import annotations

import argparse
import contextlib
import json
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

from hil.cli import common
from hil.errors import ConfigError

FOXGLOVE = "127.0.0.1:8765"
READY = "recording"  # the first line hil record prints, once it listens


def register(sub) -> None:
    rec = sub.add_parser("record", help="record everything of a robot id's runs into an MCAP file")
    common.robot_id_option(rec)
    rec.add_argument("--fleet", type=common.robot_id, help="record fleet FLEET's agents and launcher instead "
                     "(hil fleet run --fleet FLEET; through its router)")
    rec.add_argument("file", nargs="?", metavar="FILE.mcap", help="the recording to write (refused if it exists)")
    rec.add_argument("--runs", type=common.count, help="stop after this many runs have ended (default: at Ctrl-C)")
    rec.add_argument("--overwrite", action="store_true", help="replace FILE if it exists")
    rec.add_argument("--foxglove", nargs="?", const=FOXGLOVE, type=common.host_port, metavar="HOST:PORT",
                     help=f"serve a live view over the Foxglove WebSocket protocol (default {FOXGLOVE})")
    common.zenoh_client(rec, role="observer")
    rec.set_defaults(func=cmd_record, agent=True)

    rep = sub.add_parser("report", help="recompute and print a recording's figures (and plot its runs)")
    rep.add_argument("file", metavar="FILE.mcap", help="a recording (hil record, --record)")
    common.json_option(rep, 'print {"runs": [...]} as hil controller --json does')
    rep.add_argument("--plots", metavar="DIR", help="write the PNG figures of hil sim --plots into DIR")
    rep.set_defaults(func=cmd_report)

    rpl = sub.add_parser("replay", help="republish a recording on Zenoh at its recorded timing, under another id")
    rpl.add_argument("file", metavar="FILE.mcap", help="a recording")
    rpl.add_argument("--rate", type=_rate, default=1.0, metavar="X", help="speed: 2 plays twice as fast (default 1)")
    rpl.add_argument("--id", type=common.robot_id, help="the id to publish under (default <recorded id>-replay); "
                     "refused if a robot agent of that id is up")
    common.zenoh_client(rpl)
    rpl.set_defaults(func=cmd_replay)


def recording_options(p: argparse.ArgumentParser, plots: bool = True) -> None:
    """``--record FILE``, ``--foxglove [HOST:PORT]`` and (``plots``) ``--plots DIR`` of a command that runs."""
    p.add_argument("--record", metavar="FILE", help="record the runs into an MCAP file (starts hil record beside)")
    p.add_argument("--foxglove", nargs="?", const=FOXGLOVE, type=common.host_port, metavar="HOST:PORT",
                   help=f"serve a live view over the Foxglove WebSocket protocol (default {FOXGLOVE})")
    if plots:
        p.add_argument("--plots", metavar="DIR", help="write PNG figures of the runs into DIR (from their recording)")


def _rate(text: str) -> float:
    value = common.non_negative(text, "--rate")
    if value == 0:
        raise argparse.ArgumentTypeError(f"--rate must be > 0, got {text!r}")
    return value


def wanted(args: argparse.Namespace) -> bool:
    """Whether the command's options ask for a recorder (``Recorder``)."""
    return bool(args.record or args.foxglove or getattr(args, "plots", None))


def check(args: argparse.Namespace) -> None:
    """Refuse a --record FILE that exists or cannot be made, make the --plots DIR."""
    if getattr(args, "plots", None):
        common.make_directory(args.plots)
    path = args.record
    if path and Path(path).exists():
        raise ConfigError(f"--record {path!r} exists: remove it or name another file")
    if path and not Path(path).resolve().parent.is_dir():
        raise ConfigError(f"--record {path!r}: its directory does not exist")


class Recorder:
    """The ``hil record`` process that ``--record``, ``--foxglove`` and ``--plots`` start beside a
    command that runs (its own process: a recorder in the controller's would take the interpreter
    from the control loop), for ``target`` (``["--id", R]`` or ``["--fleet", F]``), with the Zenoh
    options ``zenoh``. It stops after ``runs`` figures, or at once if the command failed (``finish``)."""

    def __init__(self, args: argparse.Namespace, target: list[str], zenoh: list[str], runs: int,
                 endpoint: str | None = None):
        check(args)
        self.endpoint = endpoint
        self.plots = getattr(args, "plots", None)
        self._temporary = tempfile.TemporaryDirectory(prefix="hil-") if self.plots and not args.record else None
        self.path = str(Path(self._temporary.name) / "runs.mcap") if self._temporary else args.record
        command = [sys.executable, "-m", "hil.cli", "--log-level", args.log_level,
                   *(["--log-file", args.log_file] if args.log_file else []),
                   "record", *target, "--runs", str(runs), *zenoh]
        if args.foxglove:
            command += ["--foxglove", ":".join(map(str, args.foxglove))]
        if self.path:
            command.append(self.path)
        self.proc = subprocess.Popen(command, stdin=subprocess.DEVNULL, stdout=subprocess.PIPE, text=True)
        try:
            ready = self.proc.stdout.readline() if self.proc.stdout else ""
        except BaseException:
            self._stop()
            raise
        if not ready.startswith(READY):
            self._stop()
            raise ConfigError(f"the recorder did not start (exit {self.proc.returncode})")

    @classmethod
    def beside_controller(cls, args: argparse.Namespace, robot_id: str, runs: int) -> Recorder:
        """The recorder of a controller's runs. It reaches both agents: it connects where the
        controller connects and, between peers (which do not route), listens on a loopback port the
        controller connects to as well (``reach``); it presents the ``observer`` role under
        ``--secure``/``--auth``."""
        from hil.transport import zenoh_session

        conf = zenoh_session.config(args)
        mode = json.loads(conf.get_json("mode"))
        connect = zenoh_session.endpoints_in(conf, "connect/endpoints")
        zenoh = ["--zenoh-mode", mode, *[a for e in connect for a in ("--connect", e)]]
        endpoint = f"{'tls' if args.secure else 'tcp'}/127.0.0.1:{common.free_port()}" if mode == "peer" else None
        if endpoint:
            zenoh += ["--listen", endpoint]
        for option in ("secure", "auth", "zenoh_config"):
            if getattr(args, option, None):
                zenoh += [f"--{option.replace('_', '-')}", getattr(args, option)]
        if args.secure or args.auth:
            zenoh += ["--role", "observer"]
        for item in args.cfg:
            zenoh += ["--cfg", item]
        return cls(args, ["--id", robot_id], zenoh, runs, endpoint)

    def reach(self, args: argparse.Namespace) -> None:
        """Have the command's session connect to the recorder too (beside the endpoints it has)."""
        if self.endpoint:
            from hil.transport import zenoh_session

            connect = zenoh_session.endpoints_in(zenoh_session.config(args), "connect/endpoints")
            args.connect = [*connect, self.endpoint]

    def _stop(self) -> None:
        """Ask the recorder to close its file now (SIGTERM); kill it if it does not within 10 s."""
        common.end_process(self.proc, 0)
        if self.proc.stdout:
            self.proc.stdout.close()

    def finish(self, complete: bool) -> bool:
        """Let the recorder close its file (after the last run's figures if every run ended, now
        otherwise), then write the --plots of what it recorded. False (said on stderr) if the
        recorder failed or had not heard every run within 30 s."""
        with contextlib.suppress(subprocess.TimeoutExpired):
            self.proc.wait(timeout=30 if complete else 0)
        lagging = self.proc.poll() is None
        self._stop()
        ok = not lagging and self.proc.returncode == 0
        if complete and not ok:
            why = "had not heard every run within 30 s" if lagging else f"exited {self.proc.returncode}"
            print(f"hil: the recorder {why}: {self.path or 'the live view'} may be incomplete", file=sys.stderr)
        if self.plots and self.path:
            from hil.recording import reader

            for path in _plot(_complete(reader.read(self.path)), self.plots):
                print(f"wrote {path}", file=sys.stderr)
        if self._temporary:
            self._temporary.cleanup()
        return ok or not complete


def cmd_record(args: argparse.Namespace) -> int:
    from hil.recording.recorder import Sink
    from hil.transport import zenoh_session

    if args.fleet and args.id != "r1":
        raise ConfigError(f"--fleet {args.fleet!r} and --id {args.id!r}: give one (a fleet, or a robot)")
    if not args.file and not args.foxglove:
        raise ConfigError("give FILE.mcap to record into, or --foxglove to serve a live view (or both)")
    if args.file and Path(args.file).exists() and not args.overwrite:
        raise ConfigError(f"{args.file!r} exists: name another file or pass --overwrite")
    conf = zenoh_session.config(args)
    name, fleet = args.fleet or args.id, args.fleet is not None
    sinks: list[Sink] = []
    try:
        return _record(args, conf, name, fleet, sinks)
    finally:
        for sink in sinks:  # what was opened is closed, whatever stopped it (Ctrl-C, SIGTERM, a busy port)
            sink.close()


def _record(args: argparse.Namespace, conf, name: str, fleet: bool, sinks: list) -> int:
    from hil.recording.recorder import LiveView, McapFile, Tap
    from hil.transport import zenoh_session

    if args.file:
        try:
            sinks.append(McapFile(args.file, name, overwrite=args.overwrite, fleet=fleet))
        except OSError as exc:
            raise ConfigError(f"cannot write {args.file!r}: {exc.strerror}") from None
    if args.foxglove:
        host, port = args.foxglove
        try:
            live = LiveView(name, host, port, fleet=fleet)
        except RuntimeError as exc:  # foxglove-sdk's: the port is taken, or the host is not this machine's
            raise ConfigError(f"--foxglove {host}:{port}: {exc}") from None
        print(f"hil record: live view on ws://{host}:{live.port} (Foxglove: Open connection)", file=sys.stderr)
        sinks.append(live)
    try:
        session = zenoh_session.open_session(conf, 10.0)
    except zenoh_session.SessionUnavailable as exc:
        return common.fail(args, exc)
    done = threading.Semaphore(0)
    try:
        tap = Tap(session, name, sinks, on_figures=done.release, fleet=fleet)
        print(f"{READY} {'fleet ' if fleet else 'hil/'}{name} into {args.file or 'the live view'}", flush=True)
        try:
            for _ in range(args.runs or 0):
                done.acquire()
            if not args.runs:
                threading.Event().wait()
            tap.settle()
        finally:
            tap.close()
    finally:
        zenoh_session.close_session(session)
    return 0


def _say_if_cut(recording) -> None:
    if not recording.complete:
        print(f"hil report: {recording.path} ends early (a recorder that did not close it): reading its complete "
              f"chunks", file=sys.stderr)


def _complete(recording) -> list:
    """The recording's whole runs; what is missing of the others said on stderr."""
    from hil.recording import report

    _say_if_cut(recording)
    complete = []
    for run in report.runs(recording.records):
        if why := run.missing():
            print(f"hil report: run {run.run}: incomplete ({why})", file=sys.stderr)
        else:
            complete.append(run)
    return complete


def _plot(runs: list, directory: str) -> list[Path]:
    """hil sim --plots's figures of recorded runs, into ``directory``."""
    from hil.mobile import plots
    from hil.recording import report

    return plots.write([report.result(r) for r in runs], directory, report.scenario(runs).name) if runs else []


def cmd_report(args: argparse.Namespace) -> int:
    from hil.recording import reader, report

    recording = reader.read(args.file)
    if recording.fleet:
        return _fleet_report(args, recording)
    if args.plots:
        common.make_directory(args.plots)
    runs = _complete(recording)
    if not runs:
        return common.fail(args, f"{args.file} holds no complete run")
    common.print_figures(args, report.scenario(runs), [report.figures(r) for r in runs])
    for path in _plot(runs, args.plots) if args.plots else []:
        print(f"wrote {path}", file=sys.stderr)
    return 0


def _fleet_report(args: argparse.Namespace, recording) -> int:
    """A fleet's figures, merged again from its followers' recorded summaries."""
    from hil.consensus import report as fleet_table
    from hil.recording import report

    if args.plots:
        raise ConfigError("--plots: a fleet's recording holds its agents' states, not their traces; "
                          "hil sim --plots draws a fleet's figures")
    _say_if_cut(recording)
    scenario, figures, missing = report.fleet(recording.records, recording.fleet)
    for why in missing:
        print(f"hil report: {why}: incomplete", file=sys.stderr)
    if not figures:
        return common.fail(args, f"{args.file} holds no complete run")
    common.print_figures(args, scenario, figures, fleet_table.table)
    return 0


def about(scenario) -> list[dict]:
    """What a recording keeps of the scenario, for each of its runs (the report's table)."""
    head = {"name": scenario.name, "title": scenario.title, "source": scenario.source, "table": scenario.table}
    return [{**head, "thesis": thesis} for thesis in scenario.thesis]


def cmd_replay(args: argparse.Namespace) -> int:
    from hil.protocol import keys
    from hil.recording import reader
    from hil.recording.channels import kind
    from hil.transport import zenoh_session

    recording = reader.read(args.file)
    if recording.fleet:
        raise ConfigError(f"{args.file!r} is a fleet's recording: hil replay replays a robot's")
    if not recording.records:
        return common.fail(args, f"{args.file} holds no message")
    new = args.id or f"{recording.robot_id or 'robot'}-replay"
    try:
        session = zenoh_session.open_session(zenoh_session.config(args), 10.0)
    except zenoh_session.SessionUnavailable as exc:
        return common.fail(args, exc)
    try:
        if list(session.liveliness().get(keys.alive(new, "robot"), timeout=1.0)):
            return common.fail(args, f"refused: a robot agent of id {new!r} is up (replayed commands must "
                               f"never reach a robot); choose another --id")
        records = sorted(recording.records, key=lambda r: r.received)
        first, start = records[0].received, time.monotonic()
        print(f"hil replay: {len(records)} messages under hil/{new}/ at {args.rate:g} x", file=sys.stderr)
        for r in records:
            time.sleep(max(0.0, start + (r.received - first) / 1e9 / args.rate - time.monotonic()))
            session.put(f"hil/{new}/{kind(r.key)}", r.payload)
    finally:
        zenoh_session.close_session(session)
    return 0
