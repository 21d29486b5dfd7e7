"""What a PatrolBot's sensors report and how its actuators take commands, as ARCOS gives them.

Pure maths, no I/O: one model of sensing and actuation, used by the in-process twin
(``robot_agent.adapters.twin``), by the twin served over ARCOS (``robot_agent.arcos.server``) and by
the fleets' twins (``hil.consensus.fleet``). Sources: ``reference/arcos-protocol.md`` sections 3-5
(docs/patrolbot.md gives each number with its source).

- **Commands** (``command_units``): ARIA sends VEL in whole mm/s and RVEL in whole deg/s.
- **Acceleration profile** (``Ramp``): ARCOS moves each velocity setpoint toward the commanded value at
  the robot's acceleration (speeding up) or deceleration (slowing down), a trapezoidal profile;
  a reversal first slows down to zero.
- **Position servos** (``Servo``): MOVE and HEAD drive an input toward a distance or a heading along
  the same profile, at most the current maximum speed, braking at the deceleration.
- **Measurements** (``Sensor``): ``ideal``: the exact state plus optional white noise at every read;
  ``arcos``: a SIP every ``sip_period`` seconds, of the state then, with white noise and an optional
  odometry drift, quantised as ARCOS reports it (x, y to 1 mm, heading to 2 pi / 4096, wheel speeds
  to 1 mm/s with v = (L + R) / 2 and w = (R - L) / 2 DiffConv, ARIA's formulas); a read between
  SIPs gives the last one.

The odometry drift is a random walk driven by the distance travelled: over a SIP interval in which
the robot moved ds [m], each position offset takes a step of standard deviation
``drift[0] sqrt(ds)`` [m] and the heading offset one of ``drift[1] sqrt(ds)`` [rad], so a robot
standing still does not drift, and the error grows as the square root of the distance.
"""

from __future__ import annotations

import math
import random
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

Vec = tuple[float, ...]

SENSINGS = ("ideal", "arcos")
ANGLE_CONV = 2 * math.pi / 4096  # [rad per SIP heading unit]; ARIA rounds it to 0.001534
DIFF_CONV = 0.0056  # [rad/s per mm/s of the wheels' speed difference, halved] (patrolbot-sh.p)
MM = 0.001  # [m per mm]: the SIP's position unit and VEL's, per second, and the wheel speeds'
SIP_PERIODS = (0.001, 0.255)  # [s] the SIP cycles CONFIG can carry: whole ms, one byte
TIME_EPS = 1e-6  # [s] a SIP instant this close to the end of a step is taken at its end
# the PatrolBot's accelerations as MobileSim's CONFIG reports them (TransAccel/TransDecel 300 mm/s^2,
# RotAccel/RotDecel 100 deg/s^2): speed up, slow down of v [m/s^2], then of w [rad/s^2]
ACCELERATIONS = (0.3, 0.3, math.radians(100.0), math.radians(100.0))
# what MobileSim's CONFIG reports as the largest accelerations (TransAccelTop [mm/s^2], RotAccelTop
# [deg/s^2]; AMRISim's FAKE_*TOP, EmulatePioneer.hh:101-106): SETA/SETRA are capped there
ACCEL_TOPS = (9999, 9999)
SERVO_TOLERANCE = (0.0005, math.radians(0.1))  # [m], [rad] a servo this close to its target stops driving


def command_units(u: Sequence[float]) -> tuple[int, int]:
    """(VEL [mm/s], RVEL [deg/s]) as ARIA sends a command u = (v [m/s], w [rad/s]): whole numbers."""
    return round(u[0] / MM), round(math.degrees(u[1]))


def quantised_command(u: Sequence[float]) -> Vec:
    """The command u = (v [m/s], w [rad/s]) the robot obeys: VEL and RVEL in their units, back in SI."""
    vel, rvel = command_units(u)
    return vel * MM, math.radians(rvel)


def wheel_speeds(v: float, w: float) -> tuple[int, int]:
    """The SIP's (left, right) wheel speeds [whole mm/s] of a robot moving at v [m/s], w [rad/s]."""
    half = w / DIFF_CONV  # [mm/s] each wheel's share of the rotation
    return round(v / MM - half), round(v / MM + half)


def from_wheels(left: int, right: int) -> Vec:
    """(v [m/s], w [rad/s]) from the SIP's wheel speeds [mm/s], as ARIA derives them."""
    return 0.5 * (left + right) * MM, 0.5 * (right - left) * DIFF_CONV


def quantised_state(x: Sequence[float]) -> tuple[Vec, Vec]:
    """(q, nu) of the state x = (x [m], y [m], theta [rad], v [m/s], w [rad/s]) in a SIP's units."""
    q = (round(x[0] / MM) * MM, round(x[1] / MM) * MM, round(x[2] / ANGLE_CONV) * ANGLE_CONV)
    return q, from_wheels(*wheel_speeds(x[3], x[4]))


@dataclass
class Ramp:
    """ARCOS's trapezoidal velocity profile for one input: the setpoint moves toward the goal at
    ``accel`` while speeding up and ``decel`` while slowing down [units/s^2]; inf: at once."""

    accel: float = math.inf
    decel: float = math.inf

    @property
    def limited(self) -> bool:
        return math.isfinite(self.accel) or math.isfinite(self.decel)

    def toward(self, u: float, goal: float, h: float) -> float:
        """The setpoint u moved toward ``goal`` over h [s] (a reversal slows down to zero first)."""
        if u * goal < 0.0:
            goal = 0.0
        step = (self.accel if abs(goal) > abs(u) else self.decel) * h
        return goal if abs(goal - u) <= step else u + math.copysign(step, goal - u)


