"""The operator's commands on running agents: ``hil channel show|set``, ``hil status``, ``hil estop``.

Each one opens its own Zenoh session and talks to the robot agent, the pair's point of contact:
it answers for itself and relays its controller agents' answers (peers do not route for each
other, and the operator may reach only the robot's host). A change goes to the robot agent, which
coordinates it with the controller (hil.protocol.switching); the request expires on the robot's own clock,
read from its last answer, so a robot agent that reads it late (frozen, say) never applies a
change that was reported as failed. ``ConfigError`` is a bad argument (exit 2: a bad value, an
unknown robot id), ``ConsoleError`` a failure (exit 1).
"""

from __future__ import annotations

import argparse
import json
import socket
import time

import zenoh

from hil.cli import common
from hil.control.regularisation import FORMS
from hil.errors import ConfigError
from hil.protocol import keys
from hil.protocol.control import AgentsAnswer, Answer, ChangeRequest, EStopAnswer, EStopRequest
from hil.protocol.descriptor import CHANNEL_FIELDS, COMPENSATIONS, MODES, RunDescriptor
from hil.transport import zenoh_session
from hil.transport.zenoh_session import SessionUnavailable, answers, close_session, open_session

ASK_TIMEOUT = 2.0  # [s] for a read
SET_TIMEOUT = 3.0  # [s] for the robot agent to read a change and agree it with its controller
CONFIRM_TIMEOUT = 3.0  # [s] after the change's step, for both agents to report it in force


class ConsoleError(Exception):
    """The agents could not do what was asked; the message says why."""


def _tokens(session: zenoh.Session, key: str) -> list[str]:
    return [str(r.ok.key_expr) for r in session.liveliness().get(key, timeout=ASK_TIMEOUT) if r.ok is not None]


def _up(session: zenoh.Session, robot_id: str) -> None:
    """ConfigError unless robot ``robot_id``'s agent is up."""
    if not keys.valid_id(robot_id):
        raise ConfigError(f"--id {robot_id!r} is not a robot id (letters, digits, '-' and '_')")
    if not list(session.info.peers_zid()) and not list(session.info.routers_zid()):
        raise ConsoleError("this session reached no Zenoh peer or router (check --connect; a frozen agent "
                           "does not complete the connection)")
    if not _tokens(session, keys.alive(robot_id, "robot")):
        raise ConfigError(f"--id {robot_id!r}: no robot agent of that id is up "
                          "(hil status lists the agents this host can reach)")


def read(session: zenoh.Session, robot_id: str) -> list[dict]:
    """The pair's state: the robot agent's answer, then its controllers'."""
    _up(session, robot_id)
    for answer in answers(session, keys.channel(robot_id, "robot"), kind=AgentsAnswer):
        return [agent.model_dump() for agent in answer.agents]
    raise ConsoleError(f"robot {robot_id!r} is up but its agent did not answer within {ASK_TIMEOUT:g} s")


def change(session: zenoh.Session, robot_id: str, changes: dict) -> dict:
    """Switch the running pair's channel configuration; the agents' state once both use it.

    Validates the change against the robot's descriptor before anything is sent (ConfigError),
    and raises ConsoleError if the agents did not both apply it (then neither did)."""
    robot, *_ = read(session, robot_id)
    if "descriptor" not in robot:
        raise ConsoleError(f"robot {robot_id!r} is {robot.get('state', 'not running')}: no run to change")
    current = RunDescriptor.from_dict(robot["descriptor"])
    new = current.changed(changes)  # ConfigError names the value
    request = ChangeRequest(from_version=current.version, changes=changes, expires=robot["now"] + SET_TIMEOUT)
    replies = answers(session, keys.channel(robot_id, "robot"), request, SET_TIMEOUT + 1.0, kind=Answer)
    if not replies:
        raise ConsoleError(f"robot {robot_id!r} did not answer the change within {SET_TIMEOUT:g} s; it expires "
                           f"unapplied (version {current.version} stays in force)")
    result = replies[0].model_dump(exclude_none=True)
    if not replies[0].ok:
        raise ConsoleError(f"robot {robot_id!r}: change to version {new.version} failed: {replies[0].error}")
    wait = CONFIRM_TIMEOUT + max(0, result["step"] - robot.get("step", 0)) * current.dt
    deadline = time.monotonic() + wait
    while True:
        agents = read(session, robot_id)
        if in_force(agents, result["version"], result["step"]):
            return {**result, "agents": agents}
        if time.monotonic() > deadline:
            raise ConsoleError(f"robot {robot_id!r}: version {result['version']} was committed for step "
                               f"{result['step']}, but both agents did not report it within {wait:.1f} s (a "
                               "stalled controller agent asks the robot agent for the decision when it "
                               "reaches that step; hil channel show tells what is in force)")
        time.sleep(0.1)


