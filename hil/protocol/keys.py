"""Key expressions, one namespace per robot id (DESIGN.md section 4)."""

from __future__ import annotations


def state(robot: str) -> str:
    """Sensor channel, robot to controller."""
    return f"hil/{robot}/state"


def cmd(robot: str) -> str:
    """Actuator channel, controller to robot."""
    return f"hil/{robot}/cmd"


def run(robot: str) -> str:
    """The robot agent's queryable: a query with a run descriptor starts a run."""
    return f"hil/{robot}/run"


def tick(robot: str, role: str) -> str:
    """Lockstep clock ticks of ``role`` (robot or controller): under that side's channel key
    (``state/tick``, ``cmd/tick``), so that the peer takes both with one subscriber (``received``).
    Whatever else is put under a channel key reaches that subscriber too (and is dropped there, or
    refused by the access control, which lets the peer subscribe to the whole subtree)."""
    if role not in ("robot", "controller"):
        raise ValueError(f"role {role!r} is not robot or controller")
    return f"{state(robot) if role == 'robot' else cmd(robot)}/tick"


def received(channel: str) -> str:
    """What an agent subscribes to for the channel key its FIFO takes (lockstep; the real-time
    controller's states): the key and its sender's ticks."""
    return f"{channel}/**"


def wake(channel: str) -> str:
    """Where an agent's waker puts its session-local deletes, under ``received(channel)``."""
    return f"{channel}/wake"


def summary(robot: str) -> str:
    """The robot agent's figures at the end of a run."""
    return f"hil/{robot}/telemetry/summary"


def trace(robot: str) -> str:
    """The robot agent's per-step trace during a run (``TraceBatch``: what recordings and live views show)."""
    return f"hil/{robot}/telemetry/trace"


def descriptor(robot: str) -> str:
    """The controller agent's run descriptors: version 1 as a run starts, each new version as it takes effect."""
    return f"hil/{robot}/telemetry/descriptor"


def figures(robot: str) -> str:
    """The controller agent's merged figures of each finished run."""
    return f"hil/{robot}/telemetry/figures"


def channel(robot: str, role: str) -> str:
    """An agent's channel queryable: ``robot`` (read both agents, change; the pair's point of
    contact) or ``controller/<session id>`` (read, prepare, commit, abort)."""
    return f"hil/{robot}/channel/{role}"


def heartbeat(robot: str) -> str:
    """The controller agent's heartbeats during a real-time run (safety, not channel traffic)."""
    return f"hil/{robot}/heartbeat"


def estop(robot: str) -> str:
    """The robot agent's e-stop queryable."""
    return f"hil/{robot}/estop"


def alive(robot: str, role: str) -> str:
    """Liveliness token of the robot agent (``role="robot"``), or the key under which each controller
    session declares its own token (``controller/<session id>``); ``controller/**`` watches them."""
    return f"hil/{robot}/alive/{role}"


def history(group: str) -> str:
    """A fleet host's queryable of its group's states, by step (a late subscriber asks it)."""
    return f"hil/{group}/history"


def fleet_record(fleet: str) -> str:
    """The fleet launcher's account of its runs (``FleetRecord``: as they start, and their figures at the end)."""
    return f"hil/{fleet}/telemetry/fleet"


def fleet_agents(fleet: str) -> str:
    """The ids of every agent of fleet ``fleet`` (``<fleet>-leader``, ``<fleet>-f1``, ...), as a key chunk."""
    return f"{fleet}-$*"


def states(group: str) -> str:
    """A fleet host's agents' states at each step (``AgentStatesMsg``), ``group`` from ``fleet_group``."""
    return f"hil/{group}/states"


LEADER_ID = "leader"  # a fleet's leader, among its followers f1, f2, ...


def fleet_group(fleet: str, agents: list[str]) -> str:
    """The id of a group of fleet ``fleet``'s agents (those one host runs), as a key chunk that
    names them: ``<fleet>-`` and, joined by ``+``, ``leader`` and runs of followers ``fA..fB`` or
    ``fA``, in fleet order (``F-leader+f1..f499``). Access control grants a host this chunk's keys,
    so the key itself says which agents' states a message may carry. ValueError on an agent that is
    neither ``leader`` nor a follower ``fN`` as ``follower_number`` reads it."""
    odd = [a for a in agents if a != LEADER_ID and follower_number(a) is None]
    if odd or len(set(agents)) != len(agents):
        raise ValueError(f"fleet agents {agents!r}: not distinct ids among leader, f1, f2, ...")
    numbers = sorted(n for a in agents if (n := follower_number(a)) is not None)
    parts = [LEADER_ID] if LEADER_ID in agents else []
    start = None
    for i, nxt in zip(numbers, [*numbers[1:], None]):
        start = i if start is None else start
        if nxt != i + 1:
            parts.append(f"f{start}" if start == i else f"f{start}..f{i}")
            start = None
    return f"{fleet}-{'+'.join(parts)}"


MAX_GROUP = 100_000  # agents a group's key may name (a key naming more is refused, not expanded)


def group_agents(fleet: str, group: str) -> list[str] | None:
    """The agents ``fleet_group`` named ``group``, in its order; None unless ``group`` is the name
    ``fleet_group`` gives a group of ``fleet``'s agents (of at most MAX_GROUP)."""
    prefix = f"{fleet}-"
    if not group.startswith(prefix) or len(group) == len(prefix):
        return None
    parts = group[len(prefix):].split("+")
    leader = [LEADER_ID] if parts[0] == LEADER_ID else []
    runs = []
    for part in parts[len(leader):]:
        first, dots, end = part.partition("..")
        a, b = follower_number(first), follower_number(end if dots else first)
        if a is None or b is None or b < a:
            return None
        runs.append((a, b))
    if sum(b - a + 1 for a, b in runs) + len(leader) > MAX_GROUP:
        return None
    agents = leader + [f"f{i}" for a, b in runs for i in range(a, b + 1)]
    distinct = len(set(agents)) == len(agents)
    return agents if distinct and fleet_group(fleet, agents) == group else None  # the one name of these agents


def follower_number(agent: str) -> int | None:
    """N of follower id ``fN`` (N >= 1 in ASCII digits, no leading zero), else None."""
    digits = agent[1:]
    ok = agent[:1] == "f" and digits.isdigit() and digits.isascii() and digits[0] != "0"
    return int(digits) if ok else None


def valid_id(robot: str) -> bool:
    """A robot id is one key chunk: letters, digits, '-' and '_'."""
    return bool(robot) and all(c.isalnum() or c in "-_" for c in robot)