@dataclass
class Servo:
    """ARCOS's position servo of one input: MOVE's distance [m] or HEAD's heading [rad].

    The goal of the input is the largest speed from which the robot can still stop at ``target`` at
    the deceleration, at most the maximum speed; the input's ``Ramp`` then takes it there, so the
    move is a trapezoidal (or triangular) profile. The servo plans on where the robot would come to
    rest if its input were zeroed now (``rest``: the position plus the velocity times the velocity
    loop's time constant), so the velocity loop's lag does not carry it past the target.
    """

    target: float
    tolerance: float

    def goal(self, rest: float, speed_max: float, decel: float) -> float:
        """The input's goal [units/s] with the robot's rest position at ``rest``."""
        error = self.target - rest
        if abs(error) <= self.tolerance:
            return 0.0
        return math.copysign(min(speed_max, math.sqrt(2.0 * decel * abs(error))), error)


@dataclass
class Sensor:
    """What the robot's sensors report of its true state x = (x, y, theta, v, w).

    Parameters
    ----------
    sensing : ``ideal`` or ``arcos`` (module docstring)
    noise : standard deviations of the white noise on (x [m], y [m], theta [rad], v [m/s], w [rad/s])
    seed : seed of the noise and the drift
    sip_period : [s] between SIPs (``arcos``)
    drift : odometry drift intensities (position [m / sqrt(m)], heading [rad / sqrt(m)]) (``arcos``)

    ``ideal`` draws its noise at each ``read``, as the twin always has; ``arcos`` at each SIP
    (``capture``), so that what a run measures does not depend on how often it reads. The plant's
    integration goes through ``integrate``, which takes the SIPs at their own instants (the n-th at
    n ``sip_period``, counted, so that a clock summed from steps cannot take one twice).
    ``fresh`` says whether the last ``read`` brought a measurement the previous one had not.
    """

    sensing: str = "ideal"
    noise: Vec = (0.0,) * 5
    seed: int = 0
    sip_period: float = 0.1
    drift: Vec = (0.0, 0.0)
    # set in __post_init__, as compiled code needs (hil/native.py)
    _rng: random.Random = field(init=False, repr=False)
    _sip: tuple[Vec, Vec] | None = field(init=False, repr=False)
    _offset: list = field(init=False, repr=False)
    _moved_from: Vec | None = field(init=False, repr=False)
    _next_sip: int = field(init=False, repr=False)
    _captured: int = field(init=False, repr=False)
    _read: int = field(init=False, repr=False)
    fresh: bool = field(init=False)

    def __post_init__(self) -> None:
        self.noise = tuple(self.noise)
        self._rng = random.Random(self.seed)
        self._sip = None
        self._offset = [0.0, 0.0, 0.0]
        self._moved_from = None
        self._next_sip = 1  # the SIP at 0 comes with the first read
        self._captured = 0
        self._read = -1  # SIPs captured at the last read
        self.fresh = True

    def read(self, x: Sequence[float]) -> tuple[Vec, Vec]:
        """(q, nu) as the robot reports them now, its true state being x."""
        if self.sensing == "arcos":
            if self._sip is None:
                self.capture(x)
            assert self._sip is not None, "capture takes a SIP"
            self.fresh, self._read = self._captured != self._read, self._captured
            return self._sip
        if any(self.noise):
            x = tuple(a + self._rng.gauss(0.0, s) if s else a for a, s in zip(x, self.noise))
        return tuple(x[:3]), tuple(x[3:])

    def integrate(self, t0: float, dt: float, x: Vec, step: Callable[[float, Vec, float], Vec],
                  substeps: int = 1) -> Vec:
        """The state after dt [s] from t0, in ``substeps`` equal steps of ``step(t, x, h)`` (x after h
        [s] from t), each split at the SIPs due inside it, which are taken then (``arcos``)."""
        h = dt / substeps
        for i in range(substeps):
            start = t0 + i * h
            end = start + h
            while self._sip_due(end - TIME_EPS):  # a SIP inside this step: integrate up to it
                at = self._next_sip * self.sip_period
                if at > start:
                    x, start = step(start, x, at - start), at
                self._take(x)
            x = step(start, x, h if start == t0 + i * h else end - start)
            if self._sip_due(end + TIME_EPS):
                self._take(x)
        return x

    def _sip_due(self, by: float) -> bool:
        return self.sensing == "arcos" and self._next_sip * self.sip_period < by

    def _take(self, x: Vec) -> None:
        self.capture(x)
        self._next_sip += 1

    def capture(self, x: Sequence[float]) -> None:
        """Take the SIP of the true state x: drift, then noise, then ARCOS's quantisation."""
        if any(self.drift):
            here = (x[0], x[1])
            ds = math.dist(here, self._moved_from) if self._moved_from is not None else 0.0
            self._moved_from = here
            p, h = self.drift
            for i, s in ((0, p), (1, p), (2, h)):
                if s and ds:
                    self._offset[i] += self._rng.gauss(0.0, s * math.sqrt(ds))
        seen = [a + o for a, o in zip(x[:3], self._offset)] + list(x[3:])
        seen = [a + self._rng.gauss(0.0, s) if s else a for a, s in zip(seen, self.noise)]
        self._sip = quantised_state(seen)
        self._captured += 1