def in_force(agents: list[dict], version: int, step: int) -> bool:
    """The robot agent and a controller agent both run ``version`` since ``step``."""
    def running(role):
        return any(a.get("role") == role and a.get("version") == version and a.get("since_step") == step
                   for a in agents)
    return running("robot") and running("controller")


def status(session: zenoh.Session) -> list[dict]:
    """Every agent up that this session can reach, robots with their controllers."""
    tokens = _tokens(session, keys.alive("*", "**"))
    seen: set[str] = set()
    agents = []
    for answer in answers(session, keys.channel("*", "robot"), kind=AgentsAnswer):
        for agent in map(lambda a: a.model_dump(), answer.agents):
            if agent.get("zid") not in seen:
                seen.add(agent.get("zid"))
                agents.append(agent)
    answered = {(a.get("id"), a.get("role"), a.get("zid")) for a in agents}
    for token in tokens:  # up, but not answering (or a controller its robot cannot reach)
        _, robot_id, _, role, *zid = token.split("/")
        if role == "robot" and not any(a[0] == robot_id and a[1] == "robot" for a in answered):
            agents.append({"id": robot_id, "role": "robot", "state": "not answering"})
        if role == "controller" and (robot_id, "controller", zid[0] if zid else None) not in answered:
            agents.append({"id": robot_id, "role": "controller", "zid": zid[0] if zid else None,
                           "state": "not answering"})
    return sorted(agents, key=lambda a: (a.get("id", ""), a.get("role") != "robot"))


def estop(session: zenoh.Session, robot_id: str, by: str, release: bool = False) -> dict:
    """Ask the robot agent to stop the robot now and refuse runs (or, with ``release``, to serve
    runs again); its answer. ConsoleError if it does not answer."""
    _up(session, robot_id)
    replies = answers(session, keys.estop(robot_id), EStopRequest(by=by[:100], release=release), ASK_TIMEOUT,
                      kind=EStopAnswer)
    if not replies:
        raise ConsoleError(f"robot {robot_id!r} did not answer the e-stop within {ASK_TIMEOUT:g} s")
    return replies[0].model_dump(exclude_none=True)


COLUMNS = (("id", "robot"), ("role", "agent"), ("state", "state"), ("clock", "clock"), ("run", "run"),
           ("version", "version"), ("since_step", "since step"), ("step", "step"))


def format_agents(agents: list[dict]) -> str:
    """A table of agents: who, state, configuration version and the configuration in force,
    then each one's last figures."""
    def cell(value):
        return "-" if value in (None, "") else (f"{value:.4g}" if isinstance(value, float) else str(value))

    rows = [[label for _, label in COLUMNS] + list(CHANNEL_FIELDS)]
    for a in agents:
        config = a.get("config") or {}
        rows.append([cell(a.get(k)) for k, _ in COLUMNS] + [cell(config.get(k)) for k in CHANNEL_FIELDS])
    widths = [max(len(r[i]) for r in rows) for i in range(len(rows[0]))]
    lines = ["  ".join(c.ljust(w) for c, w in zip(r, widths)).rstrip() for r in rows]
    for a in agents:
        if a.get("halted"):
            lines.append(f"{a['id']} {a['role']}: halted ({a['halted']})")
        if a.get("last"):
            figures = ", ".join(f"{k} {cell(v)}" for k, v in a["last"].items())
            lines.append(f"{a['id']} {a['role']}: last run {figures}")
    return "\n".join(lines)


