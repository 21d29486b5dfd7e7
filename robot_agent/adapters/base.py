"""The adapter interface between the robot agent and a robot, and its conformance checker."""

from __future__ import annotations

import math
import time
from abc import ABC, abstractmethod
from collections.abc import Sequence

Vec = tuple[float, ...]


class RobotAdapter(ABC):
    """A robot as the robot agent sees it.

    ``read`` samples the pose and velocities as the robot's sensors report them, ``truth`` gives
    the true ones where they are known (a twin; None for a real robot), ``command`` sets the input
    held until the next command (already clamped by the agent; an adapter may clamp again, never
    widen), ``advance`` lets simulated time pass (a real robot's time passes by itself), ``close``
    stops the robot.
    """

    realtime = False  # True for a robot whose time passes by itself (then ``advance`` does nothing)

    @abstractmethod
    def read(self) -> tuple[Vec, Vec]:
        """(q = (x [m], y [m], theta [rad]), nu = (v [m/s], w [rad/s]))."""

    @abstractmethod
    def command(self, u: Sequence[float]) -> None:
        """Hold the input u until the next command."""

    @abstractmethod
    def limits(self) -> tuple[float, float]:
        """Symmetric limits of the two inputs."""

    def truth(self) -> tuple[Vec, Vec] | None:
        """The true (q, nu) where the robot knows them (a twin), else None: figures then use ``read``."""
        return None

    def status(self) -> dict:
        """Figures of the link to the robot (packets, drops, battery), as plain data; none for a twin."""
        return {}

    def advance(self, dt: float) -> None:  # noqa: B027  (a hook: a real robot's time passes by itself)
        """Let dt [s] of simulated time pass; real robots need nothing."""

    def close(self) -> None:
        """Stop the robot and release it."""
        self.command((0.0, 0.0))


def check_adapter(adapter: RobotAdapter, dt: float = 0.02) -> None:
    """Raise AssertionError unless ``adapter`` behaves as the robot agent expects.

    Checks: read() (and truth(), where it is known) gives a 3-pose and a 2-velocity of finite floats;
    limits are positive and finite; the robot responds to a command within the limits; under a zero
    command its samples stay finite; close() is accepted. A ``realtime`` robot is given wall-clock time.
    """
    _check_sample(adapter)
    lim = adapter.limits()
    assert len(lim) == 2 and all(math.isfinite(x) and x > 0 for x in lim), f"bad limits {lim}"
    _, nu0 = adapter.read()
    adapter.command((0.5 * lim[0], 0.0))
    _let_pass(adapter, 0.2, dt)
    _, nu1 = adapter.read()
    assert abs(nu1[0] - nu0[0]) > 1e-6, "the robot does not respond to a command"
    adapter.command((0.0, 0.0))
    _let_pass(adapter, 2.0, dt)
    _check_sample(adapter)
    adapter.close()


def _let_pass(adapter: RobotAdapter, duration: float, dt: float) -> None:
    """Let ``duration`` [s] pass for the robot, sampling it every dt."""
    for _ in range(max(1, int(duration / dt))):
        if adapter.realtime:
            time.sleep(dt)
        else:
            adapter.advance(dt)
        _check_sample(adapter)


def _check_sample(adapter: RobotAdapter) -> None:
    samples = [("read", adapter.read())]
    truth = adapter.truth()
    if truth is not None:
        samples.append(("truth", truth))
    for name, (q, nu) in samples:
        assert len(q) == 3 and len(nu) == 2, f"{name}() gave shapes {len(q)}, {len(nu)}"
        assert all(isinstance(x, float) and math.isfinite(x) for x in (*q, *nu)), f"non-finite {name}() {q} {nu}"
