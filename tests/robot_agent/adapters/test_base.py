"""The adapters' conformance checker (robot_agent.adapters.base.check_adapter) refuses what the
robot agent could not drive."""

import math

import pytest

from robot_agent.adapters.base import RobotAdapter, check_adapter


class Point(RobotAdapter):
    """A robot whose speed follows its command at once; ``fault`` breaks one thing."""

    def __init__(self, fault=None):
        self.fault, self.v, self.x = fault, 0.0, 0.0

    def read(self):
        if self.fault == "nan":
            return (math.nan, 0.0, 0.0), (self.v, 0.0)
        if self.fault == "shape":
            return (self.x, 0.0), (self.v, 0.0)
        if self.fault == "int":
            return (0, 0.0, 0.0), (self.v, 0.0)
        return (self.x, 0.0, 0.0), (self.v, 0.0)

    def command(self, u):
        if self.fault != "deaf":
            self.v = float(u[0])

    def limits(self):
        return (0.0, 1.0) if self.fault == "limits" else (1.0, 1.0)

    def advance(self, dt):
        self.x += self.v * dt


def test_a_well_behaved_robot_passes():
    check_adapter(Point())


@pytest.mark.parametrize("fault, message", [
    ("nan", "non-finite read()"),
    ("shape", "read() gave shapes 2, 2"),
    ("int", "non-finite read()"),  # an int where a float belongs is refused too
    ("limits", "bad limits (0.0, 1.0)"),
    ("deaf", "the robot does not respond to a command"),
])
def test_a_robot_the_agent_could_not_drive_is_refused(fault, message):
    with pytest.raises(AssertionError, match=message.replace("(", r"\(").replace(")", r"\)")):
        check_adapter(Point(fault))