def register(sub) -> None:
    channel = sub.add_parser("channel", help="read or switch a running pair's channel configuration")
    csub = channel.add_subparsers(dest="action", required=True)
    show = csub.add_parser("show", help="both agents' configuration version and channel settings")
    common.robot_id_option(show)
    common.json_option(show, "print the agents' answers as JSON")
    common.zenoh_client(show)
    cset = csub.add_parser("set", help="switch the configuration on both agents at one step boundary")
    common.robot_id_option(cset)
    cset.add_argument("--mode", choices=MODES, help="channel mode")
    cset.add_argument("--zeta", type=common.zeta, help="trigger parameter, in (0, 1)")
    cset.add_argument("--trigger-form", choices=FORMS, help="the triggers' form (docs/robust-triggering.md)")
    cset.add_argument("--trigger-margin", type=common.margin, metavar="M",
                      help='the robust forms\' margin: "auto" or a number >= 0')
    cset.add_argument("--compensation", choices=COMPENSATIONS, help="delay compensation")
    cset.add_argument("--netem-sc", type=common.netem_spec, metavar="SPEC", help='robot-to-controller impairments, '
                      'e.g. "delay 100ms loss 1%%" ("" for none); it replaces the run\'s delay_sc')
    cset.add_argument("--netem-ca", type=common.netem_spec, metavar="SPEC", help="controller-to-robot impairments")
    cset.add_argument("--delay-sc", type=common.seconds, metavar="S", help="robot-to-controller delay [s]")
    cset.add_argument("--delay-ca", type=common.seconds, metavar="S", help="controller-to-robot delay [s]")
    common.json_option(cset, "print the outcome as JSON")
    common.zenoh_client(cset)
    channel.set_defaults(func=cmd_channel)

    st = sub.add_parser("status", help="the agents that are up: clock, mode, version, step, last figures")
    common.json_option(st, "print them as JSON")
    common.zenoh_client(st)
    st.set_defaults(func=cmd_status)

    stop = sub.add_parser("estop", help="stop the robot now (zero velocity; its run ends; no run starts until "
                          "--release)")
    common.robot_id_option(stop)
    stop.add_argument("--release", action="store_true", help="release the e-stop: the robot agent serves runs again")
    common.zenoh_client(stop)
    stop.set_defaults(func=cmd_estop)


def _with_session(args: argparse.Namespace, command) -> int:
    """Open a session for an operator command, run command(session); ConsoleError exits 1."""
    conf = zenoh_session.config(args)
    if json.loads(conf.get_json("transport/unicast/open_timeout")) == 10000:  # Zenoh's default
        conf.insert_json5("transport/unicast/open_timeout", "1500")  # a frozen agent: fail in 1.5 s, not 10
    try:
        session = open_session(conf, 0.0)
    except SessionUnavailable as exc:
        return common.fail(args, exc)
    try:
        return command(session)
    except ConsoleError as exc:
        return common.fail(args, exc)
    finally:
        close_session(session)


def cmd_channel(args: argparse.Namespace) -> int:
    if args.action == "show":
        def show_agents(session):
            agents = read(session, args.id)
            if args.json:
                common.print_json({"id": args.id, "agents": agents})
            else:
                print(format_agents(agents))
            return 0
        return _with_session(args, show_agents)
    changes = {k: getattr(args, k) for k in CHANNEL_FIELDS if getattr(args, k) is not None}
    if not changes:
        raise ConfigError("nothing to change: give --mode, --zeta, --trigger-form, --trigger-margin, --compensation, "
                          "--netem-sc, --netem-ca, --delay-sc or --delay-ca")

    def switch(session):
        result = change(session, args.id, changes)
        if args.json:
            common.print_json(result)
        else:
            settings = " ".join(f"{k}={v!r}" for k, v in changes.items())
            print(f"robot {args.id}: version {result['version']} in force on both agents from step "
                  f"{result['step']} (t = {result['t']:.3f} s): {settings}")
        return 0
    return _with_session(args, switch)


def cmd_status(args: argparse.Namespace) -> int:
    def show_status(session):
        agents = status(session)
        if args.json:
            common.print_json({"agents": agents})
        else:
            print(format_agents(agents) if agents else "no agent is up (that this host can reach)")
        return 0
    return _with_session(args, show_status)


def cmd_estop(args: argparse.Namespace) -> int:
    def stop(session):
        answer = estop(session, args.id, f"hil estop on {socket.gethostname()}", args.release)
        print(f"robot {args.id}: {answer.get('message')}")
        return 0 if answer.get("ok") else 1
    return _with_session(args, stop)
