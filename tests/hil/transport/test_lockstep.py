"""The lockstep schedule (hil.transport.lockstep), with agents that only record what they are asked."""

import pytest

from hil.transport import lockstep


class Robot:
    def __init__(self, log):
        self.log, self.seq = log, 0

    def sense(self, k):
        self.log.append(("sense", k))
        self.seq += k % 2  # a state on every other step

    def record(self, k):
        self.log.append(("record", k))

    def actuate(self, k):
        self.log.append(("actuate", k))


class Controller:
    def __init__(self, log):
        self.log, self.seq = log, 0

    def receive(self, k):
        self.log.append(("receive", k))
        self.seq += 1

    def advance(self, k):
        self.log.append(("advance", k))


class Peer:
    """A peer that logs the hand-overs and waits it is given."""

    def __init__(self, log):
        self.log = log

    def hand_over(self, event):
        self.log.append(("hand over", event.k))

    def wait(self, event):
        self.log.append(("await", event.k))


def _begin(log, side):
    return lambda k: log.append((f"begin {side}", k))


def test_in_process_orders_each_step_sense_record_receive_advance_actuate():
    log = []
    robot = lockstep.robot_side(Robot(log), 3, _begin(log, "robot"))
    controller = lockstep.controller_side(Controller(log), 3, _begin(log, "controller"))
    lockstep.in_process(robot, controller)
    calls = [c for c in log if not c[0].startswith("begin")]
    assert calls == [(name, k) for k in range(3) for name in ("sense", "record", "receive", "advance", "actuate")]
    for k in range(3):  # each side begins step k before its first phase of it
        assert log.index(("begin robot", k)) < log.index(("sense", k))
        assert log.index(("begin controller", k)) < log.index(("receive", k))


def test_over_hands_over_what_was_sent_and_waits_where_the_schedule_says():
    log, events = [], []

    class Peer:
        def hand_over(self, event):
            events.append(event)

        def wait(self, event):
            events.append(event)

    lockstep.over(lockstep.robot_side(Robot(log), 2, lambda k: None), Peer())
    assert events == [lockstep.HandOver(0, 0), lockstep.Await(0), lockstep.HandOver(1, 1), lockstep.Await(1)]
    events.clear()
    lockstep.over(lockstep.controller_side(Controller(log), 2, lambda k: None), Peer())
    assert events == [lockstep.Await(0), lockstep.HandOver(0, 1), lockstep.Await(1), lockstep.HandOver(1, 2)]


def test_two_sides_that_both_wait_first_are_a_deadlock_not_a_hang():
    waits = lockstep.controller_side(Controller([]), 2, lambda k: None)
    with pytest.raises(RuntimeError, match="waits for a side that cannot hand over"):
        lockstep.in_process(waits, lockstep.controller_side(Controller([]), 2, lambda k: None))


def test_a_side_that_ends_early_is_reported():
    short = lockstep.controller_side(Controller([]), 1, lambda k: None)
    with pytest.raises(RuntimeError, match="step 1"):
        lockstep.in_process(lockstep.robot_side(Robot([]), 2, lambda k: None), short)


def test_the_controller_hands_over_before_it_advances_its_compensator():
    """advance(k) sends nothing, so the robot need not wait for it (it runs while the robot actuates)."""
    log = []
    lockstep.over(lockstep.controller_side(Controller(log), 1, lambda k: None), Peer(log))
    assert log == [("await", 0), ("receive", 0), ("hand over", 0), ("advance", 0)]


def test_the_robot_hands_over_before_it_records_its_sample():
    """record(k) sends nothing, so the controller need not wait for it (it runs while the controller steps)."""
    log = []
    lockstep.over(lockstep.robot_side(Robot(log), 1, lambda k: None), Peer(log))
    assert log == [("sense", 0), ("hand over", 0), ("record", 0), ("await", 0), ("actuate", 0)]


def test_a_robot_that_sends_while_it_records_is_refused():
    class Recording(Robot):
        def record(self, k):
            self.seq += 1  # a state the hand-over did not count

    with pytest.raises(RuntimeError, match="robot sent after its hand-over of step 0"):
        lockstep.in_process(lockstep.robot_side(Recording([]), 2, lambda k: None),
                            lockstep.controller_side(Controller([]), 2, lambda k: None))


def test_a_controller_that_sends_while_it_advances_is_refused():
    class Sending(Controller):
        def advance(self, k):
            self.seq += 1  # a command the hand-over did not count

    with pytest.raises(RuntimeError, match="sent after its hand-over of step 0"):
        lockstep.in_process(lockstep.robot_side(Robot([]), 2, lambda k: None),
                            lockstep.controller_side(Sending([]), 2, lambda k: None))
