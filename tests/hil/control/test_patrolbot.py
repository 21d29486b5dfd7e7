import math

import pytest

from hil.control import patrolbot as pb
from hil.control.models import VelocityRobot
from hil.protocol.descriptor import RunDescriptor
from robot_agent.adapters.twin import TwinAdapter


def test_commands_go_out_in_whole_mm_per_s_and_deg_per_s():
    assert pb.command_units((0.1234, math.radians(10.6))) == (123, 11)
    assert pb.command_units((-0.0006, math.radians(-0.4))) == (-1, 0)
    v, w = pb.quantised_command((0.1234, math.radians(10.6)))
    assert v == pytest.approx(0.123) and w == pytest.approx(math.radians(11))


def test_wheel_speeds_are_whole_mm_per_s_and_give_v_and_w_as_aria_does():
    # half the rotation's share: 0.1 / 0.0056 = 17.857 mm/s per wheel
    assert pb.wheel_speeds(0.3, 0.1) == (282, 318)
    v, w = pb.from_wheels(282, 318)
    assert v == pytest.approx(0.3) and w == pytest.approx(18 * 0.0056)


def test_a_sip_quantises_position_to_mm_and_heading_to_4096ths_of_a_turn():
    q, nu = pb.quantised_state((0.12345, -0.5004, 0.0023, 0.3, 0.1))
    assert q == pytest.approx((0.123, -0.5, 1 * pb.ANGLE_CONV))
    assert nu == pytest.approx((0.3, 18 * 0.0056))


def test_the_ramp_speeds_up_slows_down_and_reverses_through_zero():
    ramp = pb.Ramp(accel=0.3, decel=0.5)
    assert ramp.toward(0.0, 1.0, 0.1) == pytest.approx(0.03)
    assert ramp.toward(0.5, 0.0, 0.1) == pytest.approx(0.45)
    assert ramp.toward(0.2, -1.0, 0.1) == pytest.approx(0.15)  # slows to zero first
    assert ramp.toward(0.02, -1.0, 0.1) == 0.0
    assert ramp.toward(0.99, 1.0, 0.1) == 1.0
    assert not pb.Ramp().limited and pb.Ramp().toward(0.0, 2.0, 0.01) == 2.0


def test_ideal_sensing_is_the_exact_state():
    assert pb.Sensor().read((1.0, 2.0, 0.5, 0.1, -0.2)) == ((1.0, 2.0, 0.5), (0.1, -0.2))


def test_arcos_sensing_holds_each_sip_until_the_next():
    # a robot at 0.5 m/s along x, read every 20 ms with SIPs every 100 ms
    twin = TwinAdapter(VelocityRobot(theta=(0.0, 0.0, 0.0, 0.0)), (0.0, 0.0, 0.0),
                       sensor=pb.Sensor("arcos", sip_period=0.1))
    twin.x = (0.0, 0.0, 0.0, 0.5, 0.0)  # no damping, no input: constant speed
    seen = []
    for _ in range(11):
        seen.append(twin.read()[0][0])
        twin.advance(0.02)
    assert seen == pytest.approx([0.0] * 5 + [0.05] * 5 + [0.1])
    assert twin.truth()[0][0] == pytest.approx(0.11)


def test_a_sip_between_samples_is_taken_at_its_own_instant():
    twin = TwinAdapter(VelocityRobot(theta=(0.0, 0.0, 0.0, 0.0)), (0.0, 0.0, 0.0),
                       sensor=pb.Sensor("arcos", sip_period=0.03))
    twin.x = (0.0, 0.0, 0.0, 1.0, 0.0)
    twin.read()
    twin.advance(0.02)
    twin.advance(0.02)  # the SIP at 0.03 s falls inside this step
    assert twin.read()[0][0] == pytest.approx(0.03)


def test_odometry_drift_grows_with_distance_not_time():
    still = pb.Sensor("arcos", drift=(0.01, 0.01), seed=3)
    for _ in range(50):
        still.capture((1.0, 1.0, 0.0, 0.0, 0.0))
    assert still.read((1.0, 1.0, 0.0, 0.0, 0.0)) == ((1.0, 1.0, 0.0), (0.0, 0.0))
    offsets = []
    for seed in range(200):  # 1 m travelled in 100 SIPs: the heading offset's variance is 0.01^2 * 1 m
        moving = pb.Sensor("arcos", drift=(0.0, 0.01), seed=seed)
        for i in range(101):
            moving.capture((0.01 * i, 0.0, 0.0, 0.0, 0.0))
        offsets.append(moving._offset[2])
    var = sum(o * o for o in offsets) / len(offsets)
    assert 0.5e-4 < var < 1.5e-4


def test_a_twin_under_arcos_sensing_obeys_commands_in_arcos_units_along_the_patrolbot_ramp():
    desc = RunDescriptor.from_dict({"sensing": "arcos"})
    twin = TwinAdapter.for_run(desc)
    twin.command((0.1234, math.radians(10.6)))
    assert twin.target == pytest.approx((0.123, math.radians(11)))
    twin.advance(0.1)
    assert twin.u == pytest.approx((0.03, math.radians(10)))  # 0.3 m/s^2 and 100 deg/s^2 for 0.1 s
    ideal = TwinAdapter.for_run(RunDescriptor.from_dict({}))
    ideal.command((0.1234, 0.2))
    assert ideal.u == (0.1234, 0.2)
